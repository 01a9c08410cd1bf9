"""Commands on test data and the virtual rig: test spectra/summary/correlate, rig.

Every command checks its options and output paths before any work, and
writes nothing when it fails. Figures are saved in the format their
extension names (``.png``, ``.pdf``, ``.svg``), atomically. ``test
correlate`` and ``rig simulate`` show a progress bar on a terminal (stderr)
unless ``--quiet``.
"""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated

import typer

from shimmylab._io import check_suffix
from shimmylab.cli.common import (
    HELP_MARKUP,
    JsonOpt,
    OptionOpt,
    QuietOpt,
    SetOpt,
    SourceArg,
    TireOpt,
    _gear,
    app,
    say_written,
)
from shimmylab.errors import InputError

test_app = typer.Typer(no_args_is_help=True, rich_markup_mode=HELP_MARKUP,
                         help="Test data: spectra, campaign summaries.")
app.add_typer(test_app, name="test")
rig_app = typer.Typer(no_args_is_help=True, rich_markup_mode=HELP_MARKUP,
                         help="The virtual flywheel test rig.")
app.add_typer(rig_app, name="rig")

FIGURES = (".png", ".pdf", ".svg")
# Python parameter of the library -> the flag that sets it
FLAGS = {"quantity": "--quantity", "assume_quantity": "--quantity", "window": "--window",
         "segments": "--segments", "count": "--peaks", "fmin": "--fmin", "fmax": "--fmax",
         "highpass_hz": "--highpass", "detrend": "--detrend", "order": "--order",
         "names": "--fit", "folder": "--out", "duration": "--duration", "fs": "--fs",
         "noise": "--noise", "runout": "--runout", "radius": "--radius", "seed": "--seed",
         "impact": "--impact", "speeds": "--speeds", "min_snr": "--min-snr", "fit": "--fit",
         "max_ratio": "--max-ratio"}

QuantityOpt = Annotated[str | None, typer.Option(
    "--quantity", help="displacement, velocity or acceleration: of the spectra (default: as "
                       "measured), and the measured quantity of records that declare none.")]
FminOpt = Annotated[float, typer.Option(
    "--fmin", help="Lowest frequency of the peaks [Hz] (>= 0).")]
FmaxOpt = Annotated[float | None, typer.Option(
    "--fmax", help="Highest frequency of the peaks [Hz] (> --fmin; inf: no limit; default: "
                   "Nyquist).", show_default=False)]
HighpassOpt = Annotated[float | None, typer.Option(
    "--highpass", help="Spectra are zero below it [Hz] (>= 0; default max(0.5 Hz, 2 bins) for "
                       "integrated spectra, none otherwise).", show_default=False)]
DetrendOpt = Annotated[str, typer.Option(
    "--detrend", help="Removed from each segment before the transform: linear or mean.")]


@contextlib.contextmanager
def _flags() -> Iterator[None]:
    """Library errors that name a Python parameter are re-raised naming its flag."""
    from shimmylab.testbench._checks import OptionError

    try:
        yield
    except OptionError as exc:
        raise exc.renamed(FLAGS) from None


def _check_output(flag: str, path: str | None, *suffixes: str) -> None:
    """Refuse an output file of the wrong type, an existing folder, or a parent that is a file."""
    if not path:
        return
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{flag} {path}: is an existing folder")
    for parent in p.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{flag} {path}: {parent} is not a folder")
            break
    check_suffix(flag, path, *suffixes)


def _check_folder(flag: str, path: str) -> None:
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{flag} {path}: exists and is not a folder")
    for parent in p.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{flag} {path}: {parent} is not a folder")
            break
    from shimmylab._io import check_writable

    check_writable(flag, path, folder=True)  # writable, and claimed: all files or none


def save_figure(fig, path: str) -> None:
    """Save ``fig`` in the format of ``path``'s extension, atomically; close it.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str
        Output file; its extension (png, pdf, svg) names the format.
    """
    import matplotlib.pyplot as plt

    from shimmylab._io import atomic_path

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format=Path(path).suffix.lower().lstrip("."), dpi=110)
    finally:
        plt.close(fig)


@contextlib.contextmanager
def progress_bar(quiet: bool, console=None) -> Iterator:
    """A ``progress(stage, done, total)`` callable drawing a rich bar, or None.

    The bar is drawn on ``console`` (default: stderr), and only when that is a
    terminal and not ``quiet``; it is removed when done.

    Parameters
    ----------
    quiet : bool
        No bar (``--quiet``).
    console : rich.console.Console, optional
        Where to draw (default: stderr).

    Yields
    ------
    callable or None
    """
    from rich.console import Console

    console = console or Console(stderr=True)
    if quiet or not console.is_terminal:
        yield None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    with Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                  transient=True) as bar:
        task = bar.add_task("starting", total=None)

        def update(stage: str, done: int, total: int | None) -> None:
            bar.update(task, description=stage, completed=done, total=total)

        yield update


