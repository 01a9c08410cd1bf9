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
from shimmylab.plots.studies import legend_below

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
        # the failures each P rests on: one failure in 4096 is not an estimate to trust
        from shimmylab.studies.uncertainty import ROUGH_FAILURES

        def rests(c: Any) -> str:
            if c.failures == 0:
                return "no failure"
            return f"{c.failures} failure{'' if c.failures == 1 else 's'}" + \
                (": rough" if c.failures < ROUGH_FAILURES else "")

        text = "\n".join(f"{c.case}: {c.probability:.3g} [{c.probability_low:.2g}, "
                         f"{c.probability_high:.2g}], {rests(c)}" for c in result.cases)
        if any(c.rough for c in result.cases):
            text += f"\n(rough: fewer than {ROUGH_FAILURES} failures)"
        right = req > 0.5 * (v[0] + v[-1])  # the text on the side with room
        a.annotate(f"V required {req:g} m/s: P(Vcr < V) [interval]\n{text}", (req, 0.98),
                   va="top",
                   ha="right" if right else "left", fontsize=7,
                   xytext=(-4 if right else 4, 0), textcoords="offset points",
                   bbox=dict(boxstyle="round,pad=0.3", fc="white", ec="0.7", alpha=0.85))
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


#: horizontal spacing [points] of the error bars of several cases at one sample count, and
#: the gap left of them of the "no failure yet" bounds (which would otherwise cover them)
DODGE_PT = 5.0
BOUND_GAP_PT = 8.0


def _shifted(a: Any, artists: Any, dx: float) -> None:
    """Move ``artists`` (drawn in data coordinates on ``a``) ``dx`` points to the right."""
    from matplotlib.transforms import offset_copy

    shift = offset_copy(a.transData, fig=a.get_figure(root=True), x=dx, y=0.0, units="points")
    for artist in artists:
        artist.set_transform(shift)


def convergence_figure(result: Any, ax: Any = None) -> Figure:
    """``P(Vcr < V_required)`` and its interval as the number of samples grows.

    An estimate is drawn by how many failures it rests on (the ``failures`` of
    :attr:`MonteCarloResult.convergence`):

    * at least :data:`~shimmylab.studies.uncertainty.ROUGH_FAILURES` (10):
      filled markers joined by a line, with their intervals;
    * 1 to 9: open markers with their intervals, **not joined**, the number of
      failures written beside each (a rough estimate: one failure in ``n``
      samples is ``1/n``, and joined such points draw a slope of -1 that looks
      like convergence);
    * none yet: only the upper bound of the interval (grey triangles; one
      series for every such case, the bound depending on ``n`` alone).

    The error bars of several cases at one ``n`` are spread a few points apart
    (:data:`DODGE_PT`) and the triangles drawn :data:`BOUND_GAP_PT` points left
    of them, so that neither covers the other; the data stay at ``n``.

    Parameters
    ----------
    result : MonteCarloResult
    ax : matplotlib Axes or Figure, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    from shimmylab.studies.uncertainty import ROUGH_FAILURES

    fig, (a,) = panels(ax, 1, figsize=(8.0, 4.5))
    conv = result.convergence
    if not conv.data_vars:
        a.text(0.5, 0.5, "no required speed: nothing to converge", ha="center",
               transform=a.transAxes)
        return fig
    n = conv.n.values
    counts = {str(case): (conv.failures.sel(case=case).values if "failures" in conv else
                          np.rint(conv.probability.sel(case=case).values * n))
              for case in conv.case.values}
    drawn = [c for c in counts if (counts[c] > 0).any()]  # cases with a failure to draw
    floor = []
    bounds: dict[float, float] = {}  # n -> upper bound with no failure: the same for every case
    none_yet: list[str] = []
    rough = False
    for i, case in enumerate(conv.case.values):
        c = conv.sel(case=case)
        p, lo, hi = c.probability.values, c.probability_low.values, c.probability_high.values
        k = counts[str(case)]
        dx = DODGE_PT * (drawn.index(str(case)) - (len(drawn) - 1) / 2) if str(case) in \
            drawn else 0.0
        enough, few = k >= ROUGH_FAILURES, (k > 0) & (k < ROUGH_FAILURES)
        if enough.any():
            bars = a.errorbar(n[enough], p[enough],
                              yerr=[p[enough] - lo[enough], hi[enough] - p[enough]],
                              fmt="o-", ms=3, capsize=2, color=f"C{i}", label=str(case))
            _shifted(a, bars.get_children(), dx)
        if few.any():  # rough: open, not joined, each with its count
            bars = a.errorbar(n[few], p[few], yerr=[p[few] - lo[few], hi[few] - p[few]],
                              fmt="o", ms=4, mfc="white", capsize=2, color=f"C{i}", ls="none",
                              label=None if enough.any() else str(case))
            _shifted(a, bars.get_children(), dx)
            for x, y, kk in zip(n[few], p[few], k[few], strict=True):
                a.annotate(f"{int(kk)}", (x, y), xytext=(dx + 4, 2), textcoords="offset points",
                           fontsize=7, color=f"C{i}")
            rough = True
        if (k == 0).any():  # no failure yet: what the run can say is the upper bound
            none_yet.append(str(case))
            bounds.update(zip(n[k == 0].tolist(), hi[k == 0].tolist(), strict=True))
        floor += [x for x in (*p[k > 0], *lo[lo > 0], *hi) if x > 0]
    if bounds:  # one series: per-case markers with no failure would lie on one another
        line, = a.plot(list(bounds), list(bounds.values()), "v", mfc="none", color="0.3",
                       label=f"no failure yet, upper bound ({', '.join(none_yet)})")
        spread = DODGE_PT * (len(drawn) - 1) / 2 if drawn else 0.0
        _shifted(a, [line], -(spread + BOUND_GAP_PT))
    a.set_xscale("log")
    if floor:
        a.set_yscale("log")
        a.set_ylim(min(floor) / 3, min(1.5, 3 * max(floor)))
    a.set_xlabel("samples n")
    a.set_ylabel(f"P(Vcr < {conv.attrs['required_speed_m_s']:g} m/s)")
    a.grid(alpha=0.3, which="both")
    handles = a.get_legend_handles_labels()[0]
    if rough:  # what the open markers mean, once for every case
        from matplotlib.lines import Line2D

        handles.append(Line2D([], [], marker="o", ms=4, mfc="white", color="0.3", ls="none",
                              label=f"open: fewer than {ROUGH_FAILURES} failures, a rough "
                                    "estimate (not joined; beside it: the failures)"))
    a.set_title(_title(result, f"convergence of the probability (bars: its "
                               f"{result.confidence:g} interval, {result.interval})"),
                fontsize=9)
    # below the axes: inside, it covered the error bars of the smallest probabilities
    legend_below(a, handles, grow=ax is None)
    fig.tight_layout()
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
