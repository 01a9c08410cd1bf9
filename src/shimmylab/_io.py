"""File output: atomic paths, dataset attributes, netCDF and CSV writers.

A result file is either complete or absent, and so is the set of outputs of
one command (:func:`output_run`): every output is tried before any work
(:func:`check_writable`, :func:`probe_writable`) and they are put in place
together when the command succeeds; a write that fails is one
:class:`WriteError` line naming the file, never a traceback.
"""

from __future__ import annotations

import contextlib
import contextvars
import csv
import glob
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from shimmylab.errors import InputError

if TYPE_CHECKING:  # datasets come from the callers; this module only reads them
    import xarray as xr


#: How long-running library functions report what they are doing: a callable
#: ``progress(stage, done, total)`` (``total`` None when unknown), given by the caller
#: (the command line draws it as a progress bar on a terminal); the library itself
#: never prints. A chunked run that resumes reports ``progress(RESUMED, done, total)``
#: once, first, with the chunks it found already done.
Progress = Callable[[str, float, "float | None"], None]
RESUMED = "resumed"


def report(progress: Progress | None, stage: str, done: float, total: float | None) -> None:
    """Call ``progress(stage, done, total)`` if a progress callback is given."""
    if progress is not None:
        progress(stage, done, total)


class WriteError(InputError):
    """An output could not be written (a full disk, no permission); nothing was left."""


def _temp_prefix(target: Path) -> str:
    return f".{target.name}."


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, someone else's
        return True
    return True


def clean_stale(path: str | os.PathLike) -> list[Path]:
    """Remove temporary files that a killed write of ``path`` left next to it.

    Temporary files are named ``.<name>.<pid>.<random>.part<suffix>``; one whose
    process is no longer running is stale. Returns the files removed.
    """
    target = Path(path)
    removed: list[Path] = []
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        return removed
    prefix = _temp_prefix(target)
    for entry in folder.glob(f"{glob.escape(prefix)}*.part{glob.escape(target.suffix)}"):
        pid = entry.name[len(prefix):].split(".", 1)[0]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            with contextlib.suppress(OSError):
                entry.unlink()
                removed.append(entry)
    return removed


def current_umask() -> int:
    """The process's file-mode creation mask (read without changing it where possible)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)  # no /proc: read it by setting it, and put it back at once
    os.umask(mask)
    return mask


def file_mode() -> int:
    """Permissions of a new output file: ``0o666 & ~umask``, as ``open()`` would give."""
    return 0o666 & ~current_umask()


def _reason(exc: OSError) -> str:
    """The one-line reason of an OSError: its strerror, else its errno's, else its text."""
    if exc.strerror:
        return exc.strerror
    return os.strerror(exc.errno) if exc.errno else str(exc) or type(exc).__name__


def _key(path: str | os.PathLike) -> str:
    return os.path.abspath(os.fspath(path))


def _missing_folders(folder: Path) -> list[Path]:
    """``folder`` and its ancestors that do not exist yet, deepest first."""
    missing = []
    folder = Path(os.path.abspath(folder))
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    return missing


