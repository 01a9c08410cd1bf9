"""Grid sweeps: vectorised results equal point-by-point results; outputs; resume."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import xarray as xr

from shimmylab import InputError, critical_speeds
from shimmylab.studies.sweeps import finish_chunks, parse_grid, sweep, write_dataset


def test_parse_grid(table1):
    axis = parse_grid("Csh=10:200:5", table1.model.Parameters.names())
    assert (axis.name, axis.start, axis.stop, axis.count) == ("Csh", 10.0, 200.0, 5)
    for bad, fragment in [("Cshh=1:2:3", "did you mean 'Csh'"), ("Csh=1:2", "START:STOP:COUNT"),
                          ("Csh=1:2:0", "at least 1"), ("Csh=a:2:3", "not a number"),
                          ("Csh=1:2:x", "not an integer"), ("Csh=1:inf:3", "finite")]:
        with pytest.raises(InputError, match=fragment):
            parse_grid(bad, table1.model.Parameters.names())


def test_sweep_equals_pointwise(table1, tmp_path):
    names = table1.model.Parameters.names()
    axes = [parse_grid("Csh=20:300:4", names), parse_grid("Lg=0.3:0.9:3", names)]
    ds = sweep(table1, axes, vmin=0, vmax=400, chunk=5)  # several chunks
    assert ds.critical_speed.shape == (4, 3)
    assert ds.critical_speed.attrs["units"] == "m/s"
    assert ds.attrs["param_Ks"] == 130600.0 and ds.attrs["model"] == "xiao2025"
    for i, csh in enumerate(axes[0].values):
        for j, lg in enumerate(axes[1].values):
            one = critical_speeds(table1.with_values(Csh=csh, Lg=lg), vmin=0, vmax=400)
            got = float(ds.critical_speed[i, j])
            if one.critical_speed_m_s is None:
                assert np.isnan(got)
            else:
                assert got == pytest.approx(one.critical_speed_m_s, rel=1e-12)
            assert int(ds.n_crossings[i, j]) == len(one.crossings)
    path = tmp_path / "out.csv"
    write_dataset(ds, str(path))
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 12
    assert list(rows[0]) == ["Csh [N m s/rad]", "Lg [m]", "critical_speed [m/s]",
                             "critical_frequency [Hz]", "stable_at_vmin [-]", "n_crossings [-]",
                             "unresolved [-]"]
    assert {r["unresolved [-]"] for r in rows} == {"false"}  # every point resolved here
    assert float(rows[1]["Lg [m]"]) == pytest.approx(0.6)  # last axis fastest
    assert float(rows[0]["critical_speed [m/s]"]) == pytest.approx(
        float(ds.critical_speed[0, 0]))
    nc = tmp_path / "out.nc"
    write_dataset(ds, str(nc))
    back = xr.load_dataset(nc, engine="h5netcdf")
    assert np.array_equal(back.critical_speed.values, ds.critical_speed.values, equal_nan=True)
    assert back.critical_speed.attrs["units"] == "m/s"
    assert back.attrs["param_Csh"] == 100.0


def test_sweep_rejects_bad_grid_values(table1):
    axes = [parse_grid("m=-1:10:3", table1.model.Parameters.names())]
    with pytest.raises(InputError, match="parameter 'm'"):
        sweep(table1, axes)


def test_resume_from_partial_chunks(table1, tmp_path):
    """Chunks on disk are reused, not recomputed; the result is the same."""
    axes = [parse_grid("Csh=20:300:7", table1.model.Parameters.names())]
    out = str(tmp_path / "r.nc")
    full = sweep(table1, axes, chunk=2)
    first = sweep(table1, axes, chunk=2, out=out)
    partial = tmp_path / "r.nc.partial"
    chunks = sorted(partial.glob("chunk-*.npz"))
    assert len(chunks) == 4
    # poison one stored chunk: a resumed run must read it rather than recompute
    data = dict(np.load(chunks[1]))
    data["critical_speed"] = data["critical_speed"] * 0 + 1234.5
    np.savez(chunks[1], **data)
    resumed = sweep(table1, axes, chunk=2, out=out)
    assert float(resumed.critical_speed[2]) == 1234.5
    assert xr.Dataset.equals(first, full)
    # a different job must not silently reuse them
    with pytest.raises(InputError, match="different run"):
        sweep(table1, axes, chunk=3, out=out)
    finish_chunks(out)
    assert not partial.exists()


# ----------------------------------------------------------------- lazy grids, limits, resume
def test_lazy_grid_equals_meshgrid(table1):
    from shimmylab.studies.sweeps import Grid

    names = table1.model.Parameters.names()
    axes = [parse_grid("Csh=20:300:7", names), parse_grid("Lg=0.3:0.9:5", names),
            parse_grid("m=log:1:100:3", names)]
    mesh = np.meshgrid(*(a.values for a in axes), indexing="ij")
    grid = Grid(axes)
    assert grid.size == 105
    for lo, hi in ((0, 105), (0, 1), (13, 58), (100, 105)):
        pts = grid.points(lo, hi)
        for a, m in zip(axes, mesh, strict=True):
            assert np.array_equal(pts[a.name], m.reshape(-1)[lo:hi])


def test_lazy_grid_of_a_huge_axis_by_formula():
    from shimmylab.studies.sweeps import Grid, GridAxis

    lin, log = GridAxis("Csh", 10.0, 200.0, 10 ** 9), GridAxis("m", 1.0, 1e4, 10 ** 9, log=True)
    grid = Grid([lin, log])
    pts = grid.points(grid.size - 3, grid.size)  # no axis of 1e9 values is ever built
    assert pts["Csh"][-1] == 200.0 and pts["m"][-1] == 1e4
    idx = np.array([0, 12345, 10 ** 9 - 1])
    assert grid._axis(lin, idx) == pytest.approx(10 + 190 * idx / (10 ** 9 - 1), rel=1e-15)
    assert grid._axis(log, idx) == pytest.approx(1e4 ** (idx / (10 ** 9 - 1)), rel=1e-12)


def test_chunk_tasks_are_built_on_demand(table1):
    from shimmylab.studies.sweeps import Grid, chunk_tasks

    names = table1.model.Parameters.names()
    axes = [parse_grid("Csh=20:300:1000", names), parse_grid("Lg=0.3:0.9:1000", names)]
    calls = []

    def transform(points):
        calls.append(len(next(iter(points.values()))))
        return dict(points)

    tasks = chunk_tasks(table1, Grid(axes), 4096, transform=transform)
    assert len(tasks) == 245 and calls == []  # nothing built yet
    last = tasks[-1]
    assert calls == [10 ** 6 - 244 * 4096] and tasks.points_in(244) == calls[0]
    assert last["params"]["Csh"][-1] == 300.0 and last["params"]["Lg"][-1] == 0.9


def test_size_limits_refused_up_front(table1, monkeypatch):
    from shimmylab.studies import sweeps

    names = table1.model.Parameters.names()
    axes = [parse_grid("Csh=20:300:100000", names), parse_grid("Lg=0.3:0.9:100000", names)]
    with pytest.raises(InputError, match=r"10,000,000,000 points .*\(MAX_POINTS\)"):
        sweep(table1, axes)
    with pytest.raises(InputError, match="more than the .* available"):
        sweep(table1, axes, allow_large=True)
    monkeypatch.setattr(sweeps, "MAX_POINTS", 5)
    with pytest.raises(InputError, match="6 points"):
        sweep(table1, [parse_grid("Csh=20:300:6", names)])


@pytest.mark.parametrize("damage", ["truncate", "garbage", "empty", "wrong-length"])
def test_corrupt_resume_chunk_is_recomputed(table1, tmp_path, damage):
    axes = [parse_grid("Csh=20:300:7", table1.model.Parameters.names())]
    out = str(tmp_path / "r.nc")
    full = sweep(table1, axes, chunk=2)
    sweep(table1, axes, chunk=2, out=out)
    chunk = tmp_path / "r.nc.partial" / "chunk-000001.npz"
    raw = chunk.read_bytes()
    if damage == "truncate":
        chunk.write_bytes(raw[: len(raw) // 2])
    elif damage == "garbage":
        chunk.write_bytes(b"not a zip file at all")
    elif damage == "empty":
        chunk.write_bytes(b"")
    else:
        np.savez(chunk, critical_speed=np.zeros(5), critical_frequency=np.zeros(5),
                 stable_at_vmin=np.zeros(5, bool), n_crossings=np.zeros(5, np.int32))
    resumed = sweep(table1, axes, chunk=2, out=out)
    assert xr.Dataset.equals(resumed, full)
    with np.load(chunk) as data:  # written again, whole
        assert data["critical_speed"].shape == (2,)


def test_stale_temporary_of_a_killed_write_is_removed(table1, tmp_path):
    import subprocess
    import sys

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()  # its pid is no longer running
    stale = tmp_path / f".r.csv.{dead.pid}.abc123.part.csv"
    stale.write_text("half a file")
    mine_alive = tmp_path / f".r.csv.{1}.zzz.part.csv"  # pid 1 is alive: not ours to touch
    mine_alive.write_text("someone else's write in progress")
    axes = [parse_grid("Csh=20:300:3", table1.model.Parameters.names())]
    write_dataset(sweep(table1, axes), str(tmp_path / "r.csv"))
    assert not stale.exists() and mine_alive.exists()
    assert (tmp_path / "r.csv").exists()


def test_refused_sweep_leaves_no_chunk_store(table1, tmp_path):
    axes = [parse_grid("K1=1e50:1e51:2", table1.model.Parameters.names())]
    with pytest.raises(InputError, match=r"at K1 = 1e\+50.*conditioning"):
        sweep(table1, axes, out=str(tmp_path / "k.nc"))
    assert list(tmp_path.iterdir()) == []


def test_output_path_checked_before_any_work(tmp_path):
    from shimmylab.studies.sweeps import check_output_path

    (tmp_path / "d.nc").mkdir()
    (tmp_path / "f").write_text("")
    for path, fragment in [(tmp_path / "d.nc", "is a folder"),
                           (tmp_path / "f" / "x.nc", "is a file, not a folder"),
                           (tmp_path / "x.txt", "unsupported file type")]:
        with pytest.raises(InputError, match=fragment):
            check_output_path(str(path))


def test_chunk_working_memory_is_checked(table1, monkeypatch):
    from shimmylab.studies import sweeps

    names = table1.model.Parameters.names()
    per = sweeps.chunk_bytes_per_point(table1)
    assert per >= 8 * 10 * 10  # at least one 10 x 10 companion matrix (n = 5, degree 1)
    monkeypatch.setattr(sweeps, "available_memory", lambda: 50 * per)
    with pytest.raises(InputError, match=r"^chunk 100: a chunk needs about"):
        sweep(table1, [parse_grid("Csh=20:300:500", names)], chunk=100)
    ds = sweep(table1, [parse_grid("Csh=20:300:120", names)], chunk=40)  # fits
    assert ds.critical_speed.size == 120


def test_no_room_on_disk_is_refused_up_front(table1, tmp_path, monkeypatch):
    import collections

    from shimmylab.studies import sweeps

    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(sweeps.shutil, "disk_usage", lambda path: usage(10 ** 6, 10 ** 6, 1000))
    axes = [parse_grid("Csh=20:300:50", table1.model.Parameters.names())]
    with pytest.raises(InputError, match=r"^out .*r.nc: the results need about 9.6 kB on disk"):
        sweep(table1, axes, out=str(tmp_path / "r.nc"))
    assert list(tmp_path.iterdir()) == []
    sweep(table1, axes)  # no output: nothing to check


def test_a_refused_grid_value_names_its_axis_once():
    """A model message that names the parameter already is not prefixed with it again
    ("axes Ks: Ks is not used ..." read as two names); one that does not is."""
    from shimmylab import load_source

    gear = load_source("xiao2025-table1").with_values(E=1e9, G=3e8)
    with pytest.raises(InputError, match=r"^axes: Ks is not used when E and G are given"):
        sweep(gear, [parse_grid("Ks=1e5:1e6:3", gear.model.Parameters.names())])
    base = load_source("xiao2025-table1")
    with pytest.raises(InputError, match=r"^axes Csh: xiao2025-table1: parameter 'Csh' = -5"):
        sweep(base, [parse_grid("Csh=-5:10:3", base.model.Parameters.names())])
