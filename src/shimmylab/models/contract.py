"""The model contract, checked: what a model must declare for the engine to use it.

A model (a :class:`~shimmylab.models.base.Model` subclass) is checked when it
is registered or loaded from outside shimmylab (:func:`register_model`, an
entry point, ``model = "package.module:Class"`` in a gear file). A model that
breaks the contract would otherwise fail much later, deep inside generated
code, with a ``KeyError`` or a ``NameError``; here each violation is one
:class:`~shimmylab.errors.InputError` line naming the model and the culprit.

The contract (also in the :class:`Model` docstring and ``docs/extending.md``):

1. ``name`` is a non-empty string without spaces or ``:``; ``title`` a string;
   ``Parameters`` a :class:`ParameterSet` subclass.
2. Every state has a name and a unit (``state_names``, ``state_units``, equal
   lengths, non-empty strings); names are unique among states, quantities,
   the speed and the ground input.
3. ``shimmy_state`` (and ``measured_state``, where declared) names a state;
   undeclared, the first state in ``rad`` is the shimmy coordinate, and a
   model without one must declare it.
4. ``options`` maps names to non-empty tuples of strings (the first is the
   default); ``needs`` refers only to declared options, values and parameters;
   ``damping_parameters`` (optional) names parameters; ``rule_writes``
   (optional) maps rule names to tuples of parameter names.
5. For every combination of options, ``equations()`` returns a
   :class:`SymbolicSystem` whose states are ``state_names`` in order, whose
   mass matrix is square (n x n), free of the states and of the speed, and
   regular, whose force is n x 1, and every free symbol of which is a state,
   the speed, a declared quantity or the ground input (the very same SymPy
   symbol: same name *and* assumptions), with no undefined functions; the
   linearisation is a Laurent polynomial in the speed.
6. ``quantities()`` returns a value for every quantity symbol the equations
   use; an optional parameter that the equations need under some option is
   declared in ``needs`` for that option.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab.errors import InputError, suggest
from shimmylab.models.base import Model, SymbolicSystem
from shimmylab.models.cache import lazy_module
from shimmylab.models.parameters import ParameterSet

if TYPE_CHECKING:
    import sympy as sp
else:  # imported when a model from outside is checked (never for the built-in ones)
    sp = lazy_module("sympy")

__all__ = ["check_model", "check_quantities", "shimmy_state", "option_combinations"]

_GOLDEN = 0.6180339887498949


def _label(model: Any) -> str:
    name = getattr(model, "name", None)
    if isinstance(name, str) and name:
        return f"model '{name}'"
    return f"model {type(model).__module__}.{type(model).__qualname__}"


def shimmy_state(model: Model) -> str | None:
    """The state whose amplitude is the shimmy amplitude.

    ``model.shimmy_state`` where the model declares it, else the first state
    whose unit is ``rad``; None if there is neither.

    Parameters
    ----------
    model : Model
        The gear model.
    """
    declared = getattr(model, "shimmy_state", None)
    if declared is not None:
        return declared
    units = tuple(getattr(model, "state_units", ()))
    names = tuple(getattr(model, "state_names", ()))
    return names[units.index("rad")] if "rad" in units and len(names) == len(units) else None


def option_combinations(model: Model) -> list[dict[str, str]]:
    """Every combination of the model's option values (one empty dict if none).

    Parameters
    ----------
    model : Model
        The gear model.
    """
    names = list(model.options)
    return [dict(zip(names, values, strict=True))
            for values in itertools.product(*(model.options[n] for n in names))]


def _system_of(model: Model, options: Mapping[str, str]) -> SymbolicSystem:
    """The (cached) system of ``options``; errors of the model's code as one line."""
    # a model without ``system`` (an older plug-in) has only ``_system``
    build = getattr(model, "system", None) or model._system  # type: ignore[attr-defined]
    try:
        system = build(dict(options))
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{_label(model)}: equations({_options_text(options)}) failed: "
                         f"{type(exc).__name__}: {_one_line(exc)}") from None
    if not isinstance(system, SymbolicSystem):
        raise InputError(f"{_label(model)}: equations() must return a SymbolicSystem"
                         f" (got {type(system).__name__})")
    return system


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else repr(exc)