class OutputRun:
    """The output files of one command, put in place together or not at all.

    Use :func:`output_run`. While it is active, every output checked with
    :func:`check_writable` (each output flag of a command, before any work) is
    claimed: :func:`atomic_path` and :func:`atomic_folder` write a claimed
    target (or a file inside a claimed folder) to its temporary file as always,
    but move it into place only when the whole command has succeeded
    (:meth:`commit`: renames, which need no space). If anything fails first, the
    temporary files are removed and no claimed output is created or replaced
    (:meth:`rollback`): "nothing was written" is true. Files written without a
    claim (a chunk store, a cache) are put in place at once, as before; work
    that must wait for the outputs (removing a chunk store) is registered with
    :func:`after_outputs`, so that a failed run keeps the store and resumes.
    """

    def __init__(self) -> None:
        self.files: set[str] = set()
        self.folders: set[str] = set()
        self.pending: dict[str, tuple[Path, Path]] = {}  # target -> (temporary, target)
        self.stages: list[tuple[Path, Path]] = []  # (staging folder, target folder)
        self.after: list[tuple[Callable[[], Any], str | None]] = []
        self.created: list[Path] = []  # folders missing when their output was claimed
        self.suspended = 0

    def claim(self, path: str | os.PathLike, *, folder: bool = False) -> None:
        """Claim an output file (or folder) of this run."""
        if self.suspended:
            return
        (self.folders if folder else self.files).add(_key(path))
        target = Path(path)
        for missing in _missing_folders(target if folder else target.parent):
            if missing not in self.created:
                self.created.append(missing)

    def claims(self, path: str | os.PathLike) -> bool:
        """Whether ``path`` is a claimed output or lies inside a claimed folder."""
        if self.suspended:
            return False
        key = _key(path)
        return key in self.files or key in self.folders or any(
            key.startswith(f.rstrip(os.sep) + os.sep) for f in self.folders)

    def defer(self, tmp: Path, target: Path) -> None:
        old = self.pending.pop(_key(target), None)
        if old is not None:  # written twice in one run: the later file wins
            with contextlib.suppress(OSError):
                os.unlink(old[0])
        self.pending[_key(target)] = (tmp, target)

    def commit(self) -> None:
        """Move every output into place; on a failed rename undo the ones already moved."""
        done: list[tuple[Path, Path | None, bool]] = []  # (target, backup of old, existed)
        moves = list(self.pending.values())
        self.pending = {}
        current: Path | None = None
        backup: Path | None = None
        try:
            for stage, target in self.stages:
                current = target
                for missing in reversed(_missing_folders(target)):
                    missing.mkdir()
                    self.created.append(missing)
                moves += [(entry, target / entry.name) for entry in sorted(stage.iterdir())]
            for tmp, target in moves:
                current = target
                existed, backup = os.path.lexists(target), None
                if existed and target.is_file():  # the old file, until all are in place
                    backup = tmp.parent / (f"{_temp_prefix(target)}{os.getpid()}."
                                           f"{os.urandom(4).hex()}.part{target.suffix}")
                    try:
                        os.link(target, backup)
                    except OSError:  # no hard links here: the old file cannot be kept
                        backup = None
                os.replace(tmp, target)
                done.append((target, backup, existed))
        except OSError as exc:
            if backup is not None and (not done or done[-1][1] is not backup):
                with contextlib.suppress(OSError):
                    os.unlink(backup)  # the failed target's own: it still holds the old file
            lost = self._undo(done)
            self._discard(tmp for tmp, _ in moves)
            tail = "nothing was written" if not lost else (
                f"the rest was not written, and {', '.join(map(str, lost))} was already "
                "replaced")
            raise WriteError(f"{current}: cannot write ({_reason(exc)}); {tail}") from None
        finally:
            for stage, _ in self.stages:
                shutil.rmtree(stage, ignore_errors=True)
            self.stages = []
        for _, backup, _ in done:
            if backup is not None:
                with contextlib.suppress(OSError):
                    os.unlink(backup)
        after, self.after = self.after, []
        for callback, _ in after:
            callback()

    def _undo(self, done: list[tuple[Path, Path | None, bool]]) -> list[Path]:
        """Put back what :meth:`commit` moved; return the targets whose old file is lost."""
        lost = []
        for target, backup, existed in reversed(done):
            try:
                if backup is not None:
                    os.replace(backup, target)
                elif existed:
                    lost.append(target)
                else:
                    os.unlink(target)
            except OSError:
                lost.append(target)
        self._remove_created()
        return lost

    def _discard(self, temporaries: Any) -> None:
        for tmp in temporaries:
            with contextlib.suppress(OSError):
                os.unlink(tmp)

    def _remove_created(self) -> None:
        for folder in sorted(self.created, key=lambda f: len(f.parts), reverse=True):
            with contextlib.suppress(OSError):
                folder.rmdir()  # only if empty: a kept chunk store keeps its folder

    def rollback(self) -> list[str]:
        """Remove every temporary file and staging folder; return the stores kept."""
        self._discard(tmp for tmp, _ in self.pending.values())
        self.pending = {}
        for stage, _ in self.stages:
            shutil.rmtree(stage, ignore_errors=True)
        self.stages = []
        self._remove_created()
        kept = [k for _, k in self.after if k is not None and os.path.exists(k)]
        self.after = []
        return kept


