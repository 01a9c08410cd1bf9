"""Maps and sweeps never shade or print a number double precision cannot resolve.

Over K1 = 1 .. 1e300 N/m (a log axis) the map's points at ordinary stiffnesses agree
with the scalar engine (its eigenvalues, and the stability its critical speeds imply),
the extreme ones are flagged ``unresolved`` (NaN, never shaded), and no unflagged
point has a wrong sign: every point is checked against the eigenvalues of the same
matrix A(V) in high precision (mpmath, 400 and 450 digits, which must agree), and at
flagged points double precision is shown to be really wrong somewhere (a sign).
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shimmylab import critical_speeds, eigenvalues, load_source
from shimmylab.cli import run
from shimmylab.errors import InputError
from shimmylab.linear.stability import _balanced_norm
from shimmylab.studies.maps import MARGINAL_GROWTH, map_task, stability_map
from shimmylab.studies.sweeps import GridAxis, sweep, unresolved_note

GEAR = load_source("xiao2025-table1")
K1_AXIS = GridAxis("K1", 1.0, 1e300, 31, log=True)  # every decade from 1 to 1e300, by 10
SPEEDS = GridAxis("V", 20.0, 180.0, 5)


def _matrix(k1: float, v: float) -> np.ndarray:
    poly = GEAR.model.linear_coefficients({**GEAR.values(), "K1": k1}, GEAR.options)
    with np.errstate(all="ignore"):
        return poly(np.array([v]))[0]


def _mp_growth(a: np.ndarray) -> float:
    """Largest real part of the eigenvalues of the double matrix ``a``, exactly enough."""
    out = []
    for dps in (400, 450):
        with mp.workdps(dps):
            ev = mp.eig(mp.matrix(a.tolist()), left=False, right=False)
            out.append(max(ev, key=lambda z: z.real).real)
    assert abs(out[0] - out[1]) <= mp.mpf(10) ** -30 * (1 + abs(out[1]))  # converged
    return float(out[1])


@pytest.fixture(scope="module")
def k1_map():
    return stability_map(GEAR, [K1_AXIS, SPEEDS])


def test_ordinary_points_agree_with_the_scalar_engine(k1_map):
    ds = k1_map
    for k1 in K1_AXIS.values[K1_AXIS.values <= 1e10]:
        gear = GEAR.with_values(K1=float(k1))
        cs = critical_speeds(gear, vmin=0.0, vmax=200.0, nonlinear=False)
        for v in SPEEDS.values:
            got = ds.sel(K1=k1, V=v)
            assert not bool(got.unresolved), (k1, v)
            e = eigenvalues(gear, float(v)).eigenvalues
            assert float(got.growth_rate) == pytest.approx(e.real.max(), rel=1e-9, abs=1e-9)
            # the sign agrees with the stability the exact crossings imply at that speed
            before = [c for c in cs.crossings if c.speed_m_s < v]
            count = before[-1].unstable_after if before else (0 if cs.stable_at_vmin else 1)
            assert (float(got.growth_rate) > 0) == (count > 0), (k1, v, cs.crossings)


def test_extreme_points_are_flagged_and_never_shaded(k1_map):
    ds = k1_map
    flag = ds.unresolved.values
    k1 = ds.K1.values
    assert not flag[k1 <= 1e20].any()  # as docs/studies.md says
    assert flag[k1 >= 1e30].all()  # the floor exceeds the growth rates of a few 1/s
    assert np.isnan(ds.growth_rate.values[flag]).all()
    assert np.isnan(ds.frequency.values[flag]).all()
    assert (ds.least_stable_mode_rank.values[flag] == -1).all()
    assert np.isfinite(ds.growth_rate.values[~flag]).all()
    assert ds.unresolved.attrs["long_name"].startswith("the least stable mode cannot")
    note = unresolved_note(ds)
    assert note.startswith(f"{int(flag.sum())} of {flag.size} points, K1 from ")
    assert "to 1e+300 N/m" in note


def test_no_unflagged_point_has_a_wrong_sign_high_precision(k1_map):
    """Every point against mpmath: unflagged ones right to their floor, flagged ones
    include points where double precision is really wrong."""
    ds = k1_map
    wrong_when_flagged = 0
    for k1 in K1_AXIS.values:
        for v in SPEEDS.values:
            a = _matrix(float(k1), float(v))
            exact = _mp_growth(a)
            got = ds.sel(K1=k1, V=v)
            if bool(got.unresolved):
                with np.errstate(all="ignore"):
                    double = np.linalg.eigvals(a).real.max()
                wrong_when_flagged += not (np.sign(double) == np.sign(exact)
                                           and abs(double - exact) < 1e-3 * abs(exact))
                continue
            floor = 1e3 * np.finfo(float).eps * _balanced_norm(a[None])[0]
            assert abs(float(got.growth_rate) - exact) <= floor, (k1, v, exact)
            assert np.sign(float(got.growth_rate)) == np.sign(exact), (k1, v, exact)
    assert wrong_when_flagged >= 10  # the flags are needed: garbage there in double
    # the example of docs/studies.md: unstable at 2.795 1/s, a stable -1e-14 in double
    a = _matrix(1e130, 100.0)
    assert _mp_growth(a) == pytest.approx(2.7952, abs=1e-4)
    assert abs(np.linalg.eigvals(a).real.max()) < 1e-12


def test_marginal_points_are_zero_not_unresolved():
    """V = 0: an eigenvalue that is exactly zero (mpmath) is growth 0, not noise."""
    ds = stability_map(GEAR, [GridAxis("Csh", 20.0, 300.0, 4), GridAxis("V", 0.0, 200.0, 3)])
    assert not ds.unresolved.values.any()
    zero = ds.sel(V=0.0)
    assert (zero.growth_rate.values == 0.0).all() and (zero.damping_ratio.values == 0.0).all()
    for csh in ds.Csh.values:
        poly = GEAR.model.linear_coefficients({**GEAR.values(), "Csh": csh}, GEAR.options)
        assert abs(_mp_growth(poly(np.array([0.0]))[0])) < MARGINAL_GROWTH


def test_a_map_with_no_resolved_point_is_refused(tmp_path):
    out = tmp_path / "k.nc"
    with pytest.raises(InputError, match=r"^axes K1: none of the 15 points .*conditioning"):
        stability_map(GEAR, [GridAxis("K1", 1e50, 1e51, 3), GridAxis("V", 0.0, 200.0, 5)],
                      out=str(out))
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(InputError, match=r"\(with m = 1e-300\).*conditioning"):
        stability_map(GEAR.with_values(m=1e-300),
                      [GridAxis("Csh", 1.0, 100.0, 3), GridAxis("V", 0.0, 200.0, 3)])


def test_sweep_flags_what_the_engine_cannot_resolve():
    ds = sweep(GEAR, [K1_AXIS], vmin=0.0, vmax=200.0)
    flag = ds.unresolved.values
    k1 = ds.K1.values
    assert not flag[k1 <= 1e20].any() and flag[k1 >= 1e30].all()
    assert np.isnan(ds.critical_speed.values[flag]).all()
    assert np.isnan(ds.critical_frequency.values[flag]).all()
    assert (ds.n_crossings.values[flag] == -1).all()
    assert np.isnan(ds.stable_at_vmin.values[flag]).all()  # no stability value: not 0
    # the resolved points: the Hurwitz route, an independent one, gives the same speeds
    for i in np.nonzero(~flag)[0]:
        r = critical_speeds(GEAR.with_values(K1=float(k1[i])), vmin=0.0, vmax=200.0,
                            method="hurwitz", nonlinear=False)
        assert float(ds.critical_speed[i]) == pytest.approx(r.critical_speed_m_s, rel=1e-7)
    # and where the sweep flags, the scalar engine refuses, naming K1 and conditioning
    with pytest.raises(InputError, match=r"K1 = 1e\+30.*conditioning"):
        critical_speeds(GEAR.with_values(K1=1e30), vmin=0.0, vmax=200.0)


def test_cli_map_warns_with_count_and_range(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = run(["map", "--out", "m.nc", "--grid", "K1=log:1:1e300:31", "--grid", "V=20:180:5",
                "--plot", "m.png", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    lines = [line for line in err.splitlines() if line.startswith("warning: ")]
    assert len(lines) == 1, err
    assert "of 155 points, K1 from 1e+30 to 1e+300 N/m" in lines[0]
    assert "conditioning" in lines[0]
    assert "note: no boundary curves drawn on the log axis K1" in err  # log axis: no curves
    assert "% unstable (of the " in out
    assert (tmp_path / "m.png").exists() and (tmp_path / "m.nc").exists()


def test_cli_sweep_warns_and_does_not_count_unresolved_as_stable(tmp_path, monkeypatch,
                                                                   capsys):
    monkeypatch.chdir(tmp_path)
    code = run(["sweep", "--out", "s.csv", "--grid", "K1=log:1e10:1e40:4", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "warning: 2 of 4 points, K1 from 1e+30 to 1e+40 N/m" in err
    assert "without a destabilizing crossing" not in out  # the 2 NaN are unresolved


def test_map_figure_greys_unresolved_cells(k1_map):
    import matplotlib

    matplotlib.use("Agg")
    from shimmylab.plots.studies import UNRESOLVED_LABEL, map_figure

    fig = map_figure(k1_map, [], "V", "K1")
    ax = fig.axes[0]
    labels = ax.get_legend_handles_labels()[1] + [t.get_text() for t in ax.get_legend().texts]
    assert UNRESOLVED_LABEL in labels
    shaded = np.ma.getmaskarray(ax.collections[0].get_array()).reshape(-1)
    flag = k1_map.unresolved.transpose("K1", "V").values.reshape(-1)
    assert (shaded == flag).all()  # no unresolved cell carries a colour of the scale


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0.0, 60.0), st.floats(5.0, 200.0), st.floats(-3.0, 3.0))
def test_property_flagged_or_right_sign(log_k1, v, log_csh):
    """Random K1 (1 to 1e60: both sides of the limit), speed and Csh: a point is
    flagged (and NaN), or its growth rate is right to its floor, with its sign."""
    k1, csh = 10.0 ** log_k1, 100.0 * 10.0 ** log_csh
    params = {**GEAR.values(), "K1": np.array([k1]), "Csh": np.array([csh])}
    out = map_task({"model": GEAR.model.name, "params": params, "options": GEAR.options,
                    "speeds": np.array([v])})
    if bool(out["unresolved"][0, 0]):
        assert np.isnan(out["growth_rate"][0, 0])
        return
    poly = GEAR.model.linear_coefficients({**GEAR.values(), "K1": k1, "Csh": csh},
                                          GEAR.options)
    a = poly(np.array([v]))[0]
    exact = _mp_growth(a)
    got = float(out["growth_rate"][0, 0])
    floor = 1e3 * np.finfo(float).eps * _balanced_norm(a[None])[0]
    assert abs(got - exact) <= floor, (k1, v, csh, got, exact)
    if got == 0:  # marginal: zero to within a floor below MARGINAL_GROWTH
        assert floor <= MARGINAL_GROWTH
    else:
        assert math.copysign(1, got) == math.copysign(1, exact), (k1, v, csh, got, exact)
