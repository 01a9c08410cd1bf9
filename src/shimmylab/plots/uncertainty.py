"""Figures of uncertain gears: the CDF of the critical speed, convergence, sensitivity indices.

Each function draws on the caller's Axes (or a new Figure) and returns the
Figure (:mod:`shimmylab.plots.common`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from shimmylab.plots.common import panels, wrap_title

__all__ = ["cdf_figure", "convergence_figure", "indices_figure", "frequency_figure"]


def _title(result: Any, what: str) -> str:
    attrs = result.dataset.attrs
    spec = attrs.get("spec_title") or attrs.get("spec", "")
    return wrap_title(f"{attrs.get('source', '')}: {what}" + (f"\n{spec}" if spec else ""))


def cdf_figure(result: Any, ax: Any = None) -> Figure:
    """Empirical CDF of the first critical speed per case, with its confidence bands.

    The pointwise interval (shaded) and the simultaneous DKW band (dotted);
    the speed range searched ends at vmax, where censored samples sit; the
    required speed, if any, is marked with ``P(Vcr < V)`` and its interval.

    Parameters
    ----------
    result : MonteCarloResult
    ax : matplotlib Axes or Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (a,) = panels(ax, 1, figsize=(8.0, 5.0))
    cdf = result.cdf
    v = cdf.speed.values
    for i, case in enumerate(cdf.case.values):
        c = cdf.sel(case=case)
        line, = a.step(v, c.cdf.values, where="post", label=str(case), color=f"C{i}")
        a.fill_between(v, c.cdf_low.values, c.cdf_high.values, step="post", alpha=0.25,
                       color=line.get_color(), linewidth=0)
        a.step(v, c.band_low.values, where="post", ls=":", lw=0.8, color=line.get_color())
        a.step(v, c.band_high.values, where="post", ls=":", lw=0.8, color=line.get_color())
    lo, hi = result.dataset.attrs.get("speed_range_m_s", [v[0], v[-1]])
    if math.isfinite(hi):
        a.axvline(hi, color="0.5", lw=0.8)
        a.annotate("vmax: censored samples\nlie beyond", (hi, 0.02), ha="right", fontsize=8,
                   color="0.4")
    req = result.cases[0].required_speed_m_s if result.cases else math.nan
    if math.isfinite(req):
        a.axvline(req, color="k", ls="--", lw=1)
        text = "\n".join(f"{c.case}: P = {c.probability:.3g} [{c.probability_low:.2g}, "
                         f"{c.probability_high:.2g}]" for c in result.cases)
        a.annotate(f"V required {req:g} m/s\n{text}", (req, 0.98), va="top", ha="left",
                   fontsize=8, xytext=(4, 0), textcoords="offset points")
    a.set_xlabel("speed [m/s]")
    a.set_ylabel("P(first critical speed < speed)")
    a.set_ylim(-0.01, 1.01)
    a.grid(alpha=0.3)
    a.legend(title=f"{result.confidence:g} pointwise ({result.interval});\ndotted: "
                   "simultaneous (DKW)", fontsize=8, title_fontsize=8, loc="upper left")
    a.set_title(_title(result, f"distribution of the first critical speed, "
                               f"{result.dataset.sizes['sample']} samples ({result.sampler})"),
                fontsize=9)
    return fig


