"""Commands in the time domain and on limit cycles: simulate, bifurcation."""

from __future__ import annotations

import json
import math
from typing import Annotated, Any

import typer

from shimmylab._io import check_suffix
from shimmylab.cli.common import (
    JsonOpt,
    OptionOpt,
    PlotOpt,
    QuietOpt,
    SetOpt,
    SourceArg,
    TireOpt,
    _assignments,
    _gear,
    _range,
    app,
    check_number,
    check_plot_path,
    flags,
    progress_bar,
    save_figure,
)
from shimmylab.errors import InputError

#: typer's default of a required option (``...``), typed so that a float parameter takes it
REQUIRED: Any = ...


@app.command()
def simulate(source: SourceArg = None,
             speed: Annotated[float, typer.Option("--speed",
                                                  help="Forward speed [m/s].")] = REQUIRED,
             t_end: Annotated[float, typer.Option("--t-end", help="Duration [s].")] = 5.0,
             dt: Annotated[float | None, typer.Option(
                 "--dt", help="Output interval [s] (default: 1/40 period).")] = None,
             x0: Annotated[list[str] | None, typer.Option(
                 "--x0", help="Initial offset from equilibrium, STATE=VALUE in the state's SI "
                              "unit (m, rad, m/s, rad/s); repeatable (default: 0.01 rad of "
                              "the shimmy angle).")] = None,
             impulse: Annotated[list[str] | None, typer.Option(
                 "--impulse", help="Jump of a state at t = 0, STATE=VALUE in the state's SI "
                                   "unit (a rate: m/s, rad/s); repeatable.")] = None,
             runway: Annotated[str | None, typer.Option(
                 "--runway", help="Lateral runway input sine:AMP:WAVELENGTH or "
                                  "bump:AMP:LENGTH [m].")] = None,
             out: Annotated[str | None, typer.Option(
                 "--out", help="CSV file of the time history: t [s] and every state in its "
                               "SI unit.")] = None,
             plot: PlotOpt = None,
             set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
             json_: JsonOpt = False, quiet: QuietOpt = False) -> None:
    """Time response of the nonlinear model at one speed."""
    from shimmylab.nonlinear.simulation import parse_runway
    from shimmylab.nonlinear.simulation import simulate as run_simulation

    check_suffix("--out", out, ".csv")
    check_plot_path(plot)
    gear = _gear(source, set_, tire, option)
    with progress_bar(quiet) as progress:
        result = run_simulation(gear, speed=speed, t_end=t_end, dt=dt,
                                x0=_assignments(x0, "--x0"),
                                impulse=_assignments(impulse, "--impulse"),
                                runway=parse_runway(runway) if runway else None,
                                progress=progress)
    if out:
        from shimmylab._io import write_table

        write_table(out, [("t", "s"), *zip(gear.model.state_names, gear.model.state_units,
                                           strict=True)], result.rows())
    if plot:
        from shimmylab.plots.nonlinear import time_history_figure

        save_figure(time_history_figure(gear, result), plot)
    assert result.summary is not None  # simulate always classifies the response
    summary = {"model": gear.model.name, "source": gear.source, "speed_m_s": speed,
               **result.summary.to_dict(),
               "units": dict(zip(gear.model.state_names, gear.model.state_units, strict=True))}
    if json_:
        print(json.dumps(summary, indent=2))
        return
    s = result.summary
    units = dict(zip(gear.model.state_names, gear.model.state_units, strict=True))
    print(_status_line(gear.title or gear.source, speed, s, units))
    print("amplitude (last fifth): " + ", ".join(f"{k} {v:.4g} {units[k]}"
                                                 for k, v in s.amplitude.items()))
    if s.forced is not None:
        f = s.forced
        rate = (f", growth rate {f.free_growth_rate_1_s:.4g} 1/s"
                if f.free_growth_rate_1_s is not None else "")
        print(f"forced by the runway at {f.forcing_frequency_hz:.4g} Hz; free motion (forcing "
              f"removed): {f.free_motion.replace('_', ' ')}{rate}; linear stability at this "
              f"speed: {f.linear_verdict}")


