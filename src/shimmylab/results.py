"""What every result object can do: dicts, JSON, tables, datasets, figures.

Results are frozen dataclasses with named fields (units in their docstrings).
Two mixins give them the same conversions:

* :class:`Result`: ``to_dict()`` (JSON-ready: numpy arrays become lists,
  complex numbers ``{"re": .., "im": ..}``), ``to_json()`` and ``plot()``;
* :class:`DatasetResult`: a result held as an :class:`xarray.Dataset`
  (``dataset`` field) adds ``to_xarray()`` and ``to_pandas()``.

Every ``to_pandas()`` names its columns by one rule (docs/conventions.md,
Units), applied by :func:`unit_frame`: a derived quantity carries its SI unit
as a suffix (``speed_m_s``, ``critical_speed_m_s``, ``growth_rate_1_s``;
:func:`unit_suffix`), dimensionless numbers, counts, flags and text none; a
parameter or axis is named exactly as the model names it (``V``, ``Csh``);
``frame.attrs["units"]`` maps every column and named index level to its unit
(``"1"`` for the unitless).

``plot()`` draws the result's standard figure on an Axes or Figure the caller
may pass and returns the Figure. The figure functions live in
:mod:`shimmylab.plots`, above every numerical layer; a result names its figure
function by import path (``_figure``) and it is resolved only when ``plot()``
is called, so that computing a result never imports matplotlib (the plotting
backend pattern of pandas).
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import re
from collections.abc import Collection, Mapping
from typing import Any, ClassVar

import numpy as np

__all__ = ["Result", "DatasetResult", "jsonable", "unit_suffix", "unit_frame", "frame_unit",
           "dataset_frame", "PER_ROW"]


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays, tuples and complex numbers made JSON-ready.

    Non-finite floats become ``None`` (JSON has no NaN).

    Parameters
    ----------
    value : object
        A result field: scalars, arrays, mappings, sequences and dataclasses of them.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        if hasattr(value, "to_dict"):
            return value.to_dict()
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return [jsonable(v) for v in value.tolist()] if value.ndim else jsonable(value.item())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, complex):
        return {"re": jsonable(value.real), "im": jsonable(value.imag)}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


# ----------------------------------------------------------------- frame column names
#: SI unit symbols (and the SI-accepted Hz) a suffix is made of; a unit with any other
#: word in it (``"state-scaled"``, ``"per row: unit"``) gives no suffix
_SI_SYMBOLS = frozenset({"kg", "m", "s", "N", "rad", "Pa", "Hz", "J", "W", "K", "A"})
_UNIT_TEXT = re.compile(r"[A-Za-z0-9 /^()]+")
_POWERED = re.compile(r"\(([^()]*)\)\^(\d+)")
_SYMBOL = re.compile(r"([A-Za-z]+)(?:\^(\d+))?")

#: start of the unit of a column whose unit differs from row to row: the rest names the
#: column that holds each row's unit (``"per row: unit"``) or says how it follows from it
PER_ROW = "per row: "


def frame_unit(unit: str | None) -> str:
    """A unit as ``attrs["units"]`` records it: ``"1"`` for dimensionless, counts, flags
    and text (``""``, ``"-"``), any other unit as given (``"m/s"``).

    Parameters
    ----------
    unit : str or None
        A unit string (SI symbols, ``"-"`` or ``""`` for none).
    """
    u = (unit or "").strip()
    return "1" if u in ("", "-", "1") else u


def unit_suffix(unit: str | None) -> str:
    """The name suffix of an SI unit: ``"m/s"`` -> ``"m_s"``, ``"1/s"`` -> ``"1_s"``,
    ``"Hz"`` -> ``"hz"``, ``"N m s/rad"`` -> ``"n_m_s_rad"``, ``"m/s^2"`` -> ``"m_s2"``,
    ``"(m/s)^2/Hz"`` -> ``"m2_s2_hz"``.

    ``""`` (no suffix) for dimensionless quantities, counts, flags and text (``"1"``,
    ``"-"``, ``""``) and for a unit that is not made of SI symbols (``"state-scaled"``).

    Parameters
    ----------
    unit : str or None
        The unit.
    """
    u = frame_unit(unit)
    if u == "1" or not _UNIT_TEXT.fullmatch(u) \
            or any(w not in _SI_SYMBOLS for w in re.findall(r"[A-Za-z]+", u)):
        return ""

    def power(m: re.Match[str]) -> str:  # (a/b^k)^n -> a^n/b^(k n)
        n = int(m.group(2))
        return _SYMBOL.sub(lambda t: f"{t.group(1)}^{int(t.group(2) or 1) * n}", m.group(1))

    u = _POWERED.sub(power, u)
    u = re.sub(r"\^1(?!\d)", "", u).replace("^", "")
    return "_".join(re.split(r"[ /]+", u.strip())).lower()


def unit_frame(frame: Any, units: Mapping[str, str | None], *,
               keep: Collection[str] = ()) -> Any:
    """``frame`` with its columns named by the frame rule and ``attrs["units"]`` set.

    Every column (the name of a Series) and every named index level must be in
    ``units``. A name in ``keep`` (a parameter or an axis: ``V``, ``Csh``) is kept as
    it is; any other name gets the suffix of its unit (:func:`unit_suffix`) unless it
    ends with it already (``speed_m_s``). ``attrs["units"]`` maps every final name to
    :func:`frame_unit` of its unit; the frame's other ``attrs`` stay.

    Parameters
    ----------
    frame : pandas.DataFrame or pandas.Series
        The frame, columns named as the quantities (``speed``) or already suffixed.
    units : mapping of str -> str
        Name -> unit of every column and named index level (SI; ``""`` or ``"-"``
        for dimensionless, counts, flags and text).
    keep : collection of str
        The names of parameters and axes.

    Returns
    -------
    pandas.DataFrame or pandas.Series
        The same object, renamed, with ``attrs["units"]``.

    Raises
    ------
    ValueError
        A column or index level without a unit in ``units``.
    """
    import pandas as pd

    def named(name: str) -> str:
        if name not in units:
            raise ValueError(f"frame column {name!r}: no unit given")
        suffix = unit_suffix(units[name])
        if name in keep or not suffix or name.endswith(f"_{suffix}"):
            return name
        return f"{name}_{suffix}"

    out: dict[str, str] = {}
    levels = [n for n in frame.index.names if n is not None]
    if isinstance(frame, pd.Series):
        columns = [] if frame.name is None else [str(frame.name)]
    else:
        columns = [str(c) for c in frame.columns]
    for name in [*levels, *columns]:
        new = named(name)
        out[new] = frame_unit(units[name])
    if isinstance(frame, pd.Series):
        if frame.name is not None:
            frame.name = named(str(frame.name))
    else:
        frame.columns = [named(c) for c in columns]
    frame.index.names = [None if n is None else named(n) for n in frame.index.names]
    frame.attrs["units"] = out
    return frame


def dataset_frame(dataset: Any, *, keep: Collection[str] | None = None,
                  rename: Mapping[str, str] | None = None) -> Any:
    """``dataset.to_dataframe()`` named by the frame rule (:func:`unit_frame`).

    The units are the variables' and coordinates' ``units`` attributes; a
    variable without one must be a flag, count or label (bool, integer, text).
    The names in ``keep`` are kept as they are (by default every coordinate:
    the grid's axes, counts and labels); ``rename`` renames variables first
    (the frame's name of an axis the dataset names otherwise: ``{"speed":
    "V"}``), and the new names are kept too.

    Parameters
    ----------
    dataset : xarray.Dataset
        The dataset.
    keep : collection of str, optional
        Variables and coordinates that are parameters or axes (dataset names;
        default: the coordinates).
    rename : mapping of str -> str, optional
        Dataset name -> frame name (kept as it is).

    Returns
    -------
    pandas.DataFrame

    Raises
    ------
    ValueError
        A floating-point variable without a ``units`` attribute.
    """
    rename = dict(rename or {})
    keep = [str(c) for c in dataset.coords] if keep is None else keep
    frame = dataset.to_dataframe()
    units: dict[str, str] = {}
    for name in [*(n for n in frame.index.names if n is not None), *frame.columns]:
        var = dataset[name]
        unit = var.attrs.get("units")
        if unit is None and var.dtype.kind == "f":
            raise ValueError(f"dataset variable {name!r}: no units attribute")
        units[rename.get(name, name)] = unit or ""
    frame = frame.rename(columns=rename)
    frame.index.names = [rename.get(n, n) if n is not None else None
                         for n in frame.index.names]
    return unit_frame(frame, units, keep={*(rename.get(n, n) for n in keep), *rename.values()})


class Result:
    """Mixin of every result dataclass: ``to_dict``, ``to_json``, ``plot``."""

    #: "module:function" of the figure drawn by :meth:`plot` (None: no standard figure)
    _figure: ClassVar[str | None] = None

    def to_dict(self) -> dict[str, Any]:
        """The fields as a JSON-ready dict."""
        assert dataclasses.is_dataclass(self)
        return {f.name: jsonable(getattr(self, f.name)) for f in dataclasses.fields(self)}

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as one JSON object.

        Parameters
        ----------
        indent : int, optional
            Indentation of the JSON text (None: one line).
        """
        return json.dumps(self.to_dict(), indent=indent)

    def plot(self, ax: Any = None, **kwargs: Any) -> Any:
        """Draw the result's standard figure and return the matplotlib Figure.

        Parameters
        ----------
        ax : matplotlib Axes or Figure, optional
            Where to draw; a new Figure if omitted.
        **kwargs
            Passed to the figure function (see :mod:`shimmylab.plots`).
        """
        if self._figure is None:
            raise TypeError(f"{type(self).__name__} has no standard figure")
        module, _, name = self._figure.partition(":")
        return getattr(importlib.import_module(module), name)(self, ax=ax, **kwargs)


