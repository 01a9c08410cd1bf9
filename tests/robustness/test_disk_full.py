"""A full disk anywhere: one ``error:`` line, exit 2, no part-written output.

The disk is "full" for files under the test's folder: every write to a file
opened there raises ``OSError(ENOSPC)``, and netCDF writes (h5py, in C) raise it
too. What may remain afterwards is only resume state: complete chunk files and
the job marker of a sweep or map, so that the same command resumes once there
is room.
"""

from __future__ import annotations

import builtins
import errno
import io
import os
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from shimmylab._io import WriteError, atomic_path
from shimmylab.cli import run

FULL = OSError(errno.ENOSPC, "No space left on device")


class _FullFile(io.RawIOBase):
    def writable(self) -> bool:
        return True

    def write(self, b) -> int:
        raise OSError(errno.ENOSPC, "No space left on device")


@pytest.fixture()
def full_disk(tmp_path, monkeypatch):
    """Writes under tmp_path fail with ENOSPC (reads and other folders work)."""
    real_open = builtins.open

    def fake_open(file, mode="r", *args, **kwargs):
        inside = isinstance(file, str | Path) and Path(file).resolve().is_relative_to(
            tmp_path.resolve())
        if inside and any(c in mode for c in "wax+"):
            real_open(file, mode, *args, **kwargs).close()  # the file appears, empty
            return io.TextIOWrapper(io.BufferedWriter(_FullFile())) if "b" not in mode \
                else io.BufferedWriter(_FullFile())
        return real_open(file, mode, *args, **kwargs)

    def fake_netcdf(self, path=None, *args, **kwargs):
        Path(path).write_bytes(b"")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(builtins, "open", fake_open)
    monkeypatch.setattr(io, "open", fake_open)
    monkeypatch.setattr(xr.Dataset, "to_netcdf", fake_netcdf)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _left(root: Path) -> list[str]:
    """Files left that are not resume state (complete chunks and job markers)."""
    out = []
    for p in root.rglob("*"):
        if p.is_dir():
            if p.name.endswith(".staging"):
                out.append(str(p.relative_to(root)))
            continue
        if p.parent.name.endswith(".partial") and p.name == "job.json":
            continue
        if p.parent.name.endswith(".partial") and p.name.startswith("chunk-"):
            with np.load(p) as data:  # must be complete
                assert data.files
            continue
        out.append(str(p.relative_to(root)))
    return out


@pytest.mark.parametrize("argv", [
    ["simulate", "--speed", "50", "--t-end", "0.2", "--out", "x.csv"],
    ["sweep", "--grid", "Csh=50:150:5", "--out", "s.csv"],
    ["sweep", "--grid", "Csh=50:150:5", "--out", "s.nc"],
    ["map", "--grid", "Csh=50:150:3", "--grid", "V=10:200:4", "--out", "m.nc"],
    ["critical", "--json"],  # writes nothing: unaffected
    pytest.param(["study", "--out", "st", "--points", "3", "--map-speeds", "3", "--quiet"],
                 marks=pytest.mark.slow),
])
def test_full_disk_is_one_line_and_leaves_nothing(full_disk, capsys, argv):
    code = run(argv)
    err = capsys.readouterr().err
    if "--out" not in argv:
        assert code == 0
        return
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "No space left on device" in lines[0] and "nothing was written" in lines[0]
    assert _left(full_disk) == []


