"""Figures of sweeps, studies and stability maps."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
from matplotlib.colors import SymLogNorm
from matplotlib.figure import Figure
from matplotlib.transforms import ScaledTranslation

from shimmylab.linear.stability import critical_speeds
from shimmylab.plots.common import axis_label, panels, parameter_meaning, wrap_title
from shimmylab.plots.stability import vgf_figure
from shimmylab.studies.oneparam import located, mode_switches, true_runs

__all__ = ["study_figure", "map_figure", "sweep_figure", "map_result_figure", "limit_figure",
           "margin_figure", "hopf_curves_figure", "draw_criticality", "growth_norm",
           "label_modes", "legend_below"]


#: line colours of boundary curves, one per mode
BOUNDARY_COLOURS = ("black", "darkgreen", "darkmagenta", "saddlebrown")

#: the subcritical parts of Hopf curves (l1 > 0): drawn over the curve in this style
SUBCRITICAL_STYLE = dict(color="orangered", lw=3.2, ls=(0, (2.5, 1.5)), solid_capstyle="butt")
SUBCRITICAL_LABEL = ("subcritical (hysteresis: an unstable cycle on the stable side; "
                     "shimmy a disturbance can start there)")
#: a curve where another mode is already unstable: the boundary of that mode only
INSIDE_STYLE = dict(color="0.55", lw=2.6, ls=(0, (0.8, 1.6)), solid_capstyle="round")
INSIDE_LABEL = "inside the unstable region (another mode already unstable)"

#: codimension-two points: marker, face colour and legend text
CODIM_TWO_STYLE = {
    "HH": ("s", "white", "HH: Hopf-Hopf (two modes on the boundary)"),
    "GH": ("D", "gold", "GH: generalised Hopf (onset changes super/subcritical)"),
    "ZH": ("^", "cyan", "ZH: zero-Hopf"),
}


def curve_name(c: Any) -> str:
    """A boundary curve's name in legends: its mode and, for a Hopf curve, its frequencies."""
    f = np.asarray(c.frequency, float)
    f = f[np.isfinite(f)]
    if c.kind != "hopf" or not f.size:
        return c.mode or c.kind
    lo, hi = float(f.min()), float(f.max())
    band = f"{lo:.3g} Hz" if f"{lo:.3g}" == f"{hi:.3g}" else f"{lo:.3g}-{hi:.3g} Hz"
    return f"{c.mode or c.kind}, {band}"


def label_modes(a: Any, c: Any) -> None:
    """Write on a drawn curve what its crossing mode is: each stretch of one label
    (:attr:`~shimmylab.studies.boundary.BoundaryCurve.modes`, the rule of ``shimmylab
    critical``) named at its middle, so a label that changes along the curve is shown where.

    Parameters
    ----------
    a : matplotlib Axes
        Where the curve is drawn.
    c : BoundaryCurve
        The curve.
    """
    modes = list(getattr(c, "point_modes", None) or [c.mode] * len(c.x))
    lo, hi = a.get_xlim()
    start = 0
    for k in range(1, len(modes) + 1):
        if k == len(modes) or modes[k] != modes[start]:
            mid = (start + k - 1) // 2
            # in the right half the text runs leftwards, never past the plot's edge
            right = (c.x[mid] - lo) > 0.5 * (hi - lo)
            a.annotate(modes[start] or c.kind, (c.x[mid], c.y[mid]), fontsize=7,
                       xytext=(-3 if right else 3, 3), textcoords="offset points",
                       ha="right" if right else "left")
            start = k


