"""Commands over many gears: sweep, map, study, design."""

from __future__ import annotations

import json
import sys
from typing import Annotated, Any

import numpy as np
import typer

from shimmylab._io import check_suffix
from shimmylab.cli.common import (
    HELP_MARKUP,
    AllowLargeOpt,
    ChunkOpt,
    JsonOpt,
    OptionOpt,
    QuietOpt,
    SchedulerOpt,
    SetOpt,
    SourceArg,
    TireOpt,
    VmaxOpt,
    VminOpt,
    WorkersOpt,
    _gear,
    _range,
    app,
    check_number,
    check_plot_path,
    flags,
    options_phrase,
    progress_bar,
    save_figure,
    say_written,
)
from shimmylab.errors import InputError
from shimmylab.models import Gear

#: typer's default of a required option (``...``), typed so that a float parameter takes it
REQUIRED: Any = ...


@app.command("sweep")
def sweep_cmd(source: SourceArg = None,
              grid: Annotated[list[str] | None, typer.Option(
                  "--grid", help="NAME=START:STOP:COUNT, START and STOP in the parameter's SI "
                                 "unit (NAME=log:START:STOP:COUNT: geometric spacing); "
                                 "repeatable (Cartesian product).")] = None,
              out: Annotated[str | None, typer.Option(
                  "--out", help="Output file: .nc (netCDF) or .csv.")] = None,
              set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
              vmin: VminOpt = None, vmax: VmaxOpt = None,
              chunk: ChunkOpt = 20000, scheduler: SchedulerOpt = None,
              workers: WorkersOpt = None, quiet: QuietOpt = False,
              allow_large: AllowLargeOpt = False) -> None:
    """Critical speed and frequency at every point of a parameter grid."""
    from shimmylab.studies.sweeps import (
        check_output_path,
        executor,
        finish_chunks,
        parse_grid,
        sweep,
        write_dataset,
    )

    if not grid:
        raise InputError("--grid: at least one NAME=START:STOP:COUNT is required")
    if not out:
        raise InputError("--out: an output file (.nc or .csv) is required")
    check_output_path(out)
    gear = _gear(source, set_, tire, option, grid=grid)
    axes = [parse_grid(g, gear.model.Parameters.names()) for g in grid]
    _check_not_set(gear, axes)
    _note_unused_axes(gear, axes)
    with progress_bar(quiet) as progress, executor(scheduler=scheduler, workers=workers) \
            as runner:
        ds = sweep(gear, axes, vmin=vmin, vmax=vmax, chunk=chunk, out=out, runner=runner,
                   progress=progress, allow_large=allow_large)
    write_dataset(ds, out)
    finish_chunks(out)
    crit = ds.critical_speed.values.reshape(-1)
    found = np.isfinite(crit)
    unresolved = ds.unresolved.values.reshape(-1)
    msg = f"{out}: {crit.size} grid points"
    if found.any():
        msg += f"; critical speed {np.nanmin(crit):.4g} to {np.nanmax(crit):.4g} m/s"
    if not (found | unresolved).all():
        msg += f"; {int((~found & ~unresolved).sum())} without a destabilizing crossing"
    print(msg)
    _warn_unresolved(ds, out, "the crossings")
    _print_rules(gear)


def _warn_unresolved(ds: Any, out: str, what: str) -> None:
    """One line on stderr: how many points are unresolved (conditioning), and where."""
    from shimmylab.studies.sweeps import unresolved_note

    note = unresolved_note(ds)
    if note:
        print(f"warning: {note}: {what} cannot be resolved in double precision there "
              f"(conditioning); NaN in {out} (variable 'unresolved'), never a result",
              file=sys.stderr)


def _check_distinct(outputs: dict[str, str | None]) -> None:
    """Refuse two output options naming one file (the second would overwrite the first)."""
    import os

    seen: dict[str, str] = {}
    for flag, path in outputs.items():
        if path:
            key = os.path.normcase(os.path.realpath(path))
            if key in seen:
                raise InputError(f"{flag} {path}: the same file as {seen[key]}; give each "
                                 "output its own file")
            seen[key] = flag


