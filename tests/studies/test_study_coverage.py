"""The study summary's "no crossing" column and its extremes next to points without one.

Checked independently of the study's batch engine: the eigenvalues of the linearisation
(numpy ``eigvals`` of ``linearise(gear)(V)``, one gear through ``Gear.with_values``) on a
fine speed grid say, at each grid point of the axis, whether the gear is stable at vmin and
whether it has a destabilizing crossing up to vmax.
"""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab import load_source
from shimmylab.linear.stability import linearise
from shimmylab.studies.oneparam import Extreme, coverage, curve_extremes, run_study


def _gear_at(gear, axis, p):
    moved = axis.params(gear, np.array([float(p)]))
    return gear.with_values(**{k: float(v[0]) for k, v in moved.items()})


def _growth(gear, speeds):
    """The largest real part of the eigenvalues of A(V) at each speed [1/s] (numpy)."""
    poly = linearise(gear)
    return np.array([np.max(np.linalg.eigvals(poly(np.array([v]))[0]).real) for v in speeds])


def _classify(gear, axis, p, vmin, vmax, n=800):
    """(stable at vmin, lowest destabilizing crossing [m/s] or NaN) by numpy on a grid: a
    destabilizing crossing is where the number of eigenvalues with Re > 0 grows."""
    speeds = np.linspace(vmin, vmax, n)
    poly = linearise(_gear_at(gear, axis, p))
    count = np.array([np.sum(np.linalg.eigvals(poly(np.array([v]))[0]).real > 1e-9)
                      for v in speeds])
    up = np.flatnonzero(count[1:] > count[:-1])
    return bool(count[0] == 0), (float(speeds[up[0] + 1]) if up.size else float("nan"))


def _row(study, name):
    i = next(i for i, a in enumerate(study.axes) if a.name == name)
    return study.axes[i], study.studies[i], study.summary.rows[i]


@pytest.fixture(scope="module")
def thota11():
    return run_study(load_source("thota-5dof"), points=11, maps=False)


def test_unstable_at_vmin_is_not_no_crossing(thota11):
    """thota-5dof, Iz on 11 points: Iz = 57.43 and 65.98 are unstable at 0.5 m/s without
    an onset (65.98 at every speed, 57.43 stabilizes near 81.5 m/s); the column said "no
    crossing up to 100 m/s for Iz = 57.43 to 65.98 (grid)", i.e. safe."""
    gear = load_source("thota-5dof")
    axis, ds, row = _row(thota11, "Iz")
    vmin, vmax = thota11.summary.speed_range_m_s
    x = ds.Iz.values
    found = [_classify(gear, axis, p, vmin, vmax) for p in x]
    stable = np.array([s for s, _ in found])
    onset = np.array([np.isfinite(v) for _, v in found])
    # the study agrees with numpy on which points have a critical speed
    assert np.array_equal(np.isfinite(ds.critical_speed.values), onset)
    unsafe = ~stable & ~onset
    assert unsafe.sum() == 2 and not (stable & ~onset).any()
    # 65.98: unstable at every speed; 57.43: a stabilizing crossing near 81.5 m/s
    (i, j) = np.flatnonzero(unsafe)
    assert np.all(_growth(_gear_at(gear, axis, x[j]), np.linspace(vmin, vmax, 2000)) > 0)
    g = _growth(_gear_at(gear, axis, x[i]), np.linspace(vmin, vmax, 2000))
    down = np.flatnonzero((g[:-1] > 0) & (g[1:] <= 0))
    assert down.size == 1 and 81.0 < np.linspace(vmin, vmax, 2000)[down[0]] < 82.0
    assert "no crossing up to" not in row.no_crossing
    assert row.no_crossing == (f"unstable at {vmin:g} m/s, no onset up to {vmax:g} m/s for "
                               f"Iz = {x[i]:.4g} to {x[j]:.4g} kg m^2 (grid)")
    assert f"| {row.no_crossing} |" in thota11.summary.to_markdown()