def _source_text(ch) -> str:
    where = {"ordinate data type": "from the ordinate data type",
             "unit label": "from the unit label", "csv header": "from the CSV header",
             "assumed": "assumed from --quantity"}.get(ch.quantity_source, ch.quantity_source)
    return f"{where}, file unit {ch.declared_unit}" if ch.declared_unit else where


@test_app.command("spectra")
def test_spectra(file: Annotated[str, typer.Argument(help="UFF (.uff/.unv) or CSV file.")],
                 quantity: QuantityOpt = None,
                 window: Annotated[str, typer.Option("--window", help="hann, rect, flattop.")
                                   ] = "hann",
                 segments: Annotated[int, typer.Option("--segments", help="Averages (>= 1).")
                                     ] = 1,
                 peaks: Annotated[int, typer.Option(
                     "--peaks", help="Peaks per channel (>= 1).")] = 5,
                 fmin: FminOpt = 0.0, fmax: FmaxOpt = None, highpass: HighpassOpt = None,
                 detrend: DetrendOpt = "linear",
                 json_: JsonOpt = False,
                 plot: Annotated[str | None, typer.Option(
                     "--plot", help="Figure (.png, .pdf or .svg).")] = None,
                 psd_out: Annotated[str | None, typer.Option(
                     "--psd", help="Also write the power spectral densities (.csv).")] = None
                 ) -> None:
    """Amplitude spectra and main peaks of every channel of a vibrometer file.
    \f
    Parameters
    ----------
    file : str
        UFF or CSV file.
    quantity : str, optional
        ``--quantity``: of the spectra, and assumed for records that declare none.
    window : str
        ``--window``.
    segments : int
        ``--segments`` (>= 1).
    peaks : int
        ``--peaks`` per channel (>= 1).
    fmin, fmax : float
        ``--fmin``/``--fmax``: band of the peaks [Hz].
    highpass : float, optional
        ``--highpass`` [Hz].
    detrend : str
        ``--detrend``: linear or mean.
    json_ : bool
        ``--json``: one JSON object on stdout.
    plot : str, optional
        ``--plot``: figure file (png, pdf, svg).
    psd_out : str, optional
        ``--psd``: CSV file of the power spectral densities.
    """
    from shimmylab.testbench._checks import band
    from shimmylab.testbench.files import read_channels
    from shimmylab.testbench.spectra import amplitude_spectrum, find_peaks, psd

    _check_output("--plot", plot, *FIGURES)
    _check_output("--psd", psd_out, ".csv")
    with _flags():
        lo, hi = band(fmin, fmax)
        channels = read_channels(file, assume_quantity=quantity)
        spectra = [amplitude_spectrum(c, quantity=quantity, window=window, segments=segments,
                                      highpass_hz=highpass, detrend=detrend) for c in channels]
        found = [find_peaks(s, count=peaks, fmin=lo, fmax=hi) for s in spectra]
        dens = ([psd(c, quantity=quantity, segments=max(segments, 8), highpass_hz=highpass,
                     detrend=detrend) for c in channels] if psd_out else [])
    fig = None
    if plot:
        from shimmylab.plots.testbench import spectra_figure

        # the peaks printed below, marked; an open band is shown to a few times the highest
        fig = spectra_figure([(c.name, s) for c, s in zip(channels, spectra, strict=True)],
                             title=file, fmin=lo, fmax=hi, peaks=found)
    if psd_out:
        import csv

        from shimmylab._io import atomic_path

        with atomic_path(psd_out) as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["frequency [Hz]", *(f"{c.name} [{d.unit}]"
                                                 for c, d in zip(channels, dens, strict=True))])
            longest = max(dens, key=lambda d: d.frequency.size)
            for i, f in enumerate(longest.frequency):
                writer.writerow([repr(float(f)), *(repr(float(d.density[i]))
                                                   if i < d.density.size else "" for d in dens)])
    if fig is not None and plot:
        save_figure(fig, plot)
    if json_:
        print(json.dumps({"file": file, "fmin_hz": lo, "fmax_hz": None if math.isinf(hi) else hi,
                          "channels": [
            {"name": c.name, "measured": c.quantity, "quantity_source": c.quantity_source,
             "declared_unit": c.declared_unit, "scale_to_si": c.scale_to_si,
             "quantity": s.quantity, "unit": s.unit, "resolution_hz": s.resolution_hz,
             "window": s.window, "detrend": s.detrend, "highpass_hz": s.highpass_hz,
             "peaks": [{"frequency_hz": p.frequency_hz, "amplitude": p.amplitude} for p in f]}
            for c, s, f in zip(channels, spectra, found, strict=True)]}, indent=2))
        return
    for c, s, f in zip(channels, spectra, found, strict=True):
        hp = f", high-pass {s.highpass_hz:.4g} Hz" if s.highpass_hz is not None else ""
        print(f"{c.name} ({c.quantity} measured, {_source_text(c)}; {s.quantity} amplitude "
              f"spectrum, {s.resolution_hz:.4g} Hz bins, {s.window} window, {s.detrend} trend "
              f"removed{hp})")
        if not f:
            print(f"  no peak between {lo:g} Hz and "
                  f"{'the Nyquist frequency' if math.isinf(hi) else f'{hi:g} Hz'}")
        for p in f:
            print(f"  {p.frequency_hz:10.4f} Hz  {p.amplitude:.4g} {s.unit}")