def _check_map_speeds(speed: float | None, grid: list[str] | None) -> None:
    """A map's speeds (--speed, or a V axis) within the engine's MAX_SPEED."""
    from shimmylab.linear.stability import MAX_SPEED

    if speed is not None and speed > MAX_SPEED:
        raise InputError(f"--speed: {speed:g} m/s is beyond the {MAX_SPEED:g} m/s the engine "
                         "resolves (MAX_SPEED)")
    for text in grid or []:
        name, _, spec = text.partition("=")
        ends = spec.split(":")[-3:-1] if name.strip() == "V" else []
        for end in ends:
            try:
                value = float(end)
            except ValueError:
                continue  # parse_grid names it
            if value > MAX_SPEED:
                raise InputError(f"--grid {text}: {value:g} m/s is beyond the {MAX_SPEED:g} "
                                 "m/s the engine resolves (MAX_SPEED)")


def _print_rules(gear: Gear) -> None:
    """One line per model rule in force (how parameters follow the ones changed)."""
    for text in gear.rules().values():
        print(f"rule: {text}")


def _axes_from_grid(gear: Gear, grid: list[str] | None):
    from shimmylab.studies.maps import SPEED
    from shimmylab.studies.sweeps import parse_grid

    names = [SPEED, *gear.model.Parameters.names()]
    axes = [parse_grid(g, names) for g in grid or []]
    _check_not_set(gear, axes)
    _note_unused_axes(gear, [a for a in axes if a.name != SPEED])
    return axes


def _note_unused_axes(gear: Gear, axes) -> None:
    """A note (stderr) for an axis the gear's equations do not use: its results are flat.

    Not for a grid the gear refuses: the command's own check says what is wrong, alone.
    """
    from shimmylab.studies.sweeps import check_grid_values

    if not axes:
        return
    try:
        check_grid_values(gear, axes)
    except InputError:
        return
    used = gear.model.used_parameters(gear.values(), gear.options)
    for name in (a.name for a in axes):
        if name not in used:
            print(f"note: --grid {name}: not used by the equations of model {gear.model.name} "
                  f"with {options_phrase(gear)}; nothing changes along this axis",
                  file=sys.stderr)


def _check_not_set(gear: Gear, axes) -> None:
    """Refuse a grid axis that --set also gives (the grid would silently win)."""
    for a in axes:
        if a.name in gear.overrides:
            raise InputError(f"--grid {a.name}: {a.name} is also given by --set "
                             f"({a.name}={gear.overrides[a.name]:g}); give it once")


