"""The one-parameter study summary: censored critical speeds, located edges and mode switches.

Every located value is checked by another route: ``critical_speeds`` (one gear through
``Gear.with_values``, not the batch engine of the study) on a fine grid around it, and the
Hopf-Hopf point of the continued stability boundary.
"""

from __future__ import annotations

import numpy as np
import pytest

import shimmylab as sl
from shimmylab import critical_speeds, load_source
from shimmylab.studies.oneparam import (
    Edge,
    coverage,
    curve_effect,
    curve_extremes,
    located,
    mode_switches,
    no_crossing_edges,
    run_study,
)

VMAX = 200.0


@pytest.fixture(scope="module")
def study():
    """``shimmylab study`` of Table 1 without its maps: 61 points per axis, 0 to 200 m/s."""
    return run_study(load_source(), maps=False)


def _pick(study, name):
    i = next(i for i, a in enumerate(study.axes) if a.name == name)
    return study.axes[i], study.studies[i], study.summary.rows[i]


def _crossings(gear, axis, p, vmax=VMAX):
    """The crossings of the gear with axis value ``p``: ``Gear.with_values`` of the moved
    parameters, then ``critical_speeds`` (the single-gear route)."""
    moved = axis.params(gear, np.array([float(p)]))
    one = gear.with_values(**{k: float(v[0]) for k, v in moved.items()})
    return critical_speeds(one, vmin=0.0, vmax=vmax, nonlinear=False)


def test_censored_points_are_no_maximum(study):
    """Cs: stable to 200 m/s over most of the range. The row said "maximum 197.3 m/s at the
    grid point Cs = 2099" and "151.6 to 197.3"; the critical speed is above 200 m/s there."""
    gear = load_source()
    axis, ds, row = _pick(study, "Cs")
    assert "maximum" not in row.effect
    assert row.effect == ("above 200 m/s (no crossing up to 200 m/s) for "
                          "Cs = 158.2 to 2057 N s/m")
    assert row.max_above_vmax and np.isnan(row.critical_speed_max_m_s)
    assert np.isnan(row.critical_speed_max_at)
    assert study.summary.speed_range_text(row) == "151.6 to > 200"
    assert "| 151.6 to > 200 |" in study.summary.to_markdown()
    # independently: inside the stretch no crossing up to 200 m/s, stable at vmin; on either
    # side a crossing below 200 m/s
    for cs in (500.0, 1000.0, 2000.0):
        r = _crossings(gear, axis, cs)
        assert r.stable_at_vmin and r.critical_speed_m_s is None
    for cs in (140.0, 2100.0):
        assert _crossings(gear, axis, cs).critical_speed_m_s < VMAX


@pytest.mark.parametrize("name, shown", [
    ("Cs", "151.6 to > 200"), ("Ktheta", "39.5 to > 200"), ("Ctheta", "151.6 to > 200"),
    ("zeta", "151.6 to > 200"), ("Csh", "0.6 to > 200"), ("slenderness", "25.3 to > 200"),
    ("Lg", "75.5 to 166.0"), ("Ks", "95.4 to 162.6"), ("H1", "122.1 to 162.6"),
])
def test_range_column_says_where_the_speed_is_above_vmax(study, name, shown):
    """"Vcr over range" hid the censored top ("151.6 to 197.3" for Cs): it is "> 200" where
    any point has no crossing up to 200 m/s, stable at vmin, and the resolved values else."""
    _axis, ds, row = _pick(study, name)
    crit, stable = ds.critical_speed.values, ds.stable_at_vmin.values
    censored = bool((~np.isfinite(crit) & (stable == 1)).any())
    assert row.max_above_vmax == censored == shown.endswith("> 200")
    assert study.summary.speed_range_text(row) == shown
    assert f"{np.nanmin(crit):.1f}" == shown.split()[0]  # the grid's lowest, no interior min
    if not censored:
        assert row.critical_speed_max_m_s >= np.nanmax(crit)


def test_zeta_at_its_nominal_point_is_above_vmax(study):
    """zeta = 0.5 (Table 1's value, the end of its axis): no crossing up to 200 m/s, the
    table says "> 200" rather than "-"."""
    gear = load_source()
    axis, _ds, row = _pick(study, "zeta")
    assert row.nominal_above_vmax and np.isnan(row.critical_speed_m_s)
    assert study.summary.nominal_speed_text(row) == "> 200"
    r = _crossings(gear, axis, axis.nominal)
    assert r.stable_at_vmin and r.critical_speed_m_s is None
    assert not _pick(study, "Cs")[2].nominal_above_vmax


