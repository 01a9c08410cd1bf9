"""The seed model: derived quantities, linearisation, invariants."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab import InputError, load_source
from shimmylab.models import Xiao2025


def test_derived_quantities_closed_form(table1):
    p = table1.values()
    q = table1.model.quantities(p)
    keff = 99000 * (0.3 / 0.5) ** 2
    assert q["Ks1"] == pytest.approx(130600 + keff, rel=1e-15)
    assert q["Cs1"] == pytest.approx(0.012 + 0.01 * 0.36, rel=1e-15)
    assert q["Leff"] == pytest.approx(0.07 + 0.1 * np.tan(0.157), rel=1e-15)
    assert keff == pytest.approx(35640.0)


def test_geometry_route_eqs_7_to_10(table1):
    e, g = 2.1e11, 8.1e10
    gear = table1.with_values(E=e, G=g)
    q = gear.model.quantities(gear.values())
    d, lg, m, inertia, zeta = 0.1, 0.5, 15.0, 1.0, 0.5
    ks = 3 * e * (np.pi * d ** 4 / 64) / lg ** 3          # 3 E I_area / L^3, cantilever
    kt = g * (np.pi * d ** 4 / 32) / lg                  # G J / L
    assert q["Ks1"] == pytest.approx(ks + 99000 * 0.36, rel=1e-14)
    assert q["Ktheta"] == pytest.approx(kt, rel=1e-14)
    assert q["Cs1"] == pytest.approx(2 * zeta * np.sqrt(ks * m) + 0.0036, rel=1e-14)
    assert q["Ctheta"] == pytest.approx(2 * zeta * np.sqrt(kt * inertia), rel=1e-14)


def test_linearisation_matches_finite_differences(table1):
    model, p = table1.model, table1.values()
    for tire in ("point", "stretched-string"):
        opts = {"tire": tire}
        for speed in (0.0, 37.0, 151.0):
            a = model.linear_coefficients(p, opts)(np.array([speed]))[0]
            h = 1e-6
            jac = np.column_stack([
                (model.vector_field(h * e, speed, p, opts) -
                 model.vector_field(-h * e, speed, p, opts)) / (2 * h)
                for e in np.eye(5)])
            assert np.allclose(a, jac, rtol=1e-7, atol=1e-6 * np.abs(a).max())


def test_state_space_against_hand_assembly(table1):
    """A(V) rebuilt by hand from eqs. (4)-(6) as a second-order system."""
    p = table1.values()
    q = table1.model.quantities(p)
    speed = 42.0
    m, inertia, lcg, le, s = q["m"], q["I"], q["Lcg"], q["Leff"], q["sigma"]
    mass = np.array([[m, m * lcg], [m * lcg, inertia]])
    # Delta_dot = [0, V, 0, 1, Le] . x ; Fn, Mn linear in x
    rate = np.array([0, speed, 0, 1, le])
    fn = q["KDelta"] * np.eye(5)[2] + q["CDelta"] * rate
    mn = (q["Kphi"] * np.eye(5)[2] + q["Cphi"] * rate) / s
    f4 = -q["Cs1"] * np.eye(5)[3] - q["Ks1"] * np.eye(5)[0] - fn
    f5 = -(q["Ctheta"] + q["Csh"]) * np.eye(5)[4] - q["Ktheta"] * np.eye(5)[1] - le * fn - mn
    acc = np.linalg.solve(mass, np.vstack([f4, f5]))
    expected = np.vstack([np.eye(5)[3], np.eye(5)[4], rate, acc])
    a = table1.model.linear_coefficients(p, table1.options)(np.array([speed]))[0]
    assert np.allclose(a, expected, rtol=1e-12, atol=1e-9)


def test_rest_invariant_point_contact(table1):
    """At V = 0 the point-contact tire conserves Delta - y - Leff*theta (eq. 6)."""
    p = table1.values()
    le = table1.model.quantities(p)["Leff"]
    a0 = table1.model.linear_coefficients(p, table1.options)(np.array([0.0]))[0]
    c = np.array([-1.0, -le, 1.0, 0.0, 0.0])
    assert np.allclose(c @ a0, 0.0, atol=1e-9)
    assert np.min(np.abs(np.linalg.eigvals(a0))) < 1e-9


def test_relaxation_decays_tire_deflection_at_rest_invariant(table1):
    """Stretched string: the Delta row gains -V/sigma on Delta (and nothing else)."""
    p = table1.values()
    pt = table1.model.linear_coefficients(p, {"tire": "point"})
    ss = table1.model.linear_coefficients(p, {"tire": "stretched-string"})
    diff = ss(np.array([10.0]))[0] - pt(np.array([10.0]))[0]
    assert diff[2, 2] == pytest.approx(-10.0 / p["sigma"])
    diff[:, 2] = 0
    assert np.allclose(diff, 0)


def test_batch_equals_single(table1, rng):
    model = Xiao2025()
    p = table1.values()
    csh = np.array([10.0, 100.0, 300.0])
    batch = model.linear_coefficients({**p, "Csh": csh}, table1.options)
    for i, c in enumerate(csh):
        one = model.linear_coefficients({**p, "Csh": c}, table1.options)
        for k in one.coefficients:
            assert np.allclose(batch.coefficients[k][i], one.coefficients[k][0])


def test_consistency_report_flags_table1(table1):
    rows = {(r[0], r[3]): r for r in table1.model.consistency(table1.values())}
    cs = rows[("Cs", "eq. 8: 2 zeta sqrt(Ks m)")]
    assert cs[2] == pytest.approx(2 * 0.5 * np.sqrt(130600 * 15))
    nu = next(r for r in rows.values() if r[0] == "nu")
    assert nu[1] > 0.5  # no isotropic material has Table 1's Ks and Ktheta


def test_table2_loads():
    gear = load_source("xiao2025-table2")
    q = gear.model.quantities(gear.values())
    assert q["Ks1"] == gear.values()["Ks"]  # no brace assumed


# -- what the model declares -----------------------------------------------------------
def test_declared_states_and_map_axes():
    model = Xiao2025()
    assert model.state_units[model.state_names.index(model.shimmy_state)] == "rad"
    assert model.shimmy_state == "theta"  # torsion about the strut axis: the shimmy angle
    assert model.measured_state == "y_dot"  # the rig's vibrometer: strut lateral velocity
    names = [a.name for a in model.study_axes(load_source().values(), {"strut": "geometry"})]
    assert set(model.map_axes) <= set(names)
    assert model.options["strut"][0] == "geometry"  # the default rule


# -- the strut rule (issue 11): one rule, on every route through Gear ------------------
def _eqs_7_to_10(lg: float, d: float) -> dict[str, float]:
    """By hand: E, G and damping ratios from Table 1 at Lg = 0.5 m, d = 0.1 m, then
    eqs. (7)-(10) at (lg, d)."""
    e = 130600 * 64 * 0.5 ** 3 / (3 * np.pi * 0.1 ** 4)
    g = 5400 * 32 * 0.5 / (np.pi * 0.1 ** 4)
    zs, zt = 0.012 / (2 * np.sqrt(130600 * 15)), 0.022 / (2 * np.sqrt(5400 * 1))
    ks = 3 * e * np.pi * d ** 4 / (64 * lg ** 3)
    kt = g * np.pi * d ** 4 / (32 * lg)
    return {"Ks": ks, "Cs": 2 * zs * np.sqrt(ks * 15), "Ktheta": kt,
            "Ctheta": 2 * zt * np.sqrt(kt * 1)}


def test_set_strut_height_follows_eqs_7_to_10():
    gear = load_source(sets=["Lg=0.8", "d=0.09"])
    p = gear.values()
    for k, v in _eqs_7_to_10(0.8, 0.09).items():
        assert p[k] == pytest.approx(v, rel=1e-13), k
    q = gear.model.quantities(p)
    assert q["Ks1"] == pytest.approx(p["Ks"] + 99000 * (0.3 / 0.8) ** 2, rel=1e-15)  # eq. 1
    assert gear.overrides == {"Lg": 0.8, "d": 0.09}


def test_strut_rule_keeps_the_nominal_gear_exactly(table1):
    assert load_source(sets=["Lg=0.5", "d=0.1"]).values() == table1.values()
    back = table1.with_values(Lg=0.9, d=0.13).with_values(Lg=0.5, d=0.1).values()
    assert back == pytest.approx(table1.values(), rel=1e-14)


def test_values_given_with_the_change_are_kept():
    a = load_source(sets=["Lg=1", "Ks=50000"]).values()
    b = load_source(sets=["Ks=50000", "Lg=1"]).values()
    assert a == b and a["Ks"] == 50000
    assert a["Ktheta"] == pytest.approx(5400 * 0.5)  # still follows Lg (eq. 9)
    assert a["Cs"] == pytest.approx(0.012 * 0.5 ** 1.5)  # the geometric factor of eq. 8
    assert load_source(sets=["m=20"]).values()["Cs"] == 0.012  # m alone moves nothing


def test_given_rule_moves_only_keff():
    gear = load_source(sets=["Lg=1", "d=0.2"], options={"strut": "given"})
    p = gear.values()
    assert (p["Ks"], p["Cs"], p["Ktheta"], p["Ctheta"]) == (130600, 0.012, 5400, 0.022)
    assert gear.model.quantities(p)["Ks1"] == pytest.approx(130600 + 99000 * 0.09, rel=1e-15)
    assert gear.rules()["strut"].startswith("strut = given")


def test_dependent_values_on_arrays(table1):
    lg = np.array([0.25, 0.5, 1.0])
    out = table1.model.dependent_values(table1.values(), {"Lg": lg}, table1.options)
    assert out["Ks"] == pytest.approx(130600 * (0.5 / lg) ** 3)
    assert out["Ktheta"] == pytest.approx(5400 * 0.5 / lg)
    moved = table1.moved({"Lg": lg})
    assert set(moved) == {"Lg", "Ks", "Cs", "Ktheta", "Ctheta"}
    assert set(table1.moved({"Csh": lg})) == {"Csh"}


def test_rule_with_e_and_g_given():
    gear = load_source(sets=["E=2.1e11", "G=8.1e10", "Lg=1"])
    assert gear.values()["Ks"] == 130600  # stored as given; eqs. 7-10 replace it in use
    q = gear.model.quantities(gear.values())
    ks = 3 * 2.1e11 * np.pi * 0.1 ** 4 / (64 * 1.0 ** 3)
    assert q["Ks1"] == pytest.approx(ks + 99000 * 0.09, rel=1e-14)
    assert "E = 2.1e+11 Pa" in gear.rules()["strut"]
    with pytest.raises(InputError, match="strut = given"):
        load_source(sets=["E=2.1e11", "G=8.1e10"], options={"strut": "given"})
    with pytest.raises(InputError, match="strut = given"):
        load_source(options={"strut": "given"}).with_values(E=2.1e11, G=8.1e10)


def test_rule_names_the_derived_constants(table1):
    text = table1.rules()["strut"]
    assert text.startswith("strut = geometry")
    assert "E = 1.109e+09 Pa" in text and "G = 2.75e+08 Pa" in text


# -- which parameters the equations use, under the options (Model.used_parameters) ----------
def _field_changes(gear, name, rng):
    """Brute force, another route: does changing ``name`` change E^-1 F at random states?"""
    model = gear.model
    x = rng.normal(scale=0.05, size=(len(model.state_names), 6))
    v, ug = rng.uniform(5, 80, 6), rng.normal(scale=0.1, size=6)
    value = gear.values()[name]
    f0 = model.field_function(gear.values(), gear.options)(x, v, ug)
    for new in (value * 1.5 + 0.5, value * 0.5 + 0.25):
        try:
            changed = gear.dependent({name: new})
        except InputError:
            changed = {**gear.values(), name: new}
        if not np.array_equal(model.field_function(changed, gear.options)(x, v, ug), f0):
            return True
    return False


XIAO_CASES = [
    ({}, [], {"H", "zeta"}),
    ({"damper": "quadratic"}, ["Cq=50"], {"H", "zeta", "Csh"}),
    ({"damper": "coulomb"}, ["Tc=1"], {"H", "zeta", "Csh"}),
    ({"damper": "freeplay"}, ["b=0.01"], {"H", "zeta"}),
    ({"damper": "linear"}, ["Cq=50", "Tc=1"], {"H", "zeta", "Cq", "Tc"}),
    ({"strut": "given"}, [], {"H", "zeta", "d"}),
    ({"force": "saturated"}, ["Fmax=2000"], {"H", "zeta"}),
    ({"tire": "stretched-string"}, [], {"H", "zeta"}),
    ({}, ["E=2.1e11", "G=8.1e10"], {"H", "Ks", "Cs", "Ktheta", "Ctheta"}),
]


@pytest.mark.parametrize(("options", "sets", "unused"), XIAO_CASES)
def test_used_parameters_follow_the_options(options, sets, unused, rng):
    gear = load_source(sets=sets, options=options)
    used = gear.model.used_parameters(gear.values(), gear.options)
    assert set(gear.values()) - used == unused
    # the other route: an unused parameter changes nothing, a used one the vector field
    for name in gear.values():
        if name != "H":  # H is not in the vector field, by declaration (used=False)
            assert _field_changes(gear, name, rng) == (name in used), name


def test_used_parameters_of_every_preset_and_option_agree_with_the_vector_field(rng):
    from shimmylab.models import preset_names

    for preset in preset_names():
        gear = load_source(preset)
        model = gear.model
        for option, allowed in model.options.items():
            for value in allowed:
                try:
                    g = load_source(preset, options={option: value})
                except InputError:  # an option that needs a parameter the preset lacks
                    continue
                used = model.used_parameters(g.values(), g.options)
                for name in g.values():
                    if name not in used:  # never a parameter that does have an effect
                        assert not _field_changes(g, name, rng), (preset, option, value, name)
                    elif _field_changes(g, name, rng):
                        continue
                    else:  # used, no effect here: a term times a zero value (Table 2:
                        # K1 = C1 = 0, Keff = K1 (H1/Lg)^2 = 0 whatever H1, Lg); not zero, it has
                        generic = g.with_values(**{k: 1.0 for k, v in g.values().items()
                                                   if v == 0})
                        assert _field_changes(generic, name, rng), (preset, option, value, name)


def test_used_quantities_drop_the_damper_law_not_chosen():
    model = Xiao2025()
    assert "Csh" in model.used_quantities({"damper": "linear"})
    assert "Csh" not in model.used_quantities({"damper": "quadratic"})
    assert "Cq" in model.used_quantities({"damper": "quadratic"})
    assert {"Cq", "Tc", "b", "Fmax"}.isdisjoint(model.used_quantities({}))