@app.command("map")
def map_cmd(source: SourceArg = None,
            grid: Annotated[list[str] | None, typer.Option(
                "--grid", help="V=START:STOP:COUNT (speed [m/s]) or NAME=START:STOP:COUNT "
                               "(a parameter, in its SI unit; log:START:STOP:COUNT for "
                               "geometric spacing); two of them.")] = None,
            out: Annotated[str | None, typer.Option(
                "--out", help="Output file: .nc (netCDF) or .csv.")] = None,
            speed: Annotated[float | None, typer.Option(
                "--speed", help="Fixed speed [m/s] for a map of two parameters.")] = None,
            boundary: Annotated[str | None, typer.Option(
                "--boundary", help="Also write the continued stability boundary curves "
                                   "(.csv, one row per point).")] = None,
            plot: Annotated[str | None, typer.Option(
                "--plot", help="Figure of the map with its boundary; the extension picks the "
                               "format (.png, .pdf, .svg, ...).")] = None,
            set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
            chunk: ChunkOpt = 25000, scheduler: SchedulerOpt = None,
            workers: WorkersOpt = None, quiet: QuietOpt = False,
            allow_large: AllowLargeOpt = False) -> None:
    """Stability map: least stable mode over two axes, and the boundary curves."""
    import warnings

    from shimmylab.api import Span, stability_map_of
    from shimmylab.studies.boundary import BoundaryWarning
    from shimmylab.studies.sweeps import check_output_path

    if not out:
        raise InputError("--out: an output file (.nc or .csv) is required")
    check_output_path(out)
    check_suffix("--boundary", boundary, ".csv")
    check_plot_path(plot)
    _check_distinct({"--out": out, "--boundary": boundary})
    if chunk < 1:
        raise InputError(f"--chunk-size: must be at least 1 (got {chunk})")
    check_number("--speed", speed, minimum=0.0, inclusive=True, what="speed")
    _check_distinct_grid(grid, "a map")
    _check_map_speeds(speed, grid)
    gear = _gear(source, set_, tire, option, grid=grid)
    axes = _axes_from_grid(gear, grid)
    if len(axes) != 2:
        raise InputError(f"--grid: a map needs exactly two axes (got {len(axes)})")
    logged = [a.name for a in axes if a.log]
    if boundary and logged:  # refused before the map is computed
        raise InputError(f"--boundary: the boundary curves are traced on linear axes; "
                         f"--grid {logged[0]}=log:... is not supported (the map's shading "
                         "shows the boundary; give a linear range to trace it)")
    # the same axes, as the API takes them (typed Any: they are keyword arguments)
    spans: dict[str, Any] = {a.name: Span(a.start, a.stop, a.count, a.log) for a in axes}
    with progress_bar(quiet) as progress, warnings.catch_warnings():
        # a curve that may be missing: one `warning:` line each, below (HopfCurves.missing)
        warnings.simplefilter("ignore", BoundaryWarning)
        # the map (written to --out) and, for --boundary or --plot, its Hopf curves
        result = stability_map_of(gear, speed=speed, boundary=bool(boundary or plot),
                                  chunk=chunk, workers=workers, scheduler=scheduler, out=out,
                                  allow_large=allow_large, progress=progress,
                                  **spans)
        if plot and logged:
            print(f"note: no boundary curves drawn on the log axis {logged[0]} (they are "
                  "traced on linear axes); the shading shows the boundary", file=sys.stderr)
    ds, curves = result.dataset, result.curves
    if boundary:
        _write_curves(curves, [(a.name, _axis_unit(gear, a.name)) for a in axes], boundary)
    if plot:
        save_figure(result.plot(), plot)
    resolved = ~ds.unresolved.values
    unstable = float(np.mean(ds.growth_rate.values[resolved] > 0))  # never all unresolved
    msg = f"{out}: {ds.growth_rate.size} points, {100 * unstable:.1f} % unstable"
    if not resolved.all():
        msg += f" (of the {int(resolved.sum())} resolved)"
    if boundary or (plot and not logged):
        msg += f"; {len(curves)} boundary curve(s)"
    print(msg)
    for line in result.boundary.missing if result.boundary is not None else []:
        print(f"warning: {line}", file=sys.stderr)
    _warn_unresolved(ds, out, "the least stable mode")
    _print_rules(gear)


def _axis_unit(gear: Gear, name: str) -> str:
    """Unit of a map axis: m/s for the speed V, else the parameter's."""
    return "m/s" if name == "V" else gear.model.Parameters.unit(name)


def _write_curves(curves, axes: list[tuple[str, str]], path: str) -> None:
    """The boundary curves as CSV, one row per point: ``curve [-], ..., V [m/s], ...``.

    ``axes``: (name, unit) of the x and y axes. ``mode [-]`` is the point's own
    (``BoundaryCurve.modes``: the rule of ``shimmylab critical``). With ``l1`` along a
    curve, its ``l1 [state-scaled]`` (only its sign is comparable: ``boundary.L1_NOTE``)
    and ``criticality [-]`` at each point (NaN and ``-`` where not computed), and
    ``inside_unstable [-]``: another mode already unstable there.
    """
    from shimmylab._io import write_table
    from shimmylab.studies.boundary import L1_UNIT

    (xname, xunit), (yname, yunit) = axes

    def rows():
        for i, c in enumerate(curves):
            inside = (np.zeros(len(c.x), bool) if c.others_unstable is None
                      else np.asarray(c.others_unstable, bool))
            for k, (x, y, f, crit, mode) in enumerate(zip(c.x, c.y, c.frequency,
                                                          c.criticality, c.point_modes,
                                                          strict=True)):
                yield (i, c.kind, mode or "-", bool(c.closed), float(x), float(y), float(f),
                       float("nan") if c.l1 is None else float(c.l1[k]), crit or "-",
                       bool(inside[k]))

    write_table(path, [("curve", "-"), ("kind", "-"), ("mode", "-"), ("closed", "-"),
                       (xname, xunit), (yname, yunit), ("frequency", "Hz"), ("l1", L1_UNIT),
                       ("criticality", "-"), ("inside_unstable", "-")], rows())


