"""Figures of time histories and bifurcation diagrams."""

from __future__ import annotations

from typing import Any

from matplotlib.figure import Figure

from shimmylab.models import Gear
from shimmylab.plots.common import axis_label, panels, wrap_title

__all__ = ["time_history_figure", "bifurcation_figure"]


def time_history_figure(gear: Gear, result: Any, *, ax: Any = None) -> Figure:
    """Time histories of every position state.

    Parameters
    ----------
    gear : Gear
        The simulated gear (state names and units).
    result : SimulationResult
        From :func:`shimmylab.nonlinear.simulation.simulate`.
    ax : Figure or Axes (one per position state), optional
        Where to draw; a new Figure if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    names = gear.model.state_names
    units = gear.model.state_units
    show = [i for i, n in enumerate(names) if not n.endswith("_dot")]
    fig, axes = panels(ax, len(show), figsize=(7, 1.8 * len(show) + 0.8))
    for a, i in zip(axes, show, strict=True):
        a.plot(result.t, result.x[:, i], lw=0.8)
        a.set_ylabel(f"{names[i]} [{units[i]}]")
        a.grid(alpha=0.3)
    axes[-1].set_xlabel("time t [s]")
    s = result.summary
    status = s.status.replace("_", " ") if s is not None else ""  # words: "limit cycle"
    axes[0].set_title(wrap_title(f"{gear.title or gear.source} at V = {result.speed_m_s:g} m/s:"
                                 f" {status}"), fontsize=9)
    fig.tight_layout()
    return fig


def bifurcation_figure(result: Any, *, ax: Any = None, title: str | None = None) -> Figure:
    """Limit-cycle amplitude against speed or a parameter: stable solid, unstable dashed.

    Parameters
    ----------
    result : BifurcationResult
        From :func:`shimmylab.nonlinear.orbits.bifurcation` (``gear.bifurcation``).
    ax : Axes or Figure, optional
        Where to draw; a new Figure if omitted.
    title : str, optional
        First title line (default: the gear's source).

    Returns
    -------
    matplotlib.figure.Figure
    """
    ds = result.dataset
    lo, hi = ds.attrs["range"]
    param = result.parameter
    fig, (a,) = panels(ax, 1, figsize=(7, 4.5))
    # short dashes: an unstable stretch only a few pixels long (thota-5dof below 1.43 m/s)
    # still shows as dashed, not as a solid (stable) line
    dashed = (0, (2.0, 1.5))
    for start, stop, stable in result.equilibrium or [(lo, hi, True)]:
        a.plot([start, stop], [0, 0], ls="-" if stable else dashed, color="0.25",
               lw=2.0 if stable else 1.2)
    for h in result.hopf_points:
        a.plot([h], [0], "o", color="k", ms=4)
    for b in result.branches:
        for j in range(len(b.speed) - 1):
            style = "-" if b.stable[j] and b.stable[j + 1] else dashed
            a.plot(b.speed[j:j + 2], b.amplitude[j:j + 2], ls=style, color="tab:red", lw=1.6)
        for v, amp in b.folds:
            a.plot([v], [amp], "s", color="tab:blue", ms=5)
    state = result.branches[0].state if result.branches else "torsion"
    name = "speed" if param == "V" else param
    unit = ds[name].attrs.get("units", "-") if name in ds else "-"
    meaning = ds[name].attrs.get("long_name", "") if name in ds and param != "V" else ""
    a.set_xlabel(axis_label(param, "m/s" if param == "V" else unit, meaning))
    a.set_ylabel(f"limit-cycle amplitude of {state} [rad]")
    fixed = f" at V = {result.speed_m_s:g} m/s" if result.speed_m_s is not None else ""
    a.set_title(wrap_title(f"{title or ds.attrs.get('source', '')}{fixed}\nsolid stable, dashed "
                           "unstable (red: limit cycles, grey: the equilibrium); dots Hopf "
                           "points, squares folds"), fontsize=8)
    a.grid(alpha=0.3)
    fig.tight_layout()
    return fig