def test_xiao_nominal_unstable_at_vmin_is_not_safe():
    """Table 1 gear, 160 to 170 m/s, 3 points: Ktheta = 5400 (Vcr 151.6) is unstable at
    160 m/s; the column said "no crossing up to 170 m/s for Ktheta >= 5400"."""
    gear = load_source()
    vmin, vmax = 160.0, 170.0
    study = run_study(gear, points=3, maps=False, vmin=vmin, vmax=vmax)
    axis, ds, row = _row(study, "Ktheta")
    x = ds.Ktheta.values
    found = [_classify(gear, axis, p, vmin, vmax, n=200) for p in x]
    stable = np.array([s for s, _ in found])
    onset = np.array([np.isfinite(v) for _, v in found])
    assert np.array_equal(np.isfinite(ds.critical_speed.values), onset)
    k = int(np.flatnonzero(np.isclose(x, axis.nominal))[0])
    assert not stable[k] and not onset[k]  # unstable at vmin, no onset
    safe, unsafe = stable & ~onset, ~stable & ~onset
    parts = row.no_crossing.split("; ")
    said_safe = [t for t in parts if t.startswith(f"no crossing up to {vmax:g} m/s")]
    said_unsafe = [t for t in parts if t.startswith(f"unstable at {vmin:g} m/s, no onset")]
    assert len(said_safe) == int(safe.any()) and len(said_unsafe) == int(unsafe.any())
    assert f"{x[k]:.4g}" in said_unsafe[0]
    if said_safe:  # the safe stretch does not reach the nominal point
        assert f"{x[k]:.4g}" not in said_safe[0]
        assert all(f"{p:.4g}" in said_safe[0] for p in x[safe]) and safe[-1]
        assert said_safe[0] == (f"no crossing up to {vmax:g} m/s for "
                                f"Ktheta >= {x[-1]:.4g} N m/rad (grid)")


def test_coverage_splits_safe_unstable_unresolved():
    """coverage() with stable_at_vmin: safe, unstable at vmin and unresolved stretches
    each said as such; every point stable and without crossing: as before."""
    x = np.linspace(0.0, 10.0, 11)
    y = np.where((x > 2) & (x < 8), 50.0, np.nan)
    stable = np.where(x <= 2, 0.0, 1.0)
    stable[10] = np.nan
    assert coverage(x, y, 100.0, "m", "L", stable=stable, vmin=0.5) == (
        "no crossing up to 100 m/s for L = 8 to 9 m (grid); "
        "unstable at 0.5 m/s, no onset up to 100 m/s for L <= 2 m (grid); "
        "unresolved for L >= 10 m (grid)")
    none = np.full(x.shape, np.nan)
    assert coverage(x, none, 100.0, "m", "L", stable=np.zeros(x.shape), vmin=0.5) == \
        "unstable at 0.5 m/s, no onset up to 100 m/s everywhere in the range"
    assert coverage(x, none, 100.0, "m", "L") == \
        "no crossing up to 100 m/s anywhere in the range"


def test_extreme_next_to_a_point_without_a_critical_speed_is_a_bound():
    """thota-5dof, Iz on 5 points: "maximum 9.7 m/s at the grid point Iz = 100" and
    "<= 0.5 to 9.7", but Iz = 70.71 (no critical speed) lies between 50 and 100, and a
    finer grid finds critical speeds far above 9.7 there (about 24 m/s near Iz = 74.5)."""
    gear = load_source("thota-5dof")
    study = run_study(gear, points=5, maps=False)
    axis, ds, row = _row(study, "Iz")
    vmin, vmax = study.summary.speed_range_m_s
    crit = ds.critical_speed.values
    k = int(np.nanargmax(crit))
    assert not np.isfinite(crit[k - 1])  # the neighbour has no critical speed
    assert row.max_at_least and row.critical_speed_max_m_s == pytest.approx(crit[k])
    assert row.effect.startswith(f"maximum at least {crit[k]:.1f} m/s at the grid point "
                                 f"Iz = {ds.Iz.values[k]:.4g} kg m^2 (next to a grid point")
    assert study.summary.speed_range_text(row).endswith(f"to >= {crit[k]:.1f}")
    # independently: between the grid points, critical speeds well above the "maximum"
    fine = [_classify(gear, axis, p, vmin, vmax, n=400)[1] for p in np.linspace(72, 78, 7)]
    assert np.nanmax(fine) > crit[k] + 10.0
    # 11 points: the grid maximum 19.0 at 75.79 is next to 65.98 (none): also a bound
    (e,) = [e for e in curve_extremes(np.array([0.0, 1, 2, 3, 4]),
                                      np.array([1.0, np.nan, 3, 2, 1])) if e.kind == "maximum"]
    assert e.bound and not e.refined
    assert Extreme("minimum", 5.0, 2.0, False, 1.0, bound=True).text("L", "m") == (
        "minimum at most 5.0 m/s at the grid point L = 2 m (next to a grid point without a "
        "critical speed; grid step 1 m)")
    # between resolved neighbours it is no bound
    (top,) = curve_extremes(np.arange(5.0), np.array([1.0, 2, 3, 2, 1.5]))
    assert top.kind == "maximum" and not top.bound and top.at == 2.0


def test_11_point_maximum_is_a_bound(thota11):
    axis, ds, row = _row(thota11, "Iz")
    crit = ds.critical_speed.values
    k = int(np.nanargmax(crit))
    assert not np.isfinite(crit[k - 1]) and row.max_at_least
    assert thota11.summary.speed_range_text(row) == f"<= 0.5 to >= {crit[k]:.1f}"
