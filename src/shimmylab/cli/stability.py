"""Commands on one gear's linear stability: analyze, critical, eig, formula, params."""

from __future__ import annotations

import json
import sys
from typing import Annotated, Any, cast

import numpy as np
import typer
from rich import box
from rich.table import Table

from shimmylab.cli.common import (
    JsonOpt,
    OptionOpt,
    SetOpt,
    SourceArg,
    TireOpt,
    VmaxOpt,
    VminOpt,
    _console,
    _equilibrium,
    _gear,
    _options,
    _summary,
    app,
    check_plot_path,
    params_app,
    save_figure,
)
from shimmylab.errors import InputError

#: typer's default of a required option (``...``), typed so that a float parameter takes it
REQUIRED: Any = ...


@app.command()
def analyze(source: SourceArg = None, set_: SetOpt = None, tire: TireOpt = None,
            option: OptionOpt = None,
            vmin: VminOpt = None, vmax: VmaxOpt = None,
            plot: Annotated[str | None, typer.Option(
                "--plot", help="Figure of eigenvalues against speed; the extension picks the "
                               "format (.png, .pdf, .svg, ...). Default: "
                               "shimmylab-analyze.png.")
            ] = None,
            no_plot: Annotated[bool, typer.Option("--no-plot", help="Skip the figure.")] = False,
            ) -> None:
    """The main job: critical shimmy speeds and frequencies, with a figure."""
    from shimmylab.linear.stability import critical_speeds
    from shimmylab.plots.stability import vgf_figure

    if no_plot and plot is not None:
        raise InputError(f"--no-plot: contradicts --plot {plot}; give one of them")
    plot = plot or "shimmylab-analyze.png"
    gear = _gear(source, set_, tire, option)
    if not no_plot:
        check_plot_path(plot)
    result = critical_speeds(gear, vmin=vmin, vmax=vmax)
    console = _console()
    _summary(console, gear, result)
    if not no_plot:
        save_figure(vgf_figure(gear, result), plot)
        console.print(f"figure: {plot}")


@app.command()
def critical(source: SourceArg = None, set_: SetOpt = None, tire: TireOpt = None,
             option: OptionOpt = None,
             vmin: VminOpt = None, vmax: VmaxOpt = None, json_: JsonOpt = False,
             method: Annotated[str, typer.Option(
                 "--method",
                 help="bialternate (default), hurwitz, general or routh.")] = "bialternate",
             ) -> None:
    """Every stability-boundary crossing in (vmin, vmax], found exactly."""
    from shimmylab.linear.stability import critical_speeds

    gear = _gear(source, set_, tire, option)
    # the library refuses an unknown method first (shown as --method)
    result = critical_speeds(gear, vmin=vmin, vmax=vmax, method=cast(Any, method))
    if json_:
        print(result.to_json())
    else:
        _summary(_console(), gear, result)


@app.command()
def eig(source: SourceArg = None,
        speed: Annotated[float, typer.Option("--speed", help="Forward speed [m/s].")] = REQUIRED,
        set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
        json_: JsonOpt = False,
        modes_: Annotated[bool, typer.Option(
            "--modes", help="Also print each mode's shape: every displacement state relative "
                            "to the dominant one, and its share of the mode's energy.")] = False
        ) -> None:
    """Eigenvalues at one speed, with frequency, damping ratio and what each mode is."""
    from shimmylab.linear.stability import eigenvalues

    gear = _gear(source, set_, tire, option)
    result = eigenvalues(gear, speed)
    if json_:
        print(json.dumps({"model": gear.model.name, "source": gear.source, **result.to_dict()},
                         indent=2))
        return
    console = _console()
    verdict = {"stable": "stable", "unstable": "UNSTABLE",
               "marginal": f"marginal (an eigenvalue on the imaginary axis to rounding, "
                           f"|Re| <= {result.axis_tol_1_s:.2g} 1/s)"}[result.verdict]
    console.print(f"{gear.title or gear.source} at V = {speed:g} m/s: {verdict}")
    if line := _equilibrium(gear, result.equilibrium):
        console.print(line)
    table = Table(box=box.MARKDOWN)
    for col in ("mode", "Re [1/s]", "Im [rad/s]", "frequency [Hz]", "damping ratio", "kind"):
        table.add_column(col, justify="left" if col == "kind" else "right")
    for i, (ev, f, z) in enumerate(zip(result.eigenvalues, result.frequency_hz,
                                       result.damping_ratio, strict=True), 1):
        table.add_row(str(i), f"{ev.real:.6g}", f"{ev.imag:.6g}", f"{f:.4f}", f"{z:.4f}",
                      result.labels[i - 1] if result.labels else "-")
    console.print(table)
    if modes_ and result.shapes is not None:
        sh = result.shapes
        for i in range(len(result.eigenvalues)):
            unit = sh.units[sh.states.index(sh.dominant[i])]
            shape = Table(box=box.MARKDOWN, title=f"mode {i + 1}: {sh.labels[i]}, "
                          f"{result.frequency_hz[i]:.4f} Hz, dominant {sh.dominant[i]}",
                          title_justify="left")
            for col in ("state", f"magnitude [unit per {unit}]", "phase [deg]",
                        "energy share"):
                shape.add_column(col, justify="left" if col == "state" else "right")
            for name, u, c, p in zip(sh.states, sh.units, sh.shapes[i], sh.participation[i],
                                     strict=True):
                shape.add_row(f"{name} [{u}]", f"{abs(c):.4g}", f"{np.degrees(np.angle(c)):.1f}",
                              f"{p:.3f}")
            console.print(shape)