def _options_text(options: Mapping[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in options.items())


def _when(options: Mapping[str, str]) -> str:
    return f" (options {_options_text(options)})" if options else ""


# ----------------------------------------------------------------- declarations
def _check_declarations(model: Any) -> None:
    label = _label(model)
    name = getattr(model, "name", None)
    if not isinstance(name, str) or not name or ":" in name or any(c.isspace() for c in name):
        raise InputError(f"{label}: 'name' must be a non-empty string without spaces or ':'"
                         f" (got {name!r})")
    if not isinstance(getattr(model, "title", None), str):
        raise InputError(f"{label}: 'title' must be a string (a one-line description)")
    params = getattr(model, "Parameters", None)
    if not (isinstance(params, type) and issubclass(params, ParameterSet)):
        raise InputError(f"{label}: 'Parameters' must be a ParameterSet subclass")
    names = getattr(model, "state_names", None)
    units = getattr(model, "state_units", None)
    if not isinstance(names, tuple | list) or not names:
        raise InputError(f"{label}: 'state_names' must be a non-empty tuple of state names")
    if not isinstance(units, tuple | list):
        raise InputError(f"{label}: 'state_units' must be a tuple of SI units, one per state")
    for i, state in enumerate(names):
        if not isinstance(state, str) or not state:
            raise InputError(f"{label}: state {i} has no name (state_names[{i}] = {state!r})")
        if i >= len(units) or not isinstance(units[i], str) or not units[i].strip():
            raise InputError(f"{label}: state '{state}' has no unit (state_units gives"
                             f" {len(units)} unit(s) for {len(names)} states)")
    if len(units) > len(names):
        raise InputError(f"{label}: state_units gives {len(units)} units for"
                         f" {len(names)} states")
    seen: set[str] = set()
    for state in names:
        if state in seen:
            raise InputError(f"{label}: state name '{state}' is used twice")
        seen.add(state)
    _check_coordinates(model, tuple(names))
    _check_options(model, params)
    _check_parameter_names(label, "damping_parameters",
                           getattr(model, "damping_parameters", ()), params)
    _check_rule_writes(model, params)
    lo_hi = getattr(model, "speed_range", (0.0, 200.0))
    try:
        lo, hi = (float(v) for v in lo_hi)
    except (TypeError, ValueError):
        raise InputError(f"{label}: 'speed_range' must be (vmin, vmax) in m/s"
                         f" (got {lo_hi!r})") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise InputError(f"{label}: 'speed_range' must have 0 <= vmin < vmax"
                         f" (got {lo_hi!r})")


def _check_coordinates(model: Any, names: tuple[str, ...]) -> None:
    label = _label(model)
    for attr in ("shimmy_state", "measured_state"):
        value = getattr(model, attr, None)
        if value is not None and value not in names:
            raise InputError(f"{label}: {attr} = {value!r} is not a state"
                             f" (states: {', '.join(names)})")
    if shimmy_state(model) is None:
        raise InputError(f"{label}: declare shimmy_state, the state whose amplitude is the"
                         " shimmy amplitude (no state has the unit 'rad')")


def _check_rule_writes(model: Any, params: type[ParameterSet]) -> None:
    label = _label(model)
    writes = getattr(model, "rule_writes", {})
    if not isinstance(writes, Mapping):
        raise InputError(f"{label}: 'rule_writes' must map rule names to tuples of parameter"
                         f" names (got {writes!r})")
    for rule, names in writes.items():
        what = f"rule_writes[{rule!r}]"
        if not isinstance(rule, str) or not rule:
            raise InputError(f"{label}: {what} must be a tuple of parameter names"
                             f" (got {names!r})")
        _check_parameter_names(label, what, names, params)


def _check_parameter_names(label: str, what: str, names: Any,
                           params: type[ParameterSet]) -> None:
    """``names`` (the model's attribute ``what``) is a tuple of its parameters' names."""
    if not isinstance(names, tuple | list) or not all(isinstance(n, str) for n in names):
        shown = f"'{what}'" if what.isidentifier() else what
        raise InputError(f"{label}: {shown} must be a tuple of parameter names (got {names!r})")
    for n in names:
        if n not in params.names():
            raise InputError(f"{label}: {what} names '{n}', which is not a"
                             f" parameter{suggest(n, params.names())}")


def _check_options(model: Any, params: type[ParameterSet]) -> None:
    label = _label(model)
    options = getattr(model, "options", {})
    if not isinstance(options, Mapping):
        raise InputError(f"{label}: 'options' must map option names to allowed values")
    for name, allowed in options.items():
        if (not isinstance(name, str) or not isinstance(allowed, tuple | list) or not allowed
                or not all(isinstance(v, str) for v in allowed)):
            raise InputError(f"{label}: option {name!r} must have a non-empty tuple of string"
                             " values (the first is the default)")
    needs = getattr(model, "needs", {})
    if not isinstance(needs, Mapping):
        raise InputError(f"{label}: 'needs' must map (option, value) to parameter names")
    for key, required in needs.items():
        if not (isinstance(key, tuple) and len(key) == 2):
            raise InputError(f"{label}: needs key {key!r} must be an (option, value) pair")
        option, value = key
        if option not in options:
            raise InputError(f"{label}: needs names unknown option '{option}'")
        if value not in options[option]:
            raise InputError(f"{label}: needs names unknown value {option} = {value!r}")
        for p in required:
            if p not in params.names():
                raise InputError(f"{label}: needs[({option!r}, {value!r})] names unknown"
                                 f" parameter '{p}'")


# ----------------------------------------------------------------- equations
def _check_system(model: Model, options: Mapping[str, str], system: SymbolicSystem) -> None:
    label, when = _label(model), _when(options)
    states = tuple(system.states)
    if not all(isinstance(s, sp.Symbol) for s in states):
        raise InputError(f"{label}: SymbolicSystem.states must be SymPy symbols{when}")
    got = tuple(s.name for s in states)
    if got != tuple(model.state_names):
        raise InputError(f"{label}: equations() has states ({', '.join(got)}) but state_names"
                         f" is ({', '.join(model.state_names)}){when}")
    n = len(states)
    mass, force = system.mass, system.force
    if not isinstance(mass, sp.MatrixBase) or mass.shape != (n, n):
        shape = getattr(mass, "shape", None)
        raise InputError(f"{label}: mass matrix must be square, {n} x {n} for {n} states"
                         f" (got shape {shape}){when}")
    if not isinstance(force, sp.MatrixBase) or force.shape != (n, 1):
        shape = getattr(force, "shape", None)
        raise InputError(f"{label}: force must be a {n} x 1 matrix (got shape {shape}){when}")
    if not isinstance(system.speed, sp.Symbol):
        raise InputError(f"{label}: SymbolicSystem.speed must be a SymPy symbol{when}")
    quantities = tuple(system.quantities)
    if not all(isinstance(q, sp.Symbol) for q in quantities):
        raise InputError(f"{label}: SymbolicSystem.quantities must be SymPy symbols{when}")
    declared: dict[str, tuple[sp.Symbol, str]] = {}
    entries = [*((s, "a state") for s in states), (system.speed, "the speed"),
               *((q, "a quantity") for q in quantities)]
    if system.ground is not None:
        entries.append((system.ground, "the ground input"))
    for sym, role in entries:
        if sym.name in declared:
            raise InputError(f"{label}: name '{sym.name}' is both {declared[sym.name][1]} and"
                             f" {role}; names must be unique{when}")
        declared[sym.name] = (sym, role)
    for name in system.equilibrium:
        if name not in got:
            raise InputError(f"{label}: equilibrium names '{name}', which is not a state{when}")
    used = mass.free_symbols | force.free_symbols
    for sym in sorted(used, key=lambda s: s.name):
        if sym.name not in declared:
            raise InputError(f"{label}: symbol '{sym.name}' in the equations is not declared"
                             f" (not a state, the speed, a quantity or the ground input){when}")
        other, role = declared[sym.name]
        if sym != other:
            raise InputError(f"{label}: symbol '{sym.name}' in the equations is not the"
                             f" declared {role.removeprefix('a ').removeprefix('the ')}"
                             f" '{sym.name}' (same name, other assumptions: "
                             f"{_assumptions(sym)} vs {_assumptions(other)}){when}")
    undefined = sp.core.function.AppliedUndef
    funcs = (mass.atoms(undefined) | force.atoms(undefined))
    if funcs:
        func = sorted(funcs, key=str)[0]
        raise InputError(f"{label}: undefined function '{func.func.__name__}' in the"
                         f" equations ({func}){when}")
    moving = [s for s in (*states, system.speed, system.ground)
              if s is not None and mass.has(s)]
    if moving:
        raise InputError(f"{label}: mass matrix depends on '{moving[0].name}'; it must depend"
                         f" on quantities only{when}")
    try:
        system.speed_powers(system.jacobian)
    except NotImplementedError as exc:
        raise InputError(f"{label}: the linearisation is not a polynomial in the speed"
                         f" '{system.speed.name}' (powers, 1/V allowed): {exc}{when}") from None


def _assumptions(sym: sp.Symbol) -> str:
    flags = {k: v for k, v in sym.assumptions0.items()
             if k in ("real", "positive", "negative", "nonnegative", "integer") and v}
    return ", ".join(f"{k}=True" for k in flags) or "none"


# ----------------------------------------------------------------- quantities
def _sample_value(params: type[ParameterSet], name: str, index: int) -> float:
    """A generic admissible value for a parameter (inside its declared bounds)."""
    lo = hi = None
    for item in params.model_fields[name].metadata:
        for attr in ("gt", "ge"):
            if getattr(item, attr, None) is not None:
                lo = float(getattr(item, attr))
        for attr in ("lt", "le"):
            if getattr(item, attr, None) is not None:
                hi = float(getattr(item, attr))
    frac = (index + 1) * _GOLDEN % 1.0 * 0.8 + 0.1      # distinct, in (0.1, 0.9)
    if lo is not None and hi is not None:
        return lo + frac * (hi - lo)
    if lo is not None:
        return lo + 0.5 + frac
    if hi is not None:
        return hi - 0.5 - frac
    return 0.5 + frac


def _samples(model: Model, options: Mapping[str, str], *, everything: bool) -> dict[str, float]:
    params = model.Parameters
    needed = {p for (opt, value), names in model.needs.items() if options.get(opt) == value
              for p in names}
    required = set(params.required_names())
    return {name: _sample_value(params, name, i) for i, name in enumerate(params.names())
            if everything or name in required or name in needed}


def _call_quantities(model: Model,
                     p: Mapping[str, Any]) -> tuple[dict | None, BaseException | None]:
    try:
        with np.errstate(all="ignore"):
            q = model.quantities(p)
    except Exception as exc:
        return None, exc
    if not isinstance(q, Mapping):
        raise InputError(f"{_label(model)}: quantities() must return a dict name -> value"
                         f" (got {type(q).__name__})")
    return dict(q), None


def _finite(value: Any) -> bool:
    try:
        return value is not None and bool(np.all(np.isfinite(np.asarray(value, dtype=float))))
    except (TypeError, ValueError):
        return False


def check_quantities(model: Model, params: Mapping[str, Any], options: Mapping[str, str],
                     *, where: str | None = None) -> None:
    """Check that ``quantities(params)`` gives every quantity the equations use.

    Parameters
    ----------
    model : Model
    params : mapping
        Parameter values (SI), as a gear holds them.
    options : mapping
        The gear's options.
    where : str, optional
        Prefix of the message (the gear file); default: the model.

    Raises
    ------
    InputError
        ``quantities()`` fails, or leaves out a quantity of the equations.
    """
    label = where or _label(model)
    system = _system_of(model, options)
    q, exc = _call_quantities(model, params)
    if exc is not None:
        raise InputError(f"{label}: {_label(model)}.quantities() failed:"
                         f" {type(exc).__name__}: {_one_line(exc)}")
    assert q is not None
    for sym in system.quantities:
        if sym.name not in q:
            raise InputError(f"{label}: {_label(model)}: quantities() does not return"
                             f" '{sym.name}', which the equations use{_when(options)}")


def _check_quantities_generic(model: Model, options: Mapping[str, str],
                              system: SymbolicSystem) -> None:
    """quantities() on generic sample values: complete, and option-dependent needs declared."""
    label, when = _label(model), _when(options)
    optional = [n for n in model.Parameters.names() if n not in model.Parameters.required_names()]
    full, full_exc = _call_quantities(model, _samples(model, options, everything=True))
    if full_exc is not None:
        if isinstance(full_exc, KeyError):
            raise InputError(f"{label}: quantities() reads {full_exc.args[0]!r}, which is not"
                             f" a parameter{when}")
        raise InputError(f"{label}: quantities() failed on sample parameter values:"
                         f" {type(full_exc).__name__}: {_one_line(full_exc)}{when}")
    assert full is not None
    for sym in system.quantities:
        if sym.name not in full:
            raise InputError(f"{label}: quantities() does not return '{sym.name}', which the"
                             f" equations use{when}")
    used = mass_force_symbols(system)
    minimal = _samples(model, options, everything=False)
    which = " or ".join(f"needs[({k!r}, {v!r})]" for k, v in options.items()) or "needs"
    some, exc = _call_quantities(model, minimal)
    if isinstance(exc, KeyError) and exc.args and exc.args[0] in optional:
        raise InputError(f"{label}: quantities() reads optional parameter {exc.args[0]!r},"
                         f" which may not be given{when}; read it with p.get() or declare it"
                         f" in {which}")
    if exc is not None:
        raise InputError(f"{label}: quantities() fails when optional parameters are not"
                         f" given: {type(exc).__name__}: {_one_line(exc)}{when}")
    assert some is not None
    gaps = [s.name for s in system.quantities
            if s in used and not _finite(some.get(s.name)) and _finite(full.get(s.name))]
    if gaps:
        culprit = next((p for p in optional if p not in minimal
                        and _fills(model, minimal, p, gaps[0])), None)
        if culprit is None:
            raise InputError(f"{label}: quantity '{gaps[0]}' of the equations has no value"
                             f" unless optional parameters are given{when}; declare them in"
                             f" {which}")
        raise InputError(f"{label}: the equations use optional parameter '{culprit}'"
                         f" (quantity '{gaps[0]}'){when}, but {which} does not declare it")
    _check_mass_regular(model, options, system, full)


def mass_force_symbols(system: SymbolicSystem) -> set[sp.Symbol]:
    """Free symbols of the mass matrix and the force."""
    return set(system.mass.free_symbols | system.force.free_symbols)


def _fills(model: Model, base: Mapping[str, float], name: str, quantity: str) -> bool:
    trial = {**base, name: _sample_value(model.Parameters, name,
                                         model.Parameters.names().index(name))}
    q, exc = _call_quantities(model, trial)
    return exc is None and q is not None and _finite(q.get(quantity))


def _check_mass_regular(model: Model, options: Mapping[str, str], system: SymbolicSystem,
                        q: Mapping[str, Any]) -> None:
    values = {}
    for sym in system.quantities:
        value = q.get(sym.name)
        if not _finite(value):
            return                               # no clean sample: nothing to say
        assert value is not None                 # _finite: not None
        if np.ndim(value) != 0:
            return
        values[sym] = float(value)
    try:
        e = np.array(system.mass.subs(values).evalf(), dtype=float)
    except (TypeError, ValueError):
        return
    if not np.all(np.isfinite(e)):
        return
    if np.linalg.matrix_rank(e) < e.shape[0]:
        raise InputError(f"{_label(model)}: mass matrix is singular (rank"
                         f" {np.linalg.matrix_rank(e)} < {e.shape[0]}) at generic parameter"
                         f" values{_when(options)}")


# ----------------------------------------------------------------- entry point
def check_model(model: Model) -> None:
    """Check ``model`` against the model contract (see the module docstring).

    Builds the equations of every combination of options (they are cached on
    the model, so nothing is built twice).

    Parameters
    ----------
    model : Model
        The gear model.

    Raises
    ------
    InputError
        One line naming the model and the first violation found.
    """
    if not isinstance(model, Model):
        raise InputError(f"{type(model).__module__}.{type(model).__qualname__} is not a"
                         " shimmylab Model (subclass shimmylab.models.Model)")
    _check_declarations(model)
    for options in option_combinations(model):
        system = _system_of(model, options)
        _check_system(model, options, system)
        _check_quantities_generic(model, options, system)