@test_app.command("summary")
def test_summary(campaign: Annotated[str, typer.Argument(help="Campaign manifest (TOML).")],
                 out: Annotated[str | None, typer.Option("--out", help="Output folder.")] = None,
                 fmin: FminOpt = 0.0, fmax: FmaxOpt = None, highpass: HighpassOpt = None,
                 min_snr: Annotated[float, typer.Option(
                     "--min-snr", help="A peak is used only if it stands this factor above "
                                       "the spectrum's noise floor (>= 0; 0: any peak).")
                 ] = 10.0,
                 quiet: QuietOpt = False) -> None:
    """Per-speed peak displacement, velocity and acceleration, ratios, trends, spectra.
    \f
    Parameters
    ----------
    campaign : str
        Campaign manifest.
    out : str
        ``--out``: output folder (summary.csv, summary.md, trends.png, spectra-*.png).
    fmin, fmax : float
        ``--fmin``/``--fmax``: band of the peaks [Hz].
    highpass : float, optional
        ``--highpass`` [Hz].
    min_snr : float
        ``--min-snr``: least ratio of a used peak to the noise floor.
    quiet : bool
        ``--quiet``: no progress bar.
    """
    from shimmylab._io import atomic_path, column_from_key, write_table
    from shimmylab.plots.testbench import spectra_figure, trends_figure
    from shimmylab.testbench.files import read_manifest
    from shimmylab.testbench.spectra import campaign_summary

    if not out:
        raise InputError("--out: an output folder is required")
    _check_folder("--out", out)
    with _flags(), progress_bar(quiet) as progress:
        result = campaign_summary(read_manifest(campaign), fmin=fmin, fmax=fmax,
                                  highpass_hz=highpass, min_snr=min_snr, progress=progress)
        figures = {"trends.png": trends_figure(result)}
        for row, specs in zip(result.rows, result.spectra, strict=True):
            figures[f"spectra-{row.speed_m_s:g}ms.png"] = spectra_figure(
                [(s.quantity, s) for s in specs], title=f"{Path(row.file).name}: "
                f"V = {row.speed_m_s:g} m/s", fmin=result.fmin_hz, fmax=result.fmax_hz,
                min_snr=result.min_snr)
        folder = Path(out)
        folder.mkdir(parents=True, exist_ok=True)
        rows = [r.to_dict() for r in result.rows]
        # NAME [UNIT] headers: speed [m/s], displacement_amplitude [m], ..., velocity_ratio [-]
        write_table(folder / "summary.csv", [column_from_key(k) for k in rows[0]],
                    ([r[k] for k in rows[0]] for r in rows))
        text = result.to_markdown()
        with atomic_path(folder / "summary.md") as tmp:
            tmp.write_text(text)
        for i, (name, fig) in enumerate(figures.items()):
            if progress is not None:
                progress("writing figures", i, len(figures))
            save_figure(fig, str(folder / name))
    print(text, end="")
    say_written(folder)


def _speed(value: float | None) -> str:
    return "none in the searched range" if value is None else f"{value:.2f}"


