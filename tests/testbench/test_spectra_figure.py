"""`test spectra --plot` marks the peaks the text prints, on an axis that shows them apart.

The figure marked no peak, and its 0-1000 Hz axis put the three peaks of a 20 m/s rig run
(6 to 19 Hz) in the left 2 % of the axis.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from shimmylab.cli import run  # noqa: E402
from shimmylab.plots.testbench import PEAK_SPAN, spectra_figure  # noqa: E402
from shimmylab.testbench.files import Channel, write_csv  # noqa: E402
from shimmylab.testbench.spectra import amplitude_spectrum, find_peaks  # noqa: E402

FS = 2000.0  # Nyquist 1000 Hz, as the rig's default
TONES = ((6.25, 3e-4), (12.5, 2e-4), (18.75, 1e-4))  # [Hz], [m/s]: on bins of 0.25 Hz


def _channel() -> Channel:
    t = np.arange(0, 4.0, 1 / FS)
    rng = np.random.default_rng(1)
    data = sum(a * np.sin(2 * np.pi * f * t) for f, a in TONES) + rng.normal(0, 1e-7, t.size)
    return Channel("strut_y", "velocity", 1 / FS, data)


def _marks(ax) -> list[tuple[float, str]]:
    return [(float(x.get_xdata()[0]), x.get_label()) for x in ax.get_lines()
            if x.get_marker() == "v"]


def test_the_peaks_are_marked_and_the_axis_ends_at_a_few_times_the_highest():
    s = amplitude_spectrum(_channel())
    found = find_peaks(s, count=3)
    assert sorted(round(p.frequency_hz, 3) for p in found) == [f for f, _ in TONES]
    fig = spectra_figure([("strut_y", s)], title="t", peaks=[found])
    ax = fig.axes[0]
    marks = _marks(ax)
    assert [m[0] for m in marks] == [p.frequency_hz for p in found]
    assert [m[1] for m in marks] == [f"{i + 1}: {p.frequency_hz:.4f} Hz, {p.amplitude:.4g} m/s"
                                     for i, p in enumerate(found)]
    numbers = sorted(t.get_text() for t in ax.texts)
    assert numbers == ["1", "2", "3"]
    top = PEAK_SPAN * max(p.frequency_hz for p in found)
    assert ax.get_xlim() == pytest.approx((0.0, top))
    assert max(ax.get_lines()[0].get_xdata()) <= top  # the spectrum drawn stops there too
    assert "shown to 4 x the highest marked peak" in ax.get_xlabel()
    for p in found:  # every peak well inside the axis, not crammed at its left end
        assert p.frequency_hz / top >= 0.05


def test_a_band_edge_given_is_the_axis_and_no_peaks_draw_the_whole_band():
    s = amplitude_spectrum(_channel())
    found = find_peaks(s, count=3)
    ax = spectra_figure([("strut_y", s)], fmax=300.0, peaks=[found]).axes[0]
    assert max(ax.get_lines()[0].get_xdata()) == pytest.approx(300.0, abs=0.25)
    assert len(_marks(ax)) == 3
    ax = spectra_figure([("strut_y", s)]).axes[0]
    assert max(ax.get_lines()[0].get_xdata()) == pytest.approx(FS / 2)
    assert _marks(ax) == [] and ax.get_xlabel() == "frequency [Hz]"


def test_the_command_marks_the_peaks_it_prints(tmp_path, capsys, monkeypatch):
    import shimmylab.cli.testbench as cli_testbench

    path = tmp_path / "run.csv"
    write_csv(str(path), [_channel()])
    saved = {}
    monkeypatch.setattr(cli_testbench, "save_figure", lambda fig, p: saved.update(fig=fig))
    assert run(["test", "spectra", str(path), "--peaks", "3", "--plot",
                str(tmp_path / "s.png")]) == 0
    printed = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    marks = _marks(saved["fig"].axes[0])
    assert [f"{x:.4f}" for x, _ in marks] == [row[0] for row in printed]
    assert [label.split(", ")[1] for _, label in marks] == [f"{row[2]} {row[3]}"
                                                            for row in printed]
