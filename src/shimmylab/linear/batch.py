"""Critical speeds of many configurations of one gear at once.

A *table* of configurations is a mapping of parameter names to arrays of one
shape (or a :class:`pandas.DataFrame`): row ``i`` is the gear with those
parameters replaced. The whole table goes through the batch engine
(:func:`shimmylab.linear.stability.critical_speeds_batch`) in one call.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from shimmylab._io import base_attrs
from shimmylab.linear.stability import CriticalBatch, model_crossings, speed_range
from shimmylab.models import Gear
from shimmylab.models.parameters import batch_arrays
from shimmylab.results import DatasetResult

__all__ = ["CriticalTable", "critical_speeds_table", "table_shape"]


@dataclass(frozen=True)
class CriticalTable(DatasetResult):
    """Critical speeds of a table of configurations.

    Attributes
    ----------
    dataset : xarray.Dataset
        A table: dimension ``config`` (one row per configuration, the input
        arrays flattened in C order); the varied parameters (SI units) and
        ``critical_speed`` [m/s], ``critical_frequency`` [Hz] (NaN: no
        destabilizing crossing in the range), ``stable_at_vmin`` (bool),
        ``n_crossings``; the gear, speed range and ``input_shape`` in the
        attributes.
    batch : CriticalBatch
        Every crossing of every configuration (NaN-padded arrays, one row per
        configuration).
    shape : tuple of int
        The shape of the input arrays (``(n,)`` for a table of ``n`` rows):
        :attr:`critical_speed_m_s` and :attr:`critical_frequency_hz` have it.
    """

    dataset: xr.Dataset
    batch: CriticalBatch
    shape: tuple[int, ...] = ()

    def _shaped(self, name: str) -> np.ndarray:
        values = self.dataset[name].values
        return values.reshape(self.shape) if self.shape else values

    @property
    def critical_speed_m_s(self) -> np.ndarray:
        """Lowest destabilizing crossing per configuration [m/s] (NaN if none), in the
        input's shape."""
        return self._shaped("critical_speed")

    @property
    def critical_frequency_hz(self) -> np.ndarray:
        """Frequency at the critical speed [Hz] (NaN if none), in the input's shape."""
        return self._shaped("critical_frequency")


def table_shape(values: Mapping[str, Any], *, where: str = "values"
                ) -> tuple[dict[str, np.ndarray], tuple[int, ...]]:
    """The arrays of a table of configurations and their one shape.

    The rule and messages of every batch route
    (:func:`shimmylab.models.parameters.batch_arrays`): arrays of one shape,
    scalars broadcast.

    Parameters
    ----------
    values : mapping of str -> float or array_like
        Parameter name -> a number or an array of numbers.
    where : str
        Named in error messages (the caller's argument).

    Returns
    -------
    (dict of str -> ndarray, tuple of int)
        The values as float arrays, and the shape every non-scalar one has
        (``(1,)`` when all are scalars).

    Raises
    ------
    InputError
        A value that is not numbers, or arrays of different shapes (naming
        the parameters and their shapes).
    """
    arrays, shape = batch_arrays(dict(values), where=where)
    return arrays, shape or (1,)


def critical_speeds_table(gear: Gear, values: Mapping[str, Any], *,
                          vmin: float | None = None, vmax: float | None = None,
                          method: str = "routh") -> CriticalTable:
    """Critical speeds of ``gear`` with parameters replaced by the rows of ``values``.

    Parameters
    ----------
    gear : Gear
        The base gear.
    values : mapping of str -> array_like, or pandas.DataFrame
        Parameter name -> values (SI units), arrays of one shape (scalars
        broadcast); each element is one configuration. An N-D shape is kept
        in :attr:`CriticalTable.shape` and the critical speeds and frequencies;
        the dataset is the flat table (``config``, C order).
    vmin, vmax : float, optional
        Speed range [m/s]; unset ends from the model's default range.
    method : {"routh", "bialternate", "hurwitz", "general"}
        Route to the crossings (as :func:`critical_speeds`); the default
        ``"routh"`` is the fastest for a table and hands the rows it cannot
        decide to ``"bialternate"``.

    Returns
    -------
    CriticalTable

    Raises
    ------
    InputError
        An unknown parameter, a value out of its bounds (naming the row),
        arrays of different shapes (naming the parameters and their shapes),
        or a bad speed range.

    Examples
    --------
    >>> import numpy as np
    >>> from shimmylab import load
    >>> t = critical_speeds_table(load(), {"Csh": np.array([50.0, 100.0])})
    >>> np.round(t.critical_speed_m_s, 2)
    array([ 70.41, 151.61])
    >>> critical_speeds_table(load(), {"Csh": np.full((2, 3), 80.0)}).critical_speed_m_s.shape
    (2, 3)
    """
    vmin, vmax = speed_range(gear, vmin, vmax)
    arrays, shape = table_shape(values)  # refused by name, before any rule or engine sees it
    table = {k: a.ravel() if a.ndim else a for k, a in arrays.items()}  # scalars broadcast
    # the model's rules apply (the seed model's strut coefficients follow Lg and d)
    params = gear.model.Parameters.validate_batch(gear.dependent(table), where="values")
    size = next(iter(params.values())).size
    flat = {k: np.broadcast_to(v, (size,)) if v.ndim else np.full(size, float(v))
            for k, v in params.items()}
    batch = model_crossings(gear.model, flat, gear.options, vmin=vmin, vmax=vmax,
                            method=method)  # type: ignore[arg-type]
    dims = "config"
    units = gear.model.Parameters.unit
    data = {
        "critical_speed": (dims, batch.critical_speed, {"units": "m/s",
                                                         "long_name": "critical shimmy speed"}),
        "critical_frequency": (dims, batch.critical_frequency,
                               {"units": "Hz", "long_name": "frequency at the critical speed"}),
        "stable_at_vmin": (dims, batch.stable_at_vmin, {"long_name": "stable just above vmin"}),
        "n_crossings": (dims, np.isfinite(batch.speed).sum(axis=1),
                        {"long_name": "stability-boundary crossings in (vmin, vmax]"}),
    }
    coords = {name: (dims, flat[name], {"units": units(name)}) for name in table}
    coords["config"] = (dims, np.arange(size), {})
    ds = xr.Dataset(data, coords=coords,
                    attrs={**base_attrs(gear), "speed_range_m_s": [vmin, vmax], "method": method,
                           "input_shape": list(shape)})
    return CriticalTable(dataset=ds, batch=batch, shape=shape)
