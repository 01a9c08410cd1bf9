"""Figures of linear stability: the V-g-f diagram (damping and frequency against speed)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from shimmylab.linear.eigen import linearisation, mode_shapes, track_modes
from shimmylab.linear.stability import CriticalSpeedResult
from shimmylab.models import Gear
from shimmylab.plots.common import axis_label, panels, wrap_title

__all__ = ["vgf_figure", "speed_scan", "vgf_speeds", "vgf_curves",
           "ModeCurve"]

#: colours of the tracked modes, in order
MODE_COLOURS = ("tab:blue", "tab:orange", "tab:purple", "tab:brown", "tab:olive", "tab:cyan",
                "tab:pink", "tab:gray")


def speed_scan(gear: Gear, speeds: np.ndarray) -> np.ndarray:
    """Eigenvalues at each speed, shape (len(speeds), n) [1/s], each column one mode.

    Parameters
    ----------
    gear : Gear
        The gear.
    speeds : ndarray
        Increasing speeds [m/s].
    """
    poly = linearisation(gear)
    eigs = np.linalg.eigvals(poly(np.asarray(speeds, dtype=float)[None, :]))[0]
    return track_modes(eigs)


def vgf_figure(gear: Gear, result: CriticalSpeedResult, *, ax: Any = None,
               points: int = 601) -> Figure:
    """The V-g-f diagram: damping ratio and frequency of every mode against speed.

    Each oscillatory mode is tracked by continuity along the speed scan and
    drawn in its own colour, named in the legend by what it is (the dominant
    degree of freedom of its shape, :func:`shimmylab.linear.eigen.mode_shapes`).
    Non-oscillatory modes (real eigenvalues, damping ratio 1) are not drawn.
    The exact crossings from ``result`` are marked and explained in the legend.

    Parameters
    ----------
    gear : Gear
        The gear.
    result : CriticalSpeedResult
        Its crossings (exact) and speed range.
    ax : Figure or two Axes, optional
        Where to draw (damping above, frequency below); a new Figure if omitted.
    points : int
        Speeds sampled for the curves (the crossings themselves are exact).

    Returns
    -------
    matplotlib.figure.Figure
    """
    vmin, vmax = result.speed_range_m_s
    speeds = vgf_speeds(vmin, vmax, points)
    curves = vgf_curves(gear, speeds)
    fig, (ax1, ax2) = panels(ax, 2, figsize=(8.0, 7.0))
    finite = np.concatenate([m.damping_ratio[np.isfinite(m.damping_ratio)] for m in curves]
                            or [np.zeros(0)])
    top = float(np.clip(finite.max(), 0.05, 1.0)) if finite.size else 1.0
    bottom = float(min(finite.min(), -0.02)) if finite.size else -0.1
    pad = 0.05 * (top - bottom)
    for m in curves:
        f = m.frequency_hz[np.isfinite(m.frequency_hz)]
        zeta = np.abs(m.damping_ratio[np.isfinite(m.damping_ratio)])
        band = f"{f.min():.1f}-{f.max():.1f} Hz"  # the range it spans, not its two ends
        label = f"{m.label} ({band})"
        if zeta.size and zeta.max() < 0.01 * (top - bottom):  # else unseen under the zero line
            label = f"{m.label} ({band}; |damping ratio| <= {zeta.max():.1g}, on the zero line)"
        ax1.plot(speeds, m.damping_ratio, "-", color=m.colour, lw=1.6, label=label, zorder=3)
        ax2.plot(speeds, m.frequency_hz, "-", color=m.colour, lw=1.6)
    ax1.axhline(0.0, color="0.35", lw=0.8, zorder=2)  # under the curves: a mode may lie on it
    for cr in result.crossings:
        destab = cr.direction == "destabilizing"
        colour_c = "tab:red" if destab else "tab:green"
        what = f"{cr.mode or 'a mode'} {'loses' if destab else 'regains'} stability"
        for a in (ax1, ax2):
            a.axvline(cr.speed_m_s, color=colour_c, lw=1.0, ls="--")
        ax1.plot([cr.speed_m_s], [0.0], "o", color=colour_c, zorder=4,
                 label=f"{cr.speed_m_s:.2f} m/s: {what} ({cr.frequency_hz:.2f} Hz)")
        ax2.plot([cr.speed_m_s], [cr.frequency_hz], "o", color=colour_c)
    ax1.set_ylim(bottom - pad, top + pad)
    ax1.set_ylabel("damping ratio -Re/|lambda| [-]\n(below 0: growing, unstable)")
    ax2.set_ylabel("frequency Im(lambda)/(2 pi) [Hz]")
    ax2.set_xlabel(axis_label("V", "m/s"))
    ax1.legend(fontsize=7, loc="best")
    crit = result.critical_speed_m_s
    opts = ", ".join(f"{k}: {v}" for k, v in gear.options.items())
    title = f"{gear.title or gear.source} ({gear.model.name}{', ' + opts if opts else ''})"
    sub = (f"critical shimmy speed {crit:.2f} m/s at {result.critical_frequency_hz:.2f} Hz"
           if crit is not None else f"no destabilizing crossing in ({vmin:g}, {vmax:g}] m/s")
    ax1.set_title(wrap_title(f"V-g-f diagram: {title}\n{sub}"), fontsize=9)
    ax1.grid(alpha=0.3)
    ax2.grid(alpha=0.3)
    ax2.set_xlim(speeds[0], speeds[-1])
    fig.tight_layout()
    return fig


def vgf_speeds(vmin: float, vmax: float, points: int = 601) -> np.ndarray:
    """The speeds a V-g-f diagram samples [m/s]: ``points`` from just above 0 to ``vmax``.

    ``A(V)`` may be singular at V = 0 (1/V terms), so the scan starts just above it.

    Parameters
    ----------
    vmin, vmax : float
        Speed range [m/s]; the scan starts at ``max(vmin, 1e-6 * vmax)``.
    points : int
        Number of speeds.
    """
    return np.linspace(max(vmin, 1e-6 * vmax), vmax, points)


@dataclass(frozen=True)
class ModeCurve:
    """One oscillatory mode of a V-g-f diagram, tracked by continuity along the speeds.

    Attributes
    ----------
    label : str
        What the mode is (the dominant degree of freedom of its shape, named by the
        model), read at its first change of sign of damping, else mid-scan.
    colour : str
        Its matplotlib colour in :func:`vgf_figure`.
    damping_ratio : ndarray
        ``-Re/|lambda|`` [-] at each speed (NaN where the mode is not oscillatory).
    frequency_hz : ndarray
        ``Im(lambda)/(2 pi)`` [Hz] at each speed (NaN where not oscillatory).
    """

    label: str
    colour: str
    damping_ratio: np.ndarray
    frequency_hz: np.ndarray


def vgf_curves(gear: Gear, speeds: np.ndarray) -> list[ModeCurve]:
    """The curves of the V-g-f diagram: every oscillatory mode over ``speeds``.

    Non-oscillatory modes (real eigenvalues) and the lower halves of conjugate
    pairs are left out.

    Parameters
    ----------
    gear : Gear
        The gear.
    speeds : ndarray
        Increasing speeds [m/s] (:func:`vgf_speeds`).

    Returns
    -------
    list of ModeCurve
    """
    eigs = speed_scan(gear, speeds)
    mag = np.abs(eigs)
    zeta = np.where(mag > 0, -eigs.real / np.where(mag > 0, mag, 1.0), 0.0)
    freq = eigs.imag / (2 * np.pi)
    poly = linearisation(gear)
    out: list[ModeCurve] = []
    for j in range(eigs.shape[1]):
        if not np.any(freq[:, j] > 1e-9 * max(1.0, float(np.abs(freq).max()))):
            continue  # a real mode, or the lower half of a conjugate pair
        osc = freq[:, j] > 0
        # name the mode where it matters: at its crossing if it has one, else mid-scan
        k = _reference_index(speeds, zeta[:, j], osc)
        label = mode_shapes(gear, poly(np.array([speeds[k]]))[0],
                            np.array([eigs[k, j]])).labels[0]
        out.append(ModeCurve(label, MODE_COLOURS[len(out) % len(MODE_COLOURS)],
                             np.where(osc, zeta[:, j], np.nan), np.where(osc, freq[:, j], np.nan)))
    return out


def _reference_index(speeds: np.ndarray, zeta: np.ndarray, osc: np.ndarray) -> int:
    """Where to read a mode's shape: its first sign change of damping, else mid-range."""
    idx = np.flatnonzero(osc)
    z = zeta[idx]
    change = np.flatnonzero(np.signbit(z[1:]) != np.signbit(z[:-1]))
    if change.size:
        return int(idx[change[0]])
    return int(idx[len(idx) // 2])