@params_app.command("show")
def params_show(source: SourceArg = None, set_: SetOpt = None, tire: TireOpt = None,
                option: OptionOpt = None,
                json_: JsonOpt = False) -> None:
    """Given and derived values with units; assumed, moved and unused values marked.

    Values that a model's rule moved because --set changed others (the strut
    coefficients following Lg and d) are listed apart, with the rule; a value
    the equations do not use under the gear's options is marked.
    """
    gear = _gear(source, set_, tire, option, note_unused=False)
    model, values = gear.model, gear.values()
    derived = model.derived(values)
    checks = model.consistency(values)
    used = model.used_parameters(values, gear.options)
    moved = gear.moved_by_rules()
    rules = gear.rules()

    def entry(k: str, v: float) -> dict[str, Any]:
        return {"value": v, "unit": model.Parameters.unit(k), "assumed": gear.assumed.get(k),
                "set": k in gear.overrides, "used_by_equations": k in used}

    if json_:
        print(json.dumps({
            "model": model.name, "source": gear.source, "options": gear.options,
            "rules": rules,
            "given": {k: entry(k, v) for k, v in values.items() if k not in moved},
            "moved_by_rules": {k: {**entry(k, values[k]), **how} for k, how in moved.items()},
            "derived": {k: {"value": float(v), "unit": u, "formula": how}
                        for k, (v, u, how) in derived.items()},
            "consistency": [{"name": n, "given": float(a), "formula_value": float(b),
                             "formula": how} for n, a, b, how in checks],
        }, indent=2))
        return
    console = _console()
    console.print(f"{gear.title or gear.source}  [model {model.name}, {_options(gear)}]")
    if gear.reference:
        console.print(f"reference: {gear.reference}")
    for text in rules.values():
        console.print(f"rule: {text}")

    def parameter_table(title: str, names: list[str], note_of) -> Table:
        table = Table(title=title, box=box.MARKDOWN, title_justify="left")
        for col in ("name", "value", "unit", "meaning", "note"):
            table.add_column(col, justify="right" if col == "value" else "left")
        for name in names:
            notes = [note_of(name), "" if name in used else "not used by the equations"]
            table.add_row(name, f"{values[name]:.6g}", model.Parameters.unit(name),
                          model.Parameters.description(name), "; ".join(n for n in notes if n))
        return table

    console.print(parameter_table(
        "given", [k for k in values if k not in moved],
        lambda k: "set on command line" if k in gear.overrides else
        f"assumed: {gear.assumed[k]}" if k in gear.assumed else ""))
    if moved:
        console.print(parameter_table("moved by the rules (--set changed what they follow)",
                                      list(moved), lambda k: moved[k]["note"]))
    table = Table(title="derived", box=box.MARKDOWN, title_justify="left")
    for col in ("name", "value", "unit", "from"):
        table.add_column(col, justify="right" if col == "value" else "left")
    for name, (value, unit, how) in derived.items():
        table.add_row(name, f"{float(value):.6g}", unit, how)
    console.print(table)
    if "E" in values:
        replaced = ", ".join(k for k in ("Ks", "Cs", "Ktheta", "Ctheta") if k in derived)
        console.print(f"E and G are given: {replaced} are computed from eqs. (7)-(10); "
                      "the given values of these are not used.")
    if checks:
        table = Table(title="given values against the paper's own formulas", box=box.MARKDOWN,
                      title_justify="left")
        for col in ("name", "given", "formula gives", "ratio", "formula"):
            table.add_column(col, justify="left" if col in ("name", "formula") else "right")
        for name, given, calc, how in checks:
            ratio = given / calc if calc else float("nan")
            table.add_row(name, f"{given:.4g}", f"{calc:.4g}", f"{ratio:.3g}", how)
        console.print(table)