#: the no-crossing edges of Table 1's study, as the summary states them (a fine sweep by
#: critical_speeds checks each)
EDGES = [("Csh", "Csh >= 126.6 N m s/rad"), ("Ctheta", "Ctheta >= 26.61 N m s/rad"),
         ("Cs", "Cs = 158.2 to 2057 N s/m"), ("zeta", "zeta >= 0.0432"),
         ("Ktheta", "Ktheta >= 1.101e+04 N m/rad"), ("slenderness", "slenderness <= 4.442")]


@pytest.mark.parametrize("name, shown", EDGES)
def test_no_crossing_edges_are_located_between_the_grid_points(study, name, shown):
    """"Csh >= 130" was the first grid point without a crossing; the edge is 126.6 N m s/rad
    (brentq on the growth rate at vmax, signed by the crossing). Checked on a fine grid of
    critical_speeds across the grid cell: the crossing below 200 m/s stops once, between
    the two fine points around the located edge, and the critical speed reaches 200 m/s."""
    gear = load_source()
    axis, ds, row = _pick(study, name)
    assert row.no_crossing == f"no crossing up to 200 m/s for {shown}"
    assert "(grid)" not in row.no_crossing and shown in row.effect
    edges, _switches = located(ds, name)
    x = ds[name].values
    assert edges and all(e.refined for e in edges)
    for e in edges:
        lo, hi = x[e.cell], x[e.cell + 1]
        assert lo < e.at < hi
        assert f"{e.at:.4g}" in row.no_crossing
        fine = np.linspace(lo, hi, 21)
        has = np.array([_crossings(gear, axis, p).critical_speed_m_s is not None for p in fine])
        assert has[0] != has[-1] and np.count_nonzero(has[1:] != has[:-1]) == 1
        j = int(np.flatnonzero(has[1:] != has[:-1])[0])
        assert fine[j] <= e.at <= fine[j + 1]
        # to far better than the fine grid: a crossing just on one side, none on the other
        delta = 1e-4 * (hi - lo)
        before = _crossings(gear, axis, e.at - delta).critical_speed_m_s
        after = _crossings(gear, axis, e.at + delta).critical_speed_m_s
        assert (before is None) != (after is None)
        near = before if before is not None else after
        assert near == pytest.approx(VMAX, rel=1e-3)  # the crossing leaves through vmax
        assert e.speed_m_s == pytest.approx(VMAX, rel=1e-4)


def test_an_edge_that_cannot_be_located_says_grid():
    """No crossing function, or a neighbour unstable at vmin: the end is a grid point and
    the text says "(grid)" (it did not say so)."""
    x = np.linspace(0.0, 300.0, 13)
    y = np.where(x < 125, 100 + x, np.nan)
    edges = no_crossing_edges(x, y)
    assert [(e.at, e.cell, e.refined) for e in edges] == [(125.0, 4, False)]
    assert coverage(x, y, VMAX, "N m s/rad", "Csh", edges=edges) == \
        "no crossing up to 200 m/s for Csh >= 125 N m s/rad (grid)"
    stable = np.where(x < 125, 1.0, 0.0)  # unstable at vmin: nothing to locate

    def never(p):
        raise AssertionError("not called")

    assert not no_crossing_edges(x, y, stable, never)[0].refined
    # a located one (here a known step at 137.5) is used, without "(grid)"
    located_edges = no_crossing_edges(x, y, None, lambda p: -1.0 if p < 112.5 else 1.0)
    assert located_edges[0].refined and located_edges[0].at == pytest.approx(112.5, abs=1e-4)
    assert coverage(x, y, VMAX, "N m s/rad", "Csh", edges=located_edges) == \
        "no crossing up to 200 m/s for Csh >= 112.5 N m s/rad"
    # a stretch inside the range, one end located: only the other says grid
    y2 = np.where((x > 40) & (x < 160), np.nan, 100 + x)
    e2 = no_crossing_edges(x, y2)
    e2 = [Edge(44.0, e2[0].cell, True), e2[1]]
    assert coverage(x, y2, VMAX, "-", "zeta", edges=e2) == \
        "no crossing up to 200 m/s for zeta = 44 to 150 (grid)"


