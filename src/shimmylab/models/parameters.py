"""Validated parameter sets: named, SI, checked values, and parsing of NAME=VALUE.

Every model declares its parameters as a :class:`ParameterSet` subclass whose
fields come from :func:`param` (unit, meaning, bounds). All values are SI
(kg, m, s, N, rad).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any, ClassVar, cast

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shimmylab.errors import InputError, is_real_number, suggest

__all__ = ["ParameterSet", "batch_arrays", "number_values", "param", "parse_assignment",
           "parse_number", "validate_parameters"]


def param(unit: str, description: str, default: Any = ..., *, used: bool = True,
          typical: float | None = None, **constraints: Any) -> Any:
    """Declare one parameter field: its SI unit, meaning and bounds.

    Parameters
    ----------
    unit : str
        SI unit, as printed by ``shimmylab params show`` (``"-"`` if none).
    description : str
        Meaning of the parameter, one line.
    default : optional
        ``...`` (the default) makes the parameter required; ``None`` optional.
    used : bool
        False for a parameter the model's equations do not use (kept for the
        record, such as a dimension a paper lists); declare it optional too
        (``default=None``): ``params show`` says "not used by the equations".
    typical : float, optional
        A typical (example) value, offered by ``shimmylab params template``
        for a parameter that no preset of the model gives.
    **constraints
        Passed to :func:`pydantic.Field` (``gt=0`` for positive values).
    """
    extra: dict[str, Any] = {"unit": unit, "used": used}
    if typical is not None:
        extra["typical"] = float(typical)
    return Field(default, description=description, json_schema_extra=extra, **constraints)



def batch_arrays(values: Mapping[str, Any], *, where: str
                 ) -> tuple[dict[str, np.ndarray], tuple[int, ...]]:
    """Convert the values of a batch of parameter sets to float arrays and check their shape.

    The one rule of every batch route (:meth:`ParameterSet.validate_batch`,
    :func:`shimmylab.linear.batch.critical_speeds_table`): each value is a
    number or an array of numbers; every array has one shape, and scalars
    broadcast to it. Arrays of different shapes are refused even where numpy
    would broadcast them (``(2, 1)`` with ``(1, 3)``): row ``i`` of a batch is
    element ``i`` of each array, never an outer product.

    Parameters
    ----------
    values : mapping of str -> float or array_like
        Parameter name -> a number or an array of numbers (real; not strings,
        booleans or complex numbers).
    where : str
        Named at the start of error messages (the source, or the caller's argument).

    Returns
    -------
    (dict of str -> ndarray, tuple of int)
        The values as float arrays (scalars stay 0-d), and the shape of every
        non-scalar one (``()`` when all are scalars).

    Raises
    ------
    InputError
        A value that is not numbers (naming the parameter and the value), or
        arrays of different shapes (naming one parameter of each shape and the shape).

    Examples
    --------
    >>> arrays, shape = batch_arrays({"Csh": [50.0, 100.0], "Lg": 0.6}, where="values")
    >>> shape, arrays["Lg"].shape
    ((2,), ())
    >>> batch_arrays({"Csh": [[1.0], [2.0]], "Lg": [[0.5, 0.6, 0.7]]}, where="values")
    Traceback (most recent call last):
    ...
    shimmylab.errors.InputError: values: Csh has shape (2, 1), Lg has shape (1, 3): the arrays ...
    """
    arrays: dict[str, np.ndarray] = {}
    for name, v in values.items():
        try:
            raw = np.asarray(v)
            if raw.dtype.kind not in "iufO" or (raw.dtype.kind == "O" and not all(
                    isinstance(x, numbers.Real) and not isinstance(x, bool) for x in raw.flat)):
                raise TypeError                # strings, booleans, complex numbers, None, ...
            arrays[str(name)] = np.asarray(raw, dtype=float)
        except (TypeError, ValueError):        # ValueError: ragged lists, "abc"
            raise InputError(f"{where}: {name} must be a number or an array of numbers of one "
                             f"shape (got {v!r:.60})") from None
    first: dict[tuple[int, ...], str] = {}     # one parameter named per shape
    for name, a in arrays.items():
        if a.ndim:
            first.setdefault(a.shape, name)
    if len(first) > 1:
        listed = ", ".join(f"{name} has shape {shape}" for shape, name in first.items())
        raise InputError(f"{where}: {listed}: the arrays must have one shape (or be scalars)")
    return arrays, next(iter(first), ())

class ParameterSet(BaseModel):
    """Base class of every model's parameter set: named, SI, validated, frozen.

    Subclasses declare fields with :func:`param`. Values must be finite real
    numbers; unknown names are rejected.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)

    #: cross-field constraints that also hold for sweeps, as
    #: ``(description, function of a mapping of numpy arrays -> bool array)``
    constraints: ClassVar[tuple[tuple[str, Any], ...]] = ()

    @classmethod
    def names(cls) -> list[str]:
        """All parameter names, in declaration order."""
        return list(cls.model_fields)

    @classmethod
    def required_names(cls) -> list[str]:
        """Names that a parameter file must give."""
        return [n for n, f in cls.model_fields.items() if f.is_required()]

    @classmethod
    def unit(cls, name: str) -> str:
        """SI unit of parameter ``name``.

        Parameters
        ----------
        name : str
            Parameter name.
        """
        extra = cast(dict[str, Any], cls.model_fields[name].json_schema_extra or {})
        return str(extra.get("unit", "-"))

    @classmethod
    def description(cls, name: str) -> str:
        """One-line meaning of parameter ``name``.

        Parameters
        ----------
        name : str
            Parameter name.
        """
        return cls.model_fields[name].description or ""

    @classmethod
    def _extra(cls, name: str) -> dict[str, Any]:
        extra = cls.model_fields[name].json_schema_extra
        return extra if isinstance(extra, dict) else {}

    @classmethod
    def used(cls, name: str) -> bool:
        """Whether the model's equations use parameter ``name`` (:func:`param`'s ``used``).

        Parameters
        ----------
        name : str
            Parameter name.
        """
        return bool(cls._extra(name).get("used", True))

    @classmethod
    def typical(cls, name: str) -> float | None:
        """The declared typical value of parameter ``name``, or None.

        Parameters
        ----------
        name : str
            Parameter name.
        """
        value = cls._extra(name).get("typical")
        return None if value is None else float(value)  # type: ignore[arg-type]

    @classmethod
    def bounds(cls, name: str) -> dict[str, float]:
        """The bounds of parameter ``name``: ``{"gt": 0.0}``, ``{"ge": 0.0, "lt": 1.5}``, ...

        Parameters
        ----------
        name : str
            Parameter name.
        """
        out = {}
        for meta in cls.model_fields[name].metadata:
            for attr in ("gt", "ge", "lt", "le"):
                bound = getattr(meta, attr, None)
                if bound is not None:
                    out[attr] = float(bound)
        return out

    @classmethod
    def validate_batch(cls, values: Mapping[str, Any], *, where: str) -> dict[str, np.ndarray]:
        """Check arrays of values (a batch of parameter sets) without building each set.

        Every array must be finite and respect its field's bounds; the
        cross-field :attr:`constraints` are evaluated elementwise. The arrays
        must have one shape, scalars broadcast to it (:func:`batch_arrays`).

        Parameters
        ----------
        values : mapping of str -> float or array_like
            A complete parameter mapping (scalars are broadcast).
        where : str
            Named in error messages (the source, or the caller's argument).

        Returns
        -------
        dict of str -> ndarray
            The values as float arrays of one shape (scalars broadcast to it).

        Raises
        ------
        InputError
            An unknown or missing parameter; a value that is not numbers, or
            arrays of different shapes (as :func:`batch_arrays`); a value out
            of its bounds or a broken cross-field rule, naming the parameter,
            the first offending index and the bound.
        """
        known = cls.names()
        for name in values:
            if name not in known:
                raise InputError(f"{where}: unknown parameter '{name}'{suggest(name, known)}")
        for name in cls.required_names():
            if name not in values:
                raise InputError(f"{where}: missing required parameter '{name}'")
        given, _ = batch_arrays(values, where=where)   # one shape, scalars broadcast
        arrays = dict(zip(given, np.broadcast_arrays(*given.values()), strict=True))
        for name, a in arrays.items():
            bad = ~np.isfinite(a)
            for meta in cls.model_fields[name].metadata:
                for attr, fails in (("gt", np.less_equal), ("ge", np.less),
                                    ("lt", np.greater_equal), ("le", np.greater)):
                    bound = getattr(meta, attr, None)
                    if bound is not None:
                        bad |= fails(a, bound)
            if bad.any():
                i = int(np.flatnonzero(bad.ravel())[0])
                bounds = ", ".join(
                    f"{attr} {getattr(m, attr)}" for m in cls.model_fields[name].metadata
                    for attr in ("gt", "ge", "lt", "le") if getattr(m, attr, None) is not None)
                raise InputError(f"{where}: parameter '{name}' = {float(a.ravel()[i])!r} at"
                                 f" index {i}: must be finite{', ' + bounds if bounds else ''}")
        for description, check in cls.constraints:
            ok = np.broadcast_to(np.asarray(check(arrays), dtype=bool), next(
                iter(arrays.values())).shape)
            if not ok.all():
                i = int(np.flatnonzero(~ok.ravel())[0])
                raise InputError(f"{where}: at index {i}: {description}")
        return arrays

    def values(self) -> dict[str, float]:
        """The given values as a plain dict (optional parameters left out if unset)."""
        return {k: float(v) for k, v in self.model_dump().items() if v is not None}


