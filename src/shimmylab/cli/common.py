"""Shared pieces of the command line: the app, common options, gear loading, tables.

Every command that reads a gear takes SOURCE (a preset name or a TOML file,
default ``xiao2025-table1``), ``--set NAME=VALUE`` and ``--option NAME=VALUE``
(repeatable; ``--tire`` is shorthand for ``--option tire=...``).
Bad input prints one line ``error: ...`` on stderr and exits with status 2.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import IO, Annotated, Any, cast

import typer
from rich import box
from rich.console import Console
from rich.table import Table

from shimmylab._io import check_suffix
from shimmylab.errors import InputError
from shimmylab.models import DEFAULT_SOURCE, Gear, load_source, parse_assignment

#: help text is plain (no rich markup), so units in square brackets ("[m/s]") are shown
HELP_MARKUP = None

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  rich_markup_mode=HELP_MARKUP,
                  help="shimmylab: aircraft landing-gear shimmy analysis (SI units).")
params_app = typer.Typer(no_args_is_help=True, rich_markup_mode=HELP_MARKUP,
                         help="Inspect parameter sets.")
app.add_typer(params_app, name="params")


def _version(value: bool) -> None:
    if value:
        import importlib.metadata

        print(f"shimmylab {importlib.metadata.version('shimmylab')}")
        raise typer.Exit()


@app.callback()
def _main(version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True,
        help="Print the version and exit.")] = False) -> None:
    """shimmylab: aircraft landing-gear shimmy analysis (SI units)."""

SourceArg = Annotated[str | None, typer.Argument(
    help=f"Preset name or TOML file (default {DEFAULT_SOURCE}).", show_default=False)]
SetOpt = Annotated[list[str] | None, typer.Option(
    "--set", help="Override a parameter, NAME=VALUE (SI units); repeatable.")]
TireOpt = Annotated[str | None, typer.Option(
    "--tire", help="Shorthand for --option tire=NAME (xiao2025: point or stretched-string).")]
OptionOpt = Annotated[list[str] | None, typer.Option(
    "--option", help="Model option NAME=VALUE, e.g. force=linear; repeatable.")]
VminOpt = Annotated[float | None, typer.Option(
    "--vmin", help="Lowest speed [m/s] (default: the model's range).", show_default=False)]
VmaxOpt = Annotated[float | None, typer.Option(
    "--vmax", help="Highest speed [m/s] (default: the model's range).", show_default=False)]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object on stdout.")]
PlotOpt = Annotated[str | None, typer.Option(
    "--plot", help="Figure file; the extension picks the format (.png, .pdf, .svg, ...).")]


class _Stdout:
    """``sys.stdout`` (looked up at each write: a test's capture replaces it) with the trailing
    spaces of every line removed. Rich draws a markdown table's blank top and bottom edges as
    spaces the table's width: a pipe received lines of 120 spaces."""

    def __init__(self) -> None:
        self._line = ""

    def write(self, text: str) -> int:
        *done, self._line = (self._line + text).split("\n")
        if done:
            sys.stdout.write("".join(line.rstrip(" ") + "\n" for line in done))
        return len(text)

    def flush(self) -> None:
        if self._line:
            sys.stdout.write(self._line)
            self._line = ""
        sys.stdout.flush()

    def __getattr__(self, name: str) -> Any:  # isatty, encoding, fileno: stdout's
        return getattr(sys.stdout, name)


def _console() -> Console:
    # emoji=False: text is printed as given (no ":name:" codes; nor their table's import)
    return Console(file=cast(IO[str], _Stdout()), width=160 if not sys.stdout.isatty() else None,
                   highlight=False, markup=False, emoji=False, soft_wrap=True)


def _gear(source: str | None, sets: list[str] | None, tire: str | None,
          option: list[str] | None, *, note_unused: bool = True,
          grid: list[str] | None = None) -> Gear:
    pairs = [parse_assignment(text, option="--option") for text in option or []]
    _once("--option", [name for name, _ in pairs])
    _once("--set", [parse_assignment(text, option="--set")[0] for text in sets or []])
    options = dict(pairs)
    if tire:
        if options.get("tire", tire) != tire:
            raise InputError(f"--tire {tire}: contradicts --option tire={options['tire']}; "
                             "give one")
        options["tire"] = tire
    gear = load_source(source, sets=sets or [], options=options)
    # a --grid axis replaces the gear's value of it: noted as an axis (its own note), not as
    # a value of the gear
    axes = [g.partition("=")[0].strip() for g in grid or []]
    if note_unused and (note := unused_note(gear, skip=axes)):
        print(note, file=sys.stderr)
    return gear


def options_phrase(gear: Gear) -> str:
    """``options damper quadratic`` (those not at their default), or ``the default options``."""
    defaults = {name: allowed[0] for name, allowed in gear.model.options.items()}
    changed = ", ".join(f"{k} {v}" for k, v in gear.options.items() if defaults.get(k) != v)
    return f"options {changed}" if changed else "the default options"


def unused_note(gear: Gear, skip: list[str] | tuple[str, ...] = ()) -> str | None:
    """``note: ...`` naming the values the user gave that the gear's equations do not use.

    Given: set with ``--set``, or (a gear file) a value that the equations
    would use with one option changed (``Csh`` under ``damper = quadratic``,
    ``Cq`` under ``damper = linear``): a file carries every required parameter,
    so what no option uses (``H``; ``zeta`` without ``E`` and ``G``) is not
    named for it. A note, not an error: the value is valid, and used under
    other options.
    """
    from shimmylab.models import preset_names

    model, values = gear.model, gear.values()
    if not gear.overrides and gear.source in preset_names():
        return None
    used = model.used_parameters(values, gear.options)
    unused = [n for n in values if n not in used and n not in skip]
    in_file = [n for n in unused if n not in gear.overrides]
    if in_file and gear.source not in preset_names():
        elsewhere: set[str] = set()
        for name, allowed in model.options.items():
            for value in allowed:
                if value != gear.options.get(name):
                    elsewhere |= model.used_parameters(values, {**gear.options, name: value})
        in_file = [n for n in in_file if n in elsewhere]
    else:
        in_file = []
    named = [f"{n} (--set)" if n in gear.overrides else n for n in unused
             if n in gear.overrides or n in in_file]
    if not named:
        return None
    return (f"note: not used by the equations of model {model.name} with "
            f"{options_phrase(gear)} and these values: "
            f"{', '.join(named)}; {'its value has' if len(named) == 1 else 'their values have'}"
            " no effect")


def _once(option: str, names: list[str]) -> None:
    """Refuse the same NAME given twice to a repeatable NAME=VALUE option."""
    seen = set()
    for name in names:
        if name in seen:
            raise InputError(f"{option} {name}: given twice; give each name once")
        seen.add(name)


def _options(gear: Gear) -> str:
    return ", ".join(f"{k} {v}" for k, v in gear.options.items()) or "no options"


def _equilibrium(gear: Gear, eq: dict[str, float]) -> str | None:
    nonzero = {k: v for k, v in eq.items() if v != 0}
    if not nonzero:
        return None
    units = dict(zip(gear.model.state_names, gear.model.state_units, strict=True))
    return "equilibrium: " + ", ".join(f"{k} = {v:.6g} {units[k]}" for k, v in nonzero.items())


def _crossing_table(result) -> Table:
    table = Table(box=box.MARKDOWN)
    for col in ("speed [m/s]", "frequency [Hz]", "direction", "kind", "mode", "dRe/dV [1/m]",
                "unstable after", "criticality"):
        table.add_column(col, justify="left" if col in ("direction", "mode", "criticality")
                         else "right", no_wrap=True)
    for c in result.crossings:
        table.add_row(f"{c.speed_m_s:.4f}", f"{c.frequency_hz:.4f}", c.direction, c.kind,
                      c.mode or "-", f"{c.slope_1_m:.4g}", str(c.unstable_after),
                      c.criticality or "-")
    return table


def _summary(console: Console, gear: Gear, result) -> None:
    vmin, vmax = result.speed_range_m_s
    console.print(f"{gear.title or gear.source}  [model {gear.model.name}, {_options(gear)}]")
    if line := _equilibrium(gear, result.equilibrium):
        console.print(line)
    console.print(f"speed range {vmin:g} to {vmax:g} m/s; stable at vmin: "
                  f"{'yes' if result.stable_at_vmin else 'no'}")
    if result.crossings:
        console.print(_crossing_table(result))
    else:
        console.print("no stability-boundary crossing in the range")
    # unstable at vmin: the headline must not read as "stable up to the critical speed"
    if not result.stable_at_vmin:
        console.print(f"UNSTABLE already just above vmin = {vmin:g} m/s" + (
            "" if result.crossings else f", and at every speed up to {vmax:g} m/s"))
    if result.critical_speed_m_s is not None:
        later = "" if result.stable_at_vmin else " (the first onset after vmin)"
        console.print(f"critical shimmy speed: {result.critical_speed_m_s:.4f} m/s at "
                      f"{result.critical_frequency_hz:.4f} Hz{later}")
        first = next((c for c in result.crossings if c.direction == "destabilizing"), None)
        if first is not None and first.mode:
            console.print(f"critical mode: {first.mode}")
    else:
        console.print("critical shimmy speed: none in the range")
    if getattr(result, "note", ""):
        console.print(f"note: {result.note}")


ChunkOpt = Annotated[int, typer.Option(
    "--chunk-size", help="Grid points per chunk: the unit of progress, resume and distribution.")]
SchedulerOpt = Annotated[str | None, typer.Option(
    "--scheduler", help="Run on an existing dask.distributed scheduler, tcp://HOST:PORT.")]
WorkersOpt = Annotated[int | None, typer.Option(
    "--workers", help="Run on a local dask cluster of N worker processes.")]
QuietOpt = Annotated[bool, typer.Option(
    "--quiet", help="No progress bar and no resume note on stderr (the bar is drawn only "
                    "on a terminal).")]


def resume_note(done: float, total: float | None) -> str:
    """``resuming: N of M chunks already done``: what a resumed sweep or map says."""
    return f"resuming: {int(done)} of {int(total or 0)} chunks already done"


@contextlib.contextmanager
def progress_bar(quiet: bool, console: Console | None = None) -> Iterator[Any]:
    """The command line's progress reporter: a ``progress(stage, done, total)`` callable.

    Library functions report to it (:data:`shimmylab._io.Progress`); it draws
    one rich progress bar on ``console`` (default: stderr) when that is a
    terminal, removed when done, and nothing otherwise. A resumed chunked run
    (stage :data:`shimmylab._io.RESUMED`) is said in one line that stays,
    ``resuming: N of M chunks already done``, on a terminal or not. ``quiet``
    (``--quiet``): None, so nothing at all is shown.

    Parameters
    ----------
    quiet : bool
        ``--quiet``.
    console : rich.console.Console, optional
        Where to draw (default: stderr).

    Yields
    ------
    callable or None
    """
    from shimmylab._io import RESUMED

    if quiet:
        yield None
        return
    console = console or Console(stderr=True, highlight=False, markup=False)
    if not console.is_terminal:
        def note(stage: str, done: float, total: float | None) -> None:
            if stage == RESUMED:
                console.print(resume_note(done, total), markup=False, highlight=False)

        yield note
        return
    from rich.progress import (
        BarColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                  TextColumn("{task.fields[count]}"), TimeElapsedColumn(), console=console,
                  transient=True) as bar:
        task = bar.add_task("starting", total=None, count="")

        def update(stage: str, done: float, total: float | None) -> None:
            if stage == RESUMED:
                bar.console.print(resume_note(done, total), markup=False, highlight=False)
                return
            count = f"{done:g}/{total:g}" if total is not None else ""
            bar.update(task, description=stage, completed=done, total=total, count=count)

        yield update
AllowLargeOpt = Annotated[bool, typer.Option(
    "--allow-large", help="Run a request of more than the point limit (MAX_POINTS); "
                          "the results must still fit in memory.")]


def _range(text: str | None, default: tuple[float, float]) -> tuple[float, float]:
    from shimmylab.models import parse_number

    if text is None:
        return default
    parts = text.split(":")
    if len(parts) != 2:
        raise InputError(f"--range {text}: expected START:STOP")
    a = parse_number(parts[0], what="--range START")
    b = parse_number(parts[1], what="--range STOP")
    if not a < b:
        raise InputError(f"--range {text}: START must be less than STOP")
    return a, b


def _assignments(texts: list[str] | None, option: str) -> dict[str, float]:
    from shimmylab.models import parse_number

    out = {}
    for text in texts or []:
        name, raw = parse_assignment(text, option=option)
        if name in out:
            raise InputError(f"{option} {name}: given twice; give each name once")
        out[name] = parse_number(raw, what=f"{option} {name}")
    return out


def check_plot_path(path: str | None, option: str = "--plot") -> None:
    """Refuse, before any work, a figure file of a type matplotlib is not asked to write."""
    from shimmylab._io import FIGURE_TYPES

    check_suffix(option, path, *FIGURE_TYPES)


def say_written(folder: Any) -> None:
    """Print where a command's outputs are, once they are in place.

    Inside the command's output run (:func:`shimmylab._io.output_run`) the line
    waits until every output is moved into place, so a run whose outputs cannot
    be put there never says "written to".
    """
    from shimmylab._io import after_outputs

    after_outputs(lambda: print(f"\nwritten to {folder}/"), output=None)


def save_figure(fig: Any, path: str) -> None:
    """Save a figure by its extension (png, pdf, svg, ...) and release it."""
    from shimmylab._io import save_figure as write

    write(fig, path)
    if hasattr(fig, "clear"):
        fig.clear()


@contextlib.contextmanager
def flags(mapping: dict[str, str]) -> Iterator[None]:
    """Translate library argument names at the start of an error message into CLI flags.

    The library names its Python parameters (``speed: must be positive``);
    the command line names its options (``--speed: must be positive``).
    """
    try:
        yield
    except InputError as exc:
        text = str(exc)
        for name, flag in mapping.items():
            if text.startswith(name + ":") or text.startswith(name + " "):
                raise InputError(flag + text[len(name):]) from None
        raise


def check_number(option: str, value: float | None, *, minimum: float | None = None,
                 inclusive: bool = False, what: str = "number") -> None:
    """Refuse, naming ``option``, a value that is not finite or not above ``minimum``.

    ``None`` (an option not given) passes. With ``inclusive`` the minimum itself
    is allowed (``>=``); otherwise the value must exceed it.
    """
    import math

    if value is None:
        return
    if not math.isfinite(value):
        raise InputError(f"{option}: must be a finite {what} (got {value})")
    if minimum is not None and (value < minimum if inclusive else value <= minimum):
        bound = "at least" if inclusive else "greater than"
        raise InputError(f"{option}: must be {bound} {minimum:g} (got {value:g})")