@params_app.command("template")
def params_template(
        model: Annotated[str, typer.Argument(
            help="Model name (see shimmylab models) or package.module:Class.",
            show_default=False)],
        out: Annotated[str | None, typer.Option(
            "--out", help="Write the template to this .toml file instead of stdout.")] = None
        ) -> None:
    """A commented gear file of MODEL: every parameter with unit, meaning, typical value.

    The values are those of the model's preset where one exists; every option
    is listed with its allowed values. Redirect it to a file and edit it:
    shimmylab params template xiao2025 > gear.toml
    """
    from shimmylab._io import atomic_path, check_suffix
    from shimmylab.models.templates import gear_template

    check_suffix("--out", out, ".toml")
    text = gear_template(model)
    if out:
        with atomic_path(out) as tmp:
            tmp.write_text(text)
        print(f"{out}: gear file template of model {model}")
        return
    print(text, end="")


@params_app.command("check")
def params_check(file: Annotated[str, typer.Argument(
        help="Gear file (TOML) to check.", show_default=False)],
        vmin: VminOpt = None, vmax: VmaxOpt = None) -> None:
    """Every problem of a gear file at once, each with its line; exit 2 if any.

    Unknown keys, options and parameters, values that are not numbers or
    are out of range, every missing required parameter, then the rules
    between values, and last values beyond double precision, which critical
    and analyze refuse (one 'error: FILE:LINE: ...' line per problem). The
    precision is checked up to the speeds you will run: give the --vmin/--vmax
    you will give critical (default: the model's speed range; A(V) grows with
    the speed, so a gear that passes over the default range can be refused up
    to a wider --vmax). It checks the file, not the stability engine's
    conditioning: critical can still refuse a valid gear as unresolvable
    (thota-5dof's template up to --vmax 1e10 passes here).
    """
    from pathlib import Path

    from shimmylab.linear.stability import check_precision, speed_range, suspect_parameter
    from shimmylab.models.templates import GearProblem, _key_lines, check_gear_file

    problems, gear = check_gear_file(file)
    if gear is not None:
        speed_range(gear, vmin, vmax)  # a bad range is the command line's error, not the file's
        try:  # the refusal of `critical FILE --vmin --vmax`, on the suspect's line
            check_precision(gear, vmin=vmin, vmax=vmax)
        except InputError as exc:
            path = Path(file)
            keys, tables = _key_lines(path.read_text("utf-8") if path.is_file() else "")
            line = keys.get(("parameters", suspect_parameter(gear)[0]), tables.get("parameters"))
            problems = [GearProblem(line, str(exc).removeprefix(f"{gear.source}: "))]
    if problems:
        for p in sorted(problems, key=lambda p: (p.line is None, p.line or 0)):
            where = f"{file}:{p.line}" if p.line is not None else file
            print(f"error: {where}: {p.message}", file=sys.stderr)
        raise typer.Exit(2)
    assert gear is not None
    used = gear.model.used_parameters(gear.values(), gear.options)
    unused = [n for n in gear.values() if n not in used]
    print(f"{file}: a valid gear for model {gear.model.name} ({len(gear.values())} "
          f"parameters; {_options(gear)})")
    if unused:
        print(f"not used by the equations: {', '.join(unused)}")


@app.command()
def formula(source: SourceArg = None, tire: TireOpt = None, option: OptionOpt = None,
            set_: SetOpt = None,
            latex: Annotated[bool, typer.Option(
                "--latex", help="Print the conditions as LaTeX (no evaluation).")] = False,
            vmin: VminOpt = None, vmax: VmaxOpt = None) -> None:
    """Routh-Hurwitz critical-speed conditions in symbolic form (SymPy).

    Then, for the gear, the speed polynomials H_(n-1)(V) and a_n(V) and their
    real roots in (vmin, vmax]: the crossings, in rational arithmetic (a
    transcendental number of the parameters, such as the cosine of a rake angle,
    is rounded to 60 digits first).
    """
    from shimmylab.linear.analytic import formula_report

    gear = _gear(source, set_, tire, option)
    # everything is computed before anything is printed; the library's vmin/vmax errors
    # are shown as --vmin/--vmax
    print(formula_report(gear, vmin=vmin, vmax=vmax, latex=latex).render(), end="")


