"""The V-g-f diagram shows every mode its legend lists."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from shimmylab import load_source  # noqa: E402
from shimmylab.linear.stability import critical_speeds, eigenvalues  # noqa: E402
from shimmylab.plots.stability import vgf_figure  # noqa: E402


def _figure(preset: str):
    gear = load_source(preset)
    result = critical_speeds(gear)
    return gear, result, vgf_figure(gear, result, points=121)


def test_a_mode_on_the_zero_line_is_drawn_over_it_and_said():
    """thota-7dof's longitudinal bending (|damping ratio| ~ 2e-4 on a 0.1 scale) sat under the
    black zero line, listed in the legend and not seen."""
    gear, _, fig = _figure("thota-7dof")
    ax = fig.axes[0]
    zero = next(line for line in ax.get_lines()
                if np.all(np.asarray(line.get_ydata()) == 0) and line.get_label().startswith("_"))
    curves = [line for line in ax.get_lines() if "Hz" in line.get_label()
              and len(line.get_xdata()) > 2]
    assert curves and all(c.get_zorder() > zero.get_zorder() for c in curves)
    flat = [c for c in curves if "on the zero line" in c.get_label()]
    assert [c.get_label().split(" (")[0] for c in flat] == ["longitudinal bending"]
    # the bound the label prints holds on the curve, and it is that mode's own damping
    zeta = np.abs(np.asarray(flat[0].get_ydata(), float))
    bound = float(flat[0].get_label().split("<= ")[1].split(",")[0])
    assert np.nanmax(zeta) <= bound * 1.5
    e = eigenvalues(gear, 50.0)
    f = np.abs(e.eigenvalues.imag) / (2 * np.pi)
    k = int(np.argmin(np.abs(f - 15.5)))
    assert abs(e.eigenvalues[k].real) / abs(e.eigenvalues[k]) <= bound * 1.5


def test_legend_frequencies_are_the_range_each_mode_spans():
    """Table 1's slow lateral-bending mode dips to 7.9 Hz near 22 m/s; the legend said
    9.2-13.7 Hz (its two ends)."""
    _, _, fig = _figure("xiao2025-table1")
    freq = fig.axes[1].get_lines()
    for line in fig.axes[0].get_lines():
        label = line.get_label()
        if "Hz" not in label or "m/s:" in label:
            continue
        lo, hi = (float(x) for x in label.split("(")[1].split(" Hz")[0].split("-"))
        match = next(f for f in freq if f.get_color() == line.get_color())
        y = np.asarray(match.get_ydata(), float)
        assert (lo, hi) == (round(np.nanmin(y), 1), round(np.nanmax(y), 1))
    assert any(float(line.get_label().split("(")[1].split("-")[0]) < 8.5
               for line in fig.axes[0].get_lines() if "lateral bending (" in line.get_label())