_RUN: contextvars.ContextVar[OutputRun | None] = contextvars.ContextVar("output_run",
                                                                        default=None)


def active_run() -> OutputRun | None:
    """The :class:`OutputRun` in force, or None (outside :func:`output_run`)."""
    return _RUN.get()


@contextlib.contextmanager
def output_run() -> Iterator[OutputRun]:
    """Collect the outputs of one command: all are put in place at the end, or none.

    The command line runs every command inside one (``shimmylab.cli.run``); a
    nested call joins the one in force. On success the claimed outputs are
    moved into place (:meth:`OutputRun.commit`). On any exception they are not:
    their temporary files are removed and an output that existed before keeps
    its old content; a :class:`WriteError` (a full disk mid-run) says which
    resume stores were kept, so its "nothing was written" stays true.
    """
    outer = _RUN.get()
    if outer is not None:
        yield outer
        return
    run = OutputRun()
    token = _RUN.set(run)
    try:
        try:
            yield run
        except BaseException as exc:
            kept = run.rollback()
            if isinstance(exc, WriteError) and kept:
                raise WriteError(f"{exc} (the completed chunks are kept in "
                                 f"{', '.join(kept)}: the same command resumes)") from None
            raise
        run.commit()
    finally:
        _RUN.reset(token)


def after_outputs(callback: Callable[[], Any], *, output: str | os.PathLike | None,
                  keeps: str | None = None) -> None:
    """Call ``callback`` once ``output`` is in place: now, or at the end of the run.

    Inside :func:`output_run`, an ``output`` that is written but waits for the
    run's other outputs (:meth:`OutputRun.commit`) defers the callback until
    they are all in place; it is not called if the run fails. Otherwise (no
    run, or ``output`` not waiting: a refused run) it is called now.
    ``output=None``: inside a run, deferred until the outputs the run writes
    later are all in place (a chunk store kept until then); outside one, now.
    ``keeps``: the path that the callback removes (a chunk store); if the run
    fails it is kept and the error message says so.
    """
    run = _RUN.get()
    if run is None or (output is not None and _key(output) not in run.pending):
        callback()
    else:
        run.after.append((callback, keeps))


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it into place on success.

    On any exception the temporary file is removed and ``path`` is untouched,
    so an interrupted or failed run never leaves a partial output file. Stale
    temporary files of an earlier, killed write are removed first
    (:func:`clean_stale`). Any OSError of creating, writing or renaming the
    temporary file (a full disk, a quota, a read-only file system, no
    permission, a folder that cannot hold files such as ``/proc``) raises
    :class:`WriteError` naming ``path`` (an :class:`InputError`: one line,
    nothing written) instead of an OSError traceback. The file gets the usual
    permissions of a new file, ``0o666 & ~umask`` (:func:`file_mode`), not
    mkstemp's 0600. Inside :func:`output_run`, a claimed output is moved into
    place with the command's other outputs, at its end.
    """
    target = Path(path)
    tmp: str | None = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        clean_stale(target)
        fd, tmp = tempfile.mkstemp(prefix=f"{_temp_prefix(target)}{os.getpid()}.",
                                   suffix=".part" + target.suffix, dir=target.parent)
        os.close(fd)
        yield Path(tmp)
        # mkstemp makes the file 0600; an output gets the usual 0666 & ~umask
        os.chmod(tmp, file_mode())
        run = _RUN.get()
        if run is not None and run.claims(target):
            run.defer(Path(tmp), target)
            tmp = None  # the run moves it into place, or removes it
        else:
            os.replace(tmp, target)
    except OSError as exc:
        raise WriteError(f"{target}: cannot write ({_reason(exc)}); nothing was written") \
            from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


@contextlib.contextmanager
def atomic_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a staging folder next to ``path``; move its files into ``path`` on success.

    A command that writes several files (a study) writes them all into the
    staging folder; only when every one is complete are they moved into place
    (renames, which need no space). On any exception the staging folder is
    removed, so a full disk leaves no part-written set of outputs; any OSError
    raises :class:`WriteError` naming ``path``. Staging folders of killed
    runs are removed by the next (:func:`clean_stale`'s rule: a dead pid).
    Inside :func:`output_run`, a claimed folder is filled at the end of the run.
    """
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    prefix = f".{target.name}."
    stage: Path | None = None
    run = _RUN.get()
    deferred = run is not None and run.claims(target)
    try:
        parent.mkdir(parents=True, exist_ok=True)
        for entry in parent.glob(f"{glob.escape(prefix)}*.staging"):
            pid = entry.name[len(prefix):].split(".", 1)[0]
            if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
                shutil.rmtree(entry, ignore_errors=True)
        stage = Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}.", suffix=".staging",
                                      dir=parent))
        if run is not None:
            run.suspended += 1  # files inside the stage are the stage's, put in place now
        try:
            yield stage
        finally:
            if run is not None:
                run.suspended -= 1
        if deferred and run is not None:
            run.stages.append((stage, target))
            stage = None  # the run moves its files into place, or removes it
            return
        target.mkdir(parents=True, exist_ok=True)
        for entry in sorted(stage.iterdir()):
            os.replace(entry, target / entry.name)
    except OSError as exc:
        raise WriteError(f"{target}: cannot write ({_reason(exc)}); nothing was written") \
            from None
    finally:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)