@test_app.command("correlate")
def test_correlate(campaign: Annotated[str, typer.Argument(help="Campaign manifest (TOML).")],
                   source: SourceArg = None,
                   fit: Annotated[list[str] | None, typer.Option(
                       "--fit", help="Parameter to calibrate; repeatable, each once.")] = None,
                   order: Annotated[int, typer.Option(
                       "--order", help="Poles kept by the matrix pencil (>= 2).")] = 8,
                   fmin: Annotated[float, typer.Option(
                       "--fmin", help="Lowest mode frequency [Hz] (>= 0).")] = 0.5,
                   fmax: Annotated[float | None, typer.Option(
                       "--fmax", help="Highest mode frequency [Hz] (> --fmin; inf: no limit; "
                                      "default: Nyquist).", show_default=False)] = None,
                   max_ratio: Annotated[float, typer.Option(
                       "--max-ratio", help="Largest ratio of test to model frequency (either "
                                           "way) of a run used by the fits (> 1).")] = 1.5,
                   plot: Annotated[str | None, typer.Option(
                       "--plot", help="Figure of model and test against speed (.png, .pdf, "
                                      ".svg).")] = None,
                   set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
                   json_: JsonOpt = False, quiet: QuietOpt = False) -> None:
    """Model against test: identified modes, damping extrapolation, calibration.
    \f
    Parameters
    ----------
    campaign : str
        Campaign manifest with impact runs.
    source : str, optional
        The model (preset or TOML).
    fit : list of str, optional
        ``--fit``: parameters to calibrate, each once.
    order : int
        ``--order``: poles of the matrix pencil.
    fmin, fmax : float
        ``--fmin``/``--fmax``: band of the identified modes [Hz].
    max_ratio : float
        ``--max-ratio``: a run whose test and model frequencies differ by more
        than this factor is flagged (a ``warning:`` line) and left out of the fits.
    plot : str, optional
        ``--plot``: figure file (png, pdf, svg).
    set_, tire, option
        ``--set``, ``--tire``, ``--option`` of the model.
    json_ : bool
        ``--json``.
    quiet : bool
        ``--quiet``: no progress bar.
    """
    import sys

    from shimmylab.testbench._checks import band, integer
    from shimmylab.testbench.correlation import correlate
    from shimmylab.testbench.files import read_manifest

    _check_output("--plot", plot, *FIGURES)
    with _flags():
        integer("order", order, minimum=2)
        band(fmin, fmax)
        runs = read_manifest(campaign)
        gear = _gear(source, set_, tire, option)
        with progress_bar(quiet) as progress:
            r = correlate(gear, runs, fit=fit or [], order=order, fmin=fmin, fmax=fmax,
                          max_ratio=max_ratio, progress=progress)
    label = gear.title or gear.source
    for row in r.excluded:
        print(f"warning: {row.file} ({row.speed_m_s:g} m/s): the identified mode "
              f"({row.test_frequency_hz:.4f} Hz) is not the model mode "
              f"({row.model_frequency_hz:.4f} Hz, a factor {row.frequency_ratio:.3g} > "
              f"--max-ratio {r.max_ratio:g}): left out of the damping trend and the "
              "calibration", file=sys.stderr)
    if plot:
        from shimmylab.plots.testbench import correlation_figure

        save_figure(correlation_figure(r, title=f"{label} against {campaign}"), plot)
    if json_:
        print(json.dumps({"campaign": campaign, "model": gear.model.name,
                          "source": gear.source, **r.to_dict()}, indent=2))
        return

    def show(rows, title):
        print(title)
        print("| V [m/s] | test f [Hz] | test zeta | model f [Hz] | model zeta | used |")
        print("|---|---|---|---|---|---|")
        for row in rows:
            used = ("yes" if row.matched else
                    f"no: frequencies a factor {row.frequency_ratio:.3g} apart")
            print(f"| {row.speed_m_s:g} | {row.test_frequency_hz:.4f} | "
                  f"{row.test_damping_ratio:.4f} | {row.model_frequency_hz:.4f} | "
                  f"{row.model_damping_ratio:.4f} | {used} |")

    show(r.rows, f"{label} against {campaign} (impact runs):")
    if r.calibration is not None:
        c = r.calibration
        for p in c.parameters:
            print(f"calibrated {p.name} = {p.value:.6g} {p.unit} "
                  f"(95 % CI {p.ci95[0]:.6g} to {p.ci95[1]:.6g})")
        show(r.calibrated_rows, f"after calibration (relative residual rms "
                                f"{c.residual_rms:.3g}):")
    route, pred = _test_route(r.extrapolation)
    lo, hi = r.search_range_m_s
    print(f"critical speeds [m/s] (model searched from {lo:g} to {hi:g} m/s):")
    print("| route | critical speed [m/s] |")
    print("|---|---|")
    print(f"| {route} | {pred} |")
    print(f"| model | {_speed(r.model_critical_speed_m_s)} |")
    if r.calibration is not None:
        print(f"| calibrated model | {_speed(r.calibrated_critical_speed_m_s)} |")
    if r.extrapolation.method != "fit":
        print(f"test damping: {r.extrapolation.note}")


