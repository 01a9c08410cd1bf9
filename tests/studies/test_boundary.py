"""Hopf curves without a map, the first Lyapunov coefficient along them, HH/GH points.

Independent routes: numpy's eigenvalues of the linearisation at every point
(exactly on the boundary; at an HH point two pairs on the axis), the one-point
:func:`shimmylab.linear.hopf.lyapunov_coefficient` for the batched l1 (and at
a GH point, where it must vanish and change sign), the exact crossings of
``critical_speeds`` along constant-Fz lines; AUTO-07p's HH and GH points are
compared in ``tests/validation/test_auto_reference.py``.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from shimmylab import critical_speeds, eigenvalues, load_source
from shimmylab.cli import run
from shimmylab.errors import InputError
from shimmylab.linear.hopf import lyapunov_coefficient
from shimmylab.studies.boundary import boundary_curves, hopf_curves
from shimmylab.studies.sweeps import GridAxis

#: the plane where the thota-7dof Hopf curves cross twice and the loop is partly subcritical
V_AXIS = GridAxis("V", 0.5, 100.0, 2)
FZ_AXIS = GridAxis("Fz", 20000.0, 200000.0, 2)


@pytest.fixture(scope="module")
def gear7():
    return load_source("thota-7dof")


@pytest.fixture(scope="module")
def result(gear7):
    return hopf_curves(gear7, V_AXIS, FZ_AXIS)


def pairs_on_axis(gear, speed, fz, tol=1e-9):
    """Eigenvalues (Im > 0) of the linearisation with |Re| < tol |lambda|, by numpy."""
    eigs = eigenvalues(gear.with_values(Fz=fz), speed).eigenvalues
    return eigs[(eigs.imag > 0) & (np.abs(eigs.real) < tol * np.abs(eigs))]


def test_codim_two_points_found(result):
    kinds = [p.kind for p in result.points]
    assert sorted(kinds) == ["GH", "GH", "HH", "HH"]
    assert len(result.curves) == 2 and all(c.kind == "hopf" for c in result.curves)
    for p in result.points:
        assert 0.5 < p.x < 100.0 and 20000.0 < p.y < 200000.0
        assert p.residual < 1e-10
        if p.kind == "HH":                       # where the two curves cross
            assert p.curves == (0, 1) and len(p.frequency_hz) == 2
        else:                                    # GH: on the loop
            assert p.curves == (1,) and len(p.frequency_hz) == 1


def test_hh_points_have_two_pairs_on_the_axis(gear7, result):
    for p in (q for q in result.points if q.kind == "HH"):
        on = pairs_on_axis(gear7, p.x, p.y)
        assert len(on) == 2
        assert np.sort(on.imag / (2 * np.pi)) == pytest.approx(sorted(p.frequency_hz),
                                                              rel=1e-9)
        # and only there: a little off the point along V, one pair leaves the axis
        assert len(pairs_on_axis(gear7, p.x * (1 + 1e-5), p.y)) < 2


def test_gh_points_l1_vanishes_and_changes_sign(gear7, result):
    loop = result.curves[1]
    for p in (q for q in result.points if q.kind == "GH"):
        on = pairs_on_axis(gear7, p.x, p.y)
        assert len(on) == 1
        lam = complex(on[0])
        l1 = lyapunov_coefficient(gear7.with_values(Fz=p.y), p.x, eigenvalue=lam).l1
        scale = np.max(np.abs(loop.l1))
        assert abs(l1) < 1e-10 * scale
        # the loop's neighbouring points have l1 of both signs
        k = int(np.argmin(np.hypot((loop.x - p.x) / 100, (loop.y - p.y) / 1e5)))
        near = loop.l1[max(k - 2, 0):k + 3]
        assert near.min() < 0 < near.max()


def test_every_curve_point_is_on_the_boundary(gear7, result):
    """Traced on a surrogate of A, every point is then polished onto the exact A."""
    for c in result.curves:
        for x, y, f in zip(c.x, c.y, c.frequency, strict=True):
            eigs = eigenvalues(gear7.with_values(Fz=float(y)), float(x)).eigenvalues
            lam = eigs[np.argmin(np.abs(eigs - 2j * np.pi * f))]
            assert abs(lam.real) < 1e-8 * abs(lam)


def test_curves_meet_the_exact_crossings_on_constant_fz_lines(gear7, result):
    for fz in (60000.0, 140000.0):
        exact = [c.speed_m_s for c in critical_speeds(gear7.with_values(Fz=fz), vmin=0.5,
                                                      vmax=100.0, nonlinear=False).crossings
                 if c.kind == "hopf"]
        for v in exact:
            # a curve point within 1 % of the plane of (v, fz), and on the boundary there
            d = min(np.min(np.hypot((c.x - v) / 99.5, (c.y - fz) / 1.8e5))
                    for c in result.curves)
            assert d < 0.02


def test_batched_l1_matches_the_one_point_formula(gear7, result):
    c = result.curves[1]
    idx = np.linspace(0, len(c.x) - 1, 12).astype(int)
    ref = [lyapunov_coefficient(gear7.with_values(Fz=float(c.y[k])), float(c.x[k]),
                                eigenvalue=2j * np.pi * c.frequency[k]).l1 for k in idx]
    assert c.l1[idx] == pytest.approx(ref, rel=1e-8, abs=1e-12 * np.max(np.abs(ref)))


def test_subcritical_part_is_between_the_gh_points(result):
    low, loop = result.curves
    assert not low.subcritical.any()
    assert loop.subcritical.any() and not loop.subcritical.all()
    gh = [p for p in result.points if p.kind == "GH"]
    vlo, vhi = sorted(p.x for p in gh)
    # on the loop's top (high Fz), subcritical exactly between the two GH speeds
    top = loop.y > 150000.0
    inside = (loop.x > vlo) & (loop.x < vhi) & top
    assert np.array_equal(loop.subcritical[top], inside[top])
    assert 0 < result.subcritical_fraction() < 0.5


def test_same_curves_as_boundary_curves(gear7, result):
    curves = boundary_curves(gear7, V_AXIS, FZ_AXIS)
    assert len(curves) == len(result.curves)
    for a, b in zip(curves, result.curves, strict=True):
        assert a.l1 is None and b.l1 is not None
        assert np.allclose(a.x, b.x) and np.allclose(a.y, b.y)


def test_results_are_typed_and_tabular(result):
    d = result.to_dict()
    assert d["xname"] == "V" and d["yunit"] == "N" and len(d["points"]) == 4
    df = result.to_pandas()
    # l1 with <q, q> = 1 over states in m, rad, m/s, rad/s is not dimensionless: its unit
    # "state-scaled" (no SI suffix), its meaning in attrs (was "l1 [-]")
    assert list(df.columns) == ["curve", "kind", "mode", "V", "Fz", "frequency_hz", "l1",
                                "criticality"]
    assert df.attrs["units"]["V"] == "m/s" and df.attrs["units"]["Fz"] == "N"
    assert df.attrs["units"]["l1"] == "state-scaled"
    assert "only its sign" in df.attrs["l1"] and "<q, q> = 1" in df.attrs["l1"]
    assert len(df) == sum(len(c.x) for c in result.curves)
    assert set(df["criticality"]) == {"supercritical", "subcritical"}
    pts = result.points_frame()
    assert list(pts["kind"]) == [p.kind for p in result.points]
    assert "l1" in pts.columns and "only its sign" in pts.attrs["l1"]
    assert pts.attrs["units"]["l1"] == "state-scaled" and "residual_1_s" in pts.columns


def test_no_lyapunov_gives_hh_only(gear7):
    r = hopf_curves(gear7, V_AXIS, FZ_AXIS, lyapunov=False)
    assert sorted(p.kind for p in r.points) == ["HH", "HH"]
    assert all(c.l1 is None for c in r.curves)


def test_on_the_preset_plane_no_codim_two_points(gear7):
    """20-120 kN (the plane of the AUTO curve job): the curves do not cross, all supercritical."""
    r = hopf_curves(gear7, V_AXIS, GridAxis("Fz", 20000.0, 120000.0, 2))
    assert r.points == [] and len(r.curves) == 2
    assert all(not c.subcritical.any() for c in r.curves)


def test_facade(gear7):
    import shimmylab as sl

    g = sl.load("thota-7dof")
    r = g.hopf_curves(V=sl.linspace(0.5, 100, 2), Fz=sl.linspace(20e3, 200e3, 2))
    assert sorted(p.kind for p in r.points) == ["GH", "GH", "HH", "HH"]
    with pytest.raises(InputError, match="speed"):
        g.hopf_curves(Fz=sl.linspace(20e3, 200e3, 2), kpsi=sl.linspace(1e5, 5e5, 2))


def test_figure_marks_subcritical_parts_and_points(result):
    from shimmylab.plots.studies import INSIDE_LABEL, SUBCRITICAL_LABEL, hopf_curves_figure

    fig = hopf_curves_figure(result)
    ax = fig.axes[0]
    labels = ax.get_legend_handles_labels()[1]
    # the loop's subcritical top lies where another mode is already unstable: no
    # hysteresis there, drawn as inside the unstable region
    assert INSIDE_LABEL in labels and SUBCRITICAL_LABEL not in labels
    assert any(lab.startswith("HH") for lab in labels)
    assert any(lab.startswith("GH") for lab in labels)
    texts = [t.get_text() for t in ax.texts]
    assert texts.count("HH") == 2 and texts.count("GH") == 2


def test_boundary_cli(capsys, tmp_path):
    out, pts = tmp_path / "c.csv", tmp_path / "p.csv"
    code = run(["boundary", "thota-7dof", "--grid", "V=0.5:100", "--grid", "Fz=20000:200000",
                "--out", str(out), "--points", str(pts)])
    text = capsys.readouterr().out
    assert code == 0
    assert text.count("HH (Hopf-Hopf)") == 2 and text.count("GH (generalised Hopf") == 2
    assert "subcritical on 14 of 82 points, 0 of them on the stability boundary" in text
    assert "points inside the unstable region (another mode already unstable)" in text
    with open(out) as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["curve [-]", "kind [-]", "mode [-]", "closed [-]", "V [m/s]",
                             "Fz [N]", "frequency [Hz]", "l1 [state-scaled]",
                             "criticality [-]", "inside_unstable [-]"]
    # the rows flagged inside are the curve points where another mode is unstable
    assert sum(r["inside_unstable [-]"] == "true" for r in rows) == 17 + 19
    with open(pts) as fh:
        prow = list(csv.DictReader(fh))
    assert sorted(r["kind [-]"] for r in prow) == ["GH", "GH", "HH", "HH"]
    assert "l1 [state-scaled]" in prow[0] and "l1 [-]" not in prow[0]


@pytest.mark.parametrize("args, fragment", [
    (["--grid", "V=0.5:100"], "--grid"),
    (["--grid", "V=0.5:100", "--grid", "V=1:2"], "--grid"),
    (["--grid", "Fz=2e4:2e5", "--grid", "kpsi=1e5:5e5"], "--speed"),
    (["--grid", "V=0.5:100", "--grid", "Fz=2e4:2e5", "--out", "x.nc"], "--out"),
    (["--grid", "V=0.5:100", "--grid", "Fz=2e4:2e5", "--lines", "1"], "--lines"),
    (["--grid", "V=100:0.5", "--grid", "Fz=2e4:2e5"], "--grid V: must be finite with start < stop"),
    (["--grid", "V=0.5:100", "--grid", "cpsi=-5:100"], "--grid cpsi: cpsi = -5"),
    (["--grid", "V=0.5:1e300", "--grid", "Fz=2e4:2e5"], "--grid V: 1e+300 m/s is beyond"),
])
def test_boundary_cli_bad_input(capsys, tmp_path, args, fragment):
    code = run(["boundary", "thota-7dof", *args])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.startswith("error: ") and fragment in err


def test_plane_of_two_parameters_at_a_fixed_speed():
    """No V axis, no map: seeds from a scan along lines, continuation on the exact A."""
    gear = load_source("thota-5dof")
    r = hopf_curves(gear, GridAxis("kpsi", 1e5, 6e5, 2), GridAxis("cpsi", 20.0, 300.0, 2),
                    speed=30.0)
    assert r.speed == 30.0 and r.xunit == gear.model.Parameters.unit("kpsi")
    assert sorted(p.kind for p in r.points) == ["GH", "HH"]
    for p in r.points:
        g = gear.with_values(kpsi=p.x, cpsi=p.y)
        eigs = eigenvalues(g, 30.0).eigenvalues
        on = eigs[(eigs.imag > 0) & (np.abs(eigs.real) < 1e-9 * np.abs(eigs))]
        assert len(on) == (2 if p.kind == "HH" else 1)
        if p.kind == "GH":
            l1 = lyapunov_coefficient(g, 30.0, eigenvalue=complex(on[0])).l1
            scale = max(np.max(np.abs(c.l1)) for c in r.curves if c.l1 is not None)
            assert abs(l1) < 1e-9 * scale
    assert any(c.subcritical.any() for c in r.curves)


def test_unresolvable_seed_lines_are_reported_never_a_silent_no_curve(capsys):
    """K1 up to 1e300: the lines double precision cannot resolve are listed (a curve may
    be missing there); a plane none of whose lines resolves is refused."""
    gear = load_source("xiao2025-table1")
    res = hopf_curves(gear, GridAxis("V", 0.5, 200.0, 2), GridAxis("K1", 1.0, 1e300, 2),
                      lines=5)
    # the lines are 1, 2.5e299, 5e299, 7.5e299, 1e300: only K1 = 1 resolves
    assert res.unresolved_lines == pytest.approx([2.5e299, 5e299, 7.5e299, 1e300])
    assert "unresolved_lines" in res.to_dict()
    with pytest.raises(InputError, match=r"^axes K1: none of the 3 seed lines"):
        hopf_curves(gear, GridAxis("V", 0.5, 200.0, 2), GridAxis("K1", 1e200, 1e300, 2),
                    lines=3)
    assert run(["boundary", "--grid", "V=0.5:200", "--grid", "K1=1:1e300", "--lines", "5"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("warning: 4 of 5 seed lines (K1 from 2.5e+299 to 1e+300)")


def test_boundary_json_is_strict_json_with_undefined_l1(capsys):
    """--no-lyapunov leaves l1 undefined at the HH points: null in the JSON, never NaN."""
    import json

    assert run(["boundary", "thota-7dof", "--grid", "V=0.5:100", "--grid", "Fz=20000:200000",
                "--no-lyapunov", "--json"]) == 0

    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    data = json.loads(capsys.readouterr().out, parse_constant=refuse)
    assert [p["kind"] for p in data["points"]] == ["HH", "HH"]
    assert all(p["l1"] is None for p in data["points"])


def test_log_axes_are_not_traced(capsys, tmp_path):
    """Traced linearly over decades, a curve could be drawn where the sign is unknown
    (K1=log:1:1e60): the tracers refuse a log axis; the map draws none on one."""
    gear = load_source("xiao2025-table1")
    logk = GridAxis("K1", 1.0, 1e60, 30, log=True)
    with pytest.raises(InputError, match=r"^axes K1: the boundary curves are traced on linear"):
        hopf_curves(gear, GridAxis("V", 1.0, 200.0, 2), logk)
    with pytest.raises(InputError, match=r"^axes K1: "):
        boundary_curves(gear, GridAxis("V", 1.0, 200.0, 2), logk)
    out = tmp_path / "m.nc"
    args = ["map", "--grid", "V=1:200:5", "--grid", "K1=log:1:1e60:7", "--out", str(out)]
    assert run([*args, "--boundary", str(tmp_path / "b.csv")]) == 2
    assert "--boundary: the boundary curves are traced on linear axes" in capsys.readouterr().err
    assert not out.exists()
    assert run([*args, "--plot", str(tmp_path / "m.png")]) == 0
    assert "note: no boundary curves drawn on the log axis K1" in capsys.readouterr().err
    import shimmylab as sl

    res = sl.load().stability_map(V=sl.linspace(1.0, 200.0, 5), Csh=sl.logspace(1.0, 1e3, 4))
    assert res.curves == []


def test_hysteresis_only_where_every_other_mode_is_stable():
    """Coulomb damper (l1 > 0 at both Table 1 crossings): the first crossing bounds the
    gear's stability (hysteresis); at the second the first mode is already unstable, as
    the exact engine's unstable-mode counts say (2 unstable just below 172.03 m/s)."""
    from shimmylab.plots.studies import INSIDE_LABEL, SUBCRITICAL_LABEL, hopf_curves_figure

    gear = load_source("xiao2025-table1", sets=["Tc=1"], options={"damper": "coulomb"})
    crit = critical_speeds(gear, vmin=100.0, vmax=200.0)
    first, second = crit.crossings
    assert first.unstable_after == 2 and second.unstable_after == 4
    res = hopf_curves(gear, GridAxis("V", 100.0, 200.0, 2), GridAxis("Csh", 50.0, 150.0, 2),
                      lines=5)
    lo, hi = sorted(res.curves, key=lambda c: float(np.mean(c.x)))
    assert np.allclose(lo.x, first.speed_m_s, rtol=1e-9)
    assert np.allclose(hi.x, second.speed_m_s, rtol=1e-9)
    assert lo.subcritical.all() and lo.hysteresis.all() and not lo.others_unstable.any()
    assert hi.subcritical.all() and hi.others_unstable.all() and not hi.hysteresis.any()
    labels = hopf_curves_figure(res).axes[0].get_legend_handles_labels()[1]
    assert SUBCRITICAL_LABEL in labels and INSIDE_LABEL in labels