def convergence_figure(result: Any, ax: Any = None) -> Figure:
    """``P(Vcr < V_required)`` and its interval as the number of samples grows.

    Parameters
    ----------
    result : MonteCarloResult
    ax : matplotlib Axes or Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (a,) = panels(ax, 1, figsize=(8.0, 4.5))
    conv = result.convergence
    if not conv.data_vars:
        a.text(0.5, 0.5, "no required speed: nothing to converge", ha="center",
               transform=a.transAxes)
        return fig
    n = conv.n.values
    floor = []
    bounds: dict[float, float] = {}  # n -> upper bound with no failure: the same for every case
    none_yet: list[str] = []
    for i, case in enumerate(conv.case.values):
        c = conv.sel(case=case)
        p, lo, hi = c.probability.values, c.probability_low.values, c.probability_high.values
        some = p > 0
        if some.any():  # a case with no failure at all has no line to draw
            a.errorbar(n[some], p[some], yerr=[p[some] - lo[some], hi[some] - p[some]],
                       fmt="o-", ms=3, capsize=2, color=f"C{i}", label=str(case))
        if (~some).any():  # no failure yet: what the run can say is the upper bound
            none_yet.append(str(case))
            bounds.update(zip(n[~some].tolist(), hi[~some].tolist(), strict=True))
        floor += [x for x in (*p[some], *lo[lo > 0], *hi) if x > 0]
    if bounds:  # one series: per-case markers with no failure would lie on one another
        a.plot(list(bounds), list(bounds.values()), "v", mfc="none", color="0.3",
               label=f"no failure yet, upper bound ({', '.join(none_yet)})")
    a.set_xscale("log")
    if floor:
        a.set_yscale("log")
        a.set_ylim(min(floor) / 3, min(1.5, 3 * max(floor)))
    a.set_xlabel("samples")
    a.set_ylabel(f"P(Vcr < {conv.attrs['required_speed_m_s']:g} m/s)")
    a.grid(alpha=0.3, which="both")
    a.legend(fontsize=8, title=f"{result.confidence:g} interval ({result.interval})",
             title_fontsize=8)
    a.set_title(_title(result, "convergence of the probability"), fontsize=9)
    return fig


def frequency_figure(result: Any, ax: Any = None) -> Figure:
    """Histograms of the first critical speed and of its frequency, per case.

    Parameters
    ----------
    result : MonteCarloResult
    ax : matplotlib Figure, or a sequence of two Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (a, b) = panels(ax, 2, figsize=(8.0, 6.0), sharex=False)
    ds = result.dataset
    for i, case in enumerate(ds.case.values):
        c = ds.sel(case=case)
        keep = ~c.censored.values
        a.hist(c.critical_speed.values[keep], bins=60, histtype="step", color=f"C{i}",
               label=f"{case} ({int((~keep).sum())} censored at vmax)")
        f = c.critical_frequency.values
        b.hist(f[np.isfinite(f)], bins=60, histtype="step", color=f"C{i}", label=str(case))
    a.set_xlabel("first critical speed [m/s]")
    b.set_xlabel("frequency at the critical speed [Hz]")
    for x in (a, b):
        x.set_ylabel("samples")
        x.legend(fontsize=8)
        x.grid(alpha=0.3)
    a.set_title(_title(result, "critical speed and frequency"), fontsize=9)
    fig.tight_layout()
    return fig


def indices_figure(result: Any, ax: Any = None) -> Figure:
    """Bar chart of the sensitivity indices with their confidence intervals.

    Sobol': first-order and total indices side by side, with the bootstrap
    intervals as error bars; Morris: ``mu*`` with its interval and ``sigma``.
    The local variance shares (from the elasticities at the nominal gear) are
    drawn as markers when present.

    Parameters
    ----------
    result : SensitivityResult
    ax : matplotlib Axes or Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    ds = result.dataset
    order = result.ranking()
    fig, (a,) = panels(ax, 1, figsize=(max(6.0, 0.7 * len(order) + 3), 4.8))
    x = np.arange(len(order))
    sel = ds.sel(variable=order)
    if result.method == "sobol":
        w = 0.38
        a.bar(x - w / 2, sel.S1.values, w, yerr=sel.S1_conf.values, capsize=3,
              label="first order S1", color="C0")
        a.bar(x + w / 2, sel.ST.values, w, yerr=sel.ST_conf.values, capsize=3,
              label="total ST", color="C1")
        if "local_share" in sel:
            a.plot(x, sel.local_share.values, "kD", ms=5, label="local variance share "
                   "(elasticity x sd)^2")
        a.set_ylabel("Sobol' index [-]")
        a.axhline(0, color="k", lw=0.6)
    else:
        w = 0.38
        a.bar(x - w / 2, sel.mu_star.values, w, yerr=sel.mu_star_conf.values, capsize=3,
              label="mu* (mean |elementary effect|)", color="C0")
        a.bar(x + w / 2, sel.sigma.values, w, label="sigma (interactions, nonlinearity)",
              color="C2")
        a.set_ylabel(f"elementary effect [{ds.attrs.get('output_units', '')}]")
    a.set_xticks(x, order, rotation=35, ha="right")
    a.grid(alpha=0.3, axis="y")
    a.legend(fontsize=8, title=f"{ds.attrs.get('confidence', 0.95):g} intervals (bootstrap)",
             title_fontsize=8)
    what = ("Sobol' indices" if result.method == "sobol" else "Morris screening") + \
        f" of the critical speed, {ds.attrs.get('evaluations')} evaluations"
    a.set_title(wrap_title(f"{ds.attrs.get('source', '')}: {what} "
                           f"({ds.attrs.get('case', 'tolerances')})"), fontsize=9)
    fig.tight_layout()
    return fig
