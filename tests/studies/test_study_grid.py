"""One rule for a study's grid sizes (``points``, ``map_speeds``): check_study_grid.

run_study, build_report and the ``study`` and ``report`` commands refuse the same inputs
with the same words (the commands naming their flags), before any work. The rule was
written three times with differences: run_study took ``points=11.0`` into a TypeError
traceback and checked no size; the command checked the size only; the report alone
checked the type.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest
import xarray as xr

import shimmylab as sl
import shimmylab.report.build as build
import shimmylab.studies.oneparam as oneparam
import shimmylab.studies.sweeps as sweeps
from shimmylab.cli import run
from shimmylab.errors import InputError
from shimmylab.models import load_source
from shimmylab.report import build_report
from shimmylab.studies.oneparam import check_study_grid, run_study


def cli(*args: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(list(args))
    return code, out.getvalue(), err.getvalue()


def _no_work(*_args, **_kwargs):
    raise AssertionError("work done before the grid sizes were checked")


@pytest.fixture
def no_work(monkeypatch):
    """Every route's first piece of work fails the test: a refusal must come before it."""
    monkeypatch.setattr(oneparam, "one_parameter", _no_work)
    monkeypatch.setattr(oneparam, "study_maps", _no_work)
    monkeypatch.setattr(sl.api.Gear, "critical", _no_work)
    monkeypatch.setattr(build, "describe_gear", _no_work)


@pytest.fixture
def gear():
    return load_source("xiao2025-table1")


def _library_messages(gear, kwargs) -> list[str]:
    """The refusal of each library route: the rule itself, run_study, build_report."""
    grid = {"points": 61, "map_speeds": 201, **kwargs}
    routes = [lambda: check_study_grid(grid["points"], grid["map_speeds"]),
              lambda: run_study(gear, **kwargs),
              lambda: build_report(gear, **kwargs)]
    out = []
    for route in routes:
        with pytest.raises(InputError) as info:
            route()
        out.append(str(info.value))
    return out


NOT_INTEGERS = [
    ({"points": 11.0}, "points: must be an integer of at least 3 (got 11.0)"),
    ({"points": 11.5}, "points: must be an integer of at least 3 (got 11.5)"),
    ({"map_speeds": 5.5}, "map_speeds: must be an integer of at least 3 (got 5.5)"),
    ({"points": True}, "points: must be an integer of at least 3 (got True)"),
    ({"map_speeds": "201"}, "map_speeds: must be an integer of at least 3 (got '201')"),
    ({"points": None}, "points: must be an integer of at least 3 (got None)"),
    ({"points": np.float64(21.0)},
     f"points: must be an integer of at least 3 (got {np.float64(21.0)!r})"),
]
TOO_FEW = [({"points": 2}, "points: at least 3 (got 2)"),
           ({"points": -4}, "points: at least 3 (got -4)"),
           ({"map_speeds": 0}, "map_speeds: at least 3 (got 0)")]


@pytest.mark.parametrize(("kwargs", "message"), NOT_INTEGERS + TOO_FEW + [
    ({"map_speeds": np.int64(2)}, "map_speeds: at least 3 (got 2)")])
def test_every_library_route_refuses_with_the_same_words(gear, no_work, kwargs, message):
    assert _library_messages(gear, kwargs) == [message] * 3


@pytest.mark.parametrize(("kwargs", "message"), TOO_FEW)
@pytest.mark.parametrize("command", ["study", "report"])
def test_the_commands_say_it_with_their_flags(tmp_path, monkeypatch, no_work, kwargs, message,
                                              command):
    """The same words, the argument's flag in place of its name; one line, nothing written.
    (Typer itself refuses a flag value that is no integer.)"""
    monkeypatch.chdir(tmp_path)
    ((name, value),) = kwargs.items()
    flag = "--" + name.replace("_", "-")
    out = "r.html" if command == "report" else "study"
    code, text, err = cli(command, "--out", out, flag, str(value))
    assert (code, text) == (2, "")
    assert err == "error: " + flag + message.removeprefix(name) + "\n"
    assert list(tmp_path.iterdir()) == []


def test_numpy_integers_and_the_smallest_grid_pass():
    check_study_grid(np.int64(3), np.int32(3))
    check_study_grid(3, 3, maps=False)


