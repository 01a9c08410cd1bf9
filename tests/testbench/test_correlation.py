"""Model-test correlation on synthetic and virtual-rig data with known answers."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from shimmylab import InputError, critical_speeds, eigenvalues, load_source
from shimmylab.cli import run
from shimmylab.testbench.correlation import (
    Mode,
    calibrate,
    correlate,
    extrapolate_damping,
    identify_modes,
    track_mode,
)
from shimmylab.testbench.files import Channel, read_manifest, write_uff


def two_modes(noise=1e-6, seed=0):
    fs = 2000.0
    t = np.arange(4000) / fs
    x = (1e-3 * np.exp(-2 * np.pi * 12 * 0.03 * t) * np.sin(2 * np.pi * 12 * np.sqrt(1 - 9e-4) * t)
         + 4e-4 * np.exp(-2 * np.pi * 40 * 0.1 * t) * np.sin(2 * np.pi * 40 * np.sqrt(0.99) * t))
    x += np.random.default_rng(seed).normal(0, noise, x.size)
    return Channel("a", "velocity", 1 / fs, x, "synthetic")


def test_matrix_pencil_recovers_two_damped_modes():
    modes = identify_modes(two_modes(), order=8)
    m1, m2 = modes[:2]
    assert m1.frequency_hz == pytest.approx(12 * np.sqrt(1 - 9e-4), rel=1e-4)
    assert m1.damping_ratio == pytest.approx(0.03, rel=1e-3)
    assert m1.amplitude == pytest.approx(1e-3, rel=1e-2)
    assert m2.frequency_hz == pytest.approx(40 * np.sqrt(0.99), rel=1e-3)
    assert m2.damping_ratio == pytest.approx(0.1, rel=1e-2)
    assert modes.rank == 8 and modes.svd == "truncated" and modes.samples == 3000
    assert list(modes.to_pandas().columns) == ["frequency_hz", "damping_ratio", "amplitude_m_s"]


def test_truncated_svd_agrees_with_the_full_svd(seed_campaign):
    """The leading singular triplets alone give the same poles as the full SVD."""
    impacts = read_manifest(str(seed_campaign)).impact
    for ch in [two_modes()] + [impacts[i].load() for i in (0, 3)]:
        # 1500 samples (a 1000 x 500 Hankel matrix): the full SVD is the slow route
        fast = identify_modes(ch, order=8, svd="truncated", max_samples=1500)
        full = identify_modes(ch, order=8, svd="full", max_samples=1500)
        for a in list(fast)[:2]:  # the physical modes (strongest)
            b = min(full, key=lambda m: abs(m.frequency_hz - a.frequency_hz))
            assert a.frequency_hz == pytest.approx(b.frequency_hz, rel=1e-10)
            assert a.damping_ratio == pytest.approx(b.damping_ratio, rel=1e-8)
            assert a.amplitude == pytest.approx(b.amplitude, rel=1e-8)


def test_degenerate_records_are_refused_not_linalg_errors(tmp_path):
    zeros = Channel("z", "velocity", 1e-3, np.zeros(2000), "zeros.uff: record 1")
    with pytest.raises(InputError, match="all zeros"):
        identify_modes(zeros)
    with pytest.raises(InputError, match="no oscillation"):
        identify_modes(Channel("c", "velocity", 1e-3, np.full(2000, 2.0), "const"))
    with pytest.raises(InputError, match="order 400: too few samples"):
        identify_modes(two_modes(), order=400, max_samples=1000)
    # a campaign of all-zero impact runs, and one of runs at a single speed
    write_uff(str(tmp_path / "z.uff"), [zeros])
    write_uff(str(tmp_path / "m.uff"), [Channel("z", "velocity", 1 / 2000, two_modes().data)])
    for name, file, speeds, fragment in (("zeros", "z.uff", (90, 100, 110), "all zeros"),
                                         ("one", "m.uff", (100, 100, 100), "all at 100 m/s")):
        (tmp_path / f"{name}.toml").write_text("".join(
            f'[[run]]\nfile = "{file}"\nchannel = "z"\nspeed_m_s = {v}\ntest = "impact"\n'
            for v in speeds))
        with pytest.raises(InputError, match=fragment):
            correlate(load_source(), read_manifest(str(tmp_path / f"{name}.toml")))
    with pytest.raises(InputError, match="1 distinct speed"):
        extrapolate_damping([100, 100, 100], [0.01, 0.02, 0.015])


def test_extrapolation_of_a_linear_damping_trend():
    v = np.array([60.0, 70.0, 80.0, 90.0])
    zeta = 0.002 * (120.0 - v) + np.array([1e-4, -1e-4, 5e-5, -5e-5])
    r = extrapolate_damping(v, zeta)
    assert r.critical_speed_m_s == pytest.approx(120.0, abs=3 * r.std_m_s + 0.5)
    assert 0 < r.std_m_s < 5
    # the fitted line, checked against the closed-form least-squares slope
    slope = np.sum((v - v.mean()) * (zeta - zeta.mean())) / np.sum((v - v.mean()) ** 2)
    assert r.coefficients[0] == pytest.approx(slope, rel=1e-12)
    assert r.critical_speed_m_s == pytest.approx(v.mean() - zeta.mean() / slope, rel=1e-12)
    assert list(r.to_pandas()["speed_m_s"]) == list(v)
    rising = extrapolate_damping(v, 0.01 + 0.001 * v)
    assert np.isnan(rising.critical_speed_m_s)  # damping grows: no crossing ahead
    assert r.method == "fit" and rising.method == "none"


def test_convex_damping_is_extrapolated_with_the_trend_of_the_highest_speeds():
    """A linear fit of all runs that reaches zero inside the tested range, where the measured
    damping is still positive, is not the estimate: the line through the two highest speeds
    is extrapolated, a lower bound of a convex damping curve (the tester's finding: 133.9 m/s
    reported as no crossing, with damping 0.0105 at 140 m/s)."""
    v = np.array([40.0, 80.0, 120.0, 140.0])
    zeta = 0.001 * (150.0 - v) + 3e-5 * (150.0 - v) ** 2     # convex, zero at 150 m/s
    r = extrapolate_damping(v, zeta)
    slope = np.sum((v - v.mean()) * (zeta - zeta.mean())) / np.sum((v - v.mean()) ** 2)
    assert r.fit_zero_m_s == pytest.approx(v.mean() - zeta.mean() / slope, rel=1e-12)
    assert v[0] < r.fit_zero_m_s < v[-1]                     # the fit crosses inside
    secant = 140.0 + zeta[-1] * 20.0 / (zeta[-2] - zeta[-1])
    assert r.method == "highest speeds" and r.lower_bound
    assert r.critical_speed_m_s == pytest.approx(secant, rel=1e-12)
    assert v[-1] < r.critical_speed_m_s < 150.0               # beyond the tests, below the truth
    assert np.isnan(r.std_m_s) and "no statistical uncertainty" in r.note
    assert "inside the tested range" in r.note and "lower bound" in r.note
    assert np.polyval(r.trend_coefficients, r.critical_speed_m_s) == pytest.approx(0, abs=1e-15)
    # repeated runs at the two highest speeds give the line a statistical uncertainty
    rv = np.r_[v, 120.0, 140.0]
    rz = np.r_[zeta, zeta[-2] + 1e-3, zeta[-1] - 1e-3]
    rep = extrapolate_damping(rv, rz)
    assert rep.method == "highest speeds" and 0 < rep.std_m_s < 10
    # a linear trend stays the fit of all runs
    assert extrapolate_damping(v, 0.002 * (150.0 - v) + 1e-4 * np.array([1, -1, 1, -1])
                               ).method == "fit"



def test_highest_speeds_estimate_and_spread_come_from_one_fit_with_unequal_repeats():
    """Two runs at 120 m/s and four at 140 m/s: the estimate is the zero of the least-squares
    line of those six runs and its 1-sigma comes from that line's covariance (recomputed here
    from the normal equations and the implicit-function theorem, not with the library)."""
    v = np.array([40.0, 80.0, 120.0, 120.0, 140.0, 140.0, 140.0, 140.0])
    clean = 0.001 * (150.0 - v) + 3e-5 * (150.0 - v) ** 2
    z = clean + np.array([0.0, 0.0, 8e-4, -2e-4, 6e-4, -1e-4, 3e-4, -9e-4])
    r = extrapolate_damping(v, z)
    assert r.method == "highest speeds" and "repeated runs" in r.note
    x, y = v[2:], z[2:]
    design = np.column_stack([x, np.ones_like(x)])
    gram = design.T @ design
    coef = np.linalg.solve(gram, design.T @ y)                 # [slope, intercept]
    resid = y - design @ coef
    cov = np.linalg.inv(gram) * (resid @ resid) / (x.size - 2)
    zero = -coef[1] / coef[0]
    grad = np.array([-zero / coef[0], -1.0 / coef[0]])         # d zero / d (slope, intercept)
    assert r.critical_speed_m_s == pytest.approx(zero, rel=1e-12)
    assert r.std_m_s == pytest.approx(np.sqrt(grad @ cov @ grad), rel=1e-9)
    assert np.allclose(r.trend_coefficients, coef, rtol=1e-12, atol=0)
    # the line of the runs passes through the two mean dampings (two distinct speeds)
    m120, m140 = z[2:4].mean(), z[4:].mean()
    assert r.critical_speed_m_s == pytest.approx(140.0 + m140 * 20.0 / (m120 - m140), rel=1e-12)
    assert np.isfinite(r.std_m_s) and r.std_m_s > 0

def test_damping_changing_sign_is_interpolated_and_none_is_explained():
    v = [60.0, 80.0, 100.0, 120.0]
    r = extrapolate_damping(v, [0.05, 0.03, 0.01, -0.02])
    assert r.method == "interpolated"
    assert r.critical_speed_m_s == pytest.approx(100.0 + 20.0 * 0.01 / 0.03, rel=1e-12)
    below = extrapolate_damping(v, [-0.01, -0.02, -0.03, -0.04])
    assert below.method == "none" and np.isnan(below.critical_speed_m_s)
    assert "below the tested speeds" in below.note
    rising = extrapolate_damping(v, [0.01, 0.02, 0.03, 0.04])
    assert rising.method == "none" and "does not fall to zero" in rising.note
    # the fit crosses inside but the two highest speeds do not fall: no estimate, said why
    flat = extrapolate_damping([40.0, 80.0, 120.0, 140.0], [0.3, 0.1, 0.02, 0.02])
    assert flat.method == "none" and "does not fall between the two highest" in flat.note
    assert flat.to_dict()["critical_speed_m_s"] is None


def test_correlate_on_a_convexly_falling_rig_campaign(convex_campaign, capsys):
    """The tester's campaign: Table 1 gear at 40, 80, 120, 140 m/s."""
    truth = load_source("xiao2025-table1")
    true_vcr = critical_speeds(truth, nonlinear=False).critical_speed_m_s
    assert run(["test", "correlate", str(convex_campaign), "xiao2025-table1", "--json"]) == 0
    e = json.loads(capsys.readouterr().out)["extrapolation"]
    assert e["method"] == "highest speeds" and e["lower_bound"]
    assert e["fit_zero_m_s"] < 140.0 < e["critical_speed_m_s"] < true_vcr
    assert e["critical_speed_m_s"] > 0.97 * true_vcr
    z = dict(zip(e["speeds_m_s"], e["damping_ratios"], strict=True))
    assert e["critical_speed_m_s"] == pytest.approx(140 + z[140] * 20 / (z[120] - z[140]),
                                                    rel=1e-9)
    assert run(["test", "correlate", str(convex_campaign), "xiao2025-table1"]) == 0
    out = capsys.readouterr().out
    assert "no zero crossing" not in out
    assert ("| test damping, extrapolation of the two highest speeds (120, 140 m/s) | "
            f"{e['critical_speed_m_s']:.2f} (no statistical uncertainty), a lower bound |") in out
    assert f"reaches zero at {e['fit_zero_m_s']:.4g} m/s, inside the tested range" in out