# ------------------------------------------------- one answer for the API, the CLI, critical
def test_a_span_count_is_said_unused_and_changes_nothing():
    """``Gear.hopf_curves`` uses only the ends of each Span (the curves are continued, not
    sampled), as ``shimmylab boundary`` uses only START:STOP of ``--grid``: a count other
    than 2 is said to be unused in a warning naming the axis (the CLI's note on a
    COUNT), and the curves are the same as from the ends alone."""
    import warnings

    import shimmylab as sl

    g = sl.load("thota-7dof")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the ends alone: nothing to say
        ends = g.hopf_curves(V=sl.linspace(0.5, 100, 2), Fz=sl.linspace(20e3, 120e3, 2),
                             lyapunov=False)
    with pytest.warns(UserWarning, match=r"^Fz: the count 31 is not used") as said:
        counted = g.hopf_curves(V=sl.linspace(0.5, 100, 2), Fz=sl.linspace(20e3, 120e3, 31),
                                lyapunov=False)
    assert len(said) == 1 and "lines=" in str(said[0].message)
    assert ends.to_pandas().equals(counted.to_pandas())
    assert len(ends.curves) == 2


def test_boundary_cli_notes_a_count(capsys):
    assert run(["boundary", "thota-7dof", "--grid", "V=0.5:100", "--grid", "Fz=2e4:1.2e5:31",
                "--no-lyapunov"]) == 0
    err = capsys.readouterr().err
    assert "--grid Fz=2e4:1.2e5:31: the COUNT is not used" in err