def test_atomic_folder_moves_all_or_nothing(tmp_path):
    from shimmylab._io import atomic_folder

    target = tmp_path / "study"
    with pytest.raises(WriteError, match="No space left"), atomic_folder(target) as stage:
        (stage / "a.csv").write_text("complete")
        raise OSError(errno.ENOSPC, "No space left on device")
    assert list(tmp_path.iterdir()) == []
    with atomic_folder(target) as stage:
        (stage / "a.csv").write_text("complete")
        (stage / "b.csv").write_text("complete")
    assert sorted(p.name for p in target.iterdir()) == ["a.csv", "b.csv"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study"]


def test_atomic_path_keeps_the_old_file(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old\n")
    with pytest.raises(WriteError, match="No space left"), atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise OSError(errno.ENOSPC, "No space left on device")
    assert target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.csv"]


@pytest.fixture()
def full_at(tmp_path, monkeypatch):
    """``full_at.append(NAME)``: the disk fills while the output NAME is written.

    Every write of NAME's temporary files (``.NAME.<pid>.<random>.part...``) fails
    with ENOSPC after the file appears, whatever writes it (open, matplotlib's
    savefig, netCDF); every other file is written as usual.
    """
    from matplotlib.figure import Figure

    names: list[str] = []
    real_open, real_savefig, real_netcdf = builtins.open, Figure.savefig, xr.Dataset.to_netcdf

    def hit(file) -> bool:
        return isinstance(file, str | Path) and any(
            Path(file).name.startswith(f".{n}.") for n in names)

    def partial(file) -> None:  # the file appears, part-written
        fd = os.open(file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        os.write(fd, b"part")
        os.close(fd)
        raise OSError(errno.ENOSPC, "No space left on device")

    def fake_open(file, mode="r", *args, **kwargs):
        if hit(file) and any(c in mode for c in "wax+"):
            partial(file)
        return real_open(file, mode, *args, **kwargs)

    def fake_savefig(self, fname, *args, **kwargs):
        if hit(fname):
            partial(fname)
        return real_savefig(self, fname, *args, **kwargs)

    def fake_netcdf(self, path=None, *args, **kwargs):
        if hit(path):
            partial(path)
        return real_netcdf(self, path, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", fake_open)
    monkeypatch.setattr(io, "open", fake_open)
    monkeypatch.setattr(Figure, "savefig", fake_savefig)
    monkeypatch.setattr(xr.Dataset, "to_netcdf", fake_netcdf)
    monkeypatch.chdir(tmp_path)
    return names


MAP = ["map", "--grid", "V=0:200:10", "--grid", "Csh=0:100:5", "--out", "x.csv"]
BOUNDARY = ["boundary", "--grid", "V=0:200", "--grid", "Csh=0:100", "--lines", "5",
            "--out", "c.csv"]


@pytest.mark.parametrize(("argv", "full", "store"), [
    (MAP + ["--plot", "p.png"], "p.png", "x.csv.partial"),
    (MAP + ["--boundary", "b.csv"], "b.csv", "x.csv.partial"),
    (["simulate", "--speed", "50", "--t-end", "0.2", "--out", "x.csv", "--plot", "p.png"],
     "p.png", None),
    (["simulate", "--speed", "50", "--t-end", "0.2", "--out", "new/x.csv", "--plot", "p.png"],
     "p.png", None),
    (BOUNDARY + ["--points", "p.csv"], "p.csv", None),
    (BOUNDARY + ["--plot", "p.png"], "p.png", None),
    (["bifurcation", "--out", "b.nc", "--plot", "p.png"], "p.png", None),
])
def test_a_later_output_that_fails_takes_the_earlier_ones_with_it(full_at, capsys, argv, full,
                                                                  store):
    """The disk fills at the second output: the first (already complete) is not left either.

    Only a resumable run's chunk store stays, said in the message; the same
    command then resumes from it and writes every output.
    """
    full_at.append(full)
    code = run(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith(f"error: {full}: cannot write (No space "
                                                   "left on device); nothing was written"), err
    root = Path.cwd()
    assert _left(root) == []  # no output, no temporary file, no folder it made (new/)
    assert sorted(p.name for p in root.iterdir()) == ([store] if store else [])
    if store is None:
        assert store is None and "kept" not in lines[0]
        return
    assert f"the completed chunks are kept in {store}: the same command resumes" in lines[0]
    full_at.clear()  # room again: the same command resumes and writes both
    code = run(argv)
    err = capsys.readouterr().err
    assert code == 0, err
    assert "resuming: 1 of 1 chunks already done" in err
    assert sorted(p.name for p in root.iterdir()) == sorted({"x.csv", full})


def test_a_failed_run_keeps_the_file_it_would_have_replaced(full_at, capsys):
    Path("x.csv").write_text("old\n")
    full_at.append("p.png")
    assert run(MAP + ["--plot", "p.png"]) == 2
    assert "nothing was written" in capsys.readouterr().err
    assert Path("x.csv").read_text() == "old\n"
    assert sorted(p.name for p in Path.cwd().iterdir()) == ["x.csv", "x.csv.partial"]
