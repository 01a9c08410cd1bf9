"""design damper sizes a damping coefficient only: each model declares its viscous damping
coefficients (Model.damping_parameters); anything else (a stiffness, a length) is refused,
where ``minimum_damper`` used to report "the smallest damping" of it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from shimmylab import critical_speeds, load_source
from shimmylab.cli import run
from shimmylab.errors import InputError
from shimmylab.linear.stability import critical_speeds_batch
from shimmylab.models.registry import MODELS
from shimmylab.models.somieski import Somieski1997
from shimmylab.models.sources import preset_names
from shimmylab.studies.design import minimum_damper

#: the SI units of a viscous damping coefficient: force per velocity, torque per rate
DAMPING_UNITS = {"N s/m", "N m s/rad"}


@pytest.mark.parametrize("name", sorted(MODELS))
def test_declared_damping_parameters_exist_and_are_dampings(name):
    model = MODELS[name]
    declared = model.damping_parameters
    names = model.Parameters.names()
    assert declared and len(set(declared)) == len(declared), declared
    for p in declared:
        assert p in names, p
        assert model.Parameters.unit(p) in DAMPING_UNITS, (p, model.Parameters.unit(p))
        assert "damping" in model.Parameters.description(p).lower(), p
    # the converse: no viscous damping coefficient of the model is left undeclared
    assert {n for n in names if model.Parameters.unit(n) in DAMPING_UNITS} == set(declared)


def test_default_damping_parameter_of_each_model():
    assert {n: m.damping_parameters[0] for n, m in MODELS.items()} == {
        "xiao2025": "Csh", "somieski1997": "k", "thota-5dof": "cpsi", "thota-7dof": "cpsi"}
    assert "cbeta" in MODELS["thota-7dof"].damping_parameters
    assert "cbeta" not in MODELS["thota-5dof"].damping_parameters


def _passes(gear, param, values, vmin, target):
    """Independently of the design scan: the batch engine at ``values``, stable on
    (vmin, target] (stable just above vmin and no destabilizing crossing up to target)."""
    poly = gear.model.linear_coefficients(
        {**gear.values(), param: np.asarray(values, dtype=float)}, gear.options)
    batch = critical_speeds_batch(poly, vmin=vmin, vmax=target)
    return batch.stable_at_vmin & ~np.isfinite(batch.critical_speed)


@pytest.mark.parametrize(("preset", "kwargs"), [
    ("xiao2025-table1", {"speed": 100.0, "margin_": 1.2}),
    ("somieski1997", {"speed": 50.0}),
    # below about 1.43 m/s the Thota gears' lateral bending is unstable whatever cpsi
    ("thota-5dof", {"speed": 20.0, "vmin": 2.0}),
    ("thota-7dof", {"speed": 20.0, "vmin": 2.0}),
])
def test_default_parameter_works_on_each_preset(preset, kwargs):
    gear = load_source(preset)
    r = minimum_damper(gear, **kwargs)
    assert r.parameter == gear.model.damping_parameters[0]
    assert r.value is not None and r.critical_speed_at_value_m_s is not None
    # at the limit the critical speed is the target (a single-gear route, not the scan)
    assert r.critical_speed_at_value_m_s == pytest.approx(r.target_m_s, rel=1e-6)
    vmin = kwargs.get("vmin", gear.model.speed_range[0])
    # the smallest damping: a little less damping fails, a little more passes
    less, more = (r.value * (1 - 1e-4), r.value * (1 + 1e-4))
    ok = _passes(gear, r.parameter, [less, more], vmin, r.target_m_s)
    assert ok.tolist() == [False, True]


def test_every_preset_runs_with_its_default():
    for preset in preset_names():
        gear = load_source(preset)
        r = minimum_damper(gear, speed=20.0)
        assert r.parameter == gear.model.damping_parameters[0]
    # the Thota gears fail at their vmin (0.5 m/s) at every scanned cpsi: nothing passes
    r = minimum_damper(load_source("thota-5dof"), speed=20.0)
    assert r.value is None and not r.scan_stable_at_vmin.any()


@pytest.mark.parametrize(("preset", "param"), [
    ("xiao2025-table1", "K1"), ("xiao2025-table1", "Ktheta"), ("xiao2025-table1", "Lg"),
    ("xiao2025-table1", "Cq"), ("somieski1997", "c"), ("somieski1997", "kappa"),
    ("thota-5dof", "kpsi"), ("thota-7dof", "kbeta")])
def test_refuses_a_parameter_that_is_not_a_damping(preset, param):
    gear = load_source(preset)
    listed = ", ".join(gear.model.damping_parameters)
    message = (f"param: '{param}' is not a damping coefficient of model {gear.model.name}; "
               f"damping parameters: {listed}")
    with pytest.raises(InputError) as info:
        minimum_damper(gear, speed=50.0, param=param)
    assert str(info.value) == message


def test_refuses_unknown_and_undeclared():
    gear = load_source("xiao2025-table1")
    with pytest.raises(InputError, match=r"^param: unknown parameter 'Cshh' \(did you mean"):
        minimum_damper(gear, speed=50.0, param="Cshh")

    class Bare(Somieski1997):
        damping_parameters = ()

    bare = dataclasses.replace(load_source("somieski1997"), model=Bare())
    with pytest.raises(InputError, match=r"^param: model somieski1997 declares no damping "):
        minimum_damper(bare, speed=50.0)
    with pytest.raises(InputError, match="damping parameters: none declared"):
        minimum_damper(bare, speed=50.0, param="k")


@pytest.mark.parametrize(("preset", "sets", "options", "param"), [
    ("xiao2025-table1", ["Cq=50"], {"damper": "quadratic"}, "Csh"),  # the torque is Cq w|w|
    ("xiao2025-table1", ["Tc=1"], {"damper": "coulomb"}, "Csh"),  # the torque is Tc tanh
    ("xiao2025-table2", [], {}, "C1"),                    # H1 = 0: Ceff = C1 (H1/Lg)^2 = 0
    ("xiao2025-table1", ["E=2.1e11", "G=8.1e10"], {}, "Cs"),  # eq. 8 replaces the given Cs
    ("xiao2025-table1", ["E=2.1e11", "G=8.1e10"], {}, "Ctheta"),  # and eq. 10 Ctheta
])
def test_refuses_a_damping_without_effect(preset, sets, options, param):
    gear = load_source(preset, sets=sets, options=options)
    with pytest.raises(InputError, match=rf"^param: {param} has no effect on this gear's linear"):
        minimum_damper(gear, speed=50.0, param=param)


def test_non_default_damping_agrees_with_an_independent_scan():
    gear = load_source("xiao2025-table1")
    speed, vmin = 100.0, 0.0
    r = minimum_damper(gear, speed=speed, param="CDelta")
    assert r.parameter == "CDelta" and r.unit == "N s/m" and r.kind == "minimum"
    assert r.range == (0.0, 5 * 200.0)
    # a coarse scan of our own with the batch engine brackets the reported minimum
    values = np.linspace(0.0, 1000.0, 21)
    ok = _passes(gear, "CDelta", values, vmin, speed)
    first = int(np.argmax(ok))
    assert ok[first] and not ok[:first].any() and first > 0
    assert values[first - 1] < r.value <= values[first]
    # and bisecting it ourselves (50 halvings) lands on the same value
    a, b = values[first - 1], values[first]
    for _ in range(50):
        mid = 0.5 * (a + b)
        a, b = (a, mid) if _passes(gear, "CDelta", [mid], vmin, speed)[0] else (mid, b)
    assert r.value == pytest.approx(b, rel=1e-8)
    at = critical_speeds(gear.with_values(CDelta=r.value), vmax=3 * speed)
    assert at.critical_speed_m_s == pytest.approx(speed, rel=1e-6)


def test_negative_convention_gives_the_smallest_damping():
    """Somieski's k is dissipative when negative: the smallest damping is the passing k
    nearest 0, not the most negative one (which the study used to report)."""
    gear = load_source("somieski1997")
    r = minimum_damper(gear, speed=50.0)
    assert r.parameter == "k" and r.kind == "maximum" and "negative" in r.note
    assert r.range == (-250.0, 0.0)
    assert r.value == r.passing_intervals[-1][1] and r.value > r.range[0]
    k = r.value
    assert _passes(gear, "k", [k * (1 + 1e-4), k * (1 - 1e-4)], 0.5, 50.0).tolist() == [
        True, False]


def test_cli_refuses_a_stiffness_naming_the_flag(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = run(["design", "damper", "--speed", "100", "--param", "K1"])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and "Traceback" not in err
    assert err.splitlines() == [
        "error: --param: 'K1' is not a damping coefficient of model xiao2025; damping "
        "parameters: Csh, Ctheta, Cs, C1, CDelta, Cphi"]
    assert list(tmp_path.iterdir()) == []


def test_cli_default_is_the_models(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = run(["design", "damper", "somieski1997", "--speed", "50", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    r = minimum_damper(load_source("somieski1997"), speed=50.0)
    assert f"k = {r.value:.6g} N m s/rad" in out


def test_docs_numbers_and_declarations():
    """The numbers docs/studies.md and docs/models.md give, and the declared lists."""
    from pathlib import Path

    docs = Path(__file__).resolve().parents[2] / "docs"
    studies = " ".join((docs / "studies.md").read_text().split())
    models = " ".join((docs / "models.md").read_text().split())
    table1 = load_source("xiao2025-table1")
    cdelta = minimum_damper(table1, speed=100.0, param="CDelta").value
    assert f"`CDelta = {cdelta:.2f} N s/m`" in studies
    k = minimum_damper(load_source("somieski1997"), speed=50.0).value
    assert f"`k = {k:.2f} N m s/rad`" in studies and f"`k = {k:.2f} N m s/rad`" in models
    for preset in ("thota-5dof", "thota-7dof"):
        r = minimum_damper(load_source(preset), speed=20.0, vmin=2.0)
        assert f"{r.value:.2f} N m s/rad (`{preset}`)" in models
        assert f"{r.passing_intervals[-1][1]:.1f}" in models
    listed = ", ".join(f"`{n}`" for n in table1.model.damping_parameters)
    assert listed.replace("`Csh`", "`Csh` (the default)") in models
    assert ", ".join(table1.model.damping_parameters) in studies


def test_a_scanned_value_the_engine_cannot_resolve_is_named(capsys):
    """cbeta = 0 leaves thota-7dof's longitudinal mode undamped (on the imaginary axis at every
    speed): the scan from 0 refuses naming that value (was a LinAlgError traceback)."""
    gear = load_source("thota-7dof")
    with pytest.raises(InputError, match=r"^cbeta = 0 \(in the scanned range 0 to "):
        minimum_damper(gear, speed=20.0, param="cbeta", vmin=2.0)
    code = run(["design", "damper", "thota-7dof", "--param", "cbeta", "--vmin", "2",
                "--speed", "20"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: cbeta = 0 ") and len(err.splitlines()) == 1
    # away from 0 the same scan answers (the mode is damped)
    res = minimum_damper(gear, speed=20.0, param="cbeta", vmin=2.0, range_=(1.0, 200.0))
    assert res.kind == "minimum"


def test_a_limit_at_the_end_of_the_scan_is_a_bound_not_the_answer(capsys):
    """design strut on 0.1-0.2 m: the gear passes all the way (the maximum found on the
    default range is 0.7008 m), so 0.2 m is a lower bound of the maximum and said so; a
    minimum damper of 0 on Table 2 is the answer (no damping passes below 0)."""
    from shimmylab.studies.design import maximum_strut

    gear = load_source("xiao2025-table1")
    short = maximum_strut(gear, speed=100.0, range_=(0.1, 0.2))
    full = maximum_strut(gear, speed=100.0)
    assert short.value == 0.2 and short.at_range_end
    assert not full.at_range_end and full.value > 0.2
    # independently: the single-gear engine at the bound and at the true maximum
    assert critical_speeds(gear.with_values(Lg=0.2), vmin=0, vmax=100.0).critical_speed_m_s \
        is None
    assert critical_speeds(gear.with_values(Lg=full.value * 1.001), vmin=0,
                           vmax=100.0).critical_speed_m_s is not None
    assert short.to_dict()["at_range_end"] is True
    assert run(["design", "strut", "--speed", "100", "--range", "0.1:0.2"]) == 0
    assert "Lg at least 0.2 m: the end of the scanned range" in capsys.readouterr().out
    zero = minimum_damper(load_source("xiao2025-table2"), speed=100.0)
    assert zero.value == 0.0 and not zero.at_range_end