def test_a_maximum_is_named_only_among_resolved_values():
    """curve_extremes / curve_effect on a curve that leaves the speed range in the middle:
    no maximum (the grid point next to the stretch is not one); a real interior minimum of
    resolved values still is; a rising curve says where it leaves the range."""
    x = np.linspace(0.0, 10.0, 21)
    y = 170.0 - 20.0 * np.exp(-(x - 2.0) ** 2) + 3.0 * x  # a minimum 156 m/s at x = 2
    y[(x > 6) & (x < 9)] = np.nan  # above 200 there
    y[x >= 9] = [199.0, 195.0, 190.0]  # the largest resolved value next to the stretch
    above = ~np.isfinite(y)
    (top, _low) = curve_extremes(x, y)  # unaware of the stretch: a "maximum" at x = 9
    assert (top.kind, top.at, top.refined) == ("maximum", 9.0, False)
    found = curve_extremes(x, y, above=above)
    assert [e.kind for e in found] == ["minimum"] and found[0].at == 2.0
    text = curve_effect(x, y, "m", "Lg", extremes=found, above=above, vmax=VMAX)
    assert text == ("above 200 m/s (no crossing up to 200 m/s) for Lg = 6.5 to 8.5 m (grid); "
                    "minimum 156.0 m/s at the grid point Lg = 2 m (grid step 0.5 m)")
    rising = np.where(x < 8, 100 + x, np.nan)
    assert curve_effect(x, rising, "m", "Lg", above=~np.isfinite(rising), vmax=VMAX) == \
        "rises; above 200 m/s (no crossing up to 200 m/s) for Lg >= 8 m (grid)"


#: the switches of the critical mode in Table 1's study: axis, where, speed [m/s]
SWITCHES = [("Lg", 0.5185, 158.894), ("Ks", 1.187e5, 162.58), ("H1", 0.2448, 162.58),
            ("Ktheta", 5978.0, 173.584)]


@pytest.mark.parametrize("name, where, speed", SWITCHES)
def test_mode_switch_is_located_at_the_corner(study, name, where, speed):
    """The critical mode changes between two grid points: located where the two modes'
    crossing speeds are equal (brentq on their difference), a corner of a continuous
    critical speed, not a gap. Checked by critical_speeds: just before it the first mode is
    critical, just after it the other, both at the switch speed; a fine grid of the cell
    changes mode once, around it."""
    gear = load_source()
    axis, ds, row = _pick(study, name)
    _edges, switches = located(ds, name)
    (w,) = switches
    assert w.kind == "corner"
    assert w.at == pytest.approx(where, rel=2e-4) and w.speed_m_s == pytest.approx(speed,
                                                                                  rel=2e-5)
    assert w.lo < w.at < w.hi
    delta = 1e-5 * abs(w.hi - w.lo)
    for side, freq in ((-1, w.frequency_before_hz), (1, w.frequency_after_hz)):
        r = _crossings(gear, axis, w.at + side * delta)
        assert r.critical_frequency_hz == pytest.approx(freq, rel=1e-3)
        assert r.critical_speed_m_s == pytest.approx(w.speed_m_s, rel=1e-5)
    fine = np.linspace(w.lo, w.hi, 21)
    freqs = np.array([_crossings(gear, axis, p).critical_frequency_hz for p in fine])
    first = np.abs(freqs - w.frequency_before_hz) < np.abs(freqs - w.frequency_after_hz)
    assert first[0] and not first[-1] and np.count_nonzero(first[1:] != first[:-1]) == 1
    j = int(np.flatnonzero(first[1:] != first[:-1])[0])
    assert fine[j] <= w.at <= fine[j + 1]
    # and the summary says where the mode changes, with the speed
    assert row.mode_changes.startswith(f"{name} = {w.at:.4g}")
    assert f"{w.speed_m_s:.1f} m/s" in row.mode_changes
    assert f"* {row.label}: {row.mode_changes}." in study.summary.to_markdown()