def probe_writable(option: str, path: str | os.PathLike, *, folder: bool = False) -> None:
    """Create and remove a temporary file where ``path`` will be written, as the writer would.

    The folder is the output's own (or, if it does not exist yet, its nearest
    existing ancestor, where it will be created). This catches what permission
    bits do not show (``/proc`` and ``/sys`` refuse files even to root; a
    read-only mount). Raises :class:`WriteError` naming ``option`` and ``path``.
    """
    target = Path(path)
    where = Path(os.path.abspath(target if folder else target.parent))
    while not where.exists() and where != where.parent:
        where = where.parent
    try:
        fd, tmp = tempfile.mkstemp(prefix=f"{_temp_prefix(target)}{os.getpid()}.",
                                   suffix=".part" + target.suffix, dir=where)
        os.close(fd)
        os.unlink(tmp)
    except OSError as exc:
        # /proc says "No such file or directory" of a folder that exists: say what it is
        there = (f"the folder {where} does not accept new files" if where.is_dir()
                 else "cannot write there")
        raise WriteError(f"{option} {path}: {there} ({_reason(exc)}); nothing was "
                         "written") from None


def check_suffix(option: str, path: str | None, *allowed: str) -> None:
    """Raise :class:`InputError` unless ``path`` (if given) ends in one of ``allowed``.

    The one check of every output file named on the command line, so a wrong
    type is refused before any work is done and nothing is written; the path
    itself is checked too (:func:`check_writable`).
    """
    if path and Path(path).suffix.lower() not in allowed:
        raise InputError(f"{option} {path}: unsupported file type (use {' or '.join(allowed)})")
    if path:
        check_writable(option, path)


def check_writable(option: str, path: str | os.PathLike, *, folder: bool = False) -> None:
    """Refuse, before any work, an output path that cannot be written.

    An output file that is an existing folder (or, with ``folder=True``, an
    output folder that is an existing file), a parent that is a file, a
    parent folder without write permission, or a folder that refuses a new
    file whatever its permissions say (:func:`probe_writable`: a temporary
    file is created there and removed). Inside :func:`output_run` the path is
    claimed as an output of the run (:class:`OutputRun`): it is put in place
    with the run's other outputs, or not at all.
    """
    target = Path(path)
    if folder:
        if target.exists() and not target.is_dir():
            raise InputError(f"{option} {path}: exists and is not a folder")
    elif target.is_dir():
        raise InputError(f"{option} {path}: is a folder; give a file name")
    elif str(path).endswith(("/", os.sep)):  # pathlib drops the separator: 'x.csv/' -> x.csv
        raise InputError(f"{option} {path}: ends with a separator (a folder); give a file name")
    parent = target if folder else target.parent
    while not parent.exists():
        if parent == parent.parent:
            break
        parent = parent.parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{option} {path}: {parent} is a file, not a folder")
    if parent.is_dir() and not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: no permission to write in {parent}")
    probe_writable(option, path, folder=folder)
    run = _RUN.get()
    if run is not None:
        run.claim(path, folder=folder)


