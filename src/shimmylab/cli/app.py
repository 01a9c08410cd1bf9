"""The ``shimmylab`` command line.

Every command that reads a gear takes SOURCE (a preset name or a TOML file,
default ``xiao2025-table1``), ``--set NAME=VALUE`` and ``--option NAME=VALUE``
(repeatable; ``--tire`` is shorthand for ``--option tire=...``).
Bad input prints one line ``error: ...`` on stderr and exits with status 2.
Each command group lives in its own module; importing them registers them.
"""

from __future__ import annotations

import copy
import re
import sys
import warnings

import typer
from typer.main import get_command_name

from shimmylab._io import output_run

# isort: off
from shimmylab.cli import stability, studies, uncertainty, nonlinear, testbench, report, models  # noqa: F401  (registers, in help order)
# isort: on
from shimmylab.cli.common import app
from shimmylab.errors import InputError
from shimmylab.models import preset_names


@app.command("presets")
def presets_cmd() -> None:
    """List the built-in presets."""
    for name in preset_names():
        print(name)


def _app_for(argv: list[str]) -> typer.Typer:
    """The app reduced to the one command or group ``argv`` names, else the whole app.

    Typer builds the parser of every registered command at each start (tens of
    milliseconds: every signature's annotations are evaluated); a run needs only
    the one it invokes. Help, errors and exit codes of that command are the same;
    anything else (no command, an option first, an unknown or misspelt command)
    goes to the whole app, which lists and suggests the commands.
    """
    if not argv or argv[0].startswith("-"):
        return app
    one = copy.copy(app)
    for info in app.registered_commands:
        if (info.name or get_command_name(getattr(info.callback, "__name__", ""))) == argv[0]:
            one.registered_commands, one.registered_groups = [info], []
            return one
    for group in app.registered_groups:
        if group.name == argv[0]:
            one.registered_commands, one.registered_groups = [], [group]
            return one
    return app


def run(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv``; return the exit status (2 for bad input)."""
    args = sys.argv[1:] if argv is None else list(argv)
    try:
        # every output of the command is put in place when it succeeds, or none (OutputRun);
        # a warning the library raises is one line `warning: ...`, as the commands' own
        with output_run(), warnings.catch_warnings():
            warnings.showwarning = _show_warning
            code = _app_for(args)(args=args, prog_name="shimmylab", standalone_mode=False)
    except InputError as exc:
        print(f"error: {as_flags(args, str(exc))}", file=sys.stderr)
        return 2
    except Exception as exc:  # click's exceptions (typer may vendor click: match by shape)
        kind = type(exc).__name__
        if kind == "NoArgsIsHelpError":  # the help text is already printed
            return 2
        if kind == "Abort":
            print("error: aborted", file=sys.stderr)
            return 130
        if hasattr(exc, "format_message") and hasattr(exc, "exit_code"):
            print(f"error: {exc.format_message()}", file=sys.stderr)
            return 2
        raise
    return code if isinstance(code, int) else 0


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A Python warning as one line on stderr: ``warning: MESSAGE`` (no file, no source line)."""
    text = " ".join(str(message).split())
    print(f"warning: {text}", file=sys.stderr)


#: the argument names a library message starts with: ``speed:``, ``t_end/dt:``, ``runway LENGTH:``
_LEADING = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:(?:/|, )[A-Za-z_][A-Za-z0-9_]*)*)(?=[: ])")


#: library argument names shown as an option of another name, where the command has it
ALIASES = {"axes": "--grid", "chunk": "--chunk-size", "sets": "--set"}


def as_flags(argv: list[str], message: str) -> str:
    """``message`` with the library argument names it starts with as the command's options.

    The library names its Python parameters (``t_end: must be positive``); the
    user typed options (``--t-end``). Each leading name that is a parameter of
    the command ``argv`` invokes (its Python name, with or without a trailing
    underscore, or its option spelt with underscores) becomes that option; a
    message whose leading names are not all the command's parameters (a gear
    source, a model parameter such as ``Csh``) is left as it is.
    """
    match = _LEADING.match(message)
    if match is None:
        return message
    try:
        import typer.main

        command = typer.main.get_command(_app_for(argv))
        for word in argv:
            sub = getattr(command, "commands", {}).get(word)
            if sub is None:
                break
            command = sub
    except Exception:  # noqa: BLE001 - an error message must never fail on its way out
        return message
    options: dict[str, str] = {}
    for param in getattr(command, "params", []):
        long = [o for o in param.opts if o.startswith("--")]
        if not long or not param.name:
            continue
        names = {param.name, param.name.rstrip("_")}
        names |= {o[2:].replace("-", "_") for o in long}
        options.update(dict.fromkeys(names, long[0]))
    for name, flag in ALIASES.items():  # library names that differ from any option's
        if flag in options.values():
            options.setdefault(name, flag)
    words = re.split(r"(/|, )", match.group(1))
    flags = [options.get(w) or options.get(w.rstrip("_")) for w in words[::2]]
    if not all(flags):
        return message
    lead = "".join(str(flags[i // 2]) if i % 2 == 0 else w for i, w in enumerate(words))
    return lead + message[match.end():]


def main() -> None:
    """Console-script entry point."""
    _leave(run())


def _leave(code: int) -> None:
    """Exit with ``code`` without the interpreter tearing down every loaded module.

    That teardown (about a thousand modules: numpy, pydantic, typer, ...) cost
    30-40 ms of every command's start-up budget and does nothing a command needs:
    what it would do that matters is done first - non-daemon threads joined, the
    exit handlers run (dask, multiprocessing, ``weakref.finalize``, logging),
    stdout and stderr flushed. Where those hooks do not exist, a normal exit.
    """
    import atexit
    import os
    import threading

    join = getattr(threading, "_shutdown", None)
    handlers = getattr(atexit, "_run_exitfuncs", None)
    if join is None or handlers is None:  # pragma: no cover - not CPython
        sys.exit(code)
    join()
    handlers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a closed pipe (| head): nothing more to say
            pass
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    main()
