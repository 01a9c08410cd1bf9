"""The virtual test rig and the campaign commands."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from shimmylab import InputError, load_source
from shimmylab.cli import run
from shimmylab.cli.testbench import progress_bar
from shimmylab.testbench import rig as rig_module
from shimmylab.testbench.files import read_channels, read_manifest
from shimmylab.testbench.rig import rig_campaign
from shimmylab.testbench.spectra import amplitude_spectrum, find_peaks


def _frf(gear, speed, freq):
    """|y / y_g| of the linearised gear at freq [Hz]: an independent, frequency-domain route."""
    from shimmylab.linear.stability import linearisation

    a = linearisation(gear)(np.array([speed]))[0]
    f = gear.model.vector_field
    h = 1e-6
    b = (f(np.zeros(5), speed, gear.values(), gear.options, ground=h)
         - f(np.zeros(5), speed, gear.values(), gear.options, ground=-h)) / (2 * h)
    w = 2j * np.pi * freq
    x = np.linalg.solve(w * np.eye(5) - a, b * w)  # u_g = d y_g / dt
    return abs(x[0])


def test_rig_response_matches_the_frequency_response(campaign):
    runs = read_manifest(str(campaign))
    assert [r.speed_m_s for r in runs] == [10.0, 30.0]
    assert [r.rotation_hz for r in campaign.runs] == pytest.approx(
        [v / (2 * np.pi * 0.5) for v in (10.0, 30.0)])
    gear = load_source("xiao2025-table2")
    for r in runs:
        ch = r.load()
        assert ch.quantity == "velocity" and ch.dt == pytest.approx(1 / 2000)
        f_rot = r.speed_m_s / (2 * np.pi * 0.5)
        peaks = sorted(find_peaks(amplitude_spectrum(ch, quantity="displacement"), count=3),
                       key=lambda pk: pk.frequency_hz)
        for k, pk in enumerate(peaks, start=1):
            assert pk.frequency_hz == pytest.approx(k * f_rot, abs=0.03)  # 0.25 Hz bins
            expected = 1e-4 / k * _frf(gear, r.speed_m_s, k * f_rot)
            assert pk.amplitude == pytest.approx(expected, rel=0.02)


def test_spectra_and_summary_commands(campaign, tmp_path, capsys):
    uff = str(campaign.folder / "run-30ms.uff")
    assert run(["test", "spectra", uff, "--json", "--quantity", "velocity",
                "--plot", str(tmp_path / "s.svg"), "--fmin", "1", "--fmax", "inf"]) == 0
    assert (tmp_path / "s.svg").read_text().lstrip().startswith("<?xml")
    data = json.loads(capsys.readouterr().out)
    (ch,) = data["channels"]
    assert ch["quantity"] == "velocity" and ch["unit"] == "m/s" and data["fmax_hz"] is None
    assert ch["quantity_source"] == "ordinate data type" and ch["detrend"] == "linear"
    amps = [pk["amplitude"] for pk in ch["peaks"]]
    assert amps == sorted(amps, reverse=True) and all(p["frequency_hz"] >= 1
                                                      for p in ch["peaks"])
    dens = tmp_path / "psd.csv"
    assert run(["test", "spectra", uff, "--psd", str(dens), "--plot", str(tmp_path / "s.pdf")]) == 0
    assert (tmp_path / "s.pdf").read_bytes()[:4] == b"%PDF"
    capsys.readouterr()
    rows = list(csv.reader(dens.open()))
    assert rows[0] == ["frequency [Hz]", "strut_y [(m/s)^2/Hz]"]
    f = np.array([float(r[0]) for r in rows[1:]])
    p = np.array([float(r[1]) for r in rows[1:]])
    (measured,) = read_channels(uff)
    assert np.trapezoid(p, f) == pytest.approx(np.var(measured.data), rel=0.05)  # Parseval
    csvfile = str(campaign.folder / "run-30ms.csv")
    assert run(["test", "spectra", csvfile, "--json", "--quantity", "velocity"]) == 0
    same = json.loads(capsys.readouterr().out)["channels"][0]["peaks"][0]
    assert same["amplitude"] == pytest.approx(ch["peaks"][0]["amplitude"], rel=1e-6)
    out = tmp_path / "summary"
    assert run(["test", "summary", str(campaign), "--out", str(out), "--fmax", "100"]) == 0
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [float(r["speed [m/s]"]) for r in rows] == [10.0, 30.0]
    assert float(rows[0]["velocity_ratio [-]"]) == 1.0
    v = [float(r["velocity_amplitude [m/s]"]) for r in rows]
    assert float(rows[1]["velocity_ratio [-]"]) == pytest.approx(v[1] / v[0])
    assert "acceleration_amplitude [m/s^2]" in rows[0]
    assert {"trends.png", "spectra-10ms.png", "spectra-30ms.png", "summary.md"} <= \
        {p.name for p in out.iterdir()}
    assert (out / "trends.png").read_bytes()[:4] == b"\x89PNG"


def test_summary_of_the_default_campaign_takes_no_noise_peak(paper_campaign, tmp_path, capsys):
    """The tester's finding: at 5 m/s the largest acceleration peak in the full band is noise
    near 1 kHz (white velocity noise rises as f); the summary reports the forced harmonic and
    flags the noise peak in the table and the figures."""
    import inspect

    from shimmylab.cli.testbench import test_summary
    from shimmylab.testbench.spectra import NOISE_FACTOR

    assert inspect.signature(test_summary).parameters["min_snr"].default == NOISE_FACTOR
    out = tmp_path / "summ"
    assert run(["test", "summary", str(paper_campaign), "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    rows = list(csv.DictReader((out / "summary.csv").open()))
    slow, fast = rows
    f_rot = 5.0 / (2 * np.pi * 0.5)                  # the flywheel's rotation at 5 m/s
    fa = float(slow["acceleration_frequency [Hz]"])
    assert min(abs(fa - k * f_rot) for k in (1, 2, 3)) < 0.05   # a run-out harmonic
    assert float(slow["acceleration_snr [-]"]) > NOISE_FACTOR
    # the reference is that harmonic: the ratio at 30 m/s by the independent route, the largest
    # peak below 200 Hz (far from the noise) of each run
    a5, a30 = (find_peaks(amplitude_spectrum(r.load(), quantity="acceleration"), count=1,
                          fmax=200.0)[0].amplitude for r in read_manifest(str(paper_campaign)))
    assert float(fast["acceleration_ratio [-]"]) == pytest.approx(a30 / a5, rel=1e-12)
    md = (out / "summary.md").read_text()
    assert "- 5 m/s, acceleration: " in md and f"| {a5:.4g} * |" in md
    assert "standing at least 10 times above the noise floor" in md
    assert {"trends.png", "spectra-5ms.png", "spectra-30ms.png"} <= {p.name for p in out.iterdir()}


@pytest.mark.parametrize("args, fragment", [
    (["test", "spectra", "MISSING.uff"], "no such file"),
    (["test", "spectra", "X.txt"], "unsupported file type"),
    (["test", "spectra", "RUN", "--fmax", "0"], "--fmax: must be positive"),
    (["test", "spectra", "RUN", "--fmax", "nan"], "--fmax: must be a finite number"),
    (["test", "spectra", "RUN", "--fmin", "-1"], "--fmin: must be at least 0"),
    (["test", "spectra", "RUN", "--fmin", "20", "--fmax", "10"], "--fmax: must be above --fmin"),
    (["test", "spectra", "RUN", "--segments", "0"], "--segments: must be at least 1"),
    (["test", "spectra", "RUN", "--peaks", "0"], "--peaks: must be at least 1"),
    (["test", "spectra", "RUN", "--highpass", "-1"], "--highpass: must be at least 0"),
    (["test", "spectra", "RUN", "--highpass", "inf"], "--highpass: must be a finite"),
    (["test", "spectra", "RUN", "--window", "kaiser"], "--window kaiser"),
    (["test", "spectra", "RUN", "--plot", "OUT.gif"], "unsupported file type"),
    (["test", "spectra", "RUN", "--plot", "FOLDER.png"], "is an existing folder"),
    (["test", "spectra", "RUN", "--plot", "AFILE/x.png"], "is not a folder"),
    (["test", "summary", "MISSING.toml", "--out", "OUT"], "no such file"),
    (["test", "summary", "CAMPAIGN", "--out", "OUT", "--fmax", "-3"], "--fmax: must be positive"),
    (["test", "summary", "CAMPAIGN", "--out", "OUT", "--fmax", "nan"], "--fmax: must be a"),
    (["test", "summary", "CAMPAIGN", "--out", "OUT", "--min-snr", "-1"],
     "--min-snr: must be at least 0"),
    (["test", "summary", "CAMPAIGN", "--out", "AFILE"], "exists and is not a folder"),
    (["test", "summary", "CAMPAIGN", "--out", "AFILE/sub"], "is not a folder"),
    (["rig", "simulate", "--out", "OUT", "--speeds", "5,-1"], "--speeds"),
    (["rig", "simulate", "--out", "OUT", "--speeds", "5,5.0"], "--speeds: 5.0, 5.0 m/s repeat"),
    (["rig", "simulate", "--out", "OUT", "--fs", "0"], "--fs: must be positive"),
    (["rig", "simulate", "--out", "OUT", "--fs", "inf"], "--fs: must be a finite"),
    (["rig", "simulate", "--out", "OUT", "--duration", "nan"], "--duration: must be a finite"),
    (["rig", "simulate", "--out", "OUT", "--duration", "0.001"], "--duration x --fs: 2 samples"),
    (["rig", "simulate", "--out", "OUT", "--duration", "1000"], "--duration x --fs: 2002001"),
    (["rig", "simulate", "--out", "OUT", "--noise", "-1"], "--noise: must be at least 0"),
    (["rig", "simulate", "--out", "OUT", "--runout", "nan"], "--runout: must be a finite"),
    (["rig", "simulate", "--out", "OUT", "--radius", "0"], "--radius: must be positive"),
    (["rig", "simulate", "--out", "OUT", "--seed", "-1"], "--seed: must be at least 0"),
    (["rig", "simulate", "--out", "OUT", "--impact", "-0.5"], "--impact: must be at least 0"),
    (["rig", "simulate", "--out", "AFILE"], "--out AFILE: exists and is not a folder"),
    (["rig", "simulate", "--out", "AFILE/sub"], "is not a folder"),
    (["rig", "simulate", "--out", "FULL"], "is not empty and is not a rig campaign"),
])
def test_bad_input(tmp_path, capsys, campaign, args, fragment):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "folder.png").mkdir()
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    subs = {"MISSING": str(tmp_path / "missing"), "OUT": str(tmp_path / "o"),
            "X.txt": str(tmp_path / "x.txt"), "RUN": str(campaign.folder / "run-10ms.uff"),
            "CAMPAIGN": str(campaign), "AFILE": str(tmp_path / "afile"),
            "FOLDER": str(tmp_path / "folder"), "FULL": str(tmp_path / "full")}
    for key, value in subs.items():
        args = [a.replace(key, value) for a in args]
        fragment = fragment.replace(key, value)
    (tmp_path / "x.txt").write_text("1,2\n")
    before = sorted(p.name for p in tmp_path.iterdir())
    code = run(args)
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and fragment in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written
    assert [p.name for p in (tmp_path / "full").iterdir()] == ["notes.txt"]


def test_rig_failure_leaves_nothing(tmp_path, monkeypatch):
    """A failure at the last speed leaves neither the earlier runs nor a folder."""
    real = rig_module.simulate

    def failing(gear, *, speed, **kwargs):
        if speed == 30.0:
            raise InputError("simulated failure")
        return real(gear, speed=speed, **kwargs)

    monkeypatch.setattr(rig_module, "simulate", failing)
    target = tmp_path / "deep" / "rig"
    with pytest.raises(InputError, match="simulated failure"):
        rig_campaign(load_source("xiao2025-table2"), target, speeds=(5.0, 30.0), duration=0.2)
    assert list(tmp_path.iterdir()) == []  # not even the parent it created
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError):
        rig_campaign(load_source("xiao2025-table2"), tmp_path / "empty", speeds=(5.0, 30.0),
                     duration=0.2)
    assert [p.name for p in tmp_path.iterdir()] == ["empty"]
    assert list((tmp_path / "empty").iterdir()) == []


def test_rig_replaces_an_earlier_campaign_whole(tmp_path):
    gear = load_source("xiao2025-table2")
    calls = []
    first = rig_campaign(gear, tmp_path / "c", speeds=(5.0, 10.0), duration=0.2,
                         progress=lambda *a: calls.append(a))
    assert calls == [("simulating runs", 1, 2), ("simulating runs", 2, 2)]
    assert sorted(p.name for p in first.folder.iterdir()) == [
        "campaign.toml", "run-10ms.csv", "run-10ms.uff", "run-5ms.csv", "run-5ms.uff"]
    second = rig_campaign(gear, tmp_path / "c", speeds=(7.0,), duration=0.2)
    assert sorted(p.name for p in second.folder.iterdir()) == [
        "campaign.toml", "run-7ms.csv", "run-7ms.uff"]
    assert [r.speed_m_s for r in read_manifest(str(second))] == [7.0]
    assert [p.name for p in tmp_path.iterdir()] == ["c"]  # no temporary sibling left
    assert list(second.to_pandas()["file"]) == ["run-7ms.uff"]


def test_progress_bar_only_on_a_terminal(tmp_path, capsys):
    from rich.console import Console

    screen = io.StringIO()
    with progress_bar(False, Console(file=screen, force_terminal=True, width=80)) as update:
        assert update is not None
        update("simulating runs", 1, 2)
    assert "simulating runs" in screen.getvalue()
    with progress_bar(True, Console(file=io.StringIO(), force_terminal=True)) as update:
        assert update is None  # --quiet
    with progress_bar(False, Console(file=io.StringIO(), force_terminal=False)) as update:
        assert update is None  # not a terminal
    assert run(["rig", "simulate", "--out", str(tmp_path / "r"), "--speeds", "5",
                "--duration", "0.2"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and "1 runs" in out