def test_identified_modes_equal_the_true_eigenvalues(seed_campaign):
    truth = load_source(sets=["Csh=80"])
    r = correlate(truth, read_manifest(str(seed_campaign)))
    for row in r.rows:  # the model is the gear that made the data: two routes agree
        assert row.test_frequency_hz == pytest.approx(row.model_frequency_hz, rel=1e-3)
        assert row.test_damping_ratio == pytest.approx(row.model_damping_ratio, rel=1e-2)
    e = eigenvalues(truth, 100.0)
    i = int(np.argmin(np.abs(e.frequency_hz - r.rows[1].test_frequency_hz)))
    assert r.rows[1].test_damping_ratio == pytest.approx(e.damping_ratio[i], rel=1e-2)
    # extrapolated damping: conservative and within 3 % of the true critical speed
    true_vcr = critical_speeds(truth, nonlinear=False).critical_speed_m_s
    pred = r.extrapolation.critical_speed_m_s
    assert 0.97 * true_vcr < pred < true_vcr
    doc = (Path(__file__).resolve().parents[2] / "docs" / "testdata.md").read_text()
    assert f"{pred:.1f} +-" in doc.replace("\n", " ") and f"true {true_vcr:.2f} m/s" in doc
    assert r.calibration is None and r.calibrated_rows == ()
    assert r.to_pandas().shape == (4, 7) and r.to_pandas()["matched"].all()


