"""Figures of test data: spectra, trends, model-test correlation.

Each function draws on a :class:`matplotlib.figure.Figure` that the caller
may pass (``fig=``, an empty figure) and returns it; none writes a file (the
command line saves them). Without ``fig`` a new figure is made with
:class:`matplotlib.figure.Figure` (no pyplot state).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

import numpy as np
from matplotlib.figure import Figure

from shimmylab.plots.common import axis_label, wrap_title
from shimmylab.testbench.correlation import CorrelationResult
from shimmylab.testbench.files import QUANTITIES, UNITS
from shimmylab.testbench.spectra import (
    CampaignSummary,
    Peak,
    Spectrum,
    find_peaks,
    noise_floor,
)

__all__ = ["spectra_figure", "trends_figure", "correlation_figure", "PEAK_SPAN"]


def _figure(fig: Figure | None, size: tuple[float, float]) -> Figure:
    return Figure(figsize=size) if fig is None else fig


#: with peaks marked and no upper band edge, the frequency axis ends at this many times the
#: highest marked peak (a 20 m/s rig run's peaks at 6 to 19 Hz filled the left 2 % of a
#: 0-1000 Hz axis)
PEAK_SPAN = 4.0


def spectra_figure(spectra: Sequence[tuple[str, Spectrum]], *, title: str = "",
                   fmin: float | None = None, fmax: float | None = None,
                   min_snr: float | None = None, peaks: Sequence[Iterable[Peak]] | None = None,
                   fig: Figure | None = None) -> Figure:
    """Amplitude spectra on a log scale, one panel each.

    With ``min_snr``, each panel also shows the noise threshold (``min_snr``
    times the :func:`~shimmylab.testbench.spectra.noise_floor`) and marks the
    largest peak above it (circle) and the largest peak below it when that is
    larger (cross, "below noise").

    With ``peaks`` (the peaks ``test spectra`` prints), each is marked by a
    numbered triangle above it and listed in the panel's legend (frequency and
    amplitude, as printed); with no upper band edge (``fmax`` None or inf) the
    frequency axis then ends at :data:`PEAK_SPAN` (4) times the highest marked
    peak (at most the Nyquist frequency), said in the title, so that the peaks
    are spread over the axis rather than crammed at its left end.

    Parameters
    ----------
    spectra : sequence of (str, Spectrum)
        Panel label and spectrum.
    title : str
        First line of the figure title.
    fmin, fmax : float, optional
        Frequency range shown [Hz] (default: from the first bin above 0 to the
        Nyquist frequency; ``inf`` is the Nyquist frequency).
    min_snr : float, optional
        Noise factor of the peaks used (the campaign summary's ``min_snr``).
    peaks : sequence of PeakList (or of sequences of Peak), optional
        The peaks to mark, one per spectrum (largest first, as
        :func:`~shimmylab.testbench.spectra.find_peaks` returns them).
    fig : Figure, optional
        An empty figure to draw on.

    Returns
    -------
    Figure
    """
    if peaks is not None and len(peaks) != len(spectra):
        raise ValueError("peaks: one sequence of peaks per spectrum")
    marks = [list(found) for found in peaks] if peaks is not None else None
    fig = _figure(fig, (7, 2.2 * len(spectra) + 0.8))
    axes = np.atleast_1d(fig.subplots(len(spectra), 1))
    marked = [p.frequency_hz for found in marks or () for p in found]
    open_top = fmax is None or math.isinf(fmax)
    span = PEAK_SPAN * max(marked) if marked and open_top else None
    for j, (ax, (label, s)) in enumerate(zip(axes, spectra, strict=True)):
        top = float(s.frequency[-1] if fmax is None or math.isinf(fmax) else fmax)
        if span is not None:
            top = min(top, span)
        keep = (s.frequency > 0) & (s.frequency <= top) & (s.frequency >= (fmin or 0.0))
        shown = s.amplitude[keep]
        ax.semilogy(s.frequency[keep], np.where(shown > 0, shown, np.nan), lw=0.8)
        if span is not None:
            ax.set_xlim(fmin or 0.0, top)
        if min_snr is not None:
            lo, hi = fmin or 0.0, math.inf if fmax is None else fmax
            ax.semilogy(s.frequency, min_snr * noise_floor(s, fmin=lo, fmax=hi), "--",
                        color="0.5", lw=0.8, label=f"{min_snr:g} x noise floor")
            found = find_peaks(s, count=1, fmin=lo, fmax=hi, min_snr=min_snr)
            if found:
                p = found[0]
                ax.plot(p.frequency_hz, p.amplitude, "o", mfc="none", color="tab:green",
                        label=f"largest peak above noise: {p.frequency_hz:.4g} Hz")
            if found.below_noise:
                p = found.below_noise[0]
                ax.plot(p.frequency_hz, p.amplitude, "x", color="tab:red",
                        label=f"below noise, not used: {p.frequency_hz:.4g} Hz")
            ax.legend(fontsize=6, loc="lower right", bbox_to_anchor=(1.0, 1.0), ncol=3,
                      frameon=False, borderaxespad=0.1)
        if marks is not None and marks[j]:
            for i, p in enumerate(marks[j]):  # as printed: frequency to 0.1 mHz, 4 digits
                ax.plot(p.frequency_hz, p.amplitude * 1.6, "v", color="tab:red", ms=5,
                        label=f"{i + 1}: {p.frequency_hz:.4f} Hz, {p.amplitude:.4g} {s.unit}")
                ax.annotate(str(i + 1), (p.frequency_hz, p.amplitude * 1.6), xytext=(0, 5),
                            textcoords="offset points", ha="center", fontsize=7,
                            color="tab:red")
            ax.set_ylim(top=max(ax.get_ylim()[1], 15 * max(p.amplitude for p in marks[j])))
            ax.legend(fontsize=7, loc="upper right", title="peaks", title_fontsize=7)
        ax.set_ylabel(f"{s.quantity} [{s.unit}]")
        ax.grid(alpha=0.3, which="both")
        ax.set_title(str(label), fontsize=8, loc="left")
    cut = span is not None and span < max(s.frequency[-1] for _, s in spectra)
    axes[-1].set_xlabel("frequency [Hz]" + (f" (shown to {PEAK_SPAN:g} x the highest marked "
                                            f"peak, {span:.4g} Hz)" if cut else ""))
    first = spectra[0][1]
    fig.suptitle(wrap_title(f"{title}\nsingle-sided peak amplitude spectra ({first.window} "
                            f"window, {first.detrend} trend removed)", 100), fontsize=9)
    fig.tight_layout()
    return fig


def trends_figure(summary: CampaignSummary, *, fig: Figure | None = None) -> Figure:
    """Largest peak of displacement, velocity and acceleration above noise, and its
    frequency, against taxi speed; speeds where the spectrum has no peak above
    noise are marked "below noise" on the axis.

    Parameters
    ----------
    summary : CampaignSummary
    fig : Figure, optional
        An empty figure to draw on.

    Returns
    -------
    Figure
    """
    fig = _figure(fig, (6.5, 7))
    axes = fig.subplots(3, 1, sharex=True)
    speeds = [r.speed_m_s for r in summary.rows]
    skipped = {(v, q) for v, q, _ in summary.below_noise}
    for ax, q in zip(axes, QUANTITIES, strict=True):
        amps = [r.amplitude(q) for r in summary.rows]
        ax.plot(speeds, amps, "o-")
        ax2 = ax.twinx()
        ax2.plot(speeds, [r.frequency(q) for r in summary.rows], "s--", color="tab:orange")
        quiet = [v for v, a in zip(speeds, amps, strict=True) if math.isnan(a)]
        if quiet:
            ax.plot(quiet, [0.04] * len(quiet), "x", color="tab:red",
                    transform=ax.get_xaxis_transform(), label="below noise")
        marked = [(v, a) for v, a in zip(speeds, amps, strict=True) if (v, q) in skipped
                  and not math.isnan(a)]
        if marked:
            ax.plot(*zip(*marked, strict=True), "o", mfc="none", ms=11, color="tab:red",
                    label="a larger peak below noise skipped")
        if quiet or marked:
            ax.legend(fontsize=7, loc="upper left")
        ax.set_ylabel(f"peak {q} [{UNITS[q]}]")
        ax2.set_ylabel("its frequency [Hz]", color="tab:orange")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel(axis_label("V", "m/s", "taxi speed"))
    axes[0].set_title(f"largest spectral peak standing {summary.min_snr:g} times above the "
                      "noise floor, against taxi speed", fontsize=9)
    fig.tight_layout()
    return fig


def correlation_figure(result: CorrelationResult, *, title: str = "",
                       fig: Figure | None = None) -> Figure:
    """Test (markers) and model (lines) frequency and damping ratio against speed,
    with the damping extrapolation to zero.

    Parameters
    ----------
    result : CorrelationResult
    title : str
    fig : Figure, optional
        An empty figure to draw on.

    Returns
    -------
    Figure
    """
    fig = _figure(fig, (6.5, 5.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    rows = result.rows
    v = [r.speed_m_s for r in rows]
    used = [r for r in rows if r.matched]
    out = [r for r in rows if not r.matched]  # paired with no model mode: left out of the fits
    for ax, key in ((ax1, "test_frequency_hz"), (ax2, "test_damping_ratio")):
        ax.plot([r.speed_m_s for r in used], [getattr(r, key) for r in used], "o", label="test")
        if out:
            ax.plot([r.speed_m_s for r in out], [getattr(r, key) for r in out], "x",
                    color="0.5", label="test, not used (no model mode within the frequency "
                                       "ratio)")
    ax1.plot(v, [r.model_frequency_hz for r in rows], "-", label="model")
    ax2.plot(v, [r.model_damping_ratio for r in rows], "-", label="model")
    if result.calibrated_rows:
        cal = result.calibrated_rows
        ax1.plot(v, [r.model_frequency_hz for r in cal], "--", label="model, calibrated")
        ax2.plot(v, [r.model_damping_ratio for r in cal], "--", label="model, calibrated")
    e = result.extrapolation
    if e.method != "fit" and np.isfinite(e.fit_zero_m_s):
        vv = np.linspace(min(v), max(v), 50)  # the fit of all runs, not used: crosses inside
        ax2.plot(vv, np.polyval(e.coefficients, vv), "--", color="0.6", lw=0.8,
                 label=f"fit of all runs (zero at {e.fit_zero_m_s:.1f} m/s inside the "
                       "tested range: not used)")
    if np.isfinite(e.critical_speed_m_s):
        start = {"fit": min(v), "highest speeds": sorted(set(v))[-2]}.get(
            e.method, e.critical_speed_m_s)
        vv = np.linspace(start, e.critical_speed_m_s, 50)
        what = {"fit": "extrapolated", "highest speeds": "extrapolated from the two highest "
                "speeds", "interpolated": "interpolated"}[e.method]
        bound = ", lower bound" if e.lower_bound else ""
        ax2.plot(vv, np.polyval(e.trend_coefficients, vv), ":", color="k")
        ax2.plot([e.critical_speed_m_s], [0.0], "kx",
                 label=f"{what}: {e.critical_speed_m_s:.1f} m/s{bound}")
    ax2.axhline(0, color="0.5", lw=0.8)
    ax1.set_ylabel("frequency [Hz]")
    ax2.set_ylabel("damping ratio [-]")
    ax2.set_xlabel(axis_label("V", "m/s", "taxi speed"))
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax1.set_title(title, fontsize=8)
    fig.tight_layout()
    return fig
