"""Commands on uncertain gears: uncertainty (Monte Carlo, FORM), sensitivity (Sobol', Morris)."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from shimmylab.cli.common import (
    AllowLargeOpt,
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
    app,
    check_number,
    flags,
    progress_bar,
    save_figure,
    say_written,
)
from shimmylab.errors import InputError

SpecOpt = Annotated[str | None, typer.Option(
    "--spec", help="Uncertainty specification (TOML): distributions, correlations, "
                   "scenarios (docs/uncertainty.md).")]
OutDirOpt = Annotated[str | None, typer.Option(
    "--out", help="Output folder (netCDF results, summary.md, figures).")]
ScenarioOpt = Annotated[list[str] | None, typer.Option(
    "--scenario", help="A degradation scenario of the spec (A+B: both together); "
                       "repeatable.")]
SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of the sampler.")]
ConfidenceOpt = Annotated[float, typer.Option(
    "--confidence", help="Level of every confidence interval.")]
ChunkOpt = Annotated[int, typer.Option("--chunk-size", help="Samples per chunk.")]

#: library argument -> command-line option, for the messages
FLAGS = {"samples": "--samples", "required_speed": "--speed", "scenarios": "--scenario",
         "sampler": "--sampler", "confidence": "--confidence", "interval": "--interval",
         "chunk": "--chunk-size", "method": "--method", "resamples": "--resamples",
         "levels": "--levels", "case": "--scenario", "form": "--form"}


def _prepare(out: str | None, spec: str | None) -> Path:
    """Check --out and --spec before any work."""
    from shimmylab._io import check_writable

    if not spec:
        raise InputError("--spec: an uncertainty specification (TOML) is required")
    if not out:
        raise InputError("--out: an output folder is required")
    check_writable("--out", out, folder=True)
    # next to the folder, never inside it ('results/' -> results.partial): a store in the
    # output folder would be an output itself, written only at the end, so no resume
    store = Path(f"{Path(out)}.partial")
    if store.exists() and not store.is_dir():
        raise InputError(f"--out {out}: {store} (its chunk store) exists and is a file")
    return store


@contextlib.contextmanager
def _store(store: Path) -> Iterator[Path]:
    """The chunk store of a run; removed when a refused run leaves it empty.

    A completed run keeps it until the command's outputs are all in place: an
    output that cannot be written (a full disk) leaves the chunks, the error says
    so, and the same command resumes.
    """
    from shimmylab._io import after_outputs

    fresh = not store.exists()
    try:
        yield store
    except InputError:
        if fresh and store.is_dir() and not any(store.rglob("chunk-*.npz")):
            shutil.rmtree(store, ignore_errors=True)
        raise
    after_outputs(lambda: shutil.rmtree(store, ignore_errors=True), output=None,
                  keeps=str(store))


def _write_md(path: Path, text: str) -> None:
    from shimmylab._io import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


@app.command("uncertainty")
def uncertainty_cmd(
        source: SourceArg = None, spec: SpecOpt = None, out: OutDirOpt = None,
        samples: Annotated[int, typer.Option(
            "--samples", help="Monte Carlo samples per case (a power of 2 for Sobol').")] = 4096,
        speed: Annotated[float | None, typer.Option(
            "--speed", help="Required speed V [m/s]: P(Vcr < V) (default: the spec's "
                            "required_speed).", show_default=False)] = None,
        scenario: ScenarioOpt = None,
        sampler: Annotated[str, typer.Option(
            "--sampler", help="sobol (scrambled Sobol' points) or random.")] = "sobol",
        seed: SeedOpt = 0, confidence: ConfidenceOpt = 0.95,
        interval: Annotated[str, typer.Option(
            "--interval", help="clopper-pearson or wilson.")] = "clopper-pearson",
        form: Annotated[bool, typer.Option(
            "--form", help="Also FORM (design point, reliability index) and importance "
                           "sampling of P(Vcr < V), side by side with Monte Carlo.")] = False,
        is_samples: Annotated[int, typer.Option(
            "--is-samples", help="Importance samples (with --form).")] = 4096,
        subset_samples: Annotated[int, typer.Option(
            "--subset-samples", help="With --form, also subset simulation with this many "
                                     "samples per level (0: none).")] = 0,
        set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
        vmin: VminOpt = None, vmax: VmaxOpt = None, chunk: ChunkOpt = 16384,
        scheduler: SchedulerOpt = None, workers: WorkersOpt = None,
        quiet: QuietOpt = False, allow_large: AllowLargeOpt = False) -> None:
    """Distribution of the first critical speed of an uncertain gear, and P(Vcr < V).

    Writes samples.nc, cdf.nc, convergence.nc (with a required speed),
    reliability.csv (with --form), summary.md and figures (cdf.png,
    convergence.png, distributions.png) to --out.
    """
    from shimmylab._io import write_dataset, write_table
    from shimmylab.plots.uncertainty import cdf_figure, convergence_figure, frequency_figure
    from shimmylab.studies.reliability import reliability
    from shimmylab.studies.sweeps import executor
    from shimmylab.studies.uncertainty import check_run, load_spec, monte_carlo

    store = _prepare(out, spec)
    check_number("--speed", speed, minimum=0.0, what="speed")
    if form and is_samples < 2:
        raise InputError(f"--is-samples: must be at least 2 (got {is_samples})")
    if subset_samples and (subset_samples < 10 or not form):
        raise InputError(f"--subset-samples: at least 10, with --form (got {subset_samples})")
    with flags(FLAGS):
        check_run(samples, sampler, confidence, interval, chunk)
    gear = _gear(source, set_, tire, option)
    uspec = load_spec(spec, gear)  # type: ignore[arg-type]
    req = speed if speed is not None else uspec.required_speed
    if form and math.isnan(req):  # no required speed
        raise InputError("--form: needs a required speed (--speed, or required_speed in the "
                         "spec)")
    with flags(FLAGS):
        uspec.check_scenarios([s for entry in scenario or [] for s in entry.split("+")])
        with _store(store), progress_bar(quiet) as progress, \
                executor(scheduler=scheduler, workers=workers) as runner:
            result = monte_carlo(gear, uspec, samples=samples, required_speed=speed,
                                 scenarios=scenario, sampler=sampler, seed=seed, vmin=vmin,
                                 vmax=vmax, confidence=confidence, interval=interval,
                                 chunk=chunk, out=str(store / "montecarlo"), runner=runner,
                                 progress=progress, allow_large=allow_large)
            rel: list = []
            if form:
                for case in result.cases:
                    names = () if case.case == "tolerances" else tuple(case.case.split("+"))
                    try:
                        r = reliability(gear, uspec, required_speed=req, scenarios=names,
                                        samples=is_samples, subset_samples=subset_samples,
                                        seed=seed, vmin=vmin, vmax=vmax,
                                        confidence=confidence, chunk=chunk,
                                        out=str(store / f"form-{case.case}"), runner=runner,
                                        progress=progress)
                    except InputError as exc:
                        if not str(exc).startswith("form:"):
                            raise
                        # FORM cannot start (no crossing at the median): say so, keep the rest
                        rel.append((str(exc), case))
                        continue
                    rel.append((r, case))
    folder = Path(out)  # type: ignore[arg-type]
    folder.mkdir(parents=True, exist_ok=True)
    write_dataset(result.dataset, str(folder / "samples.nc"))
    write_dataset(result.cdf, str(folder / "cdf.nc"))
    if result.convergence.data_vars:
        write_dataset(result.convergence, str(folder / "convergence.nc"))
        save_figure(convergence_figure(result), str(folder / "convergence.png"))
    save_figure(cdf_figure(result), str(folder / "cdf.png"))
    save_figure(frequency_figure(result), str(folder / "distributions.png"))
    text = result.to_markdown(uspec)
    if rel:
        rows = []
        text += "\n## Rare events: FORM, importance sampling and Monte Carlo\n"
        for r, case in rel:
            if isinstance(r, str):
                text += f"\n### {case.case}\n\nNo rare-event estimate: {r}.\n"
                continue
            full = dataclasses.replace(r, monte_carlo=case)
            text += f"\n### {r.case}\n\n" + full.to_markdown()
            rows += [[r.case, row["method"], row["probability"], row["low"], row["high"],
                      row["beta"], row["cov"], row["evaluations"]] for row in full.rows()]
        write_table(folder / "reliability.csv",
                    [("case", None), ("method", None), ("probability", "-"),
                     ("probability_low", "-"), ("probability_high", "-"), ("beta", "-"),
                     ("cov", "-"), ("evaluations", None)], rows)
    _write_md(folder / "summary.md", text)
    print(text, end="")
    say_written(folder)


@app.command("sensitivity")
def sensitivity_cmd(
        source: SourceArg = None, spec: SpecOpt = None, out: OutDirOpt = None,
        method: Annotated[str, typer.Option(
            "--method", help="sobol (first-order and total indices) or morris (screening).")
        ] = "sobol",
        samples: Annotated[int | None, typer.Option(
            "--samples", help="Sobol': base samples N, a power of 2 (N (d+2) evaluations; "
                              "default 1024); Morris: trajectories (default 64).",
            show_default=False)] = None,
        scenario: Annotated[str | None, typer.Option(
            "--scenario", help="Scenario(s) of the spec applied (A+B: both).",
            show_default=False)] = None,
        seed: SeedOpt = 0, confidence: ConfidenceOpt = 0.95,
        resamples: Annotated[int, typer.Option(
            "--resamples", help="Bootstrap resamples of the intervals.")] = 200,
        set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
        vmin: VminOpt = None, vmax: VmaxOpt = None, chunk: ChunkOpt = 16384,
        scheduler: SchedulerOpt = None, workers: WorkersOpt = None,
        quiet: QuietOpt = False) -> None:
    """Which parameter must I control? Global sensitivity of the critical speed.

    Writes indices.nc, indices.csv, summary.md and indices.png to --out.
    """
    from shimmylab._io import write_table
    from shimmylab.plots.uncertainty import indices_figure
    from shimmylab.studies.gsa import METHODS, check_samples, global_sensitivity
    from shimmylab.studies.sweeps import executor, write_dataset
    from shimmylab.studies.uncertainty import load_spec

    store = _prepare(out, spec)
    if method not in METHODS:
        raise InputError(f"--method {method}: must be one of {', '.join(METHODS)}")
    with flags(FLAGS):
        check_samples(method, samples, confidence, resamples, chunk)
    gear = _gear(source, set_, tire, option)
    uspec = load_spec(spec, gear)  # type: ignore[arg-type]
    names = [s.strip() for s in (scenario or "").split("+") if s.strip()]
    with flags(FLAGS):
        uspec.check_scenarios(names)
        with _store(store), progress_bar(quiet) as progress, \
                executor(scheduler=scheduler, workers=workers) as runner:
            res = global_sensitivity(gear, uspec, method=method, samples=samples,
                                     scenarios=names, vmin=vmin, vmax=vmax, seed=seed,
                                     confidence=confidence, resamples=resamples, chunk=chunk,
                                     out=str(store / method), runner=runner, progress=progress)
    folder = Path(out)  # type: ignore[arg-type]
    folder.mkdir(parents=True, exist_ok=True)
    ds = res.dataset
    write_dataset(ds, str(folder / "indices.nc"))
    cols = [str(v) for v in ds.data_vars]
    header: list[tuple[str, str | None]] = [("variable", None)]
    header += [(c, str(ds[c].attrs.get("units", "1"))) for c in cols]
    write_table(folder / "indices.csv", header,
                [[str(n), *(float(ds[c].values[i]) for c in cols)]
                 for i, n in enumerate(ds.variable.values)])
    save_figure(indices_figure(res), str(folder / "indices.png"))
    lo, hi = ds.attrs["speed_range_m_s"]
    text = (f"# Sensitivity of the critical speed: {gear.source}\n\n"
            f"{'Sobol indices' if method == 'sobol' else 'Morris screening'} of the first "
            f"critical speed (censored at vmax = {hi:g} m/s), spec `{spec}`, case "
            f"{ds.attrs['case']}, {ds.attrs['evaluations']} evaluations"
            f" ({ds.attrs['censored_evaluations']} censored); {confidence:g} bootstrap "
            f"intervals; correlations: {ds.attrs['correlations']}. Elasticity = "
            "(p/Vcr) dVcr/dp and local share = (dVcr/dx sd)^2 / sum at the nominal gear.\n\n"
            + res.to_markdown()
            + f"\nMost influential first: {', '.join(res.ranking())}.\n")
    _write_md(folder / "summary.md", text)
    print(text, end="")
    say_written(folder)