def _pieces(x: np.ndarray, y: np.ndarray, flag: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """The runs of consecutive points where ``flag`` holds (two points or more)."""
    return [(x[a:b], y[a:b]) for a, b in true_runs(flag) if b - a > 1]


def _no_onset_label(lo: float, hi: float) -> str:
    """No destabilizing crossing in the range, but unstable at its start."""
    return f"unstable at {lo:g} m/s, no onset up to {hi:g} m/s"


def _subcritical_pieces(c: Any) -> list[tuple[np.ndarray, np.ndarray]]:
    """The pieces of a curve where l1 > 0 on the stability boundary, cut at the
    interpolated sign changes of l1 (points inside the unstable region count as l1 <= 0)."""
    if getattr(c, "l1", None) is None:
        return []
    inside = getattr(c, "others_unstable", None)
    x, y, l1 = (np.asarray(v, float) for v in (c.x, c.y, c.l1))
    if inside is not None:
        l1 = np.where(np.asarray(inside, bool), -1.0, l1)
    pieces, cur_x, cur_y = [], [], []
    for k in range(len(x)):
        if k > 0 and np.isfinite(l1[k - 1]) and np.isfinite(l1[k]) \
                and (l1[k - 1] > 0) != (l1[k] > 0):
            t = l1[k - 1] / (l1[k - 1] - l1[k])
            cur_x.append(x[k - 1] + t * (x[k] - x[k - 1]))
            cur_y.append(y[k - 1] + t * (y[k] - y[k - 1]))
            if l1[k] <= 0:  # leaving a subcritical piece
                pieces.append((np.array(cur_x), np.array(cur_y)))
                cur_x, cur_y = [], []
        if l1[k] > 0:
            cur_x.append(x[k])
            cur_y.append(y[k])
    if len(cur_x) > 1:
        pieces.append((np.array(cur_x), np.array(cur_y)))
    return [p for p in pieces if len(p[0]) > 1]


def _criticality_words(c: Any) -> str:
    """A curve's onset in a legend: subcritical where drawn so (on the stability boundary),
    or only inside the unstable region, where no stretch is drawn (the legend must not
    promise a subcritical part the figure does not show)."""
    sub = np.asarray(c.subcritical, bool)
    inside = getattr(c, "others_unstable", None)
    inside = np.zeros_like(sub) if inside is None else np.asarray(inside, bool)
    if (sub & ~inside).any():
        return "partly subcritical"
    if sub.any():
        return "supercritical on the boundary; subcritical only inside the unstable region"
    return "supercritical"


def draw_criticality(a: Any, curves: Any, points: Any = ()) -> None:
    """Over drawn curves: their subcritical parts, and the codimension-two points, labelled.

    Parameters
    ----------
    a : matplotlib Axes
        Where the curves are drawn.
    curves : list of BoundaryCurve
        Curves (those with ``l1`` get their subcritical parts marked).
    points : list of CodimTwoPoint
        HH, GH and ZH points (markers labelled with their kind).
    """
    labelled = inside_labelled = False
    for c in curves:
        inside = getattr(c, "others_unstable", None)
        if inside is not None:
            for px, py in _pieces(np.asarray(c.x), np.asarray(c.y), np.asarray(inside, bool)):
                a.plot(px, py, **INSIDE_STYLE, zorder=3,
                       label=None if inside_labelled else INSIDE_LABEL)
                inside_labelled = True
        for px, py in _subcritical_pieces(c):
            a.plot(px, py, **SUBCRITICAL_STYLE, zorder=3,
                   label=None if labelled else SUBCRITICAL_LABEL)
            labelled = True
    seen: set[str] = set()
    for p in points:
        marker, face, text = CODIM_TWO_STYLE.get(p.kind, ("o", "white", p.kind))
        a.plot([p.x], [p.y], marker, ms=8, mfc=face, mec="black", mew=1.3, ls="none", zorder=5,
               label=None if p.kind in seen else text)
        a.annotate(p.kind, (p.x, p.y), xytext=(6, -11), textcoords="offset points",
                   fontsize=8, fontweight="bold", zorder=6)
        seen.add(p.kind)

#: legend of the points double precision cannot resolve (a map's or a sweep's ``unresolved``)
UNRESOLVED_LABEL = "unresolved (conditioning)"


def _unresolved(ds: Any, dims: list[str]) -> np.ndarray | None:
    """The ``unresolved`` flag on ``dims`` (transposed), or None where nothing is flagged."""
    if "unresolved" not in ds or not bool(ds["unresolved"].any()):
        return None
    return np.asarray(ds["unresolved"].transpose(*dims).values, dtype=bool)


def geometric(values: np.ndarray) -> bool:
    """True if the grid values are positive and geometrically spaced (a log axis)."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size < 3 or not np.all(v > 0):
        return False
    step = np.diff(np.log(v))
    return bool(np.allclose(step, step[0], rtol=1e-6, atol=0.0) and
                not np.allclose(np.diff(v), v[1] - v[0], rtol=1e-6, atol=0.0))


#: a geometric axis reaching past these is drawn as log10 of its values on a linear axis
#: (matplotlib's log scale overflows on ticks near 1e308)
LOG_SCALE_LIMITS = (1e-200, 1e200)


def axis_scale(values: np.ndarray) -> str:
    """How to draw a grid axis: ``"linear"``, ``"log"`` or ``"log10"`` (log10 of the values)."""
    if not geometric(values):
        return "linear"
    v = np.asarray(values, dtype=float)
    inside = v.min() >= LOG_SCALE_LIMITS[0] and v.max() <= LOG_SCALE_LIMITS[1]
    return "log" if inside else "log10"


def _to_axes(values: Any, scale: str) -> Any:
    """Values in the coordinates of an axis drawn with ``scale``."""
    return np.log10(values) if scale == "log10" else values


def _scale_axes(a: Any, xscale: str, yscale: str) -> None:
    if xscale == "log":
        a.set_xscale("log")
    if yscale == "log":
        a.set_yscale("log")


def cell_edges(values: np.ndarray) -> np.ndarray:
    """Edges of the cells centred on the grid values: midpoints, geometric on a log axis."""
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return np.array([v[0] - 0.5, v[0] + 0.5]) if v.size else v
    w = np.log(v) if geometric(v) else v
    mid = 0.5 * (w[1:] + w[:-1])
    edges = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    if not geometric(v):
        return edges
    with np.errstate(over="ignore", under="ignore"):
        out = np.exp(edges)
    # half a cell past 1e300 (or below 1e-300) is not a float: end the cell at the value
    out[0] = out[0] if out[0] > 0 else v[0]
    out[-1] = out[-1] if np.isfinite(out[-1]) else v[-1]
    return out


def _hatch_unresolved(a: Any, x: np.ndarray, y: np.ndarray, flag: np.ndarray) -> Any:
    """Grey hatched cells where ``flag`` (shape (y, x)) is set; the legend handle."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    a.pcolor(cell_edges(x), cell_edges(y), np.ma.masked_where(~flag, np.ones(flag.shape)),
             cmap=ListedColormap(["0.75"]), hatch="///", edgecolor="0.45", linewidth=0.0)
    return Patch(facecolor="0.75", edgecolor="0.45", hatch="///", label=UNRESOLVED_LABEL)