def _test_route(e) -> tuple[str, str]:
    """Route label and value of the test's critical speed (a DampingExtrapolation)."""
    sigma = (f" +- {e.std_m_s:.2f} (1 sigma)" if math.isfinite(e.std_m_s) else
             " (no statistical uncertainty)")
    if e.method == "fit":
        return ("test damping, linear extrapolation to zero" if e.degree == 1 else
                f"test damping, degree-{e.degree} extrapolation to zero",
                f"{e.critical_speed_m_s:.2f}{sigma}")
    if e.method == "highest speeds":
        a, b = sorted(set(e.speeds_m_s))[-2:]
        bound = ", a lower bound" if e.lower_bound else ""
        return (f"test damping, extrapolation of the two highest speeds ({a:g}, {b:g} m/s)",
                f"{e.critical_speed_m_s:.2f}{sigma}{bound}")
    if e.method == "interpolated":
        return ("test damping, interpolated where it changes sign",
                f"{e.critical_speed_m_s:.2f}")
    return "test damping", "none (see below)"


@rig_app.command("simulate")
def rig_simulate(source: Annotated[str | None, typer.Argument(
                     help="Preset or TOML (default xiao2025-table2).")] = None,
                 out: Annotated[str | None, typer.Option(
                     "--out", help="Output folder (new, empty, or an earlier rig campaign).")
                 ] = None,
                 speeds: Annotated[str, typer.Option(
                     "--speeds", help="Taxi speeds [m/s], comma-separated, distinct, > 0.")
                 ] = "5,10,15,20,25,30",
                 duration: Annotated[float, typer.Option(
                     "--duration", help="Recorded length of each run [s] (> 0).")] = 4.0,
                 fs: Annotated[float, typer.Option(
                     "--fs", help="Sampling rate [Hz] (> 0).")] = 2000.0,
                 noise: Annotated[float, typer.Option(
                     "--noise", help="Measurement noise std [m/s] (>= 0).")] = 1e-5,
                 runout: Annotated[float, typer.Option(
                     "--runout", help="Flywheel lateral run-out [m] (>= 0).")] = 1e-4,
                 radius: Annotated[float, typer.Option(
                     "--radius", help="Flywheel radius [m] (> 0).")] = 0.5,
                 seed: Annotated[int, typer.Option("--seed", help="Random seed (>= 0).")] = 0,
                 impact: Annotated[float, typer.Option(
                     "--impact", help="Also write free decays after an impact of this "
                                      "torsion rate [rad/s] (> 0; 0: none).")] = 0.0,
                 set_: SetOpt = None, tire: TireOpt = None, option: OptionOpt = None,
                 quiet: QuietOpt = False) -> None:
    """Simulate a flywheel test campaign; write UFF 58b and CSV files and a manifest.
    \f
    Parameters
    ----------
    source : str, optional
        The test gear (default xiao2025-table2).
    out : str
        ``--out``: campaign folder, written whole or not at all.
    speeds : str
        ``--speeds``: comma-separated taxi speeds [m/s].
    duration, fs, noise, runout, radius, seed, impact
        The rig options ``--duration`` [s], ``--fs`` [Hz], ``--noise`` [m/s],
        ``--runout`` [m], ``--radius`` [m], ``--seed``, ``--impact`` [rad/s].
    set_, tire, option
        ``--set``, ``--tire``, ``--option`` of the gear.
    quiet : bool
        ``--quiet``: no progress bar.
    """
    from shimmylab.models import parse_number
    from shimmylab.testbench.rig import check_folder, rig_campaign

    if not out:
        raise InputError("--out: an output folder is required")
    if any(not v.strip() for v in speeds.split(",")):
        raise InputError(f"--speeds {speeds}: an empty value; give speeds like 5,10,20")
    values = [parse_number(v, what="--speeds") for v in speeds.split(",")]
    with _flags():
        check_folder(out)
        gear = _gear(source or "xiao2025-table2", set_, tire, option)
        with progress_bar(quiet) as progress:
            result = rig_campaign(gear, out, speeds=values, duration=duration, fs=fs,
                                  noise=noise, runout=runout, radius=radius, seed=seed,
                                  impact=impact, progress=progress)
    listed = ", ".join(f"{v:g}" for v in values)
    print(f"{result.manifest}: {len(result.runs)} runs of {gear.source} at {listed} m/s")
