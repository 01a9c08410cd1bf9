"""Parameter sweeps: critical speed and frequency over a grid of parameters.

A grid is one or more axes ``NAME=START:STOP:COUNT`` (``COUNT`` points,
``numpy.linspace``); the sweep covers their Cartesian product. Every point is
computed by the vectorised engine (:func:`shimmylab.stability.critical_speeds_batch`)
in chunks, never one point at a time.
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import xarray as xr

from ._io import atomic_path
from .errors import InputError, suggest
from .parameters import Gear, parse_assignment, parse_number
from .stability import CriticalBatch, critical_speeds_batch, speed_range

__all__ = ["GridAxis", "SweepResult", "parse_grid", "sweep"]


@dataclass(frozen=True)
class GridAxis:
    """One sweep axis: parameter ``name`` from ``start`` to ``stop`` in ``count`` points."""

    name: str
    start: float
    stop: float
    count: int

    @property
    def values(self) -> np.ndarray:
        """The axis values (SI units of the parameter)."""
        return np.linspace(self.start, self.stop, self.count)


def parse_grid(text: str, known: Sequence[str]) -> GridAxis:
    """Parse ``NAME=START:STOP:COUNT``; raise :class:`InputError` naming the problem."""
    name, spec = parse_assignment(text, option="--grid")
    if name not in known:
        raise InputError(f"--grid {text}: unknown parameter '{name}'{suggest(name, known)}")
    parts = spec.split(":")
    if len(parts) != 3:
        raise InputError(f"--grid {text}: expected NAME=START:STOP:COUNT")
    start = parse_number(parts[0], what=f"--grid {name} START")
    stop = parse_number(parts[1], what=f"--grid {name} STOP")
    try:
        count = int(parts[2])
    except ValueError:
        raise InputError(f"--grid {name} COUNT: {parts[2]!r} is not an integer") from None
    if count < 1:
        raise InputError(f"--grid {name} COUNT: must be at least 1 (got {count})")
    return GridAxis(name, start, stop, count)


@dataclass
class SweepResult:
    """Critical speed and frequency at every grid point.

    Attributes
    ----------
    axes : list of GridAxis
    batch : CriticalBatch
        Engine output, grid points flattened in C order (last axis fastest).
    gear : Gear
        The base gear (parameters not on a grid).
    """

    axes: list[GridAxis]
    batch: CriticalBatch
    gear: Gear

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape, one entry per axis."""
        return tuple(a.count for a in self.axes)

    def to_dataset(self) -> xr.Dataset:
        """The sweep as an :class:`xarray.Dataset` with units in the attributes."""
        coords = {a.name: (a.name, a.values, {"units": self.gear.model.Parameters.unit(a.name)})
                  for a in self.axes}
        dims = [a.name for a in self.axes]
        b = self.batch
        data = {
            "critical_speed": (dims, b.critical_speed.reshape(self.shape), {"units": "m/s"}),
            "critical_frequency": (dims, b.critical_frequency.reshape(self.shape),
                                   {"units": "Hz"}),
            "stable_at_vmin": (dims, b.stable_at_vmin.reshape(self.shape)),
        }
        attrs = {"model": self.gear.model.name, "source": self.gear.source,
                 "speed_range_m_s": [b.vmin, b.vmax],
                 **{f"param_{k}": v for k, v in self.gear.values().items()},
                 **{f"option_{k}": v for k, v in self.gear.options.items()}}
        return xr.Dataset(data, coords=coords, attrs=attrs)

    def rows(self) -> Iterable[list]:
        """CSV rows: the grid values, then the results (empty cell = none)."""
        grids = list(itertools.product(*(a.values for a in self.axes)))
        b = self.batch
        count = np.sum(np.isfinite(b.speed), axis=1)
        for i, point in enumerate(grids):
            crit, freq = b.critical_speed[i], b.critical_frequency[i]
            yield [*(repr(float(x)) for x in point), str(bool(b.stable_at_vmin[i])).lower(),
                   "" if math.isnan(crit) else repr(float(crit)),
                   "" if math.isnan(freq) else repr(float(freq)), int(count[i])]

    def header(self) -> list[str]:
        """CSV header row."""
        return [*(a.name for a in self.axes), "stable_at_vmin", "critical_speed_m_s",
                "critical_frequency_hz", "n_crossings"]

    def write(self, path: str) -> None:
        """Write the sweep to ``path`` (``.csv``), atomically."""
        if not str(path).lower().endswith(".csv"):
            raise InputError(f"--out {path}: unsupported file type (use .csv)")
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(self.header())
            writer.writerows(self.rows())


def _check_corners(gear: Gear, axes: Sequence[GridAxis]) -> None:
    # parameter bounds are intervals and the cross-constraints monotone in each
    # parameter, so validating every corner of the grid validates all of it
    for corner in itertools.product(*((a.start, a.stop) for a in axes)):
        try:
            gear.with_values(**dict(zip((a.name for a in axes), corner, strict=True)))
        except InputError as exc:
            names = ", ".join(a.name for a in axes)
            raise InputError(f"--grid {names}: {exc}") from None


def sweep(gear: Gear, axes: Sequence[GridAxis], *, vmin: float | None = None,
          vmax: float | None = None, chunk: int = 20000) -> SweepResult:
    """Critical speed and frequency over the Cartesian product of ``axes``.

    Parameters
    ----------
    gear : Gear
        Base gear; parameters on a grid are replaced by the grid values.
    axes : sequence of GridAxis
    vmin, vmax : float, optional
        Speed range [m/s] (default: the model's range).
    chunk : int
        Grid points per vectorised engine call (bounds the memory used).

    Returns
    -------
    SweepResult
    """
    vmin, vmax = speed_range(gear, vmin, vmax)
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise InputError(f"--grid: parameter given twice ({', '.join(names)})")
    _check_corners(gear, axes)
    mesh = np.meshgrid(*(a.values for a in axes), indexing="ij")
    flat = {a.name: m.reshape(-1) for a, m in zip(axes, mesh, strict=True)}
    total = int(np.prod([a.count for a in axes]))
    base = gear.values()
    parts: list[CriticalBatch] = []
    for lo in range(0, total, chunk):
        params = {**base, **{k: v[lo:lo + chunk] for k, v in flat.items()}}
        poly = gear.model.linear_coefficients(params, gear.options)
        parts.append(critical_speeds_batch(poly, vmin=vmin, vmax=vmax))
    return SweepResult(list(axes), _concat(parts), gear)


def _concat(parts: Sequence[CriticalBatch]) -> CriticalBatch:
    width = max(p.speed.shape[1] for p in parts)

    def pad(x: np.ndarray, fill) -> np.ndarray:
        return np.pad(x, ((0, 0), (0, width - x.shape[1])), constant_values=fill)

    return CriticalBatch(
        speed=np.concatenate([pad(p.speed, np.nan) for p in parts]),
        frequency=np.concatenate([pad(p.frequency, np.nan) for p in parts]),
        slope=np.concatenate([pad(p.slope, np.nan) for p in parts]),
        hopf=np.concatenate([pad(p.hopf, False) for p in parts]),
        stable_at_vmin=np.concatenate([p.stable_at_vmin for p in parts]),
        unstable_after=np.concatenate([pad(p.unstable_after, 0) for p in parts]),
        vmin=parts[0].vmin, vmax=parts[0].vmax)
