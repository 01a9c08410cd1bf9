"""Commands for the design review in a browser: report (one HTML file), explore (a local app)."""

from __future__ import annotations

import sys
from typing import Annotated

import typer

from shimmylab.cli.common import (
    OptionOpt,
    SetOpt,
    SourceArg,
    TireOpt,
    _gear,
    app,
    check_number,
    flags,
)
from shimmylab.errors import InputError


@app.command("report")
def report_cmd(source: SourceArg = None,
               out: Annotated[str | None, typer.Option(
                   "--out", help="The report, one self-contained HTML file (.html).")] = None,
               required: Annotated[float | None, typer.Option(
                   "--required", help="Required speed [m/s]: the gear must be stable up to "
                                      "it (margin, PASS or FAIL, design answers).",
                   show_default=False)] = None,
               uncertainty: Annotated[str | None, typer.Option(
                   "--uncertainty", help="Uncertainty spec (TOML, as shimmylab uncertainty "
                                         "--spec): P(Vcr < required) and the spread of Vcr.",
                   show_default=False)] = None,
               set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
               points: Annotated[int, typer.Option(
                   "--points", help="Points per study axis (as shimmylab study).")] = 61,
               map_speeds: Annotated[int, typer.Option(
                   "--map-speeds", help="Speeds per stability map (as shimmylab study).")] = 201,
               t_end: Annotated[float, typer.Option(
                   "--t-end", help="Duration of the time histories [s] (as shimmylab "
                                   "simulate).")] = 5.0,
               quiet: Annotated[bool, typer.Option(
                   "--quiet", help="Do not name the stages on stderr.")] = False) -> None:
    """A design-review report: the gear, critical speeds, margin, design answers, studies."""
    import time

    from shimmylab._io import atomic_path, check_suffix
    from shimmylab.report import build_report, render_html, source_arguments

    if not out:
        raise InputError("--out: an output file (.html) is required")
    check_suffix("--out", out, ".html", ".htm")
    check_number("--required", required, minimum=0.0, what="speed")
    check_number("--t-end", t_end, minimum=0.0, what="duration")
    gear = _gear(source, set_, tire, option)
    start = time.perf_counter()

    def stage(name: str) -> None:
        if not quiet:
            print(f"report: {name} ({time.perf_counter() - start:.1f} s)", file=sys.stderr)

    # the report's margin is design.margin(speed=required): its speed is --required
    with flags({"required_speed": "--required", "required": "--required", "speed": "--required",
                "points": "--points", "map_speeds": "--map-speeds", "t_end": "--t-end"}):
        result = build_report(gear, required=required, uncertainty=uncertainty, points=points,
                              map_speeds=map_speeds, t_end=t_end,
                              source_args=source_arguments(gear), progress=stage)
    # the header's command is the report's own settings (every option that changes it)
    html = render_html(result, invocation=result.invocation(out))
    with atomic_path(out) as tmp:
        tmp.write_text(html, encoding="utf-8")
    crit = result.critical.critical_speed_m_s
    line = f"{out}: critical shimmy speed " + (f"{crit:.4f} m/s" if crit is not None else "none")
    if result.margin is not None:
        line += (f"; margin {result.margin.margin:.3f} against {required:g} m/s: "
                 f"{'PASS' if result.margin.passes else 'FAIL'}")
    print(line + f" ({len(result.figures)} figures, {result.elapsed_s:.1f} s)")


@app.command("explore")
def explore_cmd(source: SourceArg = None,
                host: Annotated[str, typer.Option(
                    "--host", help="Address to listen on. Default 127.0.0.1 (this machine "
                                   "only); any other address lets other machines in.")
                ] = "127.0.0.1",
                port: Annotated[int, typer.Option(
                    "--port", help="Port (0: any free port).")] = 5006,
                set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
                show: Annotated[bool, typer.Option(
                    "--show", help="Open the page in the default browser.")] = False,
                quit_after: Annotated[float | None, typer.Option(
                    "--quit-after", help="Stop the server by itself after this time [s].",
                    show_default=False)] = None) -> None:
    """A live explorer in the browser: sliders for every parameter, V-g-f, critical speeds, map.

    Needs the optional extra: pip install 'shimmylab[explorer]'.
    """
    from shimmylab.explorer import check_host, explorer_available, serve

    if not explorer_available():
        raise InputError("explore: needs the explorer extra (pip install 'shimmylab[explorer]':"
                         " bokeh)")
    if not 0 <= port <= 65535:
        raise InputError(f"--port: must be 0 to 65535 (got {port})")
    check_number("--quit-after", quit_after, minimum=0.0, what="duration")
    loud = check_host(host)
    gear = _gear(source, set_, tire, option)  # bad input refused before the server starts

    def announce(text: str) -> None:
        # the warning once the server listens there: a host it cannot listen on is one
        # error line (naming --host), not a warning about listening followed by the error
        if loud:
            print(loud, file=sys.stderr, flush=True)
        print(text, flush=True)

    serve(gear, host=host, port=port, show=show, quit_after=quit_after, announce=announce)