def _check_distinct_grid(grid: list[str] | None, what: str) -> None:
    """Refuse a --grid axis given twice (the API takes the axes by name: one would be lost)."""
    names = [g.partition("=")[0].strip() for g in grid or []]
    for name in names:
        if name and names.count(name) > 1:
            raise InputError(f"--grid {name}: given twice; {what} needs two different axes")


def _plane_axes(gear: Gear, grid: list[str] | None):
    """The two axes of a plane: ``--grid NAME=START:STOP`` (a COUNT, if given, is not used)."""
    _check_distinct_grid(grid, "a plane")
    texts = []
    for text in grid or []:
        name, sep, spec = text.partition("=")
        parts = spec.split(":")
        if not sep or not name.strip() or len(parts) not in (2, 3) or parts[0] == "log":
            raise InputError(f"--grid {text}: expected NAME=START:STOP (a plane's ranges)")
        if len(parts) == 3:  # said, not dropped in silence
            print(f"note: --grid {text}: the COUNT is not used (the curves are continued, "
                  "not sampled; --lines sets the seed lines)", file=sys.stderr)
        texts.append(f"{text}:2" if len(parts) == 2 else text)
    try:
        axes = _axes_from_grid(gear, texts)
    except InputError as exc:  # the message shows the --grid the user typed, not with :2
        message = str(exc)
        for text, typed in zip(texts, grid or [], strict=True):
            if text != typed:
                message = message.replace(f"{text}:", f"{typed}:", 1)
        raise InputError(message) from None
    if len(axes) != 2:
        raise InputError(f"--grid: a plane needs exactly two axes (got {len(axes)})")
    for a in axes:
        if a.start == a.stop:
            raise InputError(f"--grid {a.name}: START and STOP are equal ({a.start:g})")
    return axes


