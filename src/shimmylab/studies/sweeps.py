"""Parameter sweeps at any scale: grids, chunked execution, resume, outputs.

A grid is one or more axes ``NAME=START:STOP:COUNT`` (``COUNT`` points,
``numpy.linspace``); a sweep covers their Cartesian product, in C order (the
last axis varies fastest). Work is cut into chunks of grid points; every chunk
is computed by the vectorised engine, never one point at a time, and can run

* in this process (the default),
* on a local dask.distributed cluster (``workers=N``), or
* on an existing cluster (``scheduler="tcp://host:8786"``).

Each completed chunk is written at once (atomically) to ``<out>.partial/``;
a run that is killed and started again with the same command and output
resumes from the completed chunks, and the final result equals an
uninterrupted run. A chunk file that is corrupt or truncated is detected on
resume and computed again. Outputs are :class:`xarray.Dataset` objects
written to netCDF (``.nc``) or CSV (``.csv``) by the output file's extension.

Grids are never materialised: each chunk's points come from its flat index
range (:class:`Grid`, ``numpy.unravel_index``), so the working memory is
bounded by the chunk size whatever the grid. The results themselves are held
in memory (:data:`RESULT_BYTES_PER_POINT` per point) and written at the end; a
request of more than :data:`MAX_POINTS` points is refused up front unless
asked for explicitly (``allow_large``, ``--allow-large``), and one whose
results would not fit in the memory available is refused in any case
(:func:`check_size`).
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import math
import os
import shutil
import zipfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from shimmylab._io import (
    RESUMED,
    Progress,
    WriteError,
    after_outputs,
    atomic_path,
    base_attrs,
    check_suffix,
    check_writable,
    report,
    write_dataset,
)
from shimmylab.errors import InputError, suggest
from shimmylab.linear.stability import UnresolvedError, model_crossings, speed_range
from shimmylab.models import Gear, parse_assignment, parse_number
from shimmylab.models.registry import model_ref, resolve_model

__all__ = ["GridAxis", "Grid", "parse_grid", "sweep", "run_chunks", "executor",
           "write_dataset", "check_output_path", "critical_task", "check_size", "check_disk",
           "MAX_POINTS", "RESULT_BYTES_PER_POINT", "CRITICAL_ATTRS", "parameter_attrs",
           "UNRESOLVED_ATTRS", "unresolved_note", "no_stability"]

OUTPUT_TYPES = (".nc", ".csv")

#: grid points (x speeds, for a map) one request may hold unless ``allow_large``
MAX_POINTS = 10_000_000
#: memory [bytes] the results take per grid point (values, coordinates, CSV text, slack)
RESULT_BYTES_PER_POINT = 96
#: chunk tasks in flight at once on a dask cluster (per worker), so that the tasks
#: themselves (each holds its points) never all exist at once
TASKS_IN_FLIGHT = 4


@dataclass(frozen=True)
class GridAxis:
    """One sweep axis: parameter ``name`` from ``start`` to ``stop`` in ``count`` points.

    ``log=True`` spaces the points geometrically (``numpy.geomspace``; both
    ends positive).

    Attributes
    ----------
    name : str
        Parameter name (or ``V``, the speed).
    start, stop : float
        Ends of the axis (the parameter's SI unit).
    count : int
        Number of points.
    log : bool
        Geometric spacing.
    """

    name: str
    start: float
    stop: float
    count: int
    log: bool = False

    @property
    def values(self) -> np.ndarray:
        """The axis values (SI units of the parameter)."""
        if self.log:
            return np.geomspace(self.start, self.stop, self.count)
        return np.linspace(self.start, self.stop, self.count)


def parse_grid(text: str, known: Sequence[str]) -> GridAxis:
    """Parse ``NAME=START:STOP:COUNT`` or ``NAME=log:START:STOP:COUNT`` (geometric).

    Raises :class:`InputError` naming the problem.

    Parameters
    ----------
    text : str
        The ``--grid`` text.
    known : sequence of str
        Names an axis may have (the model's parameters, and ``V`` where allowed).
    """
    name, spec = parse_assignment(text, option="grid")
    if name not in known:
        raise InputError(f"grid {text}: unknown parameter '{name}'{suggest(name, known)}")
    parts = spec.split(":")
    log = parts[0].strip().lower() == "log"
    if log:
        parts = parts[1:]
    if len(parts) != 3:
        raise InputError(f"grid {text}: expected NAME=START:STOP:COUNT or "
                         "NAME=log:START:STOP:COUNT")
    start = parse_number(parts[0], what=f"grid {name} START")
    stop = parse_number(parts[1], what=f"grid {name} STOP")
    try:
        count = int(parts[2])
    except ValueError:
        raise InputError(f"grid {name} COUNT: {parts[2]!r} is not an integer") from None
    if count < 1:
        raise InputError(f"grid {name} COUNT: must be at least 1 (got {count})")
    if start == stop and count > 1:
        raise InputError(f"grid {name}: START and STOP are equal ({start:g}): the points "
                         "would all be one value")
    if log and not (start > 0 and stop > 0):
        raise InputError(f"grid {text}: a log grid needs START and STOP > 0")
    return GridAxis(name, start, stop, count, log=log)


def check_output_path(path: str, allowed: Sequence[str] = OUTPUT_TYPES) -> None:
    """Refuse, before any work, an ``--out`` that cannot be written.

    The type must be one of ``allowed``; the path must not be a folder, its
    parent must not be a file, and its chunk store ``<out>.partial`` must not be
    a file.

    Parameters
    ----------
    path : str
        The output file.
    allowed : sequence of str
        Allowed suffixes.
    """
    check_suffix("out", path, *allowed)
    check_writable("out", path)
    partial = Path(f"{path}.partial")
    if partial.exists() and not partial.is_dir():
        raise InputError(f"out {path}: {partial} (its chunk store) exists and is a file")


def _fmt_bytes(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"  # pragma: no cover


def available_memory() -> float:
    """Bytes this process may still allocate: physical memory, or a lower ulimit."""
    limit = math.inf
    with contextlib.suppress(ValueError, OSError, AttributeError):
        limit = float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    try:
        import resource

        for which in (resource.RLIMIT_AS, resource.RLIMIT_DATA):
            soft, _hard = resource.getrlimit(which)
            if soft != resource.RLIM_INFINITY:
                used = 0.0
                with contextlib.suppress(OSError, ValueError):
                    # virtual size now (Linux); the rest is what may still be mapped
                    pages = int(Path("/proc/self/statm").read_text().split()[0])
                    used = pages * os.sysconf("SC_PAGE_SIZE")
                limit = min(limit, max(float(soft) - used, 0.0))
    except ImportError:  # pragma: no cover - not on POSIX
        pass
    return limit


def check_size(points: int, *, what: str = "axes", allow_large: bool = False,
               per_point: float = RESULT_BYTES_PER_POINT, liftable: bool = True) -> None:
    """Refuse, before any allocation, a request too large for the stated limits.

    Parameters
    ----------
    points : int
        Grid points of the request (times the speeds of a map).
    what : str
        The option to name in the message.
    allow_large : bool
        Lift :data:`MAX_POINTS` (``--allow-large``); the memory the results
        need must still be available.
    per_point : float
        Bytes of results per point (:data:`RESULT_BYTES_PER_POINT`).
    liftable : bool
        Whether the caller offers ``allow_large``: if not (the report), the
        refusal does not suggest it.
    """
    need = float(points) * per_point
    if points > MAX_POINTS and not allow_large:
        lift = ", or pass allow_large=True (--allow-large) to run it anyway" if liftable else ""
        raise InputError(f"{what}: {points:,} points (about {_fmt_bytes(need)} of results) "
                         f"exceed the limit of {MAX_POINTS:,} points (MAX_POINTS); use fewer "
                         f"points{lift}")
    avail = available_memory()
    if need > avail:
        raise InputError(f"{what}: {points:,} points need about {_fmt_bytes(need)} of memory "
                         f"for their results, more than the {_fmt_bytes(avail)} available; "
                         "use fewer points")


def check_grid_values(gear: Gear, axes: Sequence[GridAxis]) -> None:
    """Validate every grid value (via the corners of the grid).

    Parameter bounds are intervals and the cross-field constraints are
    monotone in each parameter, so the corners validate the whole grid.
    """
    names = [a.name for a in axes]
    if len(set(names)) != len(names):
        raise InputError(f"axes: parameter given twice ({', '.join(names)})")
    for corner in itertools.product(*((a.start, a.stop) for a in axes)):
        try:
            gear.with_values(**dict(zip(names, corner, strict=True)))
        except InputError as exc:
            message = str(exc)
            # a message that starts with an axis name names it already
            named = any(message.startswith((f"{n}:", f"{n} ")) for n in names)
            raise InputError(f"axes: {message}" if named
                             else f"axes {', '.join(names)}: {message}") from None


#: an axis with more points than this is evaluated point by point (never as a whole)
_AXIS_CACHE = 1_000_000


class Grid:
    """The Cartesian product of grid axes (C order), generated lazily.

    ``points(lo, hi)`` gives the points of the flat index range ``[lo, hi)``
    from ``numpy.unravel_index``; no meshgrid of the whole grid is ever built.

    Parameters
    ----------
    axes : sequence of GridAxis
        The axes, outermost first.
    """

    def __init__(self, axes: Sequence[GridAxis]):
        self.axes = list(axes)
        self.shape = tuple(int(a.count) for a in self.axes)
        self.size = math.prod(self.shape)
        self._values = {a.name: a.values for a in self.axes if a.count <= _AXIS_CACHE}

    def __len__(self) -> int:
        return self.size

    def _axis(self, a: GridAxis, idx: np.ndarray) -> np.ndarray:
        if a.name in self._values:
            return self._values[a.name][idx]
        if a.count == 1:
            return np.full(idx.shape, float(a.start))
        t = idx / (a.count - 1)
        if getattr(a, "log", False):
            out = a.start * (a.stop / a.start) ** t
        else:
            out = a.start + (a.stop - a.start) * t
        return np.where(idx == a.count - 1, a.stop, out)

    def points(self, lo: int, hi: int) -> dict[str, np.ndarray]:
        """Points ``lo .. hi-1`` (flat C-order indices), name -> values.

        Parameters
        ----------
        lo, hi : int
            Flat index range ``[lo, hi)``.
        """
        flat = np.arange(lo, min(hi, self.size), dtype=np.int64)
        idx = np.unravel_index(flat, self.shape) if self.shape else ()
        return {a.name: self._axis(a, i) for a, i in zip(self.axes, idx, strict=True)}


def check_disk(out: str | None, points: int, *, per_point: float = RESULT_BYTES_PER_POINT,
               what: str = "out") -> None:
    """Refuse, before any work, an output the disk has no room for.

    The chunk store and the output file each hold the results (about
    ``per_point`` bytes a point); both must fit in the free space of the
    output's file system.

    Parameters
    ----------
    out : str or None
        The output file (None: nothing is written, nothing to check).
    points : int
        Grid points of the run.
    per_point : float
        Bytes of results per point.
    what : str
        The option named in the message.
    """
    if not out:
        return
    folder = Path(out).parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        free = float(shutil.disk_usage(folder).free)
    except OSError:
        return
    need = 2.0 * points * per_point
    if need > free:
        raise InputError(f"{what} {out}: the results need about {_fmt_bytes(need)} on disk "
                         f"(chunk store and output), more than the {_fmt_bytes(free)} free")


def chunk_bytes_per_point(gear: Gear) -> float:
    """Working memory [bytes] of one grid point of a critical-speed chunk (an estimate).

    The largest arrays are the companion matrices of the bialternate pencil:
    ``(d N)^2`` doubles, ``N = n(n-1)/2``, ``d`` the pencil's degree in V, held a
    few times over (:data:`_WORK_COPIES`).
    """
    n = len(gear.model.state_names)
    try:
        powers = gear.model.linear_coefficients(gear.values(), gear.options).powers
        degree = max(1, max(powers) - min(powers))
    except (InputError, ValueError, np.linalg.LinAlgError):
        degree = 2
    size = degree * n * (n - 1) // 2
    return float(_WORK_COPIES * 8 * size * size + 64 * n * n)


#: copies of the largest per-point array a chunk holds at once (pencil, solves, eig workspace)
_WORK_COPIES = 8


def check_chunk(points: int, per_point: float, *, what: str = "chunk") -> None:
    """Refuse a chunk whose working memory would not fit in the memory available."""
    need = float(points) * per_point
    avail = available_memory()
    if need > avail:
        raise InputError(f"{what} {points}: a chunk needs about {_fmt_bytes(need)} of memory, "
                         f"more than the {_fmt_bytes(avail)} available; use a smaller "
                         f"{what}")


def grid_points(axes: Sequence[GridAxis]) -> dict[str, np.ndarray]:
    """Flattened Cartesian product of the axes (C order), name -> values.

    The whole grid in memory: for small grids (a map's boundary seeding, a
    study); sweeps and maps cut a :class:`Grid` chunk by chunk instead.
    """
    grid = Grid(axes)
    check_size(grid.size)
    return grid.points(0, grid.size)


# ----------------------------------------------------------------- execution
class _Serial:
    def run(self, func: Callable, tasks: Sequence[dict], indices: Sequence[int]):
        for i in indices:
            yield i, func(tasks[i])


class _Dask:
    def __init__(self, client):
        self.client = client

    def run(self, func: Callable, tasks: Sequence[dict], indices: Sequence[int]):
        from distributed import as_completed

        # a bounded window of tasks in flight: each task holds its chunk's points; it is
        # counted in threads (task slots), so that multi-threaded workers stay busy too
        workers = max(1, sum(int(w.get("nthreads", 1)) for w in
                             self.client.scheduler_info().get("workers", {}).values()))
        todo = iter(indices)
        futures: dict[Any, int] = {}

        def submit(i: int) -> Any:
            f = self.client.submit(func, tasks[i], pure=False,
                                   key=f"shimmylab-{i}-{id(tasks)}")
            futures[f] = i
            return f

        for i in itertools.islice(todo, TASKS_IN_FLIGHT * workers):
            submit(i)
        # results are fetched as the tasks finish (with_results), not by one blocking
        # round trip per task: a fifth less client time per task; a task's error is raised
        pending = as_completed(list(futures), with_results=True)
        for future, result in pending:
            if future.status == "cancelled":  # a lost worker or scheduler
                raise result if isinstance(result, BaseException) else RuntimeError(
                    f"task {future.key} was cancelled")
            i = futures.pop(future)
            nxt = next(todo, None)
            if nxt is not None:
                pending.add(submit(nxt))
            yield i, result


@contextlib.contextmanager
def executor(*, scheduler: str | None = None, workers: int | None = None,
             connect_timeout: float = 10.0) -> Iterator[Any]:
    """Where chunks run: in-process, a local dask cluster, or an existing one.

    Parameters
    ----------
    scheduler : str, optional
        Address of a running dask.distributed scheduler (``tcp://host:8786``).
    workers : int, optional
        Start a local cluster of this many single-threaded worker processes.
    connect_timeout : float
        Seconds to wait for ``scheduler``.
    """
    if scheduler and workers:
        raise InputError("scheduler, workers: give one or the other")
    if workers is not None and workers < 1:
        raise InputError(f"workers: must be at least 1 (got {workers})")
    if not scheduler and not workers:
        yield _Serial()
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - dask is a dependency
        raise InputError("scheduler/workers: need dask.distributed installed") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout=connect_timeout)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"scheduler {scheduler}: cannot connect ({exc})") from None
        with client:
            yield _Dask(client)
        return
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        yield _Dask(client)


def _job_hash(spec: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(spec, sort_keys=True, default=repr).encode()).hexdigest()


def run_chunks(func: Callable[[dict], dict[str, np.ndarray]], tasks: Sequence[dict], *,
               out: str | None, spec: Mapping[str, Any], runner: Any = None,
               progress: Progress | None = None,
               label: str = "chunks") -> list[dict[str, np.ndarray]]:
    """Run ``func`` on every task; keep completed chunks on disk; resume.

    Parameters
    ----------
    func : callable
        Module-level function (picklable for dask) mapping a task to arrays.
    tasks : sequence of dict
    out : str or None
        Final output file; chunks are kept in ``<out>.partial/`` until the
        caller writes it. None: nothing is kept.
    spec : mapping
        Everything that defines the job; a rerun resumes only if it matches.
    runner : optional
        From :func:`executor`; default in-process.
    progress : callable, optional
        ``progress(label, done, total)`` in chunks, at the start and after
        each chunk; first ``progress(RESUMED, done, total)`` when a rerun
        finds completed chunks (:data:`shimmylab._io.Progress`).
    label : str
        The stage named in the progress reports.

    Returns
    -------
    list of dict
        One result per task, in task order.
    """
    runner = runner or _Serial()
    results: dict[int, dict[str, np.ndarray]] = {}
    partial = Path(f"{out}.partial") if out else None
    fresh = False
    if partial is not None:
        digest = _job_hash({**spec, "chunks": len(tasks)})
        marker = partial / "job.json"
        fresh = not partial.exists()
        if not fresh:
            try:
                same = json.loads(marker.read_text())["hash"] == digest
            except FileNotFoundError:  # killed before its marker was written: ours, empty
                same, fresh = True, True
                _clear_chunks(partial)
            except (OSError, ValueError, KeyError, TypeError):
                same = False
            if not same:
                raise InputError(f"{partial}: holds partial results of a different run; "
                                 "delete it or write to another output file")
            for i in range(len(tasks)):
                loaded = _load_chunk(partial / f"chunk-{i:06d}.npz", tasks, i)
                if loaded is not None:
                    results[i] = loaded
        if fresh:
            partial.mkdir(parents=True, exist_ok=True)
            try:
                with atomic_path(marker) as tmp:
                    tmp.write_text(json.dumps({"hash": digest, "spec": spec}, default=repr))
            except BaseException:
                shutil.rmtree(partial, ignore_errors=True)
                raise
    todo = [i for i in range(len(tasks)) if i not in results]
    if results:
        report(progress, RESUMED, len(results), len(tasks))
    report(progress, label, len(results), len(tasks))
    try:
        for i, result in runner.run(func, tasks, todo):
            if partial is not None:
                with atomic_path(partial / f"chunk-{i:06d}.npz") as tmp:
                    with open(tmp, "wb") as fh:
                        np.savez(fh, **result)
            results[i] = result
            report(progress, label, len(results), len(tasks))
    except InputError as exc:
        # a refused job leaves nothing behind; a write that failed (a full disk) keeps the
        # completed chunks, so that the same command resumes once there is room
        if partial is not None and fresh and not isinstance(exc, WriteError):
            shutil.rmtree(partial, ignore_errors=True)
        raise
    return [results[i] for i in range(len(tasks))]


def _clear_chunks(partial: Path) -> None:
    for entry in partial.glob("chunk-*.npz"):
        with contextlib.suppress(OSError):
            entry.unlink()


def _load_chunk(path: Path, tasks: Sequence[dict], i: int) -> dict[str, np.ndarray] | None:
    """A completed chunk from the store, or None (absent, corrupt or truncated: removed)."""
    if not path.exists():
        return None
    expected = tasks.points_in(i) if hasattr(tasks, "points_in") else None
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
        if not out:
            raise ValueError("empty chunk")
        if expected is not None and any(v.shape[:1] != (expected,) for v in out.values()):
            raise ValueError("wrong length")
        return out
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile):
        with contextlib.suppress(OSError):
            path.unlink()  # computed again
        return None


def finish_chunks(out: str | None) -> None:
    """Remove the chunk store once the final output is written.

    Inside :func:`shimmylab._io.output_run` (a command), once ``out`` is written
    but not yet in place, the store is removed only when all the command's
    outputs are: a later output that fails (a full disk) leaves the store, so
    that the same command resumes. Otherwise (a refused run) it is removed now.
    """
    if out:
        after_outputs(lambda: shutil.rmtree(f"{out}.partial", ignore_errors=True),
                      output=out, keeps=f"{out}.partial")


# ----------------------------------------------------------------- outputs
# ----------------------------------------------------------------- critical-speed sweep
def critical_task(task: dict) -> dict[str, np.ndarray]:
    """Critical speed and frequency at the grid points of one chunk (a dask task).

    Parameters
    ----------
    task : dict
        One chunk from :func:`chunk_tasks`: ``model`` (a :class:`ModelRef` or name),
        ``params`` (parameter arrays of its points), ``options``, ``vmin`` and ``vmax`` [m/s];
        optional ``on_unresolved``: ``"raise"`` (default: a point the engine cannot
        resolve refuses the chunk, named) or ``"flag"`` (it is returned unresolved:
        NaN speed, frequency and ``stable_at_vmin``, ``n_crossings`` -1).

    Returns
    -------
    dict
        Arrays over the chunk's points, as :data:`CRITICAL_ATTRS` describes them:
        ``stable_at_vmin`` is float (1.0 stable, 0.0 unstable, NaN no result) and
        ``n_crossings`` int32 (-1: no result); ``unresolved`` (bool).
    """
    model = resolve_model(task["model"])
    flag = task.get("on_unresolved", "raise") == "flag"
    try:
        batch = model_crossings(model, task["params"], task["options"], vmin=task["vmin"],
                                vmax=task["vmax"], on_unresolved="flag" if flag else "raise")
    except UnresolvedError as exc:
        raise InputError(f"{_point(task['params'], exc.rows[0])}: {exc.problems[0]} "
                         f"({len(exc.rows)} point(s) of this chunk; narrow the grid)") from None
    # the engine's post-checks (_verify: counts, conditioning) decided ``resolved``; its
    # unresolved rows already have NaN crossings
    bad = ~batch.resolved
    return {"critical_speed": np.where(bad, np.nan, batch.critical_speed),
            "critical_frequency": np.where(bad, np.nan, batch.critical_frequency),
            "stable_at_vmin": no_stability(batch.stable_at_vmin, bad),
            "n_crossings": np.where(bad, -1, np.sum(np.isfinite(batch.speed), axis=1))
            .astype(np.int32),
            "unresolved": bad}


def no_stability(stable: np.ndarray, unresolved: np.ndarray) -> np.ndarray:
    """``stable_at_vmin`` as a sweep stores it: 1.0 stable, 0.0 unstable, NaN no result.

    Parameters
    ----------
    stable : ndarray of bool
        The engine's ``stable_at_vmin`` (meaningless where ``unresolved``).
    unresolved : ndarray of bool
        The points without a result.
    """
    return np.where(unresolved, np.nan, np.asarray(stable, dtype=float))


#: units and long names of the variables of a critical-speed sweep (netCDF and CSV);
#: ``stable_at_vmin`` is float so that an unresolved point carries no value (NaN: an
#: empty CSV cell, the netCDF fill value, ``null`` in JSON), never the 0 of "unstable"
CRITICAL_ATTRS: dict[str, dict[str, Any]] = {
    "critical_speed": {"units": "m/s", "long_name": "critical shimmy speed: the lowest "
                       "destabilizing crossing in (vmin, vmax] (NaN: none, or unresolved)"},
    "critical_frequency": {"units": "Hz", "long_name": "frequency of the mode that loses "
                           "stability at the critical shimmy speed (NaN: none, or "
                           "unresolved)"},
    "stable_at_vmin": {"units": "1", "long_name": "equilibrium stable just above vmin "
                       "(1: yes, 0: no, NaN (an empty CSV cell): unresolved, no result)",
                       "flag_values": np.array([0.0, 1.0]), "flag_meanings": "false true"},
    "n_crossings": {"units": "1", "long_name": "number of stability-boundary crossings in "
                    "(vmin, vmax] (-1: unresolved, no result, never a count)"},
}
#: the flag of a sweep's points that the engine cannot resolve (:func:`sweep`)
UNRESOLVED_ATTRS = {"units": "1", "long_name": "the crossings cannot be resolved in double "
                    "precision at this point (conditioning): the engine's post-checks failed "
                    "on the requested route and on the general one; critical_speed, "
                    "critical_frequency and stable_at_vmin are NaN there and n_crossings "
                    "-1, none of them a result (1: unresolved, 0: resolved)"}


def unresolved_note(ds: xr.Dataset, flag: str = "unresolved") -> str:
    """Where ``ds[flag]`` is set: ``"3 of 31 points, K1 from 1e+130 to 1e+300 N/m"``.

    "" where it is set nowhere (or ``ds`` has no such variable).

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep or a map.
    flag : str
        The boolean variable.
    """
    if flag not in ds:
        return ""
    mask = np.asarray(ds[flag].values, dtype=bool)
    count = int(mask.sum())
    if not count:
        return ""
    dims = list(ds[flag].dims)
    where = []
    for k, dim in enumerate(dims):
        hit = np.any(mask, axis=tuple(j for j in range(len(dims)) if j != k))
        values = np.asarray(ds[dim].values, dtype=float)[hit]
        unit = ds[dim].attrs.get("units", "")
        unit = f" {unit}" if unit not in ("", "1", "-") else ""
        lo, hi = float(values.min()), float(values.max())
        where.append(f"{dim} = {lo:g}{unit}" if lo == hi else
                     f"{dim} from {lo:g} to {hi:g}{unit}")
    for name, coord in ds[flag].coords.items():
        if coord.ndim == 0 and name not in dims:  # a fixed speed of a map
            unit = coord.attrs.get("units", "")
            where.append(f"{name} = {float(coord):g}{' ' + unit if unit else ''}")
    return f"{count:,} of {mask.size:,} points, {', '.join(where)}"


def parameter_attrs(gear: Gear, name: str) -> dict[str, str]:
    """``units`` and ``long_name`` of a parameter axis: the parameter's unit and meaning.

    Parameters
    ----------
    gear : Gear
        The gear whose model declares the parameter.
    name : str
        Parameter name.
    """
    unit = gear.model.Parameters.unit(name)
    return {"units": "1" if unit in ("-", "") else unit,
            "long_name": gear.model.Parameters.description(name) or name}


def _point(params: Mapping[str, Any], row: int) -> str:
    """``"at K1 = 1e+50, Lg = 0.5"``: the varied values of one row of a chunk."""
    varied = [f"{k} = {float(np.asarray(v)[row]):g}" for k, v in params.items()
              if np.ndim(v) > 0]
    return "at " + ", ".join(varied) if varied else "at the base point"


class ChunkTasks(Sequence):
    """The tasks of a chunked job, each built only when it is asked for.

    Parameters
    ----------
    gear : Gear
    points : Grid or mapping of str -> ndarray
        The points (a lazy :class:`Grid`, or flattened arrays of one length).
    size : int
        Points per task.
    transform : callable, optional
        Chunk points -> parameter values (for example :meth:`Gear.moved`),
        applied to each chunk's points as the task is built.
    **extra
        Further fields of every task (speed range, speeds of a map).
    """

    def __init__(self, gear: Gear, points: Grid | Mapping[str, np.ndarray], size: int,
                 transform: Callable[[Mapping[str, np.ndarray]], Mapping[str, Any]] | None = None,
                 **extra: Any):
        self.points, self.size, self.transform, self.extra = points, int(size), transform, extra
        self.total = len(points) if isinstance(points, Grid) else \
            len(next(iter(points.values())))
        self.base = gear.values()
        self.ref = model_ref(gear.model)  # how a fresh worker process finds the model
        self.options = dict(gear.options)

    def __len__(self) -> int:
        return -(-self.total // self.size) if self.total else 0

    def points_in(self, i: int) -> int:
        """Points of task ``i``."""
        return min(self.size, self.total - i * self.size)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        lo, hi = i * self.size, min((i + 1) * self.size, self.total)
        if isinstance(self.points, Grid):
            chunk = self.points.points(lo, hi)
        else:
            chunk = {k: v[lo:hi] for k, v in self.points.items()}
        if self.transform is not None:
            chunk = self.transform(chunk)
        return {"model": self.ref, "options": dict(self.options),
                "params": {**self.base, **chunk}, **self.extra}


def chunk_tasks(gear: Gear, points: Grid | Mapping[str, np.ndarray], size: int, *,
                transform: Callable[[Mapping[str, np.ndarray]], Mapping[str, Any]] | None = None,
                **extra: Any) -> ChunkTasks:
    """Cut grid points into tasks of at most ``size`` points, built lazily.

    ``points`` is a :class:`Grid` (generated chunk by chunk) or flattened
    arrays; ``transform`` maps each chunk's points to parameter values.
    """
    return ChunkTasks(gear, points, size, transform, **extra)


def sweep(gear: Gear, axes: Sequence[GridAxis], *, vmin: float | None = None,
          vmax: float | None = None, chunk: int = 20000, out: str | None = None,
          runner: Any = None, progress: Progress | None = None,
          allow_large: bool = False) -> xr.Dataset:
    """Critical speed and frequency over the Cartesian product of ``axes``.

    Parameters
    ----------
    gear : Gear
        Base gear; parameters on a grid are replaced by the grid values.
    axes : sequence of GridAxis
    vmin, vmax : float, optional
        Speed range [m/s] (default: the model's range).
    chunk : int
        Grid points per task (bounds memory; the unit of resume and of
        distribution).
    out : str, optional
        Output file the caller will write; completed chunks are kept beside
        it so that a killed run resumes (call :func:`finish_chunks` after).
    runner : optional
        From :func:`executor`.
    progress : callable, optional
        ``progress(stage, done, total)`` in chunks (:func:`run_chunks`).
    allow_large : bool
        Run a grid of more than :data:`MAX_POINTS` points (``--allow-large``).

    Returns
    -------
    xarray.Dataset
        ``critical_speed`` [m/s], ``critical_frequency`` [Hz] (NaN: none in the
        range), ``stable_at_vmin`` (float: 1.0 stable, 0.0 unstable, NaN no
        result), ``n_crossings`` (-1: no result); one dimension per axis;
        ``unresolved`` (bool, :data:`UNRESOLVED_ATTRS`): the points whose
        crossings fail the engine's post-checks
        (:func:`shimmylab.linear.stability.critical_speeds_batch`), NaN there,
        never a number (:func:`unresolved_note` says where).

    Raises
    ------
    InputError
        Bad axes or range, a grid over the size limits (:func:`check_size`),
        or a grid none of whose points the engine can resolve (the first named,
        with the engine's reason).
    """
    vmin, vmax = speed_range(gear, vmin, vmax)
    check_grid_values(gear, axes)
    if chunk < 1:
        raise InputError(f"chunk: must be at least 1 (got {chunk})")
    grid = Grid(axes)
    check_size(grid.size, allow_large=allow_large)
    check_chunk(min(chunk, grid.size), chunk_bytes_per_point(gear))
    check_disk(out, grid.size)
    # grid values -> parameter values, the model's rules applied (strut rule: Lg moves Ks...),
    # chunk by chunk as each task is built
    tasks = chunk_tasks(gear, grid, chunk, transform=gear.moved, vmin=vmin, vmax=vmax,
                        on_unresolved="flag")
    spec = {"kind": "sweep", "model": gear.model.name, "options": gear.options,
            "base": gear.values(), "axes": [a.__dict__ for a in axes], "vmin": vmin,
            "vmax": vmax, "chunk": chunk, "checked": "unresolved"}
    parts = run_chunks(critical_task, tasks, out=out, spec=spec, runner=runner,
                       progress=progress, label="sweep")
    shape = tuple(a.count for a in axes)
    dims = [a.name for a in axes]
    data = {name: (dims, np.concatenate([p[name] for p in parts]).reshape(shape),
                   dict(attrs))
            for name, attrs in {**CRITICAL_ATTRS, "unresolved": UNRESOLVED_ATTRS}.items()}
    # again here: chunks resumed from a store written before stable_at_vmin was float held
    # False (0) at unresolved points
    flag = data["unresolved"][1]
    data["stable_at_vmin"] = (dims, no_stability(data["stable_at_vmin"][1], flag),
                              data["stable_at_vmin"][2])
    coords = {a.name: (a.name, a.values, parameter_attrs(gear, a.name)) for a in axes}
    attrs = {**base_attrs(gear), "speed_range_m_s": [vmin, vmax],
             "description": "lowest destabilizing crossing in (vmin, vmax] at each grid point"}
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    if ds["unresolved"].values.all():
        finish_chunks(out)  # a refused sweep leaves nothing behind
        # the engine's own reason, at the first point
        point = gear.moved(grid.points(0, 1))
        params = {**gear.values(), **point}
        one = model_crossings(gear.model, params, gear.options, vmin=vmin, vmax=vmax,
                              on_unresolved="flag")
        raise InputError(f"{_point(point, 0)}: {one.problem[0]} (none of the {grid.size:,} "
                         f"point(s) of the grid can be resolved: {unresolved_note(ds)}; "
                         "narrow the grid)")
    return ds