class DatasetResult(Result):
    """Mixin of results held as an :class:`xarray.Dataset` in the field ``dataset``."""

    dataset: Any

    def to_xarray(self) -> Any:
        """The result as an :class:`xarray.Dataset` (units in each variable's attrs)."""
        return self.dataset

    def _frame_keep(self) -> Collection[str]:
        """The variables and coordinates that are parameters or axes, named in the frame
        as in the dataset: every coordinate (the grid's axes, counts and labels)."""
        return [str(c) for c in self.dataset.coords]

    #: dataset name -> frame name of an axis the dataset names otherwise
    _frame_rename: ClassVar[Mapping[str, str]] = {}

    def to_pandas(self) -> Any:
        """The result as a :class:`pandas.DataFrame`, one row per point.

        The dataset's coordinates (the axes: ``V``, parameter names; counts and
        labels) index the rows; every other variable is a column named by the
        frame rule (docs/conventions.md, Units): a derived quantity with the
        suffix of its unit (``critical_speed_m_s``, ``growth_rate_1_s``), a
        parameter as the model names it. ``attrs["units"]``: name -> unit of
        every column and index level (the variables' ``units``, ``"1"`` when
        unitless).
        """
        return dataset_frame(self.dataset, keep=self._frame_keep(), rename=self._frame_rename)

    def to_dict(self) -> dict[str, Any]:
        """The dataset as a JSON-ready dict (``xarray.Dataset.to_dict``)."""
        return jsonable(self.dataset.to_dict())