@app.command("boundary")
def boundary_cmd(source: SourceArg = None,
                 grid: Annotated[list[str] | None, typer.Option(
                     "--grid", help="V=START:STOP (speed [m/s]) or NAME=START:STOP (a "
                                    "parameter, in its SI unit); two of them: the plane.")] = None,
                 speed: Annotated[float | None, typer.Option(
                     "--speed", help="Fixed speed [m/s] for a plane of two parameters.")] = None,
                 lines: Annotated[int, typer.Option(
                     "--lines", help="Parameter lines whose exact crossings start the "
                                     "curves.")] = 25,
                 out: Annotated[str | None, typer.Option(
                     "--out", help="The curves (.csv, one row per point, with l1 and "
                                   "criticality).")] = None,
                 points: Annotated[str | None, typer.Option(
                     "--points", help="The codimension-two points (.csv).")] = None,
                 plot: Annotated[str | None, typer.Option(
                     "--plot", help="Figure of the curves, subcritical parts and HH/GH points; "
                                    "the extension picks the format.")] = None,
                 no_lyapunov: Annotated[bool, typer.Option(
                     "--no-lyapunov", help="Skip l1 along the curves (and the GH points).")]
                 = False,
                 set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
                 json_: JsonOpt = False) -> None:
    """Hopf curves in a plane without a map: criticality along them, HH/GH/ZH points."""
    import warnings

    from shimmylab.studies.boundary import BoundaryWarning, hopf_curves

    check_suffix("--out", out, ".csv")
    check_suffix("--points", points, ".csv")
    check_plot_path(plot)
    _check_distinct({"--out": out, "--points": points})
    check_number("--speed", speed, minimum=0.0, inclusive=True, what="speed")
    if lines < 2:
        raise InputError(f"--lines: must be at least 2 (got {lines})")
    _check_map_speeds(speed, grid)
    gear = _gear(source, set_, tire, option, grid=grid)
    axes = _plane_axes(gear, grid)
    if speed is None and "V" not in (axes[0].name, axes[1].name):
        raise InputError("--speed: a plane of two parameters needs a fixed speed")
    with warnings.catch_warnings():  # said in `warning:` lines, below
        warnings.simplefilter("ignore", BoundaryWarning)
        result = hopf_curves(gear, axes[0], axes[1], speed=speed, lines=lines,
                             lyapunov=not no_lyapunov)
    for line in result.missing:
        print(f"warning: {line}", file=sys.stderr)
    if result.unresolved_lines:
        bad = result.unresolved_lines
        name = next(a.name for a in axes if a.name != "V")
        print(f"warning: {len(bad)} of {lines} seed lines ({name} from {min(bad):g} to "
              f"{max(bad):g}) cannot be resolved in double precision (conditioning): no curve "
              "starts there, and a curve may be missing", file=sys.stderr)
    if out:
        _write_hopf_curves(result, out)
    if points:
        _write_codim_two(result, points)
    if plot:
        save_figure(result.plot(), plot)  # HopfCurves names its gear
    if json_:
        from shimmylab.results import jsonable  # NaN (l1 not defined) -> null: valid JSON

        print(json.dumps(jsonable(result.to_dict()), allow_nan=False))
        return
    xu, yu = result.xunit, result.yunit
    print(f"{gear.source}: {len(result.curves)} curve(s) in {axes[0].name} {axes[0].start:g}-"
          f"{axes[0].stop:g} {xu} x {axes[1].name} {axes[1].start:g}-{axes[1].stop:g} {yu}")
    for i, c in enumerate(result.curves):
        sub, hyst = c.subcritical, c.hysteresis
        inside = "" if c.others_unstable is None or not np.any(c.others_unstable) else (
            f"; {int(np.sum(c.others_unstable))} points inside the unstable region "
            "(another mode already unstable)")
        crit = ("criticality not computed" if c.l1 is None else
                f"subcritical on {int(sub.sum())} of {len(sub)} points, {int(hyst.sum())} of "
                "them on the stability boundary (hysteresis)" if sub.any()
                else "supercritical everywhere") + inside
        print(f"curve {i}: {c.kind}, {c.mode or '-'}, {'closed, ' if c.closed else ''}"
              f"{len(c.x)} points, {axes[0].name} {c.x.min():.6g}-{c.x.max():.6g} {xu}, "
              f"{axes[1].name} {c.y.min():.6g}-{c.y.max():.6g} {yu}, "
              f"{c.frequency.min():.4g}-{c.frequency.max():.4g} Hz; {crit}")
    names = {"HH": "Hopf-Hopf", "GH": "generalised Hopf (Bautin)", "ZH": "zero-Hopf"}
    if not result.points:
        print("no codimension-two points on the curves")
    for p in result.points:
        freq = " and ".join(f"{f:.6g} Hz" for f in p.frequency_hz)
        print(f"{p.kind} ({names.get(p.kind, p.kind)}): {axes[0].name} = {p.x:.10g} {xu}, "
              f"{axes[1].name} = {p.y:.10g} {yu}, {freq}; on curve(s) "
              f"{', '.join(map(str, p.curves))}")
    _print_rules(gear)


def _write_hopf_curves(result, path: str) -> None:
    """The curves of :func:`hopf_curves` as CSV (:func:`_write_curves`)."""
    _write_curves(result.curves, [(result.xname, result.xunit), (result.yname, result.yunit)],
                  path)


def _write_codim_two(result, path: str) -> None:
    """The codimension-two points as CSV: kind, where, frequencies, curves, l1, residual."""
    from shimmylab._io import write_table
    from shimmylab.studies.boundary import L1_UNIT

    write_table(path, [("kind", "-"), (result.xname, result.xunit),
                       (result.yname, result.yunit), ("frequency", "Hz"), ("frequency2", "Hz"),
                       ("curves", "-"), ("l1", L1_UNIT), ("residual", "1/s")],
                ((p.kind, p.x, p.y, p.frequency_hz[0],
                  p.frequency_hz[1] if len(p.frequency_hz) > 1 else float("nan"),
                  " ".join(map(str, p.curves)), p.l1, p.residual) for p in result.points))

