"""Library errors name Python arguments; the command line shows them as its options.

The rule (docs/architecture.md, "A new command"): a library message starts with
the arguments at fault (``t_end/dt: ...``) and names no command-line flag; the
CLI turns the leading names into the invoked command's options
(``--t-end/--dt: ...``, :func:`shimmylab.cli.app.as_flags`).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from shimmylab import InputError
from shimmylab.cli import run
from shimmylab.nonlinear.simulation import MAX_ROWS, output_rows, simulate

SRC = Path(__file__).resolve().parents[1] / "src" / "shimmylab"
FLAG = re.compile(r"--[a-z]")


def test_output_rows_names_t_end_and_dt_not_their_flags():
    with pytest.raises(InputError) as info:
        output_rows(1.0, 1e-7)
    assert str(info.value) == (f"t_end/dt: 1e+07 output rows (limit {MAX_ROWS}); shorten the "
                               "run or lengthen the output interval")
    with pytest.raises(InputError) as info:
        output_rows(0.001, 0.01)
    assert str(info.value) == ("t_end/dt: the duration 0.001 s is shorter than one output "
                               "interval, 0.01 s")
    # the limits themselves: int(t_end / dt) + 1 rows from t = 0
    assert output_rows(0.02, 0.01) == 3
    assert output_rows(1.0, 1.0 / (MAX_ROWS - 2)) == MAX_ROWS - 1


@pytest.mark.parametrize(("argv", "library", "shown"), [
    (["--dt", "1e-300"], "t_end/dt: 5e+300 output rows",
     "error: --t-end/--dt: 5e+300 output rows (limit 1000000); shorten the run or lengthen "
     "the output interval\n"),
    (["--t-end", "0.001", "--dt", "0.01"], "t_end/dt: the duration 0.001 s",
     "error: --t-end/--dt: the duration 0.001 s is shorter than one output interval, "
     "0.01 s\n"),
])
def test_simulate_says_dt_and_the_command_says_dt_flag(capsys, table1, argv, library, shown):
    values = dict(zip(argv[::2], (float(v) for v in argv[1::2]), strict=True))
    with pytest.raises(InputError) as info:
        simulate(table1, speed=50.0, t_end=values.get("--t-end", 5.0), dt=values["--dt"])
    assert str(info.value).startswith(library) and not FLAG.search(str(info.value))
    assert run(["simulate", "--speed", "50", *argv]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err == shown


def test_the_default_interval_is_named_as_dt_too(capsys, table1):
    """dt not given (1/40 of the least damped period): the message names the argument the
    user can give, with the interval used."""
    with pytest.raises(InputError, match=r"^t_end/dt: the duration 1e-06 s is shorter than "
                                         r"one output interval, (\S+) s$") as info:
        simulate(table1, speed=50.0, t_end=1e-6)
    step = float(str(info.value).rsplit(", ", 1)[1].removesuffix(" s"))
    assert step > 1e-6 and np.isfinite(step)
    assert run(["simulate", "--speed", "50", "--t-end", "1e-6"]) == 2
    assert capsys.readouterr().err.startswith("error: --t-end/--dt: the duration 1e-06 s")


def test_a_foreign_chunk_store_is_refused_without_naming_a_flag(table1, tmp_path):
    from shimmylab.studies.sweeps import GridAxis, sweep

    out, axes = str(tmp_path / "r.nc"), [GridAxis("Csh", 20.0, 300.0, 4)]
    sweep(table1, axes, chunk=2, out=out)
    partial = tmp_path / "r.nc.partial"
    with pytest.raises(InputError) as info:  # its chunks are not those of another job
        sweep(table1, axes, chunk=3, out=out)
    assert str(info.value) == (f"{partial}: holds partial results of a different run; delete "
                               "it or write to another output file")


def _literals(path: Path) -> list[tuple[int, str]]:
    """The string constants of a module that are not docstrings, with their lines."""
    tree = ast.parse(path.read_text())
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef
                                | ast.AsyncFunctionDef)
                  and node.body and isinstance(node.body[0], ast.Expr)}
    return [(node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in docstrings]


@pytest.mark.parametrize("package", ["nonlinear", "testbench"])
def test_no_library_text_names_a_command_line_flag(package):
    """Messages of the time-domain and test-bench layers name Python arguments (the CLI maps
    them to flags); before, simulate said ``raise --dt`` to a Python caller."""
    found = [f"{path.relative_to(SRC)}:{line}: {text!r}"
             for path in sorted((SRC / package).rglob("*.py"))
             for line, text in _literals(path) if FLAG.search(text)]
    assert found == []
