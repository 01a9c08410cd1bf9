"""One-parameter studies, the strut rule on every route, sensitivities, design charts."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from shimmylab import critical_speeds, load_source
from shimmylab.linear.batch import critical_speeds_table
from shimmylab.linear.stability import critical_speeds_batch
from shimmylab.studies.boundary import boundary_curves
from shimmylab.studies.design import limit_value, margin
from shimmylab.studies.maps import stability_map
from shimmylab.studies.oneparam import (
    StudyAxis,
    axis_critical_speed,
    coverage,
    curve_effect,
    curve_extremes,
    map_axes,
    one_parameter,
    sensitivity,
    study_axes,
    summary_table,
)
from shimmylab.studies.sweeps import GridAxis, sweep

RULES = ("geometry", "given")


def _hand_strut(lg: float, d: float = 0.1) -> dict[str, float]:
    """Eqs. (7)-(10) by hand, with E, G and the damping ratios that Table 1's Ks, Ktheta,
    Cs, Ctheta imply at Lg = 0.5 m, d = 0.1 m (the E-and-G form, not the model's ratios)."""
    e = 130600 * 64 * 0.5 ** 3 / (3 * np.pi * 0.1 ** 4)
    g = 5400 * 32 * 0.5 / (np.pi * 0.1 ** 4)
    zs, zt = 0.012 / (2 * np.sqrt(130600 * 15)), 0.022 / (2 * np.sqrt(5400 * 1))
    ks = 3 * e * np.pi * d ** 4 / (64 * lg ** 3)
    kt = g * np.pi * d ** 4 / (32 * lg)
    return {"Ks": ks, "Cs": 2 * zs * np.sqrt(ks * 15), "Ktheta": kt,
            "Ctheta": 2 * zt * np.sqrt(kt * 1)}


def test_strut_scaling_passes_through_the_given_gear(table1):
    s = table1.model.strut_scaling(table1.values())
    assert s.derived
    p = table1.values()
    at_nominal = s(p)
    for k in ("Ks", "Cs", "Ktheta", "Ctheta"):
        assert at_nominal[k] == p[k]  # exactly: the nominal gear is unchanged
    # E from eq. (7) inverted, by hand
    assert s.E == pytest.approx(130600 * 64 * 0.5 ** 3 / (3 * np.pi * 0.1 ** 4), rel=1e-12)
    assert s.G == pytest.approx(5400 * 32 * 0.5 / (np.pi * 0.1 ** 4), rel=1e-12)
    for k, v in s({**p, "Lg": 0.8, "d": 0.12}).items():
        assert v == pytest.approx(_hand_strut(0.8, 0.12)[k], rel=1e-13)


def test_strut_height_axis_follows_eqs_7_to_10(table1):
    axis = next(a for a in study_axes(table1) if a.name == "Lg")
    moved = axis.params(table1, np.array([1.0]))
    p = table1.values()
    assert moved["Ks"][0] == pytest.approx(p["Ks"] * (0.5 / 1.0) ** 3)       # ~ 1/Lg^3
    assert moved["Ktheta"][0] == pytest.approx(p["Ktheta"] * 0.5)             # ~ 1/Lg
    assert moved["Cs"][0] == pytest.approx(p["Cs"] * (0.5 / 1.0) ** 1.5)      # ~ sqrt(Ks)
    assert moved["Ctheta"][0] == pytest.approx(p["Ctheta"] * 0.5 ** 0.5)      # ~ sqrt(Ktheta)
    slender = next(a for a in study_axes(table1) if a.name == "slenderness")
    moved = slender.params(table1, np.array([10.0]))
    assert moved["d"][0] == pytest.approx(0.05)
    assert moved["Ks"][0] == pytest.approx(p["Ks"] / 16)                      # ~ d^4
    assert "Lg" not in moved


def test_strut_height_axis_under_the_given_rule(table1):
    given = load_source(options={"strut": "given"})
    axis = next(a for a in study_axes(given) if a.name == "Lg")
    moved = axis.params(given, np.array([0.25, 1.0]))
    assert set(moved) == {"Lg"}  # only Keff, Ceff follow (in the model's quantities)
    q = given.model.quantities({**given.values(), "Lg": 1.0})
    assert q["Ks1"] == pytest.approx(130600 + 99000 * 0.3 ** 2, rel=1e-15)
    assert "strut = given" in axis.note
    assert set(one_parameter(given, StudyAxis("Lg", "Lg", "m", 0.5, 0.25, 1.0, 4)).data_vars) \
        == {"critical_speed", "critical_frequency", "stable_at_vmin", "n_crossings"}


def test_geometry_route_when_e_and_g_given(table1):
    gear = table1.with_values(E=1.1e9, G=2.75e8, zeta=1e-4)
    s = gear.model.strut_scaling(gear.values())
    assert not s.derived and s.E == 1.1e9
    assert "E = 1.1e+09 Pa" in gear.rules()["strut"]
    axis = next(a for a in study_axes(gear, count=7) if a.name == "Lg")
    ds = one_parameter(gear, axis, vmax=400)
    assert set(ds.data_vars) == {"critical_speed", "critical_frequency", "stable_at_vmin",
                                 "n_crossings"}  # the model's own geometry route moves Ks...
    found = 0
    for i, lg in enumerate(ds.Lg.values):
        one = critical_speeds(gear.with_values(Lg=float(lg)), vmax=400)
        got = float(ds.critical_speed[i])
        if one.critical_speed_m_s is None:
            assert np.isnan(got)
        else:
            found += 1
            assert got == pytest.approx(one.critical_speed_m_s, rel=1e-12)
    assert found >= 2


def test_one_parameter_study_equals_pointwise(table1):
    axis = next(a for a in study_axes(table1, count=7) if a.name == "Lg")
    ds = one_parameter(table1, axis)
    assert "Ks" in ds and ds.Ks.attrs["units"] == "N/m"
    assert "strut = geometry" in ds.attrs["axis_note"]
    assert "derived from the given Ks" in ds.attrs["rule_strut"]
    assert ds.attrs["option_strut"] == "geometry"
    for i in (0, 2, 6):
        lg = float(ds.Lg[i])
        for k, v in _hand_strut(lg).items():  # the moved values are eqs. 7-10
            assert float(ds[k][i]) == pytest.approx(v, rel=1e-13)
        # pointwise, every moved value given explicitly (the rule then moves nothing more)
        one = critical_speeds(table1.with_values(Lg=lg, **_hand_strut(lg)))
        got = float(ds.critical_speed[i])
        assert (np.isnan(got) and one.critical_speed_m_s is None) or \
            got == pytest.approx(one.critical_speed_m_s, rel=1e-10)
    assert float(ds.Lg[2]) == 0.5
    assert float(ds.critical_speed[2]) == pytest.approx(
        critical_speeds(table1).critical_speed_m_s)  # the nominal point is the given gear


def _hand_critical(lg: float, rule: str) -> float:
    """Critical speed of Table 1 with strut height lg, the rule applied by hand and the
    engine called on a raw parameter dict (no Gear, no dependent_values)."""
    gear = load_source()
    p = {**gear.values(), "Lg": lg, **(_hand_strut(lg) if rule == "geometry" else {})}
    poly = gear.model.linear_coefficients(p, gear.options)
    return float(critical_speeds_batch(poly, vmin=0.0, vmax=200.0).critical_speed[0])


@pytest.mark.parametrize("rule", RULES)
def test_same_strut_height_change_on_every_route(rule):
    """--set, sweep, map (grid and boundary), study and design strut: one rule, one answer."""
    gear = load_source(options={"strut": rule})
    heights = np.array([0.25, 0.5, 0.75, 1.0])
    by_set = [critical_speeds(load_source(sets=[f"Lg={lg}"], options={"strut": rule}))
              for lg in heights]
    want = np.array([r.critical_speed_m_s for r in by_set])
    assert all(r.stable_at_vmin for r in by_set)
    np.testing.assert_allclose(want, [_hand_critical(lg, rule) for lg in heights], rtol=1e-10)
    # and the two rules differ (issue 11: 113-156.6 against 75.5-166 m/s)
    assert abs(_hand_critical(1.0, "geometry") - _hand_critical(1.0, "given")) > 50

    swept = sweep(gear, [GridAxis("Lg", 0.25, 1.0, 4)])
    assert swept.attrs["option_strut"] == rule
    np.testing.assert_allclose(swept.critical_speed.values, want, rtol=1e-10)

    table = critical_speeds_table(gear, {"Lg": heights})  # the Python API's batch route
    np.testing.assert_allclose(table.critical_speed_m_s, want, rtol=1e-10)

    study = one_parameter(gear, StudyAxis("Lg", "strut height Lg", "m", 0.5, 0.25, 1.0, 4))
    np.testing.assert_allclose(study.critical_speed.values, want, rtol=1e-10)
    assert study.attrs["rule_strut"].startswith(f"strut = {rule}")

    studied = one_parameter(gear, next(a for a in study_axes(gear) if a.name == "Lg"))
    assert float(studied.Lg[0]) == 0.25 and float(studied.Lg[-1]) == 1.0
    for lg, v in zip(heights, want, strict=True):
        i = int(np.argmin(np.abs(studied.Lg.values - lg)))
        assert float(studied.Lg[i]) == pytest.approx(lg) and \
            float(studied.critical_speed[i]) == pytest.approx(v, rel=1e-10)

    for lg, v in zip(heights, want, strict=True):  # map: the sign changes at Vcr
        ds = stability_map(gear, [GridAxis("V", v * (1 - 1e-6), v * (1 + 1e-6), 2),
                                  GridAxis("Lg", lg, lg, 1)])
        below, above = ds.growth_rate.values[:, 0]
        assert below < 0 < above, (lg, v)
    v_axis, lg_axis = GridAxis("V", 60, 200, 15), GridAxis("Lg", 0.3, 0.9, 7)
    curves = boundary_curves(gear, v_axis, lg_axis)
    assert curves
    for c in curves:  # boundary points are crossings of the gear with that Lg, same rule
        for k in range(1, len(c.x) - 1, max(1, len(c.x) // 4)):  # (ends: cut at the edge)
            r = critical_speeds(gear.with_values(Lg=float(c.y[k])), vmin=0, vmax=400)
            assert min(abs(x.speed_m_s - c.x[k]) for x in r.crossings) < 1e-5 * c.x[k]

    design = limit_value(gear, StudyAxis("Lg", "Lg", "m", 0.5, 0.125, 2.0), speed=100.0,
                         margin_=1.2, kind="maximum")
    assert design.rules == gear.rules()
    at = critical_speeds(load_source(sets=[f"Lg={design.value}"], options={"strut": rule}),
                         vmax=400)
    if rule == "geometry":
        assert at.critical_speed_m_s == pytest.approx(120.0, rel=1e-6)
    else:  # Keff only: the gear passes up to the end of the range
        assert design.value == 2.0 and at.critical_speed_m_s > 120.0


def test_sweep_of_strut_diameter_follows_the_rule(table1):
    ds = sweep(table1, [GridAxis("d", 0.08, 0.12, 3)], vmax=400)
    assert np.all(np.isfinite(ds.critical_speed.values))
    for d, got in zip(ds.d.values, ds.critical_speed.values, strict=True):
        explicit = table1.with_values(d=float(d), **_hand_strut(0.5, float(d)))
        want = critical_speeds(explicit, vmax=400).critical_speed_m_s
        assert got == pytest.approx(want, rel=1e-10)
    given = sweep(load_source(options={"strut": "given"}), [GridAxis("d", 0.08, 0.12, 3)])
    # the sweep's route (Routh column) and the single gear's (bialternate pencil) agree
    assert given.critical_speed.values == pytest.approx(
        [critical_speeds(table1).critical_speed_m_s] * 3, rel=1e-12)


def test_zeta_axis_uses_eqs_8_and_10(table1):
    axis = next(a for a in study_axes(table1) if a.name == "zeta")
    moved = axis.params(table1, np.array([0.5]))
    assert moved["Cs"][0] == pytest.approx(2 * 0.5 * np.sqrt(130600 * 15))
    assert moved["Ctheta"][0] == pytest.approx(2 * 0.5 * np.sqrt(5400 * 1))


@pytest.mark.parametrize("name", ["Lg", "slenderness", "Ks", "Ktheta", "zeta", "H1", "Csh"])
def test_sensitivity_two_routes(table1, name):
    axis = next(a for a in study_axes(table1) if a.name == name)
    s = sensitivity(table1, axis, vmax=1000)  # zeta = 0.5: 538 m/s
    assert np.isfinite(s.derivative)
    assert s.derivative == pytest.approx(s.derivative_fd, rel=1e-5)


def test_sensitivity_other_model():
    gear = load_source("thota-5dof")
    axes = {a.name: a for a in study_axes(gear)}
    assert "kpsi" in axes and axes["kpsi"].log
    s = sensitivity(gear, axes["Fz"])
    assert s.derivative == pytest.approx(s.derivative_fd, rel=1e-4)


def test_default_axes_and_maps_of_a_model_that_declares_none():
    gear = load_source("thota-5dof")
    axes = study_axes(gear, count=5)
    p = gear.values()
    assert [a.name for a in axes] == [n for n, v in p.items() if v > 0]
    for a in axes:
        assert (a.start, a.stop, a.nominal, a.log) == (p[a.name] / 2, 2 * p[a.name],
                                                        p[a.name], True)
    rows = [SimpleNamespace(elasticity=e) for e in np.linspace(-1, 1, len(axes))]
    rows[1].elasticity = 5.0
    assert [a.name for a in map_axes(gear, axes, rows)] == [axes[1].name, axes[0].name]


def test_seed_model_names_its_map_axes(table1):
    axes = study_axes(table1, count=5)
    rows = [SimpleNamespace(elasticity=0.0)] * len(axes)
    assert [a.name for a in map_axes(table1, axes, rows)] == ["Lg", "Csh"]


def test_summary_rows_carry_the_axis_notes(table1):
    axes = [a for a in study_axes(table1, count=5) if a.name in ("Lg", "Csh")]
    rows = summary_table(table1, axes, [one_parameter(table1, a) for a in axes])
    assert "strut = geometry" in rows[0].note and rows[1].note == ""


def test_margin(table1):
    r = margin(table1, speed=100.0, required=1.2)
    assert r.margin == pytest.approx(critical_speeds(table1).critical_speed_m_s / 100)
    assert r.passes and r.rules == table1.rules()
    assert not margin(table1, speed=140.0, required=1.2).passes
    assert margin(table1.with_values(Csh=300.0), speed=50.0).margin == float("inf")


def test_minimum_damper(table1):
    axis = StudyAxis("Csh", "Csh", "N m s/rad", 100.0, 0.0, 500.0)
    r = limit_value(table1, axis, speed=100.0, margin_=1.2, kind="minimum")
    # independent check: at the limit the critical speed is the target, just below it is lower
    at = critical_speeds(table1.with_values(Csh=r.value), vmax=400)
    assert at.critical_speed_m_s == pytest.approx(120.0, rel=1e-6)
    below = critical_speeds(table1.with_values(Csh=r.value * (1 - 1e-4)), vmax=400)
    assert below.critical_speed_m_s < 120.0
    assert r.passing_intervals[0][1] == 500.0


def test_maximum_strut_height(table1):
    axis = StudyAxis("Lg", "strut height Lg", "m", 0.5, 0.125, 2.0)
    r = limit_value(table1, axis, speed=100.0, margin_=1.2, kind="maximum")
    assert r.value == pytest.approx(0.6075, abs=1e-3)
    # independent check: eqs. 7-10 by hand at the limit
    at = critical_speeds(table1.with_values(Lg=r.value, **_hand_strut(r.value)), vmax=400)
    assert at.critical_speed_m_s == pytest.approx(120.0, rel=1e-6)


def test_studies_md_strut_rule_numbers(table1):
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "docs" / "studies.md").read_text()
    for rule, shown in (("geometry", "gives {} m/s (before"), ("given", "(before: {} m/s")):
        ds = sweep(load_source(options={"strut": rule}), [GridAxis("Lg", 0.25, 1.0, 4)])
        numbers = ", ".join(f"{v:.1f}" for v in ds.critical_speed.values)
        assert shown.format(numbers) in text.replace("\n", " "), rule
    given = load_source(options={"strut": "given"})
    r = limit_value(given, StudyAxis("Lg", "Lg", "m", 0.5, 0.125, 2.0), speed=100,
                    margin_=1.2, kind="maximum")
    assert r.passing_intervals[-1][1] == 2.0 and r.value == 2.0
    assert f"`Lg = {r.passing_intervals[-1][0]:.4f} m`" in text
    s = table1.model.strut_scaling(table1.values())
    assert f"`zeta_s = {s.zeta_s:.2e}`".replace("e-06", "e-6") in text
    assert f"`zeta_theta = {s.zeta_theta:.2e}`".replace("e-04", "e-4") in text.replace("\n", " ")


def test_curve_effect_describes_the_whole_curve():
    x = np.linspace(0.0, 1.0, 11)
    assert curve_effect(x, 1 + x, "m", "Lg") == "rises"
    assert curve_effect(x, 2 - x, "m", "Lg") == "falls"
    hump = 1 - (x - 0.3) ** 2
    # unrefined, the extreme is a grid point and says so, with its grid step
    assert curve_effect(x, hump, "m", "Lg") == \
        "maximum 1.0 m/s at the grid point Lg = 0.3 m (grid step 0.1 m)"
    # the local slope at the left end is positive, the curve as a whole is not monotone
    assert curve_effect(x, np.where(x < 0.9, hump, np.nan), "m", "Lg").startswith("maximum")
    # refined between the grid neighbours: the exact optimum of a hump off the grid
    def shifted(p):
        return 100 - 50 * (p - 0.337) ** 2

    (e,) = curve_extremes(x, shifted(x), shifted)
    assert e.kind == "maximum" and e.refined
    assert e.at == pytest.approx(0.337, abs=1e-6) and e.critical_speed_m_s == pytest.approx(100)
    assert curve_effect(x, shifted(x), "m", "Lg", extremes=[e]) == \
        "maximum 100.0 m/s at Lg = 0.337 m"
    # a dimensionless axis: no unit written (a trailing "-" reads as a minus sign)
    assert curve_effect(x, shifted(x), "-", "zeta", extremes=[e]) == \
        "maximum 100.0 m/s at zeta = 0.337"
    # a search that finds no crossing (NaN everywhere) refines nothing: the grid point's
    # text, not "refined" (it was refined=True and dropped the grid step)
    (e,) = curve_extremes(x, hump, lambda p: np.nan)
    assert not e.refined and (e.at, e.critical_speed_m_s) == (x[3], hump[3])
    assert curve_effect(x, hump, "m", "Lg", extremes=[e]) == \
        "maximum 1.0 m/s at the grid point Lg = 0.3 m (grid step 0.1 m)"


def test_coverage_says_where_the_data_stops():
    x = np.linspace(0.0, 300.0, 13)
    y = np.where(x < 125, 100 + x, np.nan)
    # without located edges each end is a grid point, and says so
    assert coverage(x, y, 200.0, "N m s/rad", "Csh") == \
        "no crossing up to 200 m/s for Csh >= 125 N m s/rad (grid)"
    assert coverage(x, np.where(x > 50, y, np.nan), 200.0, "N m s/rad", "Csh") == \
        "no crossing up to 200 m/s for Csh <= 50 N m s/rad (grid) and Csh >= 125 N m s/rad (grid)"
    assert coverage(x, 100 + x, 200.0, "N m s/rad", "Csh") == ""
    assert coverage(x, y, 200.0, "-", "zeta") == \
        "no crossing up to 200 m/s for zeta >= 125 (grid)"


@pytest.mark.parametrize("name", ["Ks", "H1"])
def test_interior_maximum_is_refined_not_a_grid_point(table1, name):
    """The Ks and H1 curves peak between grid points: the summary gives the peak, the same for
    11 and 61 points, checked against a fine grid of the batch API around it."""
    rows = {}
    for count in (11, 61):
        axis = next(a for a in study_axes(table1, count=count) if a.name == name)
        (rows[count],) = summary_table(table1, [axis], [one_parameter(table1, axis)])
    r = rows[11]
    assert r.effect.startswith("maximum") and "grid point" not in r.effect
    assert r.critical_speed_max_m_s == pytest.approx(rows[61].critical_speed_max_m_s, rel=1e-6)
    assert r.critical_speed_max_at == pytest.approx(rows[61].critical_speed_max_at, rel=1e-4)
    assert f"{r.critical_speed_max_m_s:.1f} m/s at {name} = {r.critical_speed_max_at:.4g}" \
        in r.effect
    # independent: a fine grid of the batch engine (gear.critical with arrays) around the peak
    fine = np.linspace(0.97, 1.03, 1201) * r.critical_speed_max_at
    moved = axis.params(table1, fine)
    vcr = critical_speeds_table(table1, moved).critical_speed_m_s
    k = int(np.nanargmax(vcr))
    assert 0 < k < fine.size - 1  # the peak is inside the fine grid
    assert r.critical_speed_max_m_s >= vcr[k] - 1e-9 * vcr[k]
    assert r.critical_speed_max_m_s == pytest.approx(vcr[k], rel=1e-5)
    assert abs(r.critical_speed_max_at - fine[k]) <= fine[1] - fine[0]
    # and better than the best of the 11 grid points
    grid = one_parameter(table1, axis).critical_speed.values
    assert r.critical_speed_max_m_s > np.nanmax(grid)


def test_extreme_next_to_a_gap_is_stated_as_a_grid_point(table1):
    """Cs: the largest resolved value's neighbour has no crossing up to vmax (stable: its
    critical speed is above 200 m/s), so it is no maximum: the text gives the stretch above
    vmax instead (was "maximum 189.0 m/s at the grid point Cs = 2239"); the function it
    would refine is the study's."""
    axis = next(a for a in study_axes(table1, count=11) if a.name == "Cs")
    ds = one_parameter(table1, axis)
    (r,) = summary_table(table1, [axis], [ds])
    x, y = ds.Cs.values, ds.critical_speed.values
    k = int(np.nanargmax(y))
    assert not (np.isfinite(y[k - 1]) and np.isfinite(y[k + 1]))
    assert "maximum" not in r.effect and r.effect.startswith("above 200 m/s")
    assert r.max_above_vmax and np.isnan(r.critical_speed_max_m_s)
    f = axis_critical_speed(table1, axis, vmin=0.0, vmax=200.0)
    assert f(float(x[k])) == pytest.approx(y[k], rel=1e-12)


def test_study_summary_of_the_damper_states_where_it_stops(table1):
    axis = next(a for a in study_axes(table1) if a.name == "Csh")
    rows = summary_table(table1, [axis], [one_parameter(table1, axis)])
    r = rows[0]
    # beyond some Csh the gear is stable to 200 m/s: the row says so, with that value
    assert r.no_crossing.startswith("no crossing up to 200 m/s for Csh >= ")
    bound = float(r.no_crossing.split(">= ")[1].split()[0])
    assert critical_speeds(table1.with_values(Csh=bound * 1.01)).critical_speed_m_s is None
    assert r.effect.startswith("rises; above 200 m/s")