#: columns of a study's summary.csv: field of StudyRow -> (column, unit); "axis unit" is
#: the row's own unit (the column ``unit``)
SUMMARY_COLUMNS = {
    "parameter": ("parameter", "-"), "label": ("label", "-"), "unit": ("unit", "-"),
    "nominal": ("nominal", "axis unit"), "critical_speed_m_s": ("critical_speed", "m/s"),
    "dVcr_dp": ("dVcr_dp", "m/s per axis unit"), "elasticity": ("elasticity", "-"),
    "direction": ("direction", "-"), "effect": ("effect", "-"),
    "range_start": ("range_start", "axis unit"), "range_stop": ("range_stop", "axis unit"),
    "critical_speed_min_m_s": ("critical_speed_min", "m/s"),
    "critical_speed_max_m_s": ("critical_speed_max", "m/s"),
    "no_crossing": ("no_crossing", "-"), "note": ("note", "-"),
    "critical_speed_min_at": ("critical_speed_min_at", "axis unit"),
    "critical_speed_max_at": ("critical_speed_max_at", "axis unit"),
}


def _write_summary(rows: list, path) -> None:
    """A study's summary table as CSV with ``NAME [UNIT]`` headers (:data:`SUMMARY_COLUMNS`)."""
    from shimmylab._io import write_table

    dicts = [r.to_dict() for r in rows]
    keys = list(dicts[0]) if dicts else list(SUMMARY_COLUMNS)
    write_table(path, [SUMMARY_COLUMNS.get(k, (k, "-")) for k in keys],
                ([d[k] for k in keys] for d in dicts))


@app.command("study")
def study_cmd(source: SourceArg = None,
              out: Annotated[str | None, typer.Option(
                  "--out", help="Output folder (netCDF, CSV, figures, summary).")] = None,
              set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
              vmin: VminOpt = None, vmax: VmaxOpt = None,
              points: Annotated[int, typer.Option(
                  "--points", help="Points per axis (61 puts Table 1 on the grid).")] = 61,
              map_speeds: Annotated[int, typer.Option(
                  "--map-speeds", help="Speeds per stability map (from --vmin to --vmax).")
              ] = 201,
              no_maps: Annotated[bool, typer.Option("--no-maps", help="Skip the maps.")] = False,
              scheduler: SchedulerOpt = None, workers: WorkersOpt = None,
              quiet: QuietOpt = False, allow_large: AllowLargeOpt = False) -> None:
    """The paper's parameter study in one command: figures, maps, summary table."""
    from pathlib import Path

    from shimmylab._io import atomic_folder, atomic_path
    from shimmylab.plots.studies import map_figure, study_figure
    from shimmylab.studies.oneparam import run_study
    from shimmylab.studies.sweeps import executor, write_dataset

    if not out:
        raise InputError("--out: an output folder is required")
    from shimmylab._io import check_writable
    from shimmylab.studies.oneparam import check_study_grid

    folder = Path(out)
    check_writable("--out", out, folder=True)
    # the library's rule for the grid sizes (run_study's), before the gear is loaded
    grid_flags = {"points/map_speeds": "--points/--map-speeds", "points": "--points",
                  "map_speeds": "--map-speeds"}
    with flags(grid_flags):
        check_study_grid(points, map_speeds, maps=not no_maps, allow_large=allow_large)
    gear = _gear(source, set_, tire, option)
    with progress_bar(quiet) as progress:
        with flags(grid_flags), executor(scheduler=scheduler, workers=workers) as runner:
            result = run_study(gear, vmin=vmin, vmax=vmax, points=points, maps=not no_maps,
                               map_speeds=map_speeds, runner=runner, progress=progress,
                               allow_large=allow_large)
        # every file into a staging folder first, moved into --out only when all are
        # complete: a full disk leaves no part-written study
        with atomic_folder(folder) as stage:
            figures = len(result.studies) + len(result.maps)
            for i, (axis, ds) in enumerate(zip(result.axes, result.studies, strict=True)):
                if progress is not None:
                    progress("writing files and figures", i, figures)
                write_dataset(ds, str(stage / f"study-{axis.name}.nc"))
                save_figure(study_figure(ds, axis), str(stage / f"study-{axis.name}.png"))
            for i, (axis, ds, traced) in enumerate(result.maps, len(result.studies)):
                if progress is not None:
                    progress("writing files and figures", i, figures)
                write_dataset(ds, str(stage / f"map-V-{axis.name}.nc"))
                _write_curves(traced.curves, [("V", "m/s"), (axis.name, axis.unit)],
                              str(stage / f"map-V-{axis.name}.csv"))
                # the HH/GH/ZH points marked as map --plot marks them
                save_figure(map_figure(ds, traced.curves, "V", axis.name,
                                       title=f"{gear.source}: least stable mode over speed "
                                       f"and {axis.label}", points=traced.points),
                            str(stage / f"map-V-{axis.name}.png"))
            _write_summary(result.summary.rows, stage / "summary.csv")
            markdown = result.summary.to_markdown()
            with atomic_path(stage / "summary.md") as tmp:
                tmp.write_text(markdown)
    print(markdown, end="")
    say_written(folder)