def test_hopf_curves_plot_names_the_gear_and_imports_no_matplotlib(result):
    """``HopfCurves.plot()`` is :func:`hopf_curves_figure` (as ``MapResult.plot()`` is the map
    figure), the gear read from the result; computing one never imports matplotlib."""
    import subprocess
    import sys

    from shimmylab.plots.studies import hopf_curves_figure

    assert (result.source, result.model) == ("thota-7dof", "thota-7dof")
    d = result.to_dict()
    assert (d["source"], d["model"], d["options"]) == (result.source, result.model,
                                                      result.options)
    fig = result.plot()
    title = fig.axes[0].get_title()
    # the source is the model's name: said once (was "thota-7dof (thota-7dof, force magic)")
    assert title.startswith("thota-7dof (force magic): Hopf curves") and \
        title.count("thota-7dof") == 1
    same = hopf_curves_figure(result).axes[0]
    assert title == same.get_title()
    assert fig.axes[0].get_legend_handles_labels()[1] == same.get_legend_handles_labels()[1]
    code = ("import sys, shimmylab as sl\n"
            "g = sl.load('thota-7dof')\n"
            "r = g.hopf_curves(V=sl.linspace(0.5, 100, 2), Fz=sl.linspace(2e4, 1.2e5, 2),"
            " lyapunov=False)\n"
            "assert len(r.curves) == 2\n"
            "print('matplotlib' in sys.modules)\n")
    run_ = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run_.returncode == 0, run_.stderr
    assert run_.stdout.strip() == "False"