def _stable_at_vmin(ds: Any, shape: tuple[int, ...], dims: list[str] | None = None) -> Any:
    """Where the sweep starts stable (``stable_at_vmin == 1``): only there does "no onset"
    mean "stable up to vmax" (all True for a dataset without the variable)."""
    if "stable_at_vmin" not in ds:
        return np.ones(shape, bool)
    var = ds.stable_at_vmin
    return (var.transpose(*dims) if dims else var).values == 1


#: behind a label written over lines: the lines stay visible around it, not through it
_LABEL_BOX = dict(boxstyle="square,pad=0.15", fc="white", ec="none", alpha=0.85)


def _study_curves(x: np.ndarray, vcr: np.ndarray, freq: np.ndarray, edges: Any,
                  switches: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The critical-speed and frequency curves of a study through its located points.

    At a located change of the critical mode the speed curve runs through the switch
    point (a corner: continuous) or breaks there (a jump), and the frequency curve
    breaks there (two modes); at a located end of a stretch without a crossing the
    speed curve runs to the value just on its side (vmax where the crossing leaves the
    range there). A change not located (``kind == "grid"``) breaks both curves in the
    middle of the cell: a line joining two modes would draw a ramp not in the data.

    Returns
    -------
    (xs, vs, fx, fs) : ndarray
        The speed curve and the frequency curve (NaN: a break).
    """
    extra: dict[int, list[tuple[float, str, Any]]] = {}
    for e in edges:
        if e.refined and np.isfinite(e.speed_m_s):
            extra.setdefault(e.cell, []).append((e.at, "edge", e))
    for w in switches:
        extra.setdefault(w.cell, []).append((w.at, "switch", w))
    nan = float("nan")
    xs: list[float] = []
    vs: list[float] = []
    fx: list[float] = []
    fs: list[float] = []
    for i in range(len(x)):
        xs.append(x[i])
        vs.append(vcr[i])
        fx.append(x[i])
        fs.append(freq[i])
        if i + 1 == len(x):
            break
        # the points of the cell in the order of the grid
        for at, what, item in sorted(extra.get(i, []),
                                     key=lambda t: t[0] * np.sign(x[i + 1] - x[i])):
            if what == "edge":
                xs.append(at)
                vs.append(item.speed_m_s)
                fx.append(at)
                fs.append(item.frequency_hz)
            elif item.kind == "corner":
                xs.append(at)
                vs.append(item.speed_m_s)
                fx += [at, at, at]
                fs += [item.frequency_before_hz, nan, item.frequency_after_hz]
            elif item.kind == "jump":
                xs += [at, at, at]
                vs += [item.speed_before_m_s, nan, item.speed_after_m_s]
                fx += [at, at, at]
                fs += [item.frequency_before_hz, nan, item.frequency_after_hz]
            else:
                xs.append(at)
                vs.append(nan)
                fx.append(at)
                fs.append(nan)
    return np.array(xs), np.array(vs), np.array(fx), np.array(fs)


def study_figure(ds: Any, axis: Any, *, ax: Any = None) -> Figure:
    """Critical speed and frequency against one study axis, over the whole requested range.

    Where there is no destabilizing crossing up to the top of the speed range,
    the figure says so, not a curve that silently ends: a green band at ``vmax``
    marked "stable up to vmax" where the gear is stable at vmin, a red one
    ("unstable at vmin, no onset up to vmax") where it is not. The band starts
    where the study located the end of the crossings between the grid points, and
    the curve runs up to it. Where the critical mode changes, the curve runs
    through the located switch point (dashed line): at a corner (two modes
    crossing at one speed, marked with its speed) it is continuous, at a jump it
    breaks there; the frequency curve breaks there (two modes). A dataset
    without located points (:func:`shimmylab.studies.oneparam.located`) breaks
    both curves in the middle of the cell.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`shimmylab.studies.oneparam.one_parameter`.
    axis : StudyAxis
        The studied axis (name, label, unit, nominal value, spacing).
    ax : Figure or two Axes, optional
        Where to draw; a new Figure if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    x = np.asarray(ds[axis.name].values, dtype=float)
    vcr = np.asarray(ds.critical_speed.values, dtype=float)
    lo, hi = ds.attrs["speed_range_m_s"]
    fig, (ax1, ax2) = panels(ax, 2, figsize=(6.5, 5.5))
    freq = np.asarray(ds.critical_frequency.values, dtype=float)
    # where the critical mode changes (its frequency jumps) and where the crossings stop,
    # located between the grid points by the study (one_parameter); a dataset without
    # them: the mode changes at the middle of the cell, not located
    found = located(ds, axis.name)
    edges, switches = found if found is not None else (
        [], mode_switches(x, vcr, freq, log=bool(getattr(axis, "log", False))))
    xs, vs, fx, fs = _study_curves(x, vcr, freq, edges, switches)
    ax1.plot(xs, vs, "-", color="tab:blue", label="critical speed")
    ax2.plot(fx, fs, "-", color="tab:orange")
    # a grid point with a critical speed between two without: no line reaches it, so a
    # marker (thota-5dof's Iz = 50 kg m^2, 9.51 m/s, was not drawn at all)
    alone = [a for a, b in true_runs(np.isfinite(vcr)) if b - a == 1]
    ax1.plot(x[alone], vcr[alone], "o", ms=3.5, color="tab:blue")
    ax2.plot(x[alone], freq[alone], "o", ms=3.5, color="tab:orange")
    for n, w in enumerate(switches):
        for a in (ax1, ax2):
            a.axvline(w.at, color="0.5", lw=0.8, ls="--",
                      label="critical mode changes" if (a is ax1 and n == 0) else None)
        if w.kind == "corner":
            ax1.plot([w.at], [w.speed_m_s], "o", ms=3.5, color="tab:blue", zorder=4)
            ax1.annotate(f"{w.speed_m_s:.1f} m/s", (w.at, w.speed_m_s), xytext=(-5, 0),
                         textcoords="offset points", fontsize=7, ha="right", va="center",
                         color="0.3", bbox=_LABEL_BOX)
        # between the two frequencies, beside the line: no curve there near the switch
        mid_f = 0.5 * (w.frequency_before_hz + w.frequency_after_hz)
        ax2.annotate(f"{w.frequency_before_hz:.1f} -> {w.frequency_after_hz:.1f} Hz",
                     (w.at, mid_f if np.isfinite(mid_f) else np.nanmax(freq)), xytext=(3, 0),
                     textcoords="offset points", fontsize=7, ha="left", va="center",
                     color="0.3", bbox=_LABEL_BOX)
    none = ~np.isfinite(vcr)
    at_edge = {e.cell: e.at for e in edges if e.refined}
    # no destabilizing crossing: stable up to vmax only if stable at vmin to begin with
    stable0 = _stable_at_vmin(ds, none.shape)
    for mask, color, text in ((none & stable0, "tab:green", f"stable up to {hi:g} m/s"),
                              (none & ~stable0, "tab:red", _no_onset_label(lo, hi))):
        # every run of such points, as a band reaching the top of the range, from its
        # located ends (the middle of the cell where not located)
        for n, (first, stop) in enumerate(true_runs(mask)):
            last = stop - 1
            left = x[first] if first == 0 else at_edge.get(first - 1,
                                                           0.5 * (x[first - 1] + x[first]))
            right = x[last] if last == len(x) - 1 else at_edge.get(last,
                                                                   0.5 * (x[last] + x[last + 1]))
            ax1.axvspan(left, right, ymin=0.9, ymax=1.0, color=color, alpha=0.35,
                        label=text if n == 0 else None)
            ax1.annotate(text, (0.5 * (left + right), hi), ha="center", va="bottom",
                         fontsize=7, color=color)
    if none.any():
        finite = vcr[np.isfinite(vcr)]
        ax1.set_ylim(min(float(finite.min()) if finite.size else lo, lo), hi * 1.08)
    for a in (ax1, ax2):
        a.axvline(axis.nominal, color="k", lw=0.8, ls=":", label="nominal" if a is ax1 else None)
        a.grid(alpha=0.3)
    if axis.log:
        ax2.set_xscale("log")
    ax2.set_xlim(min(axis.start, axis.stop), max(axis.start, axis.stop))
    ax1.set_ylabel("critical shimmy speed [m/s]")
    ax2.set_ylabel("frequency at onset [Hz]")
    ax2.set_xlabel(axis_label(axis.name, axis.unit, axis.label))
    ax1.set_title(wrap_title(f"{ds.attrs['source']}: critical speed against {axis.label}, "
                             f"speeds searched {lo:g}-{hi:g} m/s", 70), fontsize=9)
    ax1.legend(fontsize=7)
    fig.tight_layout()
    return fig


def growth_norm(growth: Any) -> SymLogNorm:
    """The map's colour scale: symmetric about zero, logarithmic in ``|growth rate|``.

    Both ends are the largest ``|growth rate|`` of the map, so a colour means one
    magnitude on either side of zero; linear within ``linthresh``, a tenth of the
    weaker side's extreme (of the largest magnitude if the map has one sign; at
    least a millionth of it). Two sides of similar size are then drawn nearly
    linearly (a decade of log scale beyond the linear part), and where one side is
    150 times the other (thota-7dof's stable side reaches -0.017 1/s, its unstable
    side 2.5 1/s) the weaker side still spans a decade of colour: stable and
    unstable cells are told apart, and neither looks as deep as the other.

    Parameters
    ----------
    growth : array_like
        Growth rates [1/s]; NaN (unresolved) ignored.

    Returns
    -------
    matplotlib.colors.SymLogNorm
    """
    g = np.asarray(growth, float)
    g = g[np.isfinite(g)]
    top = float(np.abs(g).max()) if g.size else 0.0
    if top <= 0.0:
        top = 1.0  # nothing but exact zeros (or nothing resolved): an arbitrary scale
    weak = min(-float(g.min()), float(g.max())) if g.size else 0.0  # > 0: both signs
    linthresh = (weak if weak > 0 else top) / 10
    return SymLogNorm(max(linthresh, top * 1e-6), linscale=1.0, vmin=-top, vmax=top, base=10)


def map_figure(ds: Any, curves: Any, xname: str, yname: str, *, title: str = "",
               ax: Any = None, points: Any = ()) -> Figure:
    """Growth rate of the least stable mode on a plane, with the boundary curves.

    Shading: ``growth_rate`` [1/s], the largest real part of the eigenvalues,
    on a diverging colour scale centred on zero (blue stable, red unstable),
    symmetric and logarithmic (:func:`growth_norm`): one colour is one
    ``|growth rate|`` on either side, whatever the two sides' ranges (a gear
    whose stable side reaches -0.017 1/s and unstable side 2.5 1/s is not drawn
    as equally deep blue and red), and both sides stay visible; the lines are the
    stability boundary by continuation, each named in the legend (below the
    axes, :func:`legend_below`) by its
    mode (solid: Hopf, dashed: divergence). Where a Hopf curve carries the
    first Lyapunov coefficient (:func:`shimmylab.studies.boundary.hopf_curves`)
    its subcritical part is drawn over it in red dashes, and the
    codimension-two points are marked (HH, GH, ZH).

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`shimmylab.studies.maps.stability_map`.
    curves : list of BoundaryCurve
        Boundary curves in the same plane.
    xname, yname : str
        The dimensions on the x and y axes.
    title : str
        First title line (default: the source, model and options); the fixed
        speed and the rules in force follow from the dataset's attributes.
    ax : Axes or Figure, optional
        Where to draw; a new Figure if omitted.
    points : list of CodimTwoPoint, optional
        Codimension-two points to mark.

    Returns
    -------
    matplotlib.figure.Figure
    """
    growth = ds.growth_rate.transpose(yname, xname).values
    norm = growth_norm(growth)
    fig, (a,) = panels(ax, 1, figsize=(7.5, 5.5))
    # cells centred on the grid points; a geometric (log) axis is drawn on a log scale
    sx, sy = axis_scale(ds[xname].values), axis_scale(ds[yname].values)
    xs, ys = _to_axes(ds[xname].values, sx), _to_axes(ds[yname].values, sy)
    if "log10" in (sx, sy):  # curves and points in the axes' coordinates
        curves = [replace(c, x=_to_axes(c.x, sx), y=_to_axes(c.y, sy)) for c in curves]
        points = [replace(q, x=float(_to_axes(q.x, sx)), y=float(_to_axes(q.y, sy)))
                  for q in points]
    mesh = a.pcolormesh(cell_edges(xs), cell_edges(ys), growth, shading="flat",
                        cmap="RdBu_r", norm=norm)
    _scale_axes(a, sx, sy)
    # ticks: 0, the ends, and between them the decades (1, 2, 5 per decade over fewer than
    # three), none crowding an end or falling in the linear part
    assert norm.vmax is not None  # growth_norm sets both ends
    top, low = float(norm.vmax), float(norm.linthresh)
    decades = 10.0 ** np.arange(np.floor(np.log10(low)), np.ceil(np.log10(top)))
    steps = decades if len(decades) > 3 else np.outer(decades, [1.0, 2.0, 5.0]).ravel()
    steps = steps[(steps >= low) & (steps <= top / 1.6)]
    ticks = sorted({-top, *-steps, 0.0, *steps, top})
    bar = fig.colorbar(mesh, ax=a, ticks=ticks)
    bar.ax.set_yticklabels([f"{t:.3g}" for t in bar.get_ticks()])
    bar.set_label(f"growth rate of the least stable mode [1/s]\nblue: stable, red: unstable; "
                  f"one colour, one |rate|\n(symmetric log scale, linear within "
                  f"±{norm.linthresh:.2g})", fontsize=9)
    flag = _unresolved(ds, [yname, xname])
    handles = [] if flag is None else \
        [_hatch_unresolved(a, xs, ys, flag)]
    seen: set[str] = set()
    colours: dict[str, str] = {}
    for c in curves:
        name = f"boundary: {curve_name(c)} ({c.kind})"
        # one colour per curve name: two curves of one mode shape at different frequencies
        # (thota-7dof's two "torsion" curves) are told apart
        colour = colours.setdefault(name, BOUNDARY_COLOURS[len(colours) % len(BOUNDARY_COLOURS)])
        a.plot(c.x, c.y, "-" if c.kind == "hopf" else "--", color=colour, lw=1.6,
               label=None if name in seen else name)
        label_modes(a, c)
        seen.add(name)
    draw_criticality(a, curves, points)
    ux = ds[xname].attrs.get("units", "")
    uy = ds[yname].attrs.get("units", "")
    a.set_xlabel(axis_label(xname, ux, ds[xname].attrs.get("long_name", ""), scale=sx))
    a.set_ylabel(axis_label(yname, uy, ds[yname].attrs.get("long_name", ""), scale=sy))
    if curves or handles:  # below the axes: inside, it hid the curves it lay on
        legend_below(a, [*a.get_legend_handles_labels()[0], *handles], grow=ax is None)
    attrs = ds.attrs
    head = title or _gear_head(attrs)
    fixed = ds["V"] if "V" in ds.coords and ds["V"].ndim == 0 else None
    extra = f"; fixed speed V = {float(fixed):g} m/s" if fixed is not None else ""
    others = [n for n in (xname, yname) if n != "V"]
    held = ", ".join(f"{k[6:]} = {v:g}" for k, v in attrs.items()
                     if k.startswith("param_") and k[6:] not in others)
    rules = "; ".join(str(v).split(" (")[0] for k, v in attrs.items() if k.startswith("rule_"))
    ruled = f"\nrule in force: {rules}" if rules else ""
    a.set_title(wrap_title(f"{head}: stability map{extra}\nother parameters (the gear's values, "
                           f"except where a rule moves them): {held}{ruled}", 110), fontsize=7)
    fig.tight_layout()
    return fig


#: space between the x axis' label and a legend drawn below it [inches]
LEGEND_GAP = 0.08


def legend_below(a: Any, handles: Any = None, *, grow: bool = False) -> Any:
    """The legend of ``a`` drawn below its x axis (tick labels and label), outside the axes.

    A legend inside the axes covers what it lies on (a map's boundary curve below
    ``Lg = 0.4 m`` looked as if it ended there). The legend is anchored to the
    axes' bottom edge and moved down by the height the x axis takes, in inches, so
    it stays below the label when a layout (``tight_layout``) moves or resizes the
    axes; the layout then makes room for it.

    Parameters
    ----------
    a : matplotlib Axes
        The axes whose legend it is (their x axis already labelled).
    handles : list of artists, optional
        The legend's entries (default: the axes' labelled artists).
    grow : bool
        Make the figure taller by the legend's height (for a figure the caller
        did not give: the axes keep their height).

    Returns
    -------
    matplotlib.legend.Legend
    """
    fig = a.get_figure(root=True)
    # the x axis' extent below the axes [pixels at the figure's dpi]: ticks, tick labels, label
    below = a.get_window_extent().y0 - a.xaxis.get_tightbbox().y0
    shift = ScaledTranslation(0.0, -(max(below, 0.0) / fig.dpi + LEGEND_GAP),
                              fig.dpi_scale_trans)
    legend = a.legend(handles=handles if handles is not None else
                      a.get_legend_handles_labels()[0], fontsize=7, loc="upper center",
                      bbox_to_anchor=(0.5, 0.0), bbox_transform=a.transAxes + shift,
                      borderaxespad=0.0)
    if grow:
        w, h = fig.get_size_inches()
        tall = legend.get_window_extent().height / fig.dpi
        fig.set_size_inches(w, h + tall + LEGEND_GAP)
    return legend


def _gear_head(attrs: Any) -> str:
    """The gear in a title: ``source (model, options)`` from a dataset's attributes
    (:func:`shimmylab._io.base_attrs`); the model is not repeated when the source is its
    name (``thota-7dof (force magic)``, was ``thota-7dof (thota-7dof, force magic)``)."""
    opts = [f"{k[7:]} {v}" for k, v in attrs.items() if k.startswith("option_")]
    source, model = str(attrs.get("source", "")), str(attrs.get("model", ""))
    inside = ", ".join([*([model] if model and model != source else []), *opts])
    return f"{source} ({inside})" if inside else source


def hopf_curves_figure(result: Any, *, ax: Any = None, title: str = "") -> Figure:
    """Hopf (and divergence) curves in a plane, their subcritical parts and codim-2 points.

    Each curve in its own colour, named by its index and mode (solid: Hopf,
    dashed: divergence), each stretch of one crossing-mode label written on it
    (:func:`label_modes`); red dashes over a Hopf curve where the onset is
    subcritical (``l1 > 0``: hysteresis, shimmy that can start below the
    critical speed); HH, GH and ZH points marked and labelled. This is
    :meth:`HopfCurves.plot() <shimmylab.studies.boundary.HopfCurves>`.

    Parameters
    ----------
    result : HopfCurves
        From :func:`shimmylab.studies.boundary.hopf_curves`.
    ax : matplotlib Axes or Figure, optional
        Where to draw; a new Figure if None.
    title : str
        First title line (default: the gear the curves are of, ``source (model,
        options)`` as the map's title names it, and what is drawn).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (a,) = panels(ax, 1, figsize=(7.5, 5.5))
    for i, c in enumerate(result.curves):
        colour = BOUNDARY_COLOURS[i % len(BOUNDARY_COLOURS)]
        crit = "" if c.l1 is None else ", " + _criticality_words(c)
        a.plot(c.x, c.y, "-" if c.kind == "hopf" else "--", color=colour, lw=1.6,
               label=f"curve {i}: {curve_name(c)} ({c.kind}{crit})")
        label_modes(a, c)
    draw_criticality(a, result.curves, result.points)
    a.set_xlabel(axis_label(result.xname, result.xunit,
                            parameter_meaning(result.model, result.xname)))
    a.set_ylabel(axis_label(result.yname, result.yunit,
                            parameter_meaning(result.model, result.yname)))
    if result.curves:  # below the axes, as a map's
        legend_below(a, grow=ax is None)
    a.grid(alpha=0.3)
    fixed = f" at V = {result.speed:g} m/s" if result.speed is not None else ""
    gear = {"source": result.source, "model": result.model,
            **{f"option_{k}": v for k, v in result.options.items()}}
    head = title or (_gear_head(gear) if result.source or result.model else "")
    a.set_title(wrap_title(f"{head + ': ' if head else ''}Hopf curves{fixed} (the stability "
                           "boundary in the plane), criticality of the onset and "
                           "codimension-two points", 110), fontsize=8)
    fig.tight_layout()
    return fig


def map_result_figure(result: Any, *, ax: Any = None, title: str = "") -> Figure:
    """The figure of a :class:`shimmylab.api.MapResult` (two-axis maps only).

    Parameters
    ----------
    result : MapResult
        A two-axis stability map.
    ax : matplotlib Axes or Figure, optional
        Where to draw; a new Figure if None.
    title : str
        Figure title.
    """
    dims = list(result.dataset.growth_rate.dims)
    if len(dims) != 2:
        raise ValueError("a map figure needs a map over two axes")
    return map_figure(result.dataset, result.curves, dims[0], dims[1], title=title, ax=ax,
                      points=result.points)


def sweep_figure(result: Any, *, ax: Any = None) -> Figure:
    """Critical speed over a sweep: a curve for one axis, a shaded plane for two.

    Parameters
    ----------
    result : SweepResult
        From :func:`shimmylab.sweep`.
    ax : Axes or Figure, optional
        Where to draw; a new Figure if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    ds = result.dataset
    vcr = ds["critical_speed"]
    dims = list(vcr.dims)
    fig, (a,) = panels(ax, 1, figsize=(6.5, 4.5))
    lo, hi = ds.attrs["speed_range_m_s"]

    def label(d: str, scale: str) -> str:
        return axis_label(d, ds[d].attrs.get("units", "-"), ds[d].attrs.get("long_name", ""),
                          scale=scale)

    if len(dims) == 1:
        sx = axis_scale(ds[dims[0]].values)
        x = _to_axes(ds[dims[0]].values, sx)
        a.plot(x, vcr.values, "-", color="tab:blue")
        _scale_axes(a, sx, "linear")
        flag = _unresolved(ds, dims)
        bad = np.zeros(x.shape, bool) if flag is None else flag
        none = ~np.isfinite(vcr.values) & ~bad
        # stable up to vmax only where stable at vmin to begin with
        stable0 = _stable_at_vmin(ds, none.shape)
        if (none & stable0).any():  # stable up to vmax: drawn as such, not as a gap
            a.plot(x[none & stable0], np.full((none & stable0).sum(), hi), "^",
                   color="tab:green", ms=4, label=f"no crossing up to {hi:g} m/s")
        if (none & ~stable0).any():
            a.plot(x[none & ~stable0], np.full((none & ~stable0).sum(), lo), "v",
                   color="tab:red", ms=4, label=_no_onset_label(lo, hi))
        if bad.any():  # no result: a grey mark on the axis, never a speed
            a.plot(x[bad], np.full(bad.sum(), lo), "x", color="0.45", ms=5,
                   label=UNRESOLVED_LABEL)
        if none.any() or bad.any():
            a.legend(fontsize=8)
        a.set_xlabel(label(dims[0], sx))
        a.set_ylabel("critical shimmy speed [m/s]")
        a.grid(alpha=0.3)
    elif len(dims) == 2:
        z = vcr.transpose(dims[1], dims[0]).values
        sx, sy = axis_scale(ds[dims[0]].values), axis_scale(ds[dims[1]].values)
        xs, ys = _to_axes(ds[dims[0]].values, sx), _to_axes(ds[dims[1]].values, sy)
        mesh = a.pcolormesh(cell_edges(xs), cell_edges(ys), np.where(np.isfinite(z), z, np.nan),
                            shading="flat", cmap="viridis")
        _scale_axes(a, sx, sy)
        fig.colorbar(mesh, ax=a, label=f"critical shimmy speed [m/s] (white: stable up to "
                                       f"{hi:g} m/s)")
        handles = []
        flag = _unresolved(ds, [dims[1], dims[0]])
        # no onset but unstable from vmin: red, never the white of "stable up to vmax"
        unstable0 = ~np.isfinite(z) & ~_stable_at_vmin(ds, z.shape, [dims[1], dims[0]])
        if flag is not None:
            unstable0 &= ~flag
        if unstable0.any():
            from matplotlib.colors import ListedColormap
            from matplotlib.patches import Patch

            a.pcolormesh(cell_edges(xs), cell_edges(ys),
                         np.ma.masked_where(~unstable0, np.ones(z.shape)), shading="flat",
                         cmap=ListedColormap(["tab:red"]), alpha=0.55)
            handles.append(Patch(color="tab:red", alpha=0.55, label=_no_onset_label(lo, hi)))
        if flag is not None:
            handles.append(_hatch_unresolved(a, xs, ys, flag))
        if handles:
            a.legend(handles=handles, fontsize=7, loc="best")
        a.set_xlabel(label(dims[0], sx))
        a.set_ylabel(label(dims[1], sy))
    else:
        raise ValueError("sweep figures show one or two axes")
    a.set_title(wrap_title(f"{ds.attrs.get('source', '')}: critical speed in "
                           f"{lo:g}-{hi:g} m/s"), fontsize=9)
    fig.tight_layout()
    return fig


def limit_figure(result: Any, *, ax: Any = None) -> Figure:
    """A design search: critical speed against the parameter, the target, the limit.

    Parameters
    ----------
    result : LimitResult
        From :func:`shimmylab.studies.design.limit_value` (minimum damper,
        maximum strut height, ...).
    ax : Axes or Figure, optional
        Where to draw; a new Figure if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (a,) = panels(ax, 1, figsize=(7.0, 4.5))
    x, v = result.scan, result.scan_critical_speed_m_s
    top = 3 * result.target_m_s
    a.plot(x, v, "-", color="tab:blue", label="critical speed")
    none = result.scan_stable_at_vmin & ~np.isfinite(v)
    if none.any():
        a.plot(x[none], np.full(none.sum(), top), "^", ms=3, color="tab:green",
               label=f"no crossing up to {top:g} m/s")
    if (~result.scan_stable_at_vmin).any():
        bad = ~result.scan_stable_at_vmin
        a.plot(x[bad], np.zeros(bad.sum()), "v", ms=3, color="tab:red",
               label="unstable already at the lowest speed")
    a.axhline(result.target_m_s, color="tab:red", lw=1.0, ls="--",
              label=f"target: stable up to {result.target_m_s:g} m/s")
    for i, (lo, hi) in enumerate(result.passing_intervals):
        a.axvspan(lo, hi, color="tab:green", alpha=0.12, label="passes" if i == 0 else None)
    if result.value is not None:
        a.axvline(result.value, color="k", lw=1.2)
        a.annotate(f"{result.kind} {result.parameter} = {result.value:.4g} {result.unit}",
                   (result.value, result.target_m_s), xytext=(5, 8),
                   textcoords="offset points", fontsize=8)
    a.set_xlabel(axis_label(result.parameter, result.unit, result.label))
    a.set_ylabel("critical shimmy speed [m/s]")
    a.set_xlim(*result.range)
    a.set_ylim(0, top * 1.05)
    answer = (f"{result.kind} {result.parameter} = {result.value:.4g} {result.unit}"
              if result.value is not None else f"no {result.parameter} in the range passes")
    a.set_title(wrap_title(f"design: {answer} (stable up to {result.target_m_s:g} m/s)", 80),
                fontsize=9)
    a.legend(fontsize=7, loc="best")
    a.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def margin_figure(gear: Any, result: Any, *, ax: Any = None) -> Figure:
    """The margin of a design on its V-g-f diagram: operating speed, required speed.

    Parameters
    ----------
    gear : Gear
        The gear.
    result : MarginResult
        From :func:`shimmylab.studies.design.margin`.
    ax : Figure or two Axes, optional
        Where to draw; a new Figure if omitted.

    Returns
    -------
    matplotlib.figure.Figure
    """
    lo = gear.model.speed_range[0]
    crit = critical_speeds(gear, vmin=lo, vmax=result.search_to_m_s)
    fig = vgf_figure(gear, crit, ax=ax)
    need = result.required * result.speed_m_s
    for a in fig.axes[:2]:
        a.axvline(result.speed_m_s, color="k", lw=1.2)
        a.axvspan(result.speed_m_s, need, color="tab:orange", alpha=0.12)
    top = fig.axes[0]
    top.annotate(f"operating {result.speed_m_s:g} m/s", (result.speed_m_s, top.get_ylim()[1]),
                 xytext=(3, -10), textcoords="offset points", fontsize=7)
    verdict = "PASS" if result.passes else "FAIL"
    m = "inf" if not np.isfinite(result.margin) else f"{result.margin:.3f}"
    top.set_title(wrap_title(f"{verdict}: margin {m} (required {result.required:g}: stable up "
                             f"to {need:g} m/s, shaded)\n{top.get_title()}", 90), fontsize=8)
    return fig