design_app = typer.Typer(no_args_is_help=True, rich_markup_mode=HELP_MARKUP,
                         help="Design charts: margins, damper, strut.")
app.add_typer(design_app, name="design")
SpeedReq = Annotated[float, typer.Option(
    "--speed", help="Highest taxi or landing speed [m/s].")]
MarginOpt = Annotated[float, typer.Option(
    "--margin", help="Required ratio of critical speed to --speed [-] (>= 1).")]
#: the old name of design margin's --margin, still accepted (not shown in --help)
RequiredAlias = Annotated[float | None, typer.Option("--required", hidden=True)]


@design_app.command("margin")
def design_margin(source: SourceArg = None, speed: SpeedReq = REQUIRED,
                  required: MarginOpt = 1.0, required_old: RequiredAlias = None,
                  set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
                  vmin: VminOpt = None, json_: JsonOpt = False,
                  plot: DesignPlotOpt = None) -> None:
    """Margin of a design: critical speed over the highest operating speed."""
    from shimmylab.studies.design import margin

    if required_old is not None:
        required = required_old
    check_plot_path(plot)
    # the option the user gave for the margin
    _check_design(speed, required, vmin, name="required", limit=False,
                  margin_flag="--required" if required_old is not None else "--margin")
    gear = _gear(source, set_, tire, option)
    r = margin(gear, speed=speed, required=required, vmin=vmin)
    if plot:
        from shimmylab.plots.studies import margin_figure

        save_figure(margin_figure(gear, r), plot)
    if json_:
        print(json.dumps({"model": gear.model.name, "source": gear.source,
                          "options": gear.options, **r.to_dict()}, indent=2))
        return
    crit = ("none up to " + format(r.search_to_m_s, "g") + " m/s"
            if r.critical_speed_m_s is None else
            f"{r.critical_speed_m_s:.3f} m/s at {r.critical_frequency_hz:.3f} Hz")
    print(f"{gear.title or gear.source}: critical shimmy speed {crit}")
    if not r.stable_at_vmin:
        print("unstable already at the lowest speed: margin 0")
    # no crossing up to the search limit: the margin is a lower bound, not infinite
    shown = (f"{r.margin:.3f} (critical speed / {speed:g} m/s)" if np.isfinite(r.margin)
             else f"> {r.search_to_m_s / speed:.3f} (critical speed / {speed:g} m/s; no "
                  f"crossing up to {r.search_to_m_s:g} m/s, where the search ends)")
    print(f"margin {shown}, required {required:g}: {'PASS' if r.passes else 'FAIL'}")
    _print_rules(gear)