def test_lg_switch_is_the_hopf_hopf_point_of_the_boundary(study):
    """The strut-height switch is the HH point of the continued (V, Lg) boundary (158.894
    m/s at Lg = 0.5185 m); the study figure showed about 157, a gap, then 155."""
    _axis, ds, _row = _pick(study, "Lg")
    (w,) = located(ds, "Lg")[1]
    res = sl.load().hopf_curves(V=sl.linspace(0, 200, 2), Lg=sl.linspace(0.25, 1, 2),
                                lyapunov=False)
    (hh,) = [p for p in res.points if p.kind == "HH"]
    assert w.at == pytest.approx(hh.y, rel=1e-6)
    assert w.speed_m_s == pytest.approx(hh.x, rel=1e-6)
    assert sorted((w.frequency_before_hz, w.frequency_after_hz)) == pytest.approx(
        sorted(hh.frequency_hz), rel=1e-5)
    grid = ds.critical_speed.values
    assert w.speed_m_s > np.nanmax(grid[(ds.Lg.values > 0.45) & (ds.Lg.values < 0.6)])


def test_mode_switches_without_a_crossing_function_are_not_located():
    """No crossings to search: the change is stated between its grid points ("grid")."""
    x = np.linspace(0.0, 1.0, 5)
    y = np.array([100.0, 110.0, 120.0, 115.0, 110.0])
    f = np.array([12.0, 12.2, 12.4, 23.0, 22.5])
    (w,) = mode_switches(x, y, f)
    assert (w.kind, w.cell, w.at) == ("grid", 2, 0.625)
    assert w.text("Lg", "m") == ("between the grid points Lg = 0.5 and 0.75 m (120.0 and "
                                 "115.0 m/s, 12.4 to 23.0 Hz; not located)")


def test_located_points_survive_the_netcdf_file(study, tmp_path):
    """study-<axis>.nc carries the located edges and switches (attributes); read back they
    are the same."""
    import xarray as xr

    from shimmylab.studies.sweeps import write_dataset

    for name in ("Lg", "Cs", "Csh"):
        _axis, ds, _row = _pick(study, name)
        path = str(tmp_path / f"study-{name}.nc")
        write_dataset(ds, path)
        back = xr.load_dataset(path, engine="h5netcdf")
        assert located(back, name) == located(ds, name)


def test_a_fast_moving_frequency_is_not_a_mode_change():
    """With 7 points on Lg the onset frequency of one mode moves by more than 10 % per step
    (19.2, 15.4, 12.8 Hz): the grid rule flags three cells, and the figure broke there.
    Located, only the real change remains (the HH point, 0.5185 m); a fine grid of
    critical_speeds across the first cell shows one mode, its frequency continuous."""
    from shimmylab.studies.oneparam import MODE_JUMP, StudyAxis, one_parameter

    gear = load_source()
    axis = StudyAxis("Lg", "strut height Lg", "m", 0.5, 0.25, 1.0, 7)
    ds = one_parameter(gear, axis)
    f = ds.critical_frequency.values
    flagged = np.flatnonzero(np.abs(np.diff(f)) > MODE_JUMP * np.fmax(f[1:], f[:-1]))
    assert list(flagged) == [0, 1, 2]
    (w,) = located(ds, "Lg")[1]
    assert w.cell == 2 and w.at == pytest.approx(0.5185, rel=2e-4)
    fine = np.linspace(0.25, 0.375, 41)
    freqs = np.array([_crossings(gear, axis, p).critical_frequency_hz for p in fine])
    assert np.max(np.abs(np.diff(freqs)) / freqs[1:]) < 0.01


def test_eleven_points_locate_the_same_edges_and_switches(study):
    """Located between the grid points, the ends of the stretches without a crossing and
    the changes of mode do not depend on the grid: 11 points per axis give the 61-point
    study's words."""
    coarse = run_study(load_source(), points=11, maps=False).summary.rows
    for fine, rough in zip(study.summary.rows, coarse, strict=True):
        assert rough.no_crossing == fine.no_crossing, fine.parameter
        assert rough.mode_changes == fine.mode_changes, fine.parameter
        assert rough.max_above_vmax == fine.max_above_vmax


def test_studies_md_shows_the_study_table(study):
    """docs/studies.md's table is what ``shimmylab study`` prints (it showed columns the
    summary no longer had, and "falls from 157 m/s", the grid value)."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "studies.md").read_text()
    md = study.summary.to_markdown()
    table = [line for line in md.splitlines() if line.startswith("|")]
    assert len(table) == 2 + len(study.summary.rows)
    assert "\n".join(table) in text
    for row in study.summary.rows:
        if row.mode_changes:
            assert f"* {row.label}: {row.mode_changes}." in text
    (w,) = located(_pick(study, "Lg")[1], "Lg")[1]
    assert f"falls from {w.speed_m_s:.1f} m/s" in text and "157 m/s" not in text
