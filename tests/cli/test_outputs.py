"""Every output of a command, or none: an unwritable output is refused before any work.

An output in a folder that refuses files (``/proc`` and ``/sys`` refuse them
even to root, where permission bits stop nothing) is refused with one
``error:`` line naming it, exit 2, before any work: so an earlier output of
the same command is never left behind. The writers themselves turn every
OSError into that line (:class:`shimmylab._io.WriteError`), never a traceback,
and leave no temporary file. A later output that fails mid-run (a full disk:
see tests/robustness/test_disk_full.py) takes the earlier ones with it.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from shimmylab._io import (
    WriteError,
    atomic_folder,
    atomic_path,
    check_writable,
    output_run,
    write_table,
)
from shimmylab.cli import run

MAP = ["map", "--grid", "V=0:200:10", "--grid", "Csh=0:100:5", "--out", "x.csv"]
SIMULATE = ["simulate", "--speed", "50", "--t-end", "0.2"]
BOUNDARY = ["boundary", "--grid", "V=0:200", "--grid", "Csh=0:100", "--out", "c.csv"]


def _refuses(folder: str) -> bool:
    """Whether ``folder`` refuses a new file here (it does in any Linux container)."""
    try:
        fd = os.open(os.path.join(folder, ".shimmylab-probe"), os.O_CREAT | os.O_WRONLY, 0o600)
    except OSError:
        return True
    os.close(fd)
    os.unlink(os.path.join(folder, ".shimmylab-probe"))
    return False


BAD = [pytest.param(d, marks=pytest.mark.skipif(not _refuses(d), reason=f"{d} takes files"))
       for d in ("/proc", "/sys")]


@pytest.fixture()
def here(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.mark.parametrize("bad", BAD)
@pytest.mark.parametrize(("argv", "flag", "name"), [
    (MAP + ["--plot"], "--plot", "p.png"),
    (MAP + ["--boundary"], "--boundary", "b.csv"),
    (SIMULATE + ["--out", "x.csv", "--plot"], "--plot", "p.png"),
    (SIMULATE + ["--out"], "--out", "x.csv"),
    (["bifurcation", "--out", "b.nc", "--plot"], "--plot", "p.png"),
    (BOUNDARY + ["--points"], "--points", "p.csv"),
    (BOUNDARY + ["--plot"], "--plot", "p.png"),
    (["params", "template", "xiao2025", "--out"], "--out", "g.toml"),
    (["analyze", "--plot"], "--plot", "p.png"),
])
def test_an_unwritable_output_is_refused_before_any_work(here, capsys, bad, argv, flag, name):
    target = f"{bad}/{name}"
    code = run([*argv, target])
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert code == 2, captured.err
    # /proc and /sys exist: the message says the folder refuses files (not "no such file")
    assert lines == [lines[0]] and lines[0].startswith(
        f"error: {flag} {target}: the folder {bad} does not accept new files ("), captured.err
    assert "nothing was written" in lines[0] and "Traceback" not in captured.err
    assert list(here.iterdir()) == []  # no earlier output, no chunk store, no temporary file
    assert captured.out == ""  # refused before any work: nothing computed, nothing said
    assert not os.path.exists(target)


@pytest.mark.parametrize("bad", BAD)
def test_writers_turn_every_oserror_into_one_line(bad, tmp_path):
    # /proc: ENOENT, /sys: EACCES - neither a "disk" errno; both name the file
    with pytest.raises(WriteError, match=rf"^{bad}/x\.csv: cannot write \(.+\); nothing was "
                                         "written$"):
        write_table(f"{bad}/x.csv", [("a", "-")], [(1,)])
    with pytest.raises(WriteError, match=rf"^x {bad}/x\.csv: the folder {bad} does not accept"):
        check_writable("x", f"{bad}/x.csv")
    with pytest.raises(WriteError, match=rf"^{bad}/st: cannot write"), \
            atomic_folder(f"{bad}/st") as stage:
        (stage / "a.csv").write_text("never")  # pragma: no cover - not reached


def test_an_oserror_of_any_errno_removes_the_temporary_file(tmp_path):
    target = tmp_path / "out.csv"
    for exc in (OSError(errno.EINVAL, "Invalid argument"), FileNotFoundError("gone"),
                OSError("h5py: Unable to create file")):  # no errno at all
        with pytest.raises(WriteError, match=r"out\.csv: cannot write \(.+\); nothing was"), \
                atomic_path(target) as tmp:
            tmp.write_text("partial")
            raise exc
        assert list(tmp_path.iterdir()) == []


def test_a_failed_run_leaves_no_output_and_keeps_an_old_file(tmp_path):
    old = tmp_path / "old.csv"
    old.write_text("old\n")
    new = tmp_path / "sub" / "new.csv"  # its folder is created by the run
    with pytest.raises(RuntimeError, match="later"), output_run():
        check_writable("--a", old)
        check_writable("--b", new)
        write_table(old, [("a", "-")], [(1,)])
        write_table(new, [("a", "-")], [(2,)])
        assert old.read_text() == "old\n" and not new.exists()  # nothing in place yet
        raise RuntimeError("a later step failed")
    assert old.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.csv"]  # sub/ removed too


def test_a_run_puts_every_output_in_place_at_its_end(tmp_path):
    a, b, st = tmp_path / "a.csv", tmp_path / "b.csv", tmp_path / "st"
    a.write_text("old\n")
    done = []
    with output_run():
        for path in (a, b):
            check_writable("--out", path)
        check_writable("--folder", st, folder=True)
        write_table(a, [("a", "-")], [(1,)])
        write_table(b, [("b", "-")], [(2,)])
        with atomic_folder(st) as stage:
            write_table(stage / "s.csv", [("s", "-")], [(3,)])  # the stage's own: at once
            assert (stage / "s.csv").exists()
        unclaimed = tmp_path / "chunk.npz"  # not an output (a chunk store): in place at once
        with atomic_path(unclaimed) as tmp:
            tmp.write_bytes(b"chunk")
        assert unclaimed.exists() and a.read_text() == "old\n" and not b.exists()
        assert not st.exists()
        from shimmylab._io import after_outputs

        after_outputs(lambda: done.append("b"), output=b)  # b waits: so does this
        after_outputs(lambda: done.append("chunk"), output=unclaimed)  # in place: now
        assert done == ["chunk"]
    assert done == ["chunk", "b"]
    assert a.read_text() == "a [-]\n1\n" and b.read_text() == "b [-]\n2\n"
    assert (st / "s.csv").read_text() == "s [-]\n3\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.csv", "chunk.npz", "st"]


def test_a_rename_that_fails_at_the_end_undoes_the_others(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("old\n")
    with pytest.raises(WriteError, match=r"b\.csv: cannot write \(.+\); nothing was written"):
        with output_run() as run_:
            check_writable("--a", a)
            check_writable("--b", b)
            write_table(a, [("a", "-")], [(1,)])
            write_table(b, [("b", "-")], [(2,)])
            b.mkdir()  # the rename onto b fails now (a folder, not empty)
            (b / "keep").write_text("someone else's")
    assert a.read_text() == "old\n"  # put back from its hard link
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.csv"]
    assert [p.name for p in b.iterdir()] == ["keep"]
    assert run_.pending == {} and run_.stages == []


def test_outputs_of_a_command_are_in_place_when_it_returns(here, capsys):
    code = run([*SIMULATE, "--out", "x.csv", "--plot", "p.png"])
    assert code == 0, capsys.readouterr().err
    assert sorted(p.name for p in here.iterdir()) == ["p.png", "x.csv"]
    assert Path("x.csv").read_text().startswith("t [s],")


def test_a_failed_rename_onto_an_old_file_keeps_every_old_file(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    a.write_text("old a\n")
    b.write_text("old b\n")
    with pytest.raises(WriteError, match=r"b\.csv: cannot write \(.+\); nothing was written"):
        with output_run() as run_:
            check_writable("--a", a)
            check_writable("--b", b)
            write_table(a, [("a", "-")], [(1,)])
            write_table(b, [("b", "-")], [(2,)])
            os.unlink(run_.pending[os.path.abspath(b)][0])  # b's rename fails: no such file
    assert a.read_text() == "old a\n" and b.read_text() == "old b\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv", "b.csv"]  # no hard link