def test_boundary_cli_json_names_the_gear_from_the_result(capsys):
    import json

    assert run(["boundary", "thota-7dof", "--grid", "V=0.5:100", "--grid", "Fz=20000:120000",
                "--no-lyapunov", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert (data["model"], data["source"]) == ("thota-7dof", "thota-7dof")
    assert data["options"] == dict(load_source("thota-7dof").options)


@pytest.fixture(scope="module")
def table1_plane():
    """Table 1 over V 0-200 m/s x Csh 0-300: the curve from Csh = 0 (where ``critical``
    calls the 12.15 Hz crossing torsion) bends into a lateral-bending crossing at higher Csh."""
    table1 = load_source("xiao2025-table1")
    return table1, hopf_curves(table1, GridAxis("V", 0.0, 200.0, 2),
                               GridAxis("Csh", 0.0, 300.0, 2), lyapunov=False)


def test_a_crossing_gets_the_label_critical_gives_it(table1_plane):
    """Every curve point is a crossing along V at its Csh: ``critical_speeds`` of that gear
    (the exact engine, its own mode label: ``crossing_mode``) finds it, and labels it as the
    curve labels the point. The curve's ``mode`` lists its points' labels."""
    table1, res = table1_plane
    checked, seen = 0, set()
    for c in res.curves:
        assert len(c.modes) == len(c.x)
        assert c.mode == " / ".join(dict.fromkeys(c.modes))
        for k in np.linspace(0, len(c.x) - 1, 12).astype(int):
            if not 1.0 < c.x[k] < 199.0:  # on the plane's V edges: not inside (vmin, vmax]
                continue
            crit = critical_speeds(table1.with_values(Csh=float(c.y[k])), vmin=0.0,
                                   vmax=200.0)
            near = min(crit.crossings, key=lambda x: abs(x.speed_m_s - c.x[k]))
            assert near.speed_m_s == pytest.approx(c.x[k], rel=1e-6)
            assert near.frequency_hz == pytest.approx(c.frequency[k], rel=1e-6)
            assert c.modes[k] == near.mode
            checked += 1
            seen.add(near.mode)
    assert checked >= 15 and {"torsion", "lateral bending"} <= seen


def test_boundary_and_critical_label_the_csh0_crossing_alike(capsys, tmp_path, table1_plane):
    """The report that started it: ``critical --set Csh=0`` said torsion, ``boundary``
    lateral bending (the curve's middle). Now the curve's point there says torsion, in
    the CSV, and the curve is named by both labels."""
    import json

    assert run(["critical", "--set", "Csh=0", "--vmax", "200", "--json"]) == 0
    first = json.loads(capsys.readouterr().out)["crossings"][0]
    out = tmp_path / "c.csv"
    assert run(["boundary", "--grid", "V=0:200", "--grid", "Csh=0:300", "--no-lyapunov",
                "--out", str(out)]) == 0
    text = capsys.readouterr().out
    with open(out) as fh:
        rows = [r for r in csv.DictReader(fh) if float(r["Csh [N m s/rad]"]) == 0.0]
    at = min(rows, key=lambda r: abs(float(r["V [m/s]"]) - first["speed_m_s"]))
    assert float(at["V [m/s]"]) == pytest.approx(first["speed_m_s"], rel=1e-8)
    assert at["mode [-]"] == first["mode"] == "torsion"
    _table1, res = table1_plane
    curve = res.curves[int(at["curve [-]"])]
    assert curve.mode.startswith("torsion") and "lateral bending" in curve.mode
    assert f"curve {at['curve [-]']}: hopf, {curve.mode}," in text


def test_an_hh_point_lists_one_curve_per_pair():
    """``CodimTwoPoint.curves``: the curve of each pair on the axis. Found again following
    the same pair (a closed curve's seam, a curve traced twice) it is not listed again; the
    other pair on another curve gives (i, j), on the same curve (one curve crossing itself)
    (i, i)."""
    from shimmylab.studies.boundary import _point_pairs

    f1, f2 = 2 * np.pi * 12.18, 2 * np.pi * 22.39
    assert _point_pairs([(f1, 0)], f1 * (1 + 1e-9), 0) == [(f1, 0)]
    assert _point_pairs([(f1, 0)], f1, 3) == [(f1, 0)]
    assert _point_pairs([(f1, 0)], f2, 1) == [(f1, 0), (f2, 1)]
    assert _point_pairs([(f1, 2)], f2, 2) == [(f1, 2), (f2, 2)]


def test_an_hh_point_whose_second_curve_no_seed_found_gets_it_traced(table1):
    """Two seed lines in Table 1's (Csh, Lg) plane at 100 m/s start only the 9-17 Hz curve;
    the HH point found on it has a second pair (22.4 Hz) on the axis, whose curve is now
    traced from the point (it was `curves=(0,)`, one curve): the same curve the default 25
    lines find, every point on the boundary by numpy's eigenvalues."""
    csh, lg = GridAxis("Csh", 0.0, 100.0, 2), GridAxis("Lg", 0.3, 1.0, 2)
    seeded = boundary_curves(table1, csh, lg, speed=100.0, lines=2)  # no HH points there
    assert len(seeded) == 1
    few = hopf_curves(table1, csh, lg, speed=100.0, lines=2)
    full = hopf_curves(table1, csh, lg, speed=100.0)
    assert len(few.curves) == len(full.curves) == 2 and few.missing == []
    hh = [p for p in few.points if p.kind == "HH"]
    assert len(hh) == 1 and sorted(hh[0].curves) == [0, 1]
    fast = [few.curves[i].frequency.max() > 19 for i in hh[0].curves]
    assert sorted(fast) == [False, True]  # one curve of each pair
    second = few.curves[hh[0].curves[fast.index(True)]]
    ref = next(c for c in full.curves if c.frequency.max() > 19)
    assert (second.frequency.min(), second.frequency.max()) == pytest.approx(
        (ref.frequency.min(), ref.frequency.max()), rel=1e-6)
    for k in np.linspace(0, len(second.x) - 1, 5).astype(int):
        e = eigenvalues(table1.with_values(Csh=float(second.x[k]), Lg=float(second.y[k])),
                        100.0).eigenvalues
        near = e[np.argmin(np.abs(e - 2j * np.pi * second.frequency[k]))]
        assert abs(near.real) < 1e-8 * abs(near)
