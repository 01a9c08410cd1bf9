"""Stability maps and stability boundaries in two parameters.

A *map* evaluates the linearised gear on a grid of two (or more) axes: the
forward speed ``V`` [m/s] and/or model parameters. At every point it gives the
least stable mode (the eigenvalue with the largest real part):

* ``growth_rate`` = its real part [1/s] (> 0: unstable),
* ``damping_ratio`` = ``-Re/|lambda|`` [-],
* ``frequency`` = ``|Im|/(2 pi)`` [Hz],
* ``least_stable_mode_rank`` = its rank by frequency among the oscillatory
  modes at that point (1 = lowest frequency; 0 = a non-oscillatory, real
  eigenvalue).

The *boundary* is found separately, by pseudo-arclength continuation of the
crossing condition ``Re(lambda(x, y)) = 0`` for the eigenvalue on the axis
(:mod:`shimmylab.studies.boundary`): it follows folds (a boundary that turns
back in V) and closed loops, and starts from every exact crossing along V on a
set of parameter lines (in a plane of two parameters, from the sign changes
along scan lines), whatever the map's count; then every pair of neighbouring
map cells whose growth rate changes sign must have a traced curve crossing
between them: where none does, one is traced from the zero there, and where
that fails a ``BoundaryWarning`` names the cells. The boundary does not depend
on the map's resolution in silence.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import xarray as xr

from shimmylab._io import Progress
from shimmylab.errors import InputError
from shimmylab.linear.stability import (
    _SIGN_GUARD,
    MAX_ENTRY,
    MAX_SPEED,
    _sign_floor,
    has_inverse_speed,
    suspect_parameter,
)
from shimmylab.models import Gear
from shimmylab.models.registry import resolve_model
from shimmylab.studies.sweeps import (
    Grid,
    GridAxis,
    base_attrs,
    check_disk,
    check_grid_values,
    check_size,
    chunk_tasks,
    finish_chunks,
    parameter_attrs,
    run_chunks,
    unresolved_note,
)

#: maps axis values (name -> array) to parameter values (name -> array)
Mapper = Callable[[Mapping[str, np.ndarray]], dict[str, np.ndarray]]

__all__ = ["SPEED", "least_stable", "stability_map", "map_task"]

#: reserved axis name for the forward speed
SPEED = "V"

#: names of the map's variables where they differ from :func:`least_stable`'s keys
MAP_NAMES = {"mode": "least_stable_mode_rank"}
#: units and long names of the variables of a stability map (netCDF and CSV)
MAP_ATTRS: dict[str, dict[str, str]] = {
    "growth_rate": {"units": "1/s", "long_name": "growth rate of the least stable mode: the "
                    "largest real part of the eigenvalues (> 0: unstable)"},
    "damping_ratio": {"units": "1", "long_name": "damping ratio of the least stable mode, "
                      "-Re/|lambda|"},
    "frequency": {"units": "Hz", "long_name": "frequency of the least stable mode, "
                  "|Im(lambda)|/(2 pi)"},
    "least_stable_mode_rank": {"units": "1", "long_name": "which mode is least stable: its "
                               "rank by frequency among the oscillatory modes at that point "
                               "(1 = lowest frequency); 0 = a real, non-oscillatory "
                               "eigenvalue; -1 = no result, never a rank (unresolved, or "
                               "V = 0 where A(V) has 1/V terms)"},
    "unresolved": {"units": "1", "long_name": "the least stable mode cannot be resolved in "
                   "double precision at this point (conditioning): the eigenvalues are not "
                   f"finite, an entry of A(V) exceeds {MAX_ENTRY:g}, or the largest real part "
                   f"is within {_SIGN_GUARD:g} eps ||A(V)|| (balanced) of zero, a floor above "
                   "MARGINAL_GROWTH; growth_rate, damping_ratio and frequency are NaN there "
                   "and least_stable_mode_rank is -1 (1: unresolved, 0: resolved)"},
}

#: [1/s] a largest real part within ``1000 eps ||A||`` of zero is marginal (the growth rate
#: 0, its sign unknown) when that floor is at most this: an e-folding time of 11 days, zero
#: for a gear (an eigenvalue that is 0 at V = 0 gives floors near 1e-8 1/s); above it the
#: point is unresolved
MARGINAL_GROWTH = 1e-6


def least_stable(eigs: np.ndarray) -> dict[str, np.ndarray]:
    """Least stable mode of each eigenvalue set (last axis).

    Parameters
    ----------
    eigs : ndarray of complex, shape (..., n)
        Eigenvalues [1/s], one set per point on the last axis.

    Returns
    -------
    dict
        ``growth_rate`` [1/s], ``damping_ratio`` [-], ``frequency`` [Hz],
        ``mode`` (rank by frequency among oscillatory modes, 0 = real).
    """
    i = np.argmax(eigs.real, axis=-1)[..., None]
    lam = np.take_along_axis(eigs, i, axis=-1)[..., 0]
    scale = np.abs(eigs).max(axis=-1, keepdims=True)
    upper = eigs.imag > 1e-9 * scale
    oscillatory = np.abs(lam.imag) > 1e-9 * scale[..., 0]
    rank = np.sum(upper & (eigs.imag < np.abs(lam.imag)[..., None]), axis=-1) + 1
    mag = np.abs(lam)
    return {"growth_rate": lam.real,
            "damping_ratio": np.where(mag > 0, -lam.real / np.where(mag > 0, mag, 1), 0.0),
            "frequency": np.abs(lam.imag) / (2 * np.pi),
            "mode": np.where(oscillatory, rank, 0).astype(np.int32)}


def map_task(task: dict) -> dict[str, np.ndarray]:
    """Least stable mode at P parameter points x S speeds (one chunk; a dask task).

    Parameters
    ----------
    task : dict
        One chunk from :func:`shimmylab.studies.sweeps.chunk_tasks`: ``model``
        (a :class:`ModelRef` or name), ``params`` (parameter arrays of the P points),
        ``options`` and ``speeds`` [m/s].

    Notes
    -----
    Every point is checked, vectorised, with the exact engine's sign test
    (:func:`shimmylab.linear.stability._sign_floor`: ``1000 eps ||A(V)||``,
    balanced, 1-norm; a cheap bound first, the balancing only where the bound
    does not decide). A point is *unresolved* (``unresolved`` True, NaN values,
    mode rank -1) when an entry of ``A(V)`` is not finite or exceeds
    ``MAX_ENTRY``, an eigenvalue is not finite (or the QR iteration fails), or
    the largest real part lies within that floor of zero while the floor
    exceeds :data:`MARGINAL_GROWTH`; within a smaller floor the point is
    marginal and its growth rate and damping ratio are 0. A 1/V model at
    V = 0 is not defined: NaN, mode rank -1, not flagged.
    """
    model = resolve_model(task["model"])
    with np.errstate(all="ignore"):
        poly = model.linear_coefficients(task["params"], task["options"])
    speeds = np.asarray(task["speeds"], dtype=float)
    with np.errstate(all="ignore"):
        a = poly(np.broadcast_to(speeds, (poly.batch, speeds.size)))
    # 1/V models are not defined at V = 0: NaN there, not a failure of the numerics
    undefined = (speeds == 0) & has_inverse_speed(poly)
    with np.errstate(all="ignore"):
        size = np.abs(a).max(axis=(-2, -1))
    usable = size < MAX_ENTRY  # False for NaN and inf too
    eigs = np.full(a.shape[:-1], np.nan + 0j)
    eigs[usable] = _eigvals(a[usable])
    out = least_stable(np.where(usable[..., None], eigs, 0))
    unresolved = ~usable | ~np.isfinite(eigs).all(axis=-1)
    growth = np.where(unresolved, 0.0, out["growth_rate"])
    floor = np.full(growth.shape, np.inf)
    # the engine's floor balances only where its cheap bound does not decide; a bound at
    # or below MARGINAL_GROWTH decides too (the point is resolved or marginal either way)
    floor[~unresolved] = _sign_floor(a[~unresolved], np.maximum(np.abs(growth[~unresolved]),
                                                                 MARGINAL_GROWTH))
    blurred = ~unresolved & ~(np.abs(growth) > floor)
    # zero to within a floor too small to matter (an eigenvalue that is 0 at V = 0):
    # marginal, the growth rate 0; a larger floor hides the sign: unresolved
    marginal = blurred & (floor <= MARGINAL_GROWTH)
    unresolved |= blurred & ~marginal
    unresolved &= ~undefined
    for key in ("growth_rate", "damping_ratio"):
        out[key] = np.where(marginal, 0.0, out[key])
    for key in ("growth_rate", "damping_ratio", "frequency"):
        out[key] = np.where(unresolved | undefined, np.nan, out[key])
    out["mode"] = np.where(unresolved | undefined, -1, out["mode"]).astype(np.int32)
    out["unresolved"] = unresolved
    return out


def _eigvals(a: np.ndarray) -> np.ndarray:
    """Eigenvalues of a batch; NaN for a matrix whose QR iteration does not converge.

    :func:`numpy.linalg.eigvals` raises for the whole batch if one matrix fails: the
    batch is then halved until the failing matrices are found (rare: extreme entries).
    """
    try:
        return np.linalg.eigvals(a)
    except np.linalg.LinAlgError:
        if len(a) == 1:
            return np.full(a.shape[:-1], np.nan + 0j)
        half = len(a) // 2
        return np.concatenate([_eigvals(a[:half]), _eigvals(a[half:])])


def _split_axes(axes: Sequence[GridAxis], speed: float | None):
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise InputError(f"axes: axis given twice ({', '.join(names)})")
    speed_axes = [a for a in axes if a.name == SPEED]
    params = [a for a in axes if a.name != SPEED]
    if speed_axes and speed is not None:
        raise InputError("speed: not with a V axis (the map already spans the speed)")
    if not speed_axes and speed is None:
        raise InputError("speed: required when no V axis is given")
    if speed_axes:
        v = speed_axes[0]
        if not (np.isfinite(v.start) and np.isfinite(v.stop)):
            raise InputError(f"axes V: speeds must be finite ({v.start}:{v.stop})")
        if min(v.start, v.stop) < 0:
            raise InputError(f"axes V: speeds must not be negative ({v.start}:{v.stop})")
        _check_max_speed("axes V", max(v.start, v.stop))
        speeds = v.values
    else:
        assert speed is not None
        if not np.isfinite(speed) or speed < 0:
            raise InputError(f"speed: must be a finite speed >= 0 (got {speed})")
        _check_max_speed("speed", speed)
        speeds = np.array([float(speed)])
    return params, speeds


def _check_max_speed(name: str, speed: float) -> None:
    """Refuse a speed beyond MAX_SPEED, as ``critical`` and ``modes`` do, naming ``name``."""
    if speed > MAX_SPEED:
        raise InputError(f"{name}: {speed:g} m/s is beyond the {MAX_SPEED:g} m/s the engine "
                         "resolves in double precision (MAX_SPEED); use a smaller speed")


def stability_map(gear: Gear, axes: Sequence[GridAxis], *, speed: float | None = None,
                  chunk: int = 25000, out: str | None = None, runner: Any = None,
                  progress: Progress | None = None, mapper: Mapper | None = None,
                  allow_large: bool = False) -> xr.Dataset:
    """Least stable mode over a grid of speed and/or parameter axes.

    Parameters
    ----------
    gear : Gear
    axes : sequence of GridAxis
        ``V`` (speed, m/s) and/or parameter axes; dimensions keep this order.
    speed : float, optional
        Fixed speed [m/s] when no axis is ``V``.
    chunk : int
        Eigenvalue problems per task (about 200 bytes each in memory). The
        default, 25,000, keeps a task's arrays in the processor's cache (a
        larger one is slower per point) and cuts a 10^6-point map into 40
        tasks, enough to keep every worker of a cluster busy to the end
        (``docs/performance.md``).
    out, runner, progress
        As for :func:`shimmylab.sweeps.sweep` (resumable, distributable;
        ``progress(stage, done, total)`` in chunks).
    mapper : callable, optional
        Turns axis values into parameter values (a study axis such as strut
        height, which also moves the stiffnesses); default: axes are parameters.
    allow_large : bool
        Lift :data:`shimmylab.studies.sweeps.MAX_POINTS` (``--allow-large``).

    Returns
    -------
    xarray.Dataset
        ``growth_rate`` [1/s], ``damping_ratio``, ``frequency`` [Hz],
        ``least_stable_mode_rank`` and ``unresolved`` (:data:`MAP_ATTRS`): the
        points whose least stable mode double precision cannot resolve
        (:func:`map_task`), NaN there, never shaded
        (:func:`shimmylab.studies.sweeps.unresolved_note` says where).

    Raises
    ------
    InputError
        Bad axes or speed, a grid over the size limits, or a map none of whose
        points can be resolved (naming the axes' parameters, and the likeliest
        ``--set`` value).
    """
    params, speeds = _split_axes(axes, speed)
    if params and mapper is None:
        check_grid_values(gear, params)
    # grid values -> parameter values, the model's rules applied, chunk by chunk (lazy grid)
    points: Any = Grid(params) if params else {}
    transform = (mapper or gear.moved) if params else None
    if not params:  # speed axis only: one parameter point
        name = gear.model.Parameters.names()[0]
        points = {name: np.array([gear.values()[name]])}
    check_size((len(points) if params else 1) * speeds.size, what="axes",
               allow_large=allow_large)
    check_disk(out, (len(points) if params else 1) * speeds.size)
    per = max(1, chunk // speeds.size)
    tasks = chunk_tasks(gear, points, per, transform=transform, speeds=speeds)
    spec = {"kind": "map", "model": gear.model.name, "options": gear.options,
            "base": gear.values(), "axes": [a.__dict__ for a in axes], "speed": speed,
            "chunk": chunk, "mapper": repr(mapper), "checked": "unresolved"}
    parts = run_chunks(map_task, tasks, out=out, spec=spec, runner=runner,
                       progress=progress, label="map")
    shape = (*(a.count for a in params), speeds.size)
    dims = [*(a.name for a in params), SPEED]
    data = {MAP_NAMES.get(k, k): (dims, np.concatenate([p[k] for p in parts]).reshape(shape),
                                  dict(MAP_ATTRS[MAP_NAMES.get(k, k)]))
            for k in ("growth_rate", "damping_ratio", "frequency", "mode", "unresolved")}
    coords = {a.name: (a.name, a.values, parameter_attrs(gear, a.name)) for a in params}
    coords[SPEED] = (SPEED, speeds, {"units": "m/s", "long_name": "forward speed"})
    ds = xr.Dataset(data, coords=coords, attrs={**base_attrs(gear),
                                                "description": "least stable mode"})
    flag = ds["unresolved"].values
    if flag.all():
        if out:
            finish_chunks(out)  # a refused map leaves nothing behind
        names = [a.name for a in params]
        label = f"axes {', '.join(names)}" if names else "axes V"
        if gear.overrides or not names:
            name, value = suspect_parameter(gear)
            label += f" (with {name} = {value:g})"
        raise InputError(f"{label}: none of the {flag.size} points of the map can be resolved "
                         "in double precision: conditioning (at every point A(V) or its "
                         f"eigenvalues overflow (entries beyond {MAX_ENTRY:g}) or the largest "
                         f"real part is within {_SIGN_GUARD:g} eps ||A|| of zero; "
                         f"{unresolved_note(ds)}); narrow the grid")
    if speed is not None:
        ds = ds.squeeze(SPEED, drop=False)
    order = [a.name for a in axes if a.name in ds.dims]
    return ds.transpose(*order)
