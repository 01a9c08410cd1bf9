"""Bad arguments to the library's entry points raise InputError naming the argument.

Every call below once raised a TypeError or ValueError traceback, or was
silently taken as a number (``True`` as 1 m/s, ``"200"`` as 200): each must now
refuse with :class:`shimmylab.InputError` whose message starts with the Python
argument's name. Real numpy scalars are numbers like any other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import shimmylab as sl
from shimmylab.errors import InputError
from shimmylab.studies import design


@pytest.fixture(scope="module")
def gear():
    return sl.load()


MAP_AXES = {"Csh": sl.linspace(50, 100, 3), "Lg": sl.linspace(0.5, 1.0, 3)}

# (argument named first in the message, the call)
BAD = [
    ("source", lambda g: sl.load(5)),
    ("options", lambda g: sl.load(options=[("tire", "point")])),
    ("vmax", lambda g: g.critical(vmax=[200.0])),
    ("vmax", lambda g: g.critical(vmax=np.array([100.0, 200.0]))),
    ("vmax", lambda g: g.critical(vmax=True)),
    ("vmax", lambda g: g.critical(vmax="200")),
    ("vmin", lambda g: g.critical(vmin=np.bool_(True))),
    ("speed", lambda g: g.modes("60")),
    ("speed", lambda g: g.modes([60.0])),
    ("speed", lambda g: g.modes(True)),
    ("start", lambda g: sl.logspace("1", 10, 3)),
    ("stop", lambda g: sl.logspace(1, [10], 3)),
    ("start", lambda g: sl.linspace(True, 1, 3)),
    ("count", lambda g: sl.linspace(0, 1, True)),
    ("count", lambda g: sl.linspace(0, 1, 3.0)),
    ("speed", lambda g: design.margin(g, speed="100")),
    ("speed", lambda g: design.margin(g, speed=[100.0])),
    ("speed", lambda g: design.margin(g, speed=True)),
    ("required", lambda g: design.margin(g, speed=100, required="1.2")),
    ("vmin", lambda g: design.margin(g, speed=100, vmin="0")),
    ("range_", lambda g: design.minimum_damper(g, speed=100, range_=(0, 500, 3))),
    ("range_", lambda g: design.minimum_damper(g, speed=100, range_=("0", 500))),
    ("range_", lambda g: design.maximum_strut(g, speed=100, range_=5.0)),
    ("margin_", lambda g: design.minimum_damper(g, speed=100, margin_=True)),
    ("speed", lambda g: g.stability_map(speed="100", boundary=False, **MAP_AXES)),
    ("speed", lambda g: g.stability_map(speed=True, boundary=False, **MAP_AXES)),
    ("chunk", lambda g: sl.sweep(g, chunk=True, Csh=sl.linspace(50, 100, 2))),
    ("chunk", lambda g: sl.sweep(g, chunk=2.5, Csh=sl.linspace(50, 100, 2))),
]


@pytest.mark.parametrize(("name", "call"), BAD, ids=[f"{i}-{n}" for i, (n, _) in enumerate(BAD)])
def test_bad_argument_is_refused_naming_it(gear, name, call):
    with pytest.raises(InputError) as info:
        call(gear)
    assert str(info.value).startswith(name + ":"), str(info.value)
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------ load: values with options
OPTION_VALUES = [
    ("force=saturated", "Fmax", 5000.0),
    ("damper=quadratic", "Cq", 1.0),
    ("damper=coulomb", "Tc", 0.5),
    ("damper=freeplay", "b", 0.002),
]


@pytest.mark.parametrize(("option", "name", "value"), OPTION_VALUES)
def test_load_passes_the_values_an_option_needs(capsys, option, name, value):
    """``load(options=..., Fmax=...)`` was refused 'needs parameter Fmax': the options were
    checked before the values were applied. The CLI's route gives the same crossings."""
    import json

    from shimmylab.cli import run

    key, setting = option.split("=")
    gear = sl.load(options={key: setting}, **{name: value})
    assert gear.values()[name] == value and gear.overrides == {name: value}
    api = gear.critical().to_dict()
    assert run(["critical", "--option", option, "--set", f"{name}={value}", "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    assert api["crossings"], "no crossing: the comparison would be empty"
    assert cli["critical_speed_m_s"] == api["critical_speed_m_s"]
    assert cli["crossings"] == api["crossings"]


def test_load_coulomb_damper_equals_its_viscous_equivalent():
    """Independent route: the Coulomb damper T = Tc tanh(w / eps) is linearised as the
    viscous Csh = Tc / eps, so its critical speed is the viscous gear's."""
    from shimmylab.models.xiao2025 import COULOMB_EPS

    coulomb = sl.load(options={"damper": "coulomb"}, Tc=0.5).critical()
    viscous = sl.load(Csh=0.5 / COULOMB_EPS).critical()
    assert coulomb.critical_speed_m_s == pytest.approx(viscous.critical_speed_m_s, rel=1e-9)


def test_load_still_refuses_a_missing_option_parameter():
    with pytest.raises(InputError, match="needs parameter 'Fmax'"):
        sl.load(options={"force": "saturated"})


# ------------------------------------------------------------------ numpy scalars
NUMPY = [np.int64(80), np.int32(80), np.float32(80.0), np.float64(80.0), np.uint8(80)]


@pytest.mark.parametrize("value", NUMPY, ids=lambda v: type(v).__name__)
def test_numpy_scalars_are_numbers(value):
    """np.int64(80) was 'not a number' (load, replace); np.float32 too, and linspace."""
    plain = sl.load(Csh=80.0)
    for gear in (sl.load(Csh=value), sl.load().replace(Csh=value)):
        assert gear.values() == plain.values()
        assert type(gear.overrides["Csh"]) is float   # JSON-ready, as --set's
    assert sl.linspace(np.float32(0), value, 3) == sl.linspace(0.0, 80.0, 3)
    assert sl.load().critical(vmax=value).speed_range_m_s == (0.0, 80.0)
    assert sl.load().modes(value).speed_m_s == 80.0


@pytest.mark.parametrize("value", [True, np.bool_(True), "80", None, [80.0], np.array([80.0])],
                         ids=repr)
def test_parameter_values_that_are_not_numbers_are_refused(value):
    for call in (lambda: sl.load(Csh=value), lambda: sl.load().replace(Csh=value)):
        with pytest.raises(InputError, match=r"^xiao2025-table1: parameter 'Csh' = .* is not a "
                                             "number$"):
            call()


def test_a_string_for_a_rule_parameter_is_refused_not_a_traceback():
    """Lg drives the strut rule: 'a' reached its arithmetic (ValueError traceback)."""
    with pytest.raises(InputError, match="parameter 'Lg' = 'a' is not a number"):
        sl.load(Lg="a")


# ------------------------------------------------------------------ design: vmin below speed
def test_margin_refuses_a_vmin_at_or_above_the_speed():
    """margin(speed=100, vmin=120) gave 1.516, passing, with 0-120 m/s never examined."""
    gear = sl.load()
    with pytest.raises(InputError, match=r"^vmin: must be below the speed asked about, 100 "
                                         r"m/s \(got 120\)"):
        design.margin(gear, speed=100, vmin=120)
    with pytest.raises(InputError, match="^vmin: must be below"):
        design.margin(gear, speed=100, vmin=100)
    assert design.margin(gear, speed=100, vmin=50).margin == pytest.approx(
        gear.critical(vmin=50, vmax=300).critical_speed_m_s / 100, rel=1e-12)


def test_margin_refuses_a_speed_below_the_models_lowest():
    """somieski1997's range starts at 0.5 m/s: a margin at 0.4 m/s examined nothing below."""
    with pytest.raises(InputError, match=r"^speed: the speed asked about, 0\.4 m/s, is not "
                                         r"above the model's lowest speed 0\.5 m/s"):
        design.margin(sl.load("somieski1997"), speed=0.4)


@pytest.mark.parametrize("call", [design.minimum_damper, design.maximum_strut])
def test_design_limits_refuse_a_vmin_at_or_above_margin_times_speed(call):
    with pytest.raises(InputError, match=r"^vmin: must be below margin x speed = 100 m/s"):
        call(sl.load(), speed=50, margin_=2, vmin=100)


def test_margin_search_must_reach_required_speed():
    """search < 1 looked only below required x speed: 'no crossing' would pass."""
    with pytest.raises(InputError, match="^search: must be at least 1"):
        design.margin(sl.load(), speed=140, search=0.5)


@pytest.mark.parametrize(("argv", "kwargs", "flag"), [
    (["margin", "--speed", "100", "--vmin", "120"],
     dict(speed=100.0, margin_=1.0, vmin=120.0, name="required", limit=False), "--vmin"),
    (["margin", "--speed", "50", "--required", "0.5"],
     dict(speed=50.0, margin_=0.5, name="required", limit=False), "--required"),
    (["margin", "--speed", "50", "--margin", "0.5"],
     dict(speed=50.0, margin_=0.5, name="required", limit=False), "--margin"),
    (["damper", "--speed", "50", "--vmin", "60"], dict(speed=50.0, margin_=1.0, vmin=60.0),
     "--vmin"),
    (["strut", "--speed", "50", "--margin", "2", "--vmin", "100"],
     dict(speed=50.0, margin_=2.0, vmin=100.0), "--vmin"),
    (["strut", "--speed", "-1"], dict(speed=-1.0, margin_=1.0), "--speed"),
])
def test_the_cli_design_check_is_the_librarys(capsys, argv, kwargs, flag):
    """The command line refuses with the library's message, its argument shown as the flag."""
    from shimmylab.cli import run

    with pytest.raises(InputError) as info:
        design.check_design(**kwargs)
    library = str(info.value)
    assert run(["design", *argv]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == f"error: {flag}{library[library.index(':'):]}\n"


@pytest.mark.parametrize("value", [np.array(200.0), "xarray", "decimal"])
def test_a_single_value_in_any_numeric_form_is_a_number(gear, value):
    """One value picked out of a result's dataset is a 0-d array or DataArray: refused as
    'must be a finite number (got array(200.))' by the number rule when it was written."""
    import decimal

    import xarray as xr

    value = {"xarray": xr.DataArray(200.0), "decimal": decimal.Decimal("200")}.get(
        value, value) if isinstance(value, str) else value
    ref = gear.critical(vmax=200.0)
    assert gear.critical(vmax=value).critical_speed_m_s == ref.critical_speed_m_s
    np.testing.assert_array_equal(gear.modes(value).eigenvalues, gear.modes(200.0).eigenvalues)


@pytest.mark.parametrize("value", ["100", True, [100.0]])
@pytest.mark.parametrize("method", ["uncertainty", "reliability"])
def test_the_required_speed_of_uncertainty_runs_is_a_number(gear, method, value):
    """uncertainty(speed="100") ran as 100 m/s and speed=True as 1 m/s."""
    spec = Path(__file__).resolve().parents[1] / "docs" / "uncertainty-table1.toml"
    with pytest.raises(InputError, match=r"^speed: must be a finite number"):
        getattr(gear, method)(str(spec), speed=value, samples=64)