def parse_assignment(text: str, *, option: str = "sets") -> tuple[str, str]:
    """Split ``NAME=VALUE``; raise :class:`InputError` if malformed.

    Parameters
    ----------
    text : str
        The ``NAME=VALUE`` text.
    option : str
        The argument (or option) it was given as, for the error message.
    """
    name, sep, value = text.partition("=")
    name, value = name.strip(), value.strip()
    if not sep or not name or not value:
        raise InputError(f"{option} {text!r}: expected NAME=VALUE")
    return name, value


def parse_number(text: str, *, what: str) -> float:
    """Parse a finite float; raise :class:`InputError` naming ``what`` otherwise.

    Parameters
    ----------
    text : str
        The number's text.
    what : str
        What the number is (an option or field), for the error message.
    """
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{what}: must be a finite number (got {text})")
    return value


def _error_message(exc: ValidationError, where: str) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"])
    msg = err["msg"]
    if msg.startswith("Value error, "):  # our own cross-field checks
        msg = msg.removeprefix("Value error, ")
    else:  # pydantic's "Input should be ..."
        msg = msg[0].lower() + msg[1:]
    if "input" in err and loc:
        return f"{where}: parameter '{loc}' = {err['input']!r}: {msg}"
    return f"{where}: {msg}"


def _check_names(cls: type[ParameterSet], values: Mapping[str, Any], where: str) -> None:
    known = cls.names()
    for name in values:
        if name not in known:
            raise InputError(f"{where}: unknown parameter '{name}'{suggest(name, known)}")