def _status_line(title: str, speed: float, s: Any, units: dict[str, str]) -> str:
    """The first line ``simulate`` prints: the status of the response ``s`` and its numbers."""
    # the status in words (limit cycle, at rest); the machine value (limit_cycle) in --json
    from shimmylab.nonlinear.simulation import MIN_FIT_PERIODS, MIN_JUDGE_PERIODS, MODE_MIN_SHARE

    line = f"{title} at V = {speed:g} m/s: {s.status.replace('_', ' ')}"
    offsets = ", ".join(f"{k} {v:.4g} {units[k]}" for k, v in s.offset.items())
    if s.status == "no_motion":
        line += " (nothing moved: every state stays at its equilibrium; the disturbance is zero)"
    elif s.status == "too_short":
        line += (f" to judge (too few peaks for a fit, and fewer than {MIN_JUDGE_PERIODS} periods "
                 "of the slowest oscillating mode of the linearisation at this speed: at least "
                 f"{s.judge_s:.3g} s; lengthen --t-end)")
    elif s.status == "at_rest":
        line += (" (the motion has stopped: the gear comes to rest away from its equilibrium, "
                 f"at {offsets} from it)")
    elif s.offset:  # settling about a level held by a persistent input (classify)
        line += (f" (about a steady offset from its equilibrium, at {offsets} from it: the "
                 "motion is measured about that level)")

    if s.growth_rate_1_s is not None and s.forced is None:
        line += f", growth rate {s.growth_rate_1_s:.4g} 1/s"
    elif s.status in ("decaying", "growing") and s.fit_periods is not None \
            and s.fit_periods < MIN_FIT_PERIODS and s.oscillation_end_s is not None:
        # the oscillation died out within the record: lengthening adds no peaks
        line += (f", growth rate not estimated (the oscillation has decayed below what its "
                 f"peaks resolve by t = {s.oscillation_end_s:.3g} s: the fitted peaks span "
                 f"{s.fit_periods} period{'s' if s.fit_periods != 1 else ''}, fewer than "
                 f"{MIN_FIT_PERIODS}, and a longer run "
                 "adds none)")
    elif s.status in ("decaying", "growing") and s.fit_periods is not None \
            and s.fit_periods < MIN_FIT_PERIODS:
        line += (f", growth rate not estimated (the fitted peaks span {s.fit_periods} "
                 f"period{'s' if s.fit_periods != 1 else ''}, "
                 f"fewer than {MIN_FIT_PERIODS}; lengthen --t-end)")
    elif s.status in ("decaying", "growing") and s.fit_residual is not None and not s.modes:
        if s.fit_residual ** 2 >= MODE_MIN_SHARE:
            line += (f", growth rate not estimated (the record is not a sum of damped modes: "
                     f"the modal fit leaves {s.fit_residual ** 2:.2g} of it unexplained, at "
                     f"least {MODE_MIN_SHARE:g})")
        else:  # the fit is good, but no mode of it moves the shimmy state enough to name
            line += (f", growth rate not estimated (no mode of the modal fit carries "
                     f"{MODE_MIN_SHARE:g} of the shimmy state's mean square)")
    if s.frequency_hz is not None:
        line += f", frequency {s.frequency_hz:.4g} Hz"
    if len(s.modes) > 1 and s.forced is None:  # the record is a mixture: its other modes
        other = "the other" if len(s.modes) == 2 else "the others"
        # the mode reported comes first: the slowest one, or the slowest oscillating one
        # where a slower creep (a real exponent) is listed after it
        which = "slowest-decaying" if s.modes[0].growth_rate_1_s >= max(
            m.growth_rate_1_s for m in s.modes) else "slowest-decaying oscillating"
        line += (f" (the {which} of {len(s.modes)} modes in the record; {other}: "
                 + ", ".join(f"{m.growth_rate_1_s:.4g} 1/s "
                             + (f"at {m.frequency_hz:.4g} Hz" if m.frequency_hz > 0
                                else "not oscillating") for m in s.modes[1:]) + ")")
    if s.diverged_at_s is not None:
        line += f" (stopped at t = {s.diverged_at_s:.4g} s)"
    return line


