"""The one exception type for bad user input.

Everything a user can get wrong (a file, a parameter, an option value) raises
:class:`InputError` with a one-line message that names the field or file. The
command line turns it into ``error: <message>`` on stderr and exit status 2.
"""

from __future__ import annotations

import decimal
import difflib
import math
import numbers
import reprlib
from collections.abc import Iterable
from typing import Literal, overload


class InputError(ValueError):
    """Invalid user input; the message is one line and names the culprit."""


def suggest(name: str, known: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest known name, or ``""``."""
    known = list(known)
    close = difflib.get_close_matches(name, known, n=1, cutoff=0.5)
    if not close:
        lowered = {k.lower(): k for k in known}
        if name.lower() in lowered:
            close = [lowered[name.lower()]]
    return f" (did you mean '{close[0]}'?)" if close else ""


def _zero_d_kind(value: object) -> str | None:
    """The dtype kind of a 0-d array-like (a numpy 0-d array, a 0-d xarray DataArray: one
    value picked out of a result's dataset), else None."""
    dtype = getattr(value, "dtype", None)
    if dtype is None or getattr(value, "ndim", None) != 0:
        return None
    return getattr(dtype, "kind", None)


def is_real_number(value: object) -> bool:
    """Whether ``value`` is a real number: :class:`numbers.Real` (int, float, Fraction,
    numpy's integer and floating scalars), a :class:`decimal.Decimal`, or a 0-d array of
    integers or floats (``numpy.array(100.0)``, a 0-d xarray DataArray); not a bool
    (``numpy.bool_`` is no :class:`numbers.Real` either, nor a boolean array).
    Finite or not: :func:`check_number` also wants it finite."""
    if isinstance(value, bool):
        return False
    return isinstance(value, numbers.Real | decimal.Decimal) or _zero_d_kind(value) in ("i", "u",
                                                                                    "f")


_SHOWN = reprlib.Repr()
_SHOWN.maxstring = _SHOWN.maxother = 40


def _shown(value: object) -> str:
    """``value`` as a message shows it: one line, at most about 40 characters."""
    if isinstance(value, numbers.Integral) and is_real_number(value):
        return _SHOWN.repr(int(value))
    if isinstance(value, numbers.Real) and is_real_number(value):
        return repr(float(value))
    return " ".join(_SHOWN.repr(value).split())


@overload
def check_number(name: str, value: object, *, integer: Literal[False] = ...) -> float: ...
@overload
def check_number(name: str, value: object, *, integer: Literal[True]) -> int: ...


def check_number(name: str, value: object, *, integer: bool = False) -> float | int:
    """``value`` as a float (an int with ``integer``); :class:`InputError` naming ``name``.

    The one rule for a number the library is given: any real number
    (:func:`is_real_number`: int, float, the numpy integer and floating scalars,
    Fraction, Decimal, a 0-d array of numbers), finite; not a bool (``True`` is
    no speed), a string, a list or an array of more than one value. Ranges
    (positive, at least 1, ...) are the caller's to check.

    Parameters
    ----------
    name : str
        The argument the value was given as, first in the message
        (``vmax: must be a finite number (got '200')``).
    value : object
        The value given.
    integer : bool
        Require an integer (:class:`numbers.Integral`: int or a numpy integer;
        ``3.0`` is refused) and return it as an int.

    Returns
    -------
    float or int

    Raises
    ------
    InputError
        Not a real number, a bool (also ``numpy.bool_``), not finite, or (with
        ``integer``) not an integer.
    """
    if integer:
        if isinstance(value, bool) or not (isinstance(value, numbers.Integral)
                                           or _zero_d_kind(value) in ("i", "u")):
            raise InputError(f"{name}: must be an integer (got {_shown(value)})")
        return int(value)  # type: ignore[call-overload]
    v = math.nan
    if is_real_number(value):
        try:
            v = float(value)  # type: ignore[arg-type]
        except OverflowError:  # an int beyond 1.8e308
            v = math.inf
    if not math.isfinite(v):
        raise InputError(f"{name}: must be a finite number (got {_shown(value)})")
    return v