def base_attrs(gear: Any) -> dict[str, Any]:
    """Dataset attributes that record the gear: model, source, parameters, options.

    Every parameter ``NAME`` is recorded as ``param_NAME`` (its SI value) and
    ``units_param_NAME`` (its unit, ``"1"`` if dimensionless), and the
    attribute ``parameter_units`` lists ``NAME [UNIT]`` for all of them.

    Parameters
    ----------
    gear : shimmylab.models.Gear
        Any object with ``model.name``, ``model.Parameters.unit``, ``source``,
        ``values()`` and ``options`` (typed loosely so that this lowest layer
        imports no model code).
    """
    values = gear.values()
    units = {k: cf_unit(gear.model.Parameters.unit(k)) for k in values}
    return {"model": gear.model.name, "source": gear.source,
            **{f"param_{k}": v for k, v in values.items()},
            **{f"units_param_{k}": units[k] for k in values},
            "parameter_units": ", ".join(column(k, units[k]) for k in values),
            **{f"option_{k}": v for k, v in gear.options.items()}}


#: units that mean "dimensionless" (a ratio, a count, a flag, a label)
DIMENSIONLESS = ("", "1", "-")


def cf_unit(unit: str | None) -> str:
    """A unit as netCDF (CF) writes it: ``"1"`` for a dimensionless quantity."""
    u = (unit or "").strip()
    return "1" if u in DIMENSIONLESS else u


def column(name: str, unit: str | None) -> str:
    """The header of a CSV column that shimmylab writes: ``NAME [UNIT]``.

    Dimensionless quantities, counts, flags and text are ``NAME [-]``; every
    other unit is written as given (SI: ``V [m/s]``, ``Csh [N m s/rad]``).
    """
    u = (unit or "").strip()
    return f"{name} [{'-' if u in DIMENSIONLESS else u}]"


#: unit suffixes of shimmylab's JSON keys (:func:`shimmylab.results.unit_suffix`), longest first
_KEY_UNITS = (("_m_s2", "m/s^2"), ("_1_m", "1/m"), ("_1_s", "1/s"), ("_m_s", "m/s"),
              ("_hz", "Hz"), ("_rad", "rad"), ("_deg", "deg"), ("_pa", "Pa"), ("_m", "m"),
              ("_s", "s"))


def column_from_key(key: str) -> tuple[str, str]:
    """A JSON-style key with a unit suffix as (name, unit) for :func:`column`.

    ``"speed_m_s"`` -> ``("speed", "m/s")``, ``"acceleration_amplitude_m_s2"`` ->
    ``("acceleration_amplitude", "m/s^2")``; a key without a unit suffix (a
    ratio, a name) is dimensionless: ``("velocity_ratio", "-")``.
    """
    for suffix, unit in _KEY_UNITS:
        if key.endswith(suffix) and len(key) > len(suffix):
            return key[: -len(suffix)], unit
    return key, "-"


def parse_column(header: str) -> tuple[str, str]:
    """``"V [m/s]"`` -> ``("V", "m/s")``; a header without a unit -> ``(header, "")``.

    The inverse of :func:`column` (``"[-]"`` gives ``"-"``), for readers of
    shimmylab's own CSV files.
    """
    text = header.strip()
    if text.endswith("]") and " [" in text:
        name, unit = text[:-1].rsplit(" [", 1)
        return name.strip(), unit.strip()
    return text, ""