def number_values(parameters: type[ParameterSet], values: Mapping[str, Any], *,
                  where: str) -> dict[str, float]:
    """``values`` as floats, each a parameter of ``parameters`` given as a real number.

    Real numbers are :func:`shimmylab.errors.is_real_number`: int, float and
    numpy's integer and floating scalars; not a bool, a string, None or an
    array. Whether a value is finite and within its bounds is the parameter
    set's to say (:func:`validate_parameters`).

    Parameters
    ----------
    parameters : type of ParameterSet
        The model's parameter set (``Model.Parameters``).
    values : mapping of str to object
        Parameter name -> value.
    where : str
        Where the values come from, for the error message.

    Returns
    -------
    dict of str to float

    Raises
    ------
    InputError
        An unknown name (with the closest known one), or a value that is not a
        real number (``where: parameter 'Csh' = '80' is not a number``).
    """
    _check_names(parameters, values, where)
    out = {}
    for name, value in values.items():
        if not is_real_number(value):
            raise InputError(f"{where}: parameter '{name}' = {value!r} is not a number")
        try:
            out[name] = float(value)
        except OverflowError:  # an int beyond 1.8e308: refused by the bounds as infinite
            out[name] = math.inf
    return out


def validate_parameters(cls: type[ParameterSet], values: Mapping[str, Any], *,
                        where: str) -> ParameterSet:
    """Validate ``values`` against ``cls``; unknown or missing names are errors.

    Parameters
    ----------
    values : mapping of str to object
        Parameter name -> value.
    where : str
        Where the values come from, for the error message.

    Raises
    ------
    InputError
        One line naming the parameter and ``where`` (the file or preset).
    """
    _check_names(cls, values, where)
    for name in cls.required_names():
        if name not in values:
            raise InputError(f"{where}: missing required parameter '{name}'"
                             f" [{cls.unit(name)}]: {cls.description(name)}")
    numbers_ = number_values(cls, values, where=where)
    try:
        return cls(**numbers_)
    except ValidationError as exc:
        raise InputError(_error_message(exc, where)) from None