def test_map_speeds_is_checked_without_maps_too(gear, no_work):
    """A bad value is refused, not ignored, when the maps are off."""
    with pytest.raises(InputError, match=r"^map_speeds: at least 3 \(got 1\)$"):
        run_study(gear, maps=False, map_speeds=1)


# ------------------------------------------------------------------------ the size limit
LIMIT = 100  # MAX_POINTS lowered so that a map of 5 x 21 = 105 points is over it


@pytest.fixture
def small_limit(monkeypatch):
    monkeypatch.setattr(sweeps, "MAX_POINTS", LIMIT)


def _over_limit(names: str, size: int, lift: bool) -> str:
    """The refusal of check_size, worked out here from its parts."""
    need = sweeps._fmt_bytes(size * sweeps.RESULT_BYTES_PER_POINT)
    tail = ", or pass allow_large=True (--allow-large) to run it anyway" if lift else ""
    return (f"{names}: {size:,} points (about {need} of results) exceed the limit of "
            f"{LIMIT:,} points (MAX_POINTS); use fewer points{tail}")


def test_the_largest_piece_sets_the_size(small_limit):
    """A map of points x map_speeds; without maps, the points of one axis."""
    with pytest.raises(InputError) as info:
        check_study_grid(5, 21)
    assert str(info.value) == _over_limit("points/map_speeds", 105, lift=True)
    check_study_grid(5, 21, maps=False)  # 5 points: within the limit
    check_study_grid(5, 20)  # 100 points: at the limit
    check_study_grid(5, 21, allow_large=True)
    with pytest.raises(InputError) as info:
        check_study_grid(101, 3, maps=False)
    assert str(info.value) == _over_limit("points", 101, lift=True)


def test_over_the_limit_every_route_refuses_before_any_work(gear, no_work, small_limit,
                                                           tmp_path, monkeypatch):
    """run_study and study offer allow_large (--allow-large); the report has none, and its
    refusal does not offer it."""
    monkeypatch.chdir(tmp_path)
    grid = {"points": 5, "map_speeds": 21}
    with pytest.raises(InputError) as info:
        run_study(gear, **grid)
    assert str(info.value) == _over_limit("points/map_speeds", 105, lift=True)
    with pytest.raises(InputError) as info:
        build_report(gear, **grid)
    assert str(info.value) == _over_limit("points/map_speeds", 105, lift=False)
    flagged = ("--points", "5", "--map-speeds", "21")
    for command, out, lift in (("study", "study", True), ("report", "r.html", False)):
        code, text, err = cli(command, "--out", out, *flagged)
        assert (code, text) == (2, "")
        assert err == "error: " + _over_limit("--points/--map-speeds", 105, lift) + "\n"
    assert list(tmp_path.iterdir()) == []


def test_no_memory_for_the_results_every_route_refuses(gear, no_work, tmp_path, monkeypatch):
    """allow_large lifts MAX_POINTS, not the memory the results need."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sweeps, "available_memory", lambda: 1000.0)
    start = "points/map_speeds: 12,261 points need about "  # 61 x 201, the defaults
    for route in (lambda: run_study(gear, allow_large=True), lambda: build_report(gear)):
        with pytest.raises(InputError, match="^" + start):
            route()
    code, text, err = cli("study", "--out", "study", "--allow-large")
    assert (code, text) == (2, "") and err.startswith(
        "error: --points/--map-speeds: 12,261 points need about ")
    assert list(tmp_path.iterdir()) == []


def test_allow_large_reaches_the_maps(small_limit, tmp_path):
    """--allow-large lifted the command's own check, and then run_study's maps refused the
    same grid (stability_map was called without it): now the study runs."""
    code, _, err = cli("study", "--out", str(tmp_path / "s"), "--points", "5", "--map-speeds",
                       "21", "--allow-large", "--quiet")
    assert code == 0, err
    ds = xr.load_dataset(tmp_path / "s" / "map-V-Lg.nc", engine="h5netcdf")
    assert ds.growth_rate.sizes == {"V": 21, "Lg": 5}
    result = run_study(load_source("xiao2025-table1"), points=5, map_speeds=21,
                       allow_large=True)
    assert [ds.growth_rate.size for _, ds, _ in result.maps] == [105, 105]