@app.command()
def bifurcation(source: SourceArg = None,
                param: Annotated[str, typer.Option(
                    "--param", help="Continuation parameter: V (speed) or a parameter "
                                    "name (then give --speed).")] = "V",
                range_: Annotated[str | None, typer.Option(
                    "--range", help="START:STOP of the parameter: [m/s] for V (default: the "
                                    "model's speed range), else in the parameter's SI unit "
                                    "(required).")] = None,
                speed: Annotated[float | None, typer.Option(
                    "--speed", help="Fixed speed [m/s] for a parameter other than V.")] = None,
                out: Annotated[str | None, typer.Option(
                    "--out", help="Output file of every orbit: .nc (netCDF) or .csv "
                                  "(required unless --json).")] = None,
                plot: PlotOpt = None,
                amplitude_max: Annotated[float, typer.Option(
                    "--amplitude-max", help="A branch stops once its shimmy amplitude exceeds "
                                            "this [rad], at most pi (it sets no step).")] = 0.3,
                steps: Annotated[int, typer.Option(
                    "--steps", help="Largest number of orbits per branch (>= 2).")] = 60,
                method: Annotated[str, typer.Option(
                    "--method", help="collocation (default, as AUTO-07p) or shooting.")
                ] = "collocation",
                set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
                json_: Annotated[bool, typer.Option(
                    "--json", help="Print one JSON object on stdout: the Hopf points and "
                                   "every branch, with why it ended.")] = False,
                quiet: QuietOpt = False) -> None:
    """Limit cycles against speed or a parameter: branches from every Hopf point."""
    from shimmylab.nonlinear.orbits import bifurcation
    from shimmylab.studies.sweeps import check_output_path, write_dataset

    if not out and not json_:
        raise InputError("--out: an output file (.nc or .csv) is required (or give --json)")
    if out:
        check_output_path(out)
    check_plot_path(plot)
    # --amplitude-max: the library's check_amplitudes (its limit of pi needs the gear), named
    # as the flag by cli.app.as_flags
    check_number("--speed", speed, minimum=0.0, what="speed")
    from shimmylab.linear.stability import MAX_SPEED

    if speed is not None and speed > MAX_SPEED:
        raise InputError(f"--speed: {speed:g} m/s is beyond the {MAX_SPEED:g} m/s the engine "
                         "resolves (MAX_SPEED)")
    gear = _gear(source, set_, tire, option)
    lo: float | None = None
    hi: float | None = None
    if range_ is not None:  # refused here so that the message names --range
        lo, hi = _range(range_, (0.0, 0.0))  # (the default is not used: range_ is given)
        if param == "V":
            from shimmylab.linear.stability import check_speed_range

            check_speed_range(lo, hi, names=(f"--range {range_}", f"--range {range_}"))
    with flags({"start, stop": "--range", "start": "--range", "stop": "--range"}), \
            progress_bar(quiet) as progress:
        result = bifurcation(gear, param=param, start=lo, stop=hi, speed=speed,
                             amplitude_max=amplitude_max, steps=steps, method=method,
                             progress=progress)
    branches, hopf = result.branches, result.hopf_points
    lo, hi = result.dataset.attrs["range"]
    if out:
        write_dataset(result.dataset, out)
    if plot:
        save_figure(result.plot(), plot)
    unit = "m/s" if param == "V" else gear.model.Parameters.unit(param)
    if json_:
        print(json.dumps(_bifurcation_json(gear, result, out, method, unit), indent=2))
        return
    print(f"{out}: {len(branches)} branch(es) from {len(hopf)} Hopf point(s) in "
          f"{param} = {lo:g}-{hi:g} {unit}")
    for b in branches:
        kind = "stable" if b.stable.all() else ("unstable" if not b.stable.any() else "mixed")
        top = b.amplitude.max() if b.amplitude.size else 0.0
        span = f"{b.speed.min():.4g}-{b.speed.max():.4g}" if b.speed.size else "-"
        end = b.end if math.isnan(b.joins_hopf_m_s) else (
            f"{b.end} at the Hopf point {param} = {b.joins_hopf_m_s:.6g} {unit} "
            "(the same branch: not traced again from there)")
        print(f"  from {param} = {b.hopf_speed_m_s:.6g} {unit}: {len(b.speed)} orbits, {kind}, "
              f"{b.state} amplitude up to {top:.4g} rad, {param} {span} {unit}, "
              f"folds: {len(b.folds)}, ended: {end}")
        for c in b.bifurcations:
            print(f"    {c.kind} at {param} = {c.s:.6g} {unit}, amplitude {c.amplitude:.4g} rad")


def _bifurcation_json(gear, result, out: str | None, method: str, unit: str) -> dict:
    """The JSON of ``bifurcation --json``: Hopf points, branches and why each ended."""
    param = result.parameter
    lo, hi = (float(v) for v in result.dataset.attrs["range"])

    def number(x: float) -> float | None:
        return float(x) if math.isfinite(x) else None

    branches = []
    hopf = result.hopf_points
    for b in result.branches:
        n = len(b.speed)
        branches.append({
            # numbered by the Hopf point it starts from, as the dataset's branch variable
            "branch": min(range(len(hopf)), key=lambda k: abs(hopf[k] - b.hopf_speed_m_s)),
            "hopf_point": number(b.hopf_speed_m_s), "orbits": n,
            "stability": ("stable" if b.stable.all() else "unstable" if not b.stable.any()
                          else "mixed") if n else "none",
            "amplitude_state": b.state,
            "amplitude_max_rad": number(b.amplitude.max()) if n else None,
            "parameter_range": [number(b.speed.min()), number(b.speed.max())] if n else None,
            "frequency_range_hz": [number(b.frequency.min()), number(b.frequency.max())]
            if n else None,
            "folds": [{"at": number(s), "amplitude_rad": number(a)} for s, a in b.folds],
            "bifurcations": [{"kind": c.kind, "at": number(c.s),
                              "amplitude_rad": number(c.amplitude)} for c in b.bifurcations],
            "end": b.end,
            "joins_hopf_point": number(b.joins_hopf_m_s),
        })
    return {"model": gear.model.name, "source": gear.source, "options": gear.options,
            "parameter": param, "unit": unit, "range": [lo, hi],
            "fixed_speed_m_s": result.speed_m_s, "method": method, "out": out,
            "hopf_points": [float(h) for h in result.hopf_points],
            "equilibrium": [{"from": a, "to": b, "stable": st}
                            for a, b, st in result.equilibrium],
            "branches": branches}