def read_table(path: str | os.PathLike) -> dict[str, list[str]]:
    """Columns of a CSV file that shimmylab wrote, by name (the unit dropped).

    Parameters
    ----------
    path : str or path-like
        A CSV file with ``NAME [UNIT]`` headers (:func:`column`).

    Returns
    -------
    dict of str -> list of str
        Column name -> its cells, as text (empty cells for NaN).
    """
    with open(path, newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return {}
    names = [parse_column(h)[0] for h in rows[0]]
    return {n: [r[i] if i < len(r) else "" for r in rows[1:]] for i, n in enumerate(names)}


def write_table(path: str | os.PathLike, columns: list[tuple[str, str | None]],
                rows: Any) -> None:
    """Write a CSV table with ``NAME [UNIT]`` headers (:func:`column`), atomically.

    Parameters
    ----------
    path : str or path-like
        Output file.
    columns : list of (name, unit)
        Column names and units (``None``, ``""``, ``"1"`` or ``"-"``: dimensionless).
    rows : iterable of sequences
        The cells: floats in full precision (``repr``), NaN as an empty cell,
        booleans as ``true``/``false``, anything else as text.
    """
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow([column(n, u) for n, u in columns])
        for row in rows:
            writer.writerow([_cell(x) for x in row])


def _cell(x: Any) -> str:
    if isinstance(x, np.bool_ | bool):
        return "true" if x else "false"
    if isinstance(x, np.floating | float):
        return "" if math.isnan(x) else repr(float(x))
    if isinstance(x, np.integer):
        return str(int(x))
    if x is None:
        return ""
    return str(x)


def describe(ds: xr.Dataset) -> xr.Dataset:
    """A copy of ``ds`` in which every variable and coordinate has ``units`` and ``long_name``.

    Flags and integers (counts, indices, ranks) without a unit are
    dimensionless (``"1"``); a floating-point variable without ``units`` is
    an error of the code that built the dataset (ValueError), never guessed.
    A missing ``long_name`` is the variable's name in words. Units ``"-"`` and
    ``""`` are written ``"1"`` (CF).

    Raises
    ------
    ValueError
        A floating-point variable or coordinate without a ``units`` attribute.
    """
    ds = ds.copy()
    for name in [*ds.coords, *ds.data_vars]:
        var = ds[name]
        attrs = dict(var.attrs)
        if "units" not in attrs:
            if var.dtype == bool or np.issubdtype(var.dtype, np.integer) \
                    or var.dtype.kind in "OSU":
                attrs["units"] = "1"
            else:
                raise ValueError(f"dataset variable '{name}' has no 'units' attribute")
        attrs["units"] = cf_unit(str(attrs["units"]))
        attrs.setdefault("long_name", str(name).replace("_", " "))
        ds[name].attrs.update(attrs)
    return ds


def write_dataset(ds: xr.Dataset, path: str) -> None:
    """Write ``ds`` to ``path``: netCDF for ``.nc``, CSV for ``.csv``; atomically.

    Every variable and coordinate gets ``units`` and ``long_name``
    (:func:`describe`). netCDF: booleans as int8 with ``flag_meanings``. CSV:
    one column per dimension, then one per data variable, each headed
    ``NAME [UNIT]`` (:func:`column`: ``critical_speed [m/s]``, ``Csh [N m
    s/rad]``, ``stable_at_vmin [-]``), one row per grid point (C order); empty
    cells for NaN, ``true``/``false`` for booleans.
    """
    check_suffix("output", path, ".nc", ".csv")
    ds = describe(ds)
    if path.lower().endswith(".nc"):
        for name, var in ds.data_vars.items():
            if var.dtype == bool:
                ds[name] = var.astype("int8")
                ds[name].attrs.update(var.attrs, flag_values=np.array([0, 1], dtype="int8"),
                                      flag_meanings="false true")
        with atomic_path(path) as tmp:
            ds.to_netcdf(tmp, engine="h5netcdf")
        return
    # netCDF-style datasets: every dimension and variable is named by a str
    dims = cast(list[str], list(next(iter(ds.data_vars.values())).dims) if ds.data_vars else [])
    names = cast(list[str], list(ds.data_vars))
    columns = [np.asarray(ds[d].values) for d in dims]
    mesh = [m.reshape(-1) for m in np.meshgrid(*columns, indexing="ij")] if dims else []
    flat = [ds[n].transpose(*dims).values.reshape(-1) for n in names]
    write_table(path, [(n, ds[n].attrs.get("units", "1")) for n in [*dims, *names]],
                zip(*mesh, *flat, strict=True))


#: figure formats written by name (matplotlib writes each of these without extra software)
FIGURE_TYPES = (".png", ".pdf", ".svg", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff",
                ".webp")


def save_figure(fig: Any, path: str | os.PathLike, *, dpi: int = 150) -> None:
    """Write a matplotlib Figure in the format its extension names, atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or path-like
        Output file; the extension (one of :data:`FIGURE_TYPES`) picks the format.
    dpi : int
        Resolution of raster formats.
    """
    suffix = Path(path).suffix.lower()
    check_suffix("figure", str(path), *FIGURE_TYPES)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=suffix[1:], dpi=dpi)