def _limit_report(gear: Gear, r, json_: bool) -> None:
    if json_:
        print(json.dumps({"model": gear.model.name, "source": gear.source,
                          "options": gear.options, **r.to_dict()}, indent=2))
        return
    print(f"{gear.title or gear.source}: {r.kind} {r.parameter} for stability up to "
          f"{r.target_m_s:g} m/s")
    if r.value is None:
        print(f"no value of {r.parameter} in {r.range[0]:g} to {r.range[1]:g} {r.unit} passes")
        return
    if r.at_range_end:  # a bound: the gear still passes at the end of the scan
        print(f"{r.parameter} {r.relation} {r.value:.6g} {r.unit}: the end of the scanned range, "
              f"where the gear still passes (widen --range to find the {r.kind})")
    else:
        print(f"{r.parameter} = {r.value:.6g} {r.unit}"
              + (f" (critical speed there {r.critical_speed_at_value_m_s:.3f} m/s)"
                 if r.critical_speed_at_value_m_s is not None else ""))
    spans = ", ".join(f"{a:.6g} to {b:.6g}" for a, b in r.passing_intervals)
    print(f"passing values in the scanned range: {spans} {r.unit}")
    if r.note:
        print(f"note: {r.note}")
    _print_rules(gear)


def _check_design(speed: float, margin_: float, vmin: float | None, *, name: str = "margin_",
                  limit: bool = True, margin_flag: str = "--margin") -> None:
    """--speed, --margin and --vmin of a design question, checked before any work: the
    library's check (:func:`shimmylab.studies.design.check_design`), naming the flags."""
    from shimmylab.studies.design import check_design

    with flags({"speed": "--speed", name: margin_flag, "vmin": "--vmin"}):
        check_design(speed, margin_, vmin, name=name, limit=limit)


RangeOpt = Annotated[str | None, typer.Option(
    "--range", help="Scanned range START:STOP, in the parameter's unit (damper: 0 to 5 x "
                    "nominal; strut: Lg/4 to 4 Lg [m]).", show_default=False)]
DesignPlotOpt = Annotated[str | None, typer.Option(
    "--plot", help="Figure of the answer (png, pdf, svg, ...).")]


@design_app.command("damper")
def design_damper(source: SourceArg = None, speed: SpeedReq = REQUIRED, margin_: MarginOpt = 1.0,
                  param: Annotated[str | None, typer.Option(
                      "--param", help="The damping coefficient to size, one the model "
                                      "declares, in its unit (default: the model's first: Csh "
                                      "[N m s/rad] for xiao2025).", show_default=False)] = None,
                  range_: RangeOpt = None, set_: SetOpt = None, tire: TireOpt = None,
                  option: OptionOpt = None, vmin: VminOpt = None,
                  json_: JsonOpt = False, plot: DesignPlotOpt = None,
                  quiet: QuietOpt = False) -> None:
    """Smallest damper damping that keeps the gear stable up to margin x speed."""
    from shimmylab.studies.design import minimum_damper

    _check_design(speed, margin_, vmin)
    check_plot_path(plot)
    gear = _gear(source, set_, tire, option)
    given = _range(range_, (0.0, 1.0)) if range_ is not None else None
    with flags({"param": "--param", "range_": "--range" + (f" {range_}" if range_ else "")}), \
            progress_bar(quiet) as progress:
        r = minimum_damper(gear, speed=speed, margin_=margin_, param=param, range_=given,
                           vmin=vmin, progress=progress)
    if plot:
        save_figure(r.plot(), plot)
    _limit_report(gear, r, json_)


@design_app.command("strut")
def design_strut(source: SourceArg = None, speed: SpeedReq = REQUIRED, margin_: MarginOpt = 1.0,
                 range_: RangeOpt = None, set_: SetOpt = None, tire: TireOpt = None,
                 option: OptionOpt = None, vmin: VminOpt = None,
                 json_: JsonOpt = False, plot: DesignPlotOpt = None,
                 quiet: QuietOpt = False) -> None:
    """Tallest strut (for the given section) that keeps the gear stable up to margin x speed."""
    from shimmylab.studies.design import maximum_strut

    _check_design(speed, margin_, vmin)
    check_plot_path(plot)
    gear = _gear(source, set_, tire, option)
    given = _range(range_, (1.0, 2.0)) if range_ is not None else None
    with flags({"range_": "--range" + (f" {range_}" if range_ else "")}), \
            progress_bar(quiet) as progress:
        r = maximum_strut(gear, speed=speed, margin_=margin_, range_=given, vmin=vmin,
                          progress=progress)
    if plot:
        save_figure(r.plot(), plot)
    _limit_report(gear, r, json_)