def test_calibration_recovers_the_damper(seed_campaign):
    r = correlate(load_source(), read_manifest(str(seed_campaign)), fit=["Csh"])
    (p,) = r.calibration.parameters
    assert p.value == pytest.approx(80.0, rel=1e-3) and p.unit == "N m s/rad"
    assert p.ci95[0] < p.value < p.ci95[1]
    # the calibrated gear's critical speed is the true gear's (computed independently)
    true_vcr = critical_speeds(load_source(sets=["Csh=80"]), nonlinear=False).critical_speed_m_s
    assert r.calibrated_critical_speed_m_s == pytest.approx(true_vcr, rel=1e-3)
    assert r.calibration.to_pandas()["name"].tolist() == ["Csh"]
    with pytest.raises(InputError, match="fit: 'Csh' is given 2 times"):
        correlate(load_source(), read_manifest(str(seed_campaign)), fit=["Csh", "Csh"])


def test_fit_of_a_parameter_the_equations_do_not_use_is_refused(seed_campaign, capsys,
                                                                monkeypatch):
    """The tester's finding: ``--fit H`` printed 'calibrated H = 0.31 m (95 % CI -inf to inf)'.
    H enters no equation (its eigenvalues are bit-identical when it doubles): refused by name,
    before any identification; so is Csh under a quadratic damper (no Csh in its equations)."""
    gear = load_source()
    h = gear.values()["H"]
    a, b = eigenvalues(gear, 100.0), eigenvalues(gear.with_values(H=2 * h), 100.0)
    assert np.array_equal(a.frequency_hz, b.frequency_hz)
    assert np.array_equal(a.damping_ratio, b.damping_ratio)
    runs = read_manifest(str(seed_campaign))
    with pytest.raises(InputError, match="^fit H: not used by the equations of model"):
        correlate(gear, runs, fit=["H"])
    with pytest.raises(InputError, match="^names H: not used by the equations"):
        calibrate(gear, [100.0], [Mode(12.0, 0.03, 1.0)], ["H"])
    for extra, fragment in ((["--fit", "H"], "--fit H: not used by the equations"),
                            (["--option", "damper=quadratic", "--set", "Cq=50", "--fit", "Csh"],
                             "--fit Csh: not used by the equations of model xiao2025 with "
                             "tire = point, geometry = exact, force = linear, "
                             "damper = quadratic")):
        assert run(["test", "correlate", str(seed_campaign), *extra]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.count("\n") == 1 and fragment in err, err
    # the calibration itself refuses an interval without sensitivity, whatever lets the name
    # through (here a used_parameters that wrongly says H is used): no infinite interval
    impacts = read_manifest(str(seed_campaign)).impact
    track = track_mode(impacts)
    model = type(gear.model)
    monkeypatch.setattr(model, "used_parameters",
                        lambda self, p, o: frozenset(p), raising=True)
    with pytest.raises(InputError, match="names H: not identifiable from these runs "
                                         r"\(the identified frequencies and damping ratios do "
                                         "not change with it"):
        calibrate(gear, track.speeds_m_s, track.modes, ["H"])


def test_parameters_with_proportional_effects_are_not_identifiable(seed_campaign):
    """K1 and H1 of Table 1 move the modes in fixed proportion (checked here by finite
    differences of the eigenvalues): fitted together their intervals span thousands of
    N/m around 92 (they printed as a result); refused, both named."""
    gear = load_source()
    p = gear.values()

    def moved(name):
        e = eigenvalues(gear.with_values(**{name: p[name] * np.exp(1e-5)}), 100.0)
        return np.r_[e.frequency_hz, e.damping_ratio]

    base = eigenvalues(gear, 100.0)
    base = np.r_[base.frequency_hz, base.damping_ratio]
    dk, dh = moved("K1") - base, moved("H1") - base
    assert np.allclose(dh, 2 * dk, rtol=1e-3, atol=1e-12)    # proportional columns
    impacts = read_manifest(str(seed_campaign)).impact
    track = track_mode(impacts)
    with pytest.raises(InputError, match="names K1, H1: not identifiable from these runs "
                                         r"\(known only to within a factor"):
        calibrate(gear, track.speeds_m_s, track.modes, ["K1", "H1"])


def _mixed_manifest(folder, sigma_campaign, speeds):
    """Impact runs of the sigma campaign at ``speeds`` plus its 15 m/s taxi run (a forced
    response, not a free decay) declared as an impact run at 20 m/s."""
    base = Path(sigma_campaign).parent
    runs = [(f"run-{v}ms-impact.uff", v) for v in speeds] + [("run-15ms.uff", 20)]
    path = folder / "mixed.toml"
    path.write_text("".join(f'[[run]]\nfile = "{(base / f).as_posix()}"\nchannel = "strut_y"\n'
                            f'speed_m_s = {v}\ntest = "impact"\n' for f, v in runs))
    return path


def test_a_run_whose_mode_is_not_the_model_mode_is_flagged_and_excluded(sigma_campaign,
                                                                        tmp_path, capsys):
    """The tester's finding: a taxi record given as an impact run paired test 9.2 Hz with
    model 118.6 Hz and gave a critical speed from its zero damping. Such a pair (frequencies
    more than a factor max_ratio apart) is flagged and left out of the fits: the result is
    that of the impact runs alone."""
    gear = load_source("xiao2025-table2")
    mixed = _mixed_manifest(tmp_path, sigma_campaign, (5, 15, 25))
    r = correlate(gear, read_manifest(str(mixed)), fmax=1000)
    bad = [row for row in r.rows if row.file.endswith("run-15ms.uff")]
    assert [row.matched for row in r.rows if row not in bad] == [True] * 3
    (row,) = bad
    assert not row.matched and row.speed_m_s == 20 and r.excluded == (row,)
    e = eigenvalues(gear, 20.0)                       # the model's modes at 20 m/s
    fm = e.frequency_hz[e.frequency_hz > 0]
    assert np.min(np.abs(fm / row.test_frequency_hz - 1)) > 0.5    # no model mode near it
    assert row.to_dict()["frequency_ratio"] == pytest.approx(
        row.model_frequency_hz / row.test_frequency_hz, rel=1e-12)
    doc = (Path(__file__).resolve().parents[2] / "docs" / "testdata.md").read_text()
    assert (f"gives {row.test_frequency_hz:.2f} Hz against the model's "
            f"{row.model_frequency_hz:.2f} Hz (a factor {row.frequency_ratio:.2f})"
            in doc.replace("\n  ", " ")), "docs/testdata.md: the mode-check example"
    alone = correlate(gear, read_manifest(str(sigma_campaign)), fmax=1000)
    assert r.extrapolation == alone.extrapolation and 20.0 not in r.extrapolation.speeds_m_s
    # the command line: one warning line naming the run, the row flagged, the JSON too
    assert run(["test", "correlate", str(mixed), "xiao2025-table2", "--fmax", "1000"]) == 0
    out, err = capsys.readouterr()
    assert err.count("\n") == 1 and err.startswith("warning: ") and "run-15ms.uff (20 m/s)" in err
    assert f"| 20 | {row.test_frequency_hz:.4f} |" in out and "| no: frequencies a factor" in out
    assert run(["test", "correlate", str(mixed), "xiao2025-table2", "--fmax", "1000",
                "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [x["matched"] for x in data["rows"]] == [True, True, False, True]
    assert data["max_ratio"] == 1.5
    # a looser tolerance takes the run back in (the pair is then used, as before the check)
    loose = correlate(gear, read_manifest(str(mixed)), fmax=1000, max_ratio=100)
    assert loose.excluded == () and 20.0 in loose.extrapolation.speeds_m_s
    # the figure draws the excluded run apart (grey x), not as a test point the fits used
    import matplotlib

    matplotlib.use("Agg")
    from shimmylab.plots.testbench import correlation_figure

    for ax, key in zip(correlation_figure(r).axes[:2],
                       ("test_frequency_hz", "test_damping_ratio"), strict=True):
        lines = {line.get_label(): line for line in ax.get_lines()}
        assert list(lines["test"].get_xdata()) == [x.speed_m_s for x in r.rows if x.matched]
        apart = next(line for name, line in lines.items() if name.startswith("test, not used"))
        assert list(apart.get_ydata()) == [getattr(row, key)]


def test_too_few_runs_matching_the_model_refuse_the_estimate(sigma_campaign, tmp_path, capsys):
    """Two impact runs and the taxi record (the tester's ci_taxi.toml): one run is excluded,
    two are left, too few for the damping extrapolation: refused, the run named."""
    mixed = _mixed_manifest(tmp_path, sigma_campaign, (5, 15))
    with pytest.raises(InputError, match=r"1 of the 3 impact runs identifies no mode within a "
                                         r"factor max_ratio 1.5 of a model mode \(\S*run-15ms"):
        correlate(load_source("xiao2025-table2"), read_manifest(str(mixed)), fmax=1000)
    assert run(["test", "correlate", str(mixed), "xiao2025-table2", "--fmax", "1000"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "factor --max-ratio 1.5" in err
    assert "run-15ms.uff at 20 m/s" in err and "needs at least 3" in err


def test_calibration_of_a_table2_omission(sigma_campaign):
    """The rig gear's relaxation length (not in Table 2) recovered from test data."""
    r = correlate(load_source("xiao2025-table2"), read_manifest(str(sigma_campaign)),
                  fit=["sigma"], fmax=1000)
    (p,) = r.calibration.parameters
    assert p.value == pytest.approx(0.15, rel=0.02)


def test_track_mode_reports_progress(seed_campaign):
    calls = []
    impacts = read_manifest(str(seed_campaign)).impact
    track = track_mode(impacts, progress=lambda *a: calls.append(a))
    assert calls == [("identifying modes", k, 4) for k in range(1, 5)]
    assert list(track.to_pandas()["speed_m_s"]) == [90, 100, 105, 110]


def test_correlate_cli(seed_campaign, capsys, tmp_path):
    fig = tmp_path / "c.png"
    assert run(["test", "correlate", str(seed_campaign), "--fit", "Csh", "--json",
                "--plot", str(fig)]) == 0
    assert fig.read_bytes()[:4] == b"\x89PNG"
    out, err = capsys.readouterr()
    assert err == ""  # no progress bar off a terminal
    data = json.loads(out)
    cal = data["calibration"]
    assert cal["parameters"][0]["name"] == "Csh"
    assert cal["critical_speed_m_s"] > data["extrapolation"]["critical_speed_m_s"]
    assert run(["test", "correlate", str(seed_campaign), "--fit", "Csh"]) == 0
    out = capsys.readouterr().out
    assert "| test damping, linear extrapolation to zero | " in out
    assert f"| calibrated model | {cal['critical_speed_m_s']:.2f} |" in out
    assert f"| model | {data['extrapolation']['model_critical_speed_m_s']:.2f} |" in out


@pytest.mark.parametrize("extra, fragment", [
    (["--fit", "Cshh"], "--fit: unknown parameter 'Cshh'"),
    (["--fit", "Csh", "--fit", "Csh"], "--fit: 'Csh' is given 2 times"),
    (["--fmax", "0"], "--fmax: must be positive"),
    (["--fmax", "nan"], "--fmax: must be a finite"),
    (["--fmin", "-1"], "--fmin: must be at least 0"),
    (["--order", "1"], "--order: must be at least 2"),
    (["--order", "1000"], "--order 1000: too few samples"),
    (["--plot", "c.gif"], "--plot c.gif: unsupported file type"),
    (["--max-ratio", "1"], "--max-ratio: must be greater than 1"),
    (["--max-ratio", "nan"], "--max-ratio: must be a finite"),
])
def test_correlate_bad_input(seed_campaign, capsys, extra, fragment):
    assert run(["test", "correlate", str(seed_campaign), *extra]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and fragment in err, err


def test_result_dicts_are_json_ready_like_every_other_result():
    """A value the identification could not give (NaN) is None in to_dict, as in the Result
    mixin of the other layers, so the --json objects are strict JSON."""
    import json
    import math

    from shimmylab.testbench.correlation import CorrelationRow, DampingExtrapolation, Mode

    nan = math.nan
    row = CorrelationRow(50.0, 11.8, nan, 11.7, 0.05)
    assert row.to_dict()["test_damping_ratio"] is None
    assert row.to_dict()["model_damping_ratio"] == 0.05
    assert row.to_dict()["frequency_ratio"] == pytest.approx(11.8 / 11.7, rel=1e-12)
    assert row.to_dict()["matched"] is True
    mode = Mode(nan, 0.1, 1e-3)
    json.dumps([row.to_dict(), mode.to_dict()], allow_nan=False)
    fit = DampingExtrapolation(critical_speed_m_s=nan, std_m_s=math.inf, coefficients=(1.0, nan),
                               degree=1, speeds_m_s=(10.0, 20.0), damping_ratios=(0.1, nan))
    d = fit.to_dict()
    assert d["critical_speed_m_s"] is None and d["std_m_s"] is None
    assert d["coefficients"] == [1.0, None] and d["damping_ratios"] == [0.1, None]
    json.dumps(d, allow_nan=False)
