"""The command line run in this process, for tests: ``(exit status, stdout, stderr)``."""

from __future__ import annotations

import contextlib
import io

from shimmylab.cli import run


def cli(capsys, *args: str) -> tuple[int, str, str]:
    """Run ``shimmylab ARGS``, its output read from pytest's ``capsys``."""
    code = run(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def run_captured(*args: str) -> tuple[int, str, str]:
    """Run ``shimmylab ARGS``, its output captured here (where no ``capsys`` is at hand)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = run(list(args))
    return code, out.getvalue(), err.getvalue()
