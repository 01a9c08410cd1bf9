"""Parameter studies: the paper's analysis for any model, and sensitivities.

A *study axis* is one quantity varied over a range, with everything that
depends on it recomputed. The model proposes its axes
(:meth:`Model.study_axes`: names, ranges, labels and how other parameters
follow), turns axis values into parameters (:meth:`Model.axis_values`) and
applies its own rules to them (:meth:`Model.dependent_values`, through
:meth:`Gear.moved`); this module only asks. A model that proposes no axes is
studied in every positive parameter from half to twice its value.

For the seed model the strut-height and slenderness axes move the strut
coefficients by the gear's strut rule (option ``strut``, see
``shimmylab.models.xiao2025``): under ``geometry`` (the default, and what the
paper's strut-height study means) ``Ks ~ d^4/Lg^3``, ``Ktheta ~ d^4/Lg``,
``Cs ~ sqrt(Ks)``, ``Ctheta ~ sqrt(Ktheta)`` (eqs. 7-10, with E, G and the
damping ratios derived from the given values when the source gives no E, G,
so that the study passes exactly through the given gear); under ``given`` only
``Keff = K1 (H1/Lg)^2`` follows. The rule in force is recorded in every output.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
import xarray as xr

from shimmylab._io import Progress, report
from shimmylab.errors import InputError
from shimmylab.linear.eigen import crossing_eigenvalue, eigen_derivative, eigen_sensitivity
from shimmylab.linear.stability import critical_speeds_batch, speed_range
from shimmylab.models import Gear
from shimmylab.models.base import AxisSpec
from shimmylab.results import PER_ROW, Result, unit_frame
from shimmylab.studies.boundary import HopfCurves, hopf_curves
from shimmylab.studies.maps import SPEED, stability_map
from shimmylab.studies.sweeps import (
    CRITICAL_ATTRS,
    GridAxis,
    base_attrs,
    check_size,
    chunk_tasks,
    critical_task,
    parameter_attrs,
    run_chunks,
)

__all__ = ["StudyAxis", "study_axes", "map_axes", "rule_attrs", "one_parameter", "Sensitivity",
           "sensitivity", "StudyRow", "summary_table", "curve_effect", "coverage", "Extreme",
           "curve_extremes", "refine_extreme", "axis_critical_speed", "edge_indicator", "Edge",
           "no_crossing_edges", "MODE_JUMP", "ModeSwitch", "mode_crossings", "mode_switches",
           "located_attrs", "located", "locate",
           "StudySummary", "StudyResult", "check_study_grid", "run_study", "study_maps"]


@dataclass(frozen=True)
class StudyAxis:
    """One studied quantity over a range; the model says how its parameters follow.

    Attributes
    ----------
    name : str
        Parameter name, or a quantity of the model's own (the seed model's
        ``"slenderness"``, Lg/d varied through d).
    label, unit : str
        For figures and tables.
    nominal : float
        Value at the given gear.
    start, stop : float
        Study range.
    count : int
        Points.
    log : bool
        Log-spaced values.
    note : str
        How the other parameters follow this axis (from the model).
    """

    name: str
    label: str
    unit: str
    nominal: float
    start: float
    stop: float
    count: int = 61
    log: bool = False
    note: str = ""

    @classmethod
    def from_spec(cls, spec: AxisSpec, count: int = 61) -> StudyAxis:
        """The study axis of a model's :class:`AxisSpec`, with ``count`` points.

        Parameters
        ----------
        spec : AxisSpec
            The axis the model proposes (:meth:`Model.study_axes`).
        count : int
            Number of points on the axis.
        """
        return cls(spec.name, spec.label, spec.unit, spec.nominal, spec.start, spec.stop,
                   count, spec.log, spec.note)

    @property
    def values(self) -> np.ndarray:
        """The axis values."""
        if self.log:
            return np.geomspace(self.start, self.stop, self.count)
        return np.linspace(self.start, self.stop, self.count)

    @property
    def grid(self) -> GridAxis:
        """As a map axis (linear spacing)."""
        return GridAxis(self.name, self.start, self.stop, self.count)

    def params(self, gear: Gear, values: np.ndarray,
               others: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Parameter arrays for the axis values (only the parameters that change).

        The model turns the axis values into parameters
        (:meth:`Model.axis_values`) and its rules move what follows
        (:meth:`Gear.moved`). ``others``: further parameter arrays changed
        at the same points (the other axis of a map).

        Parameters
        ----------
        gear : Gear
            The gear whose parameters move.
        values : ndarray
            Axis values (in the axis's unit).
        others : mapping of str to ndarray, optional
            Further parameter arrays changed at the same points.
        """
        others = dict(others or {})
        direct = gear.model.axis_values(self.name, np.asarray(values, dtype=float),
                                        {**gear.values(), **others})
        return gear.moved({**others, **direct})

    def mapper(self, gear: Gear) -> _AxisMapper:
        """A map-axis mapper: axis values -> parameter values.

        Parameters
        ----------
        gear : Gear
            The gear whose parameters the axis moves.
        """
        return _AxisMapper(self, gear)


@dataclass(frozen=True)
class _AxisMapper:
    axis: StudyAxis
    gear: Gear = field(repr=False)

    def __call__(self, coords: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        others = {k: v for k, v in coords.items() if k != self.axis.name}
        if self.axis.name not in coords:
            return self.gear.moved(others)
        return self.axis.params(self.gear, coords[self.axis.name], others)

    def __repr__(self) -> str:  # part of a map's job fingerprint: no object addresses
        return (f"_AxisMapper({self.axis!r}, {self.gear.values()!r}, "
                f"{self.gear.options!r})")


def study_axes(gear: Gear, *, count: int = 61) -> list[StudyAxis]:
    """The axes of the model's parameter study (:meth:`Model.study_axes`).

    Seed model (the paper's analysis): strut height Lg, slenderness Lg/d,
    bending stiffness Ks, torsional stiffness Ktheta, strut damping Cs and
    Ctheta, the damping ratio zeta (Cs and Ctheta by eqs. 8, 10), brace
    position H1, damper damping Csh. A model that proposes none: every
    parameter with a positive nominal value, from half to twice the nominal
    (log-spaced).

    Parameters
    ----------
    gear : Gear
        The gear whose model proposes the axes.
    count : int
        Number of points on each axis.
    """
    return [StudyAxis.from_spec(spec, count)
            for spec in gear.model.study_axes(gear.values(), gear.options)]


def map_axes(gear: Gear, axes: Sequence[StudyAxis], rows: Sequence[Any]) -> list[StudyAxis]:
    """The axes whose (V, axis) maps the study draws.

    Those the model names (:attr:`Model.map_axes`, in that order), else the two
    with the largest elasticity in ``rows`` (from :func:`summary_table`).

    Parameters
    ----------
    gear : Gear
        The gear studied.
    axes : sequence of StudyAxis
        The study's axes.
    rows : sequence
        The study's summary rows (:func:`summary_table`), with their elasticities.
    """
    by_name = {a.name: a for a in axes}
    named = [by_name[n] for n in gear.model.map_axes if n in by_name]
    if named:
        return named
    ranked = sorted(zip(rows, axes, strict=True),
                    key=lambda ra: -abs(np.nan_to_num(ra[0].elasticity)))
    return [a for _r, a in ranked[:2]]


def rule_attrs(gear: Gear) -> dict[str, str]:
    """Dataset attributes naming the model's rules in force: ``rule_<name>`` -> one line.

    Parameters
    ----------
    gear : Gear
        The gear whose model's rules are named.
    """
    return {f"rule_{k}": v for k, v in gear.rules().items()}


def one_parameter(gear: Gear, axis: StudyAxis, *, vmin: float | None = None,
                  vmax: float | None = None, runner: Any = None, out: str | None = None,
                  progress: Progress | None = None, chunk: int = 20000) -> xr.Dataset:
    """Critical speed and frequency along one study axis.

    ``progress(stage, done, total)`` (optional) is told the chunks done
    (:func:`shimmylab.studies.sweeps.run_chunks`).

    Parameters
    ----------
    gear : Gear
        The gear studied.
    axis : StudyAxis
        The axis varied.
    vmin, vmax : float, optional
        Speed range [m/s]; default: the model's range.
    runner : optional
        Where the chunks run (:func:`shimmylab.studies.sweeps.executor`); default in-process.
    out : str, optional
        File (``.nc`` or ``.csv``) to write, resumable chunk by chunk.
    progress : callable, optional
        ``progress(stage, done, total)``, told the chunks done.
    chunk : int
        Configurations per task.

    Returns
    -------
    xarray.Dataset
        On dimension ``axis.name``: ``critical_speed`` [m/s],
        ``critical_frequency`` [Hz], ``stable_at_vmin``, ``n_crossings``, and
        every parameter the axis moves (so the derived values are visible).
        Attributes: the gear (``param_*``, ``option_*``), ``axis_note``,
        the model's rules in force (``rule_*``, e.g. ``rule_strut``), and the
        ends of the stretches without a crossing up to vmax and the changes of
        the critical mode, located between their grid points
        (``no_crossing_edge_*``, ``mode_switch_*``: :func:`locate`,
        :func:`located_attrs`; read back with :func:`located`).
    """
    vmin, vmax = speed_range(gear, vmin, vmax)
    values = axis.values
    moved = axis.params(gear, values)
    try:  # validate the ends of the axis like any parameter value
        for i in (0, -1):
            gear.with_values(**{k: float(v[i]) for k, v in moved.items()})
    except InputError as exc:
        raise InputError(f"study axis {axis.name}: {exc}") from None
    tasks = chunk_tasks(gear, moved, chunk, vmin=vmin, vmax=vmax)
    spec = {"kind": "study", "axis": repr(axis), "base": gear.values(), "vmin": vmin,
            "vmax": vmax, "options": gear.options, "model": gear.model.name}
    parts = run_chunks(critical_task, tasks, out=out, spec=spec, runner=runner,
                       progress=progress, label=f"study {axis.name}")
    data = {k: (axis.name, np.concatenate([p[k] for p in parts]), dict(attrs))
            for k, attrs in CRITICAL_ATTRS.items()}
    for k, v in moved.items():
        if k != axis.name:
            data[k] = (axis.name, v, parameter_attrs(gear, k))
    # the ends of the stretches without a crossing and the changes of the critical mode,
    # located between their grid points (the summary and the figure use them)
    edges, switches = locate(gear, axis, values, data["critical_speed"][1],
                             data["critical_frequency"][1], data["stable_at_vmin"][1],
                             vmin=vmin, vmax=vmax)
    return xr.Dataset(data, coords={axis.name: (axis.name, values, {"units": axis.unit,
                                                                     "long_name": axis.label})},
                      attrs={**base_attrs(gear), "speed_range_m_s": [vmin, vmax],
                             "axis_note": axis.note, **rule_attrs(gear),
                             **located_attrs(edges, switches)})


@dataclass(frozen=True)
class Sensitivity(Result):
    """Sensitivity of the critical speed to one study axis at the nominal point.

    Attributes
    ----------
    critical_speed_m_s : float
        Critical speed at the nominal point [m/s] (NaN: none in the range).
    derivative : float
        ``dVcr/dp`` by the implicit-function theorem at the crossing [m/s per
        axis unit].
    derivative_fd : float
        The same by a central difference of the critical speed (the check).
    elasticity : float
        ``(p / Vcr) dVcr/dp`` [-] (NaN without a critical speed or for p = 0).
    """

    critical_speed_m_s: float
    derivative: float
    derivative_fd: float
    elasticity: float


def sensitivity(gear: Gear, axis: StudyAxis, *, vmin: float | None = None,
                vmax: float | None = None, rel: float = 1e-4) -> Sensitivity:
    """Sensitivity of the critical speed to an axis at the nominal point.

    Two routes: the implicit-function theorem at the crossing,
    ``dVcr/dp = -(d Re(lambda)/dp) / (d Re(lambda)/dV)`` (eigenvector
    perturbation for both derivatives), and a central difference of the
    critical speed itself.

    Parameters
    ----------
    gear : Gear
        The gear.
    axis : StudyAxis
        The axis.
    vmin, vmax : float, optional
        Speed range [m/s].
    rel : float
        Relative step of the central difference.

    Returns
    -------
    Sensitivity
    """
    vmin, vmax = speed_range(gear, vmin, vmax)
    base = gear.values()
    p0 = axis.nominal
    h = rel * (abs(p0) if p0 else max(abs(axis.stop - axis.start), 1.0))
    values = np.array([p0, p0 - h, p0 + h])
    params = {**base, **axis.params(gear, values)}
    poly = gear.model.linear_coefficients(params, gear.options)
    batch = critical_speeds_batch(poly, vmin=vmin, vmax=vmax)
    crit = batch.critical_speed
    if not np.isfinite(crit[0]):
        return Sensitivity(*(4 * (float("nan"),)))
    v = crit[0]
    fd = (crit[2] - crit[1]) / (2 * h) if np.all(np.isfinite(crit[1:])) else float("nan")
    # implicit route: d Re(lambda) along p (matrices at p +- h, same V) and along V
    a0 = poly.take(np.array([0]))
    lam = crossing_eigenvalue(np.linalg.eigvals(a0(np.array([v]))), True)
    dlam_dv = eigen_derivative(a0, np.array([v]), lam)[0]
    da = (poly.take(np.array([2]))(np.array([v])) - poly.take(np.array([1]))(np.array([v])))
    dlam_dp = eigen_sensitivity(a0(np.array([v])), lam, da / (2 * h))[0]
    deriv = float(-dlam_dp.real / dlam_dv.real)
    return Sensitivity(critical_speed_m_s=float(v), derivative=deriv, derivative_fd=float(fd),
                       elasticity=float(deriv * p0 / v) if p0 else float("nan"))


#: relative change of the critical speed along a curve below which it counts as flat
FLAT_TOLERANCE = 1e-3
#: an interior extreme is refined to this fraction of the grid step around it (bounded Brent)
EXTREME_XTOL = 1e-6


def _number(x: float, spec: str = ".4g") -> str:
    """``x`` formatted, ``-`` for NaN (a table cell)."""
    return "-" if not np.isfinite(x) else format(x, spec)


def _with_unit(text: str, unit: str) -> str:
    """``text unit``; a dimensionless unit ("-" or "") is not written (it reads as a minus)."""
    return text if unit in ("", "-") else f"{text} {unit}"


@dataclass(frozen=True)
class Extreme:
    """An interior maximum or minimum of the critical speed along a study axis.

    Attributes
    ----------
    kind : {"maximum", "minimum"}
    critical_speed_m_s : float
        The critical speed there [m/s].
    at : float
        The axis value where it is (axis unit).
    refined : bool
        True: located by a bounded scalar search between the grid neighbours
        (to :data:`EXTREME_XTOL` of their distance); False: the best grid point
        (its neighbours lack a crossing, or no refinement was asked for).
    step : float
        The grid step at the point (larger of the two sides; axis unit).
    bound : bool
        True: a grid neighbour has no critical speed (unresolved, no crossing up to vmax,
        or unstable at vmin without one), so the true extreme may lie beyond it: the
        value is a bound, "at least" for a maximum, "at most" for a minimum.
    """

    kind: str
    critical_speed_m_s: float
    at: float
    refined: bool
    step: float
    bound: bool = False

    def text(self, name: str, unit: str) -> str:
        """The extreme in words; a grid-limited one says so, with its grid step.

        Parameters
        ----------
        name : str
            The parameter's name.
        unit : str
            Its unit (none shown for a dimensionless one).
        """
        where = _with_unit(f"{self.at:.4g}", unit)
        step = _with_unit(f"{self.step:.2g}", unit)
        if self.bound:
            least = "at least" if self.kind == "maximum" else "at most"
            return (f"{self.kind} {least} {self.critical_speed_m_s:.1f} m/s at the grid point "
                    f"{name} = {where} (next to a grid point without a critical speed; "
                    f"grid step {step})")
        if self.refined:
            return f"{self.kind} {self.critical_speed_m_s:.1f} m/s at {name} = {where}"
        return (f"{self.kind} {self.critical_speed_m_s:.1f} m/s at the grid point {name} = "
                f"{where} (grid step {step})")


def refine_extreme(f: Callable[[float], float], lo: float, hi: float, x0: float, y0: float, *,
                   largest: bool) -> tuple[float, float, bool]:
    """The extreme of ``f`` on ``[lo, hi]``: bounded Brent (:func:`scipy.optimize.minimize_scalar`).

    ``x0, y0``: the best grid point; it is returned, not refined, if the search
    finds nothing as good (``f`` not unimodal there, or NaN: no crossing).

    Parameters
    ----------
    f : callable
        Axis value -> critical speed [m/s] (NaN: none).
    lo, hi : float
        The bracket (the grid neighbours of ``x0``).
    x0, y0 : float
        The best grid point and its critical speed.
    largest : bool
        Maximum (True) or minimum.

    Returns
    -------
    (float, float, bool)
        Where, the critical speed there, and whether the search found it (False:
        the grid point is returned).
    """
    from scipy.optimize import minimize_scalar

    sign = -1.0 if largest else 1.0

    def cost(p: float) -> float:
        y = f(p)
        return sign * y if np.isfinite(y) else np.inf

    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                          options={"xatol": EXTREME_XTOL * (hi - lo)})
    y = f(float(res.x))
    if np.isfinite(y) and sign * y <= sign * y0:
        return float(res.x), float(y), True
    return x0, y0, False


def curve_extremes(x: np.ndarray, y: np.ndarray,
                   refine: Callable[[float], float] | None = None, *,
                   above: np.ndarray | None = None,
                   below: np.ndarray | None = None) -> list[Extreme]:
    """The interior maximum and minimum of a critical-speed curve (none at the ends).

    A maximum is named only if no point is censored above (``above``: no crossing up
    to vmax, so the critical speed there is higher than any resolved one), a minimum
    only if none is censored below (``below``: unstable already at vmin).

    Parameters
    ----------
    x, y : ndarray
        Axis values and critical speeds [m/s] (NaN: no crossing).
    refine : callable, optional
        Axis value -> critical speed [m/s]: an extreme whose grid neighbours both
        have a crossing is refined between them (:func:`refine_extreme`).
        Without it (or without the neighbours) the extreme is the grid point's; one
        next to a grid point without a critical speed is a bound (``Extreme.bound``).
    above, below : ndarray of bool, optional
        The points whose critical speed is above vmax (stable at vmin, no crossing)
        and at or below vmin (unstable at vmin, no crossing); default none.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.flatnonzero(np.isfinite(y))
    censored = {"maximum": above is not None and bool(np.any(above)),
                "minimum": below is not None and bool(np.any(below))}
    out: list[Extreme] = []
    if not ok.size:
        return out
    for kind, pick in (("maximum", np.argmax), ("minimum", np.argmin)):
        if censored[kind]:  # the true extreme is beyond the speed range: not a point here
            continue
        j = int(pick(y[ok]))
        if not 0 < j < ok.size - 1:  # at an end of the points that have a crossing
            continue
        k = int(ok[j])
        step = float(max(x[k] - x[k - 1], x[k + 1] - x[k]))
        at, v, refined = float(x[k]), float(y[k]), False
        if refine is not None and np.isfinite(y[k - 1]) and np.isfinite(y[k + 1]):
            at, v, refined = refine_extreme(refine, float(x[k - 1]), float(x[k + 1]), at, v,
                                            largest=kind == "maximum")
        out.append(Extreme(kind, v, at, refined, step, bound=_next_to_gap(y, k)))
    return out


def _next_to_gap(y: np.ndarray, k: int) -> bool:
    """Whether a grid neighbour of point ``k`` has no critical speed (NaN)."""
    return any(0 <= i < len(y) and not np.isfinite(y[i]) for i in (k - 1, k + 1))


def _stretches(x: np.ndarray, mask: np.ndarray, unit: str, name: str,
               edges: Sequence[Edge] | None) -> list[str]:
    """The runs of ``mask`` along the axis in words, their ends located where ``edges`` has
    them; a grid point that is not located says so (``(grid)``)."""
    by_cell = {e.cell: e for e in edges or () if e.refined}
    last = len(x) - 1

    def end(cell: int, grid: float) -> tuple[str, bool]:
        e = by_cell.get(cell)
        return (f"{e.at:.4g}", True) if e is not None else (f"{grid:.4g}", False)

    texts = []
    for a, stop in true_runs(mask):
        b = stop - 1
        if b == last and a > 0:
            v, ok = end(a - 1, x[a])
            texts.append(_with_unit(f"{name} >= {v}", unit) + ("" if ok else " (grid)"))
        elif a == 0 and b < last:
            v, ok = end(b, x[b])
            texts.append(_with_unit(f"{name} <= {v}", unit) + ("" if ok else " (grid)"))
        elif a == 0 and b == last:
            texts.append("the whole range")
        else:
            (va, oka), (vb, okb) = end(a - 1, x[a]), end(b, x[b])
            if not oka and not okb and a == b:  # one grid point
                texts.append(_with_unit(f"{name} = {va}", unit) + " (grid)")
            elif not oka and not okb:
                texts.append(_with_unit(f"{name} = {va} to {vb}", unit) + " (grid)")
            else:
                texts.append(_with_unit(f"{name} = {va}{'' if oka else ' (grid)'} to "
                                        f"{vb}{'' if okb else ' (grid)'}", unit))
    return texts


def true_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of every run of consecutive True entries in ``mask``.

    Parameters
    ----------
    mask : ndarray of bool
        One flag per grid point.

    Returns
    -------
    list of tuple of int
        ``mask[start:stop]`` is each run, in order.
    """
    flag = np.asarray(mask, dtype=int)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], flag, [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def curve_effect(x: np.ndarray, y: np.ndarray, unit: str, name: str, *,
                 extremes: Sequence[Extreme] | None = None, above: np.ndarray | None = None,
                 vmax: float | None = None, edges: Sequence[Edge] | None = None) -> str:
    """What a critical-speed curve does over the whole range, in words.

    ``rises``/``falls`` (monotone within :data:`FLAT_TOLERANCE`), or where it
    has its maximum or minimum inside the range; computed on the points with
    a critical speed only. Where some points have no crossing up to ``vmax``
    while stable at vmin (``above``), the critical speed is higher there than
    the speed range: that stretch is the best (``above 200 m/s (no crossing up
    to 200 m/s) for Cs = 158.2 to 2057 N s/m``), never a maximum of the
    points that have one.

    Parameters
    ----------
    x, y : ndarray
        Axis values and critical speeds [m/s] (NaN: no crossing).
    unit, name : str
        The axis unit and name, for the text.
    extremes : sequence of Extreme, optional
        The interior extremes (:func:`curve_extremes`, refined); default: the
        grid points', stated with their grid step.
    above : ndarray of bool, optional
        The points stable at vmin without a crossing up to ``vmax`` (critical speed
        above vmax); default none.
    vmax : float, optional
        Top of the speed range [m/s] (needed with ``above``).
    edges : sequence of Edge, optional
        The located ends of the stretches without a crossing
        (:func:`no_crossing_edges`); an end not among them is a grid point, ``(grid)``.
    """
    y = np.asarray(y, dtype=float)
    ys = y[np.isfinite(y)]
    high = ""
    if above is not None and np.any(above):
        where = " and ".join(_stretches(np.asarray(x), np.asarray(above), unit, name, edges))
        top = f"{vmax:g} m/s" if vmax is not None else "vmax"
        high = (f"above {top} everywhere in the range (no crossing up to {top})"
                if where == "the whole range" else
                f"above {top} (no crossing up to {top}) for {where}")
    if ys.size < 2:
        return high or "n/a (fewer than two points with a crossing)"
    scale = FLAT_TOLERANCE * max(float(np.max(np.abs(ys))), 1e-300)
    dy = np.diff(ys)
    shape = ""
    if np.all(dy >= -scale):
        shape = "rises" if ys[-1] - ys[0] > scale else "flat"
    elif np.all(dy <= scale):
        shape = "falls"
    if high:
        runs = true_runs(np.asarray(above))
        # monotone towards the stretch above vmax: the curve leaves the range there
        if (shape == "rises" and all(b == len(y) for _a, b in runs)) or \
                (shape == "falls" and all(a == 0 for a, _b in runs)):
            return f"{shape}; {high}"
        found = [e for e in (curve_extremes(x, y) if extremes is None else extremes)
                 if e.kind == "minimum"]
        return "; ".join([high, *(e.text(name, unit) for e in found)])
    if shape:
        return shape
    found = curve_extremes(x, y) if extremes is None else list(extremes)
    return "; ".join(e.text(name, unit) for e in found) or "not monotone"


def coverage(x: np.ndarray, y: np.ndarray, vmax: float, unit: str, name: str, *,
             edges: Sequence[Edge] | None = None, stable: np.ndarray | None = None,
             vmin: float | None = None) -> str:
    """Where along the axis there is no crossing up to ``vmax``, in words ("" if none).

    Only a point stable at vmin without a destabilizing crossing up to vmax is safe
    there (``no crossing up to 200 m/s for ...``); one unstable at vmin without one is
    said as such (``unstable at 0.5 m/s, no onset up to 100 m/s for ...``), one the
    engine could not resolve as ``unresolved for ...``. The ends of each stretch are
    located between their grid points where ``edges`` has them
    (:func:`no_crossing_edges`); an end that is a grid point says so:
    ``Csh >= 130 N m s/rad (grid)``.

    Parameters
    ----------
    x, y : ndarray
        Axis values and critical speeds [m/s] (NaN: no destabilizing crossing).
    vmax : float
        Top of the speed range searched [m/s].
    unit, name : str
        The axis unit and name, for the text (a dimensionless unit is not written).
    edges : sequence of Edge, optional
        The located ends (refined ones are used; default: none, every end a grid point).
    stable : ndarray, optional
        ``stable_at_vmin`` at the points (1 stable, 0 not, NaN unresolved); default
        all stable.
    vmin : float, optional
        Bottom of the speed range [m/s], for the text of the points unstable there.
    """
    x, y = np.asarray(x), np.asarray(y, dtype=float)
    stable = np.ones(y.shape) if stable is None else np.asarray(stable, dtype=float)
    none = ~np.isfinite(y)
    low = f"{vmin:g} m/s" if vmin is not None else "vmin"
    texts = []
    for mask, what, everywhere in (
            (none & (stable == 1), f"no crossing up to {vmax:g} m/s", "anywhere in the range"),
            (none & (stable == 0), f"unstable at {low}, no onset up to {vmax:g} m/s",
             "everywhere in the range"),
            (none & ~np.isfinite(stable), "unresolved", "everywhere in the range")):
        if not mask.any():
            continue
        if mask.all():
            texts.append(f"{what} {everywhere}")
        else:
            texts.append(f"{what} for " + " and ".join(_stretches(x, mask, unit, name, edges)))
    return "; ".join(texts)


def _axis_batch(gear: Gear, axis: StudyAxis, *, vmin: float,
                vmax: float) -> Callable[[float], tuple[Any, Any]]:
    """Axis value -> (linear coefficients, crossings) by :func:`one_parameter`'s route.

    The model's rules move what follows the axis; the batch engine flags (not raises)
    a point it cannot resolve.
    """
    base = gear.values()

    def batch(p: float) -> tuple[Any, Any]:
        params = {**base, **axis.params(gear, np.array([float(p)]))}
        with np.errstate(all="ignore"):
            poly = gear.model.linear_coefficients(params, gear.options)
            return poly, critical_speeds_batch(poly, vmin=vmin, vmax=vmax, on_unresolved="flag")

    return batch


def axis_critical_speed(gear: Gear, axis: StudyAxis, *, vmin: float,
                        vmax: float) -> Callable[[float], float]:
    """The critical speed at one axis value, as a function (NaN: none, or unresolved).

    The same route as :func:`one_parameter` (the model's rules, the batch engine).

    Parameters
    ----------
    gear : Gear
        The gear studied.
    axis : StudyAxis
        The axis.
    vmin, vmax : float
        Speed range [m/s].
    """
    pair = _critical_pair(gear, axis, vmin=vmin, vmax=vmax)
    return lambda p: pair(p)[0]


def _critical_pair(gear: Gear, axis: StudyAxis, *, vmin: float,
                   vmax: float) -> Callable[[float], tuple[float, float]]:
    """Axis value -> (critical speed [m/s], its frequency [Hz]); NaN: none, or unresolved."""
    batch = _axis_batch(gear, axis, vmin=vmin, vmax=vmax)

    def pair(p: float) -> tuple[float, float]:
        found = batch(p)[1]
        if not found.resolved[0]:
            return float("nan"), float("nan")
        return float(found.critical_speed[0]), float(found.critical_frequency[0])

    return pair


def edge_indicator(gear: Gear, axis: StudyAxis, *, vmin: float,
                   vmax: float) -> Callable[[float], float]:
    """A function of the axis value whose sign says whether there is a crossing below vmax.

    ``-|g|`` where the gear, stable at vmin, has a destabilizing crossing in
    ``(vmin, vmax]``, ``+|g|`` where it has none; ``g`` is the largest real part of
    the eigenvalues at ``vmax`` [1/s]. Where the crossing leaves the speed range
    through ``vmax`` (the critical speed reaching vmax) ``g`` goes to zero: the
    function is continuous there and its root the edge; where a crossing vanishes
    inside the range it is a step, still bracketed. NaN where the engine cannot
    resolve the point or the gear is unstable at vmin (no edge to locate).

    Parameters
    ----------
    gear : Gear
        The gear studied.
    axis : StudyAxis
        The axis.
    vmin, vmax : float
        Speed range [m/s].
    """
    batch = _axis_batch(gear, axis, vmin=vmin, vmax=vmax)

    def indicator(p: float) -> float:
        poly, found = batch(p)
        if not (found.resolved[0] and found.stable_at_vmin[0]):
            return float("nan")
        try:
            with np.errstate(all="ignore"):
                growth = float(np.max(np.linalg.eigvals(poly(np.array([vmax]))).real))
        except (np.linalg.LinAlgError, ValueError):
            return float("nan")
        return (-1.0 if np.isfinite(found.critical_speed[0]) else 1.0) * abs(growth)

    return indicator


class _Unlocated(Exception):
    """A bracket without a sign change, or a point the engine cannot resolve in it."""


def _root(f: Callable[[float], float], lo: float, hi: float, *, xtol: float) -> float:
    """The sign change of ``f`` on ``[lo, hi]`` (:func:`scipy.optimize.brentq`, to ``xtol``).

    A NaN value (a point the engine cannot resolve: at a Hopf-Hopf point two modes
    cross at one speed) is replaced by ``f`` a few ``xtol`` to either side; raises
    :class:`_Unlocated` without a sign change or a finite value near a point.
    """
    from scipy.optimize import brentq

    a, b = min(lo, hi), max(lo, hi)

    def safe(p: float) -> float:
        y, step = f(p), xtol
        for _ in range(12):
            if np.isfinite(y):
                return y
            step *= 2.0
            for q in (p - step, p + step):
                if a < q < b:
                    y = f(q)
                    if np.isfinite(y):
                        return y
        raise _Unlocated

    fa, fb = safe(a), safe(b)
    if fa == 0.0 or fb == 0.0:
        return a if fa == 0.0 else b
    if np.sign(fa) == np.sign(fb):
        raise _Unlocated
    return float(brentq(safe, a, b, xtol=xtol))


@dataclass(frozen=True)
class Edge:
    """An end of a stretch of a study axis without a crossing up to vmax.

    Attributes
    ----------
    at : float
        The edge (axis unit): located between its grid neighbours where ``refined``,
        else the grid point on the side without a crossing.
    cell : int
        It lies between the grid points ``cell`` and ``cell + 1``.
    refined : bool
        Located by :func:`scipy.optimize.brentq` on :func:`edge_indicator` to
        :data:`EXTREME_XTOL` of the grid step; False: a grid point (the neighbours
        are not both resolved and stable at vmin, or no crossing function was given).
    speed_m_s, frequency_hz : float
        Critical speed [m/s] and frequency [Hz] just on the side with a crossing (NaN
        if not refined): ``vmax`` where the crossing leaves the speed range there.
    """

    at: float
    cell: int
    refined: bool
    speed_m_s: float = float("nan")
    frequency_hz: float = float("nan")


def no_crossing_edges(x: np.ndarray, y: np.ndarray, stable: np.ndarray | None = None,
                      indicator: Callable[[float], float] | None = None,
                      critical: Callable[[float], tuple[float, float]] | None = None
                      ) -> list[Edge]:
    """The edges of the stretches without a crossing, located between their grid points.

    Parameters
    ----------
    x, y : ndarray
        Axis values and critical speeds [m/s] (NaN: no crossing).
    stable : ndarray, optional
        ``stable_at_vmin`` at the points (1 stable, 0 not, NaN unresolved); default
        all stable.
    indicator : callable, optional
        :func:`edge_indicator`: an edge between two points stable at vmin is its root;
        without it every edge is the grid point's.
    critical : callable, optional
        Axis value -> (critical speed, frequency) (:func:`one_parameter`'s route), for
        the values on the crossing side of a located edge.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    stable = np.ones(x.shape) if stable is None else np.asarray(stable, dtype=float)
    none = ~np.isfinite(y)
    out = []
    for k in (int(i) for i in np.flatnonzero(none[1:] != none[:-1])):
        cross, empty = (k, k + 1) if none[k + 1] else (k + 1, k)
        edge = Edge(float(x[empty]), k, False)
        if indicator is not None and stable[cross] == 1 and stable[empty] == 1:
            xtol = EXTREME_XTOL * abs(float(x[k + 1] - x[k]))
            try:
                at = _root(indicator, float(x[k]), float(x[k + 1]), xtol=xtol)
            except _Unlocated:
                at = None
            if at is not None:
                # just on the side with a crossing: the curve's end at the edge
                side = float(np.clip(at + np.sign(x[cross] - x[empty]) * 2.0 * xtol,
                                     min(x[k], x[k + 1]), max(x[k], x[k + 1])))
                speed, freq = critical(side) if critical is not None else (np.nan, np.nan)
                edge = Edge(at, k, True, float(speed), float(freq))
        out.append(edge)
    return out


#: relative jump of the onset frequency between two study points taken as a change of
#: the critical mode (:func:`mode_switches`; the study figure breaks its curves there)
MODE_JUMP = 0.1
#: the modes' crossings are searched up to this multiple of vmax when a change of the
#: critical mode is located (the mode that is not critical may cross above vmax)
SWITCH_SEARCH = 2.0
#: the critical speeds on the two sides of a located switch that agree to this relative
#: tolerance make a corner (the two modes cross at one speed); more apart, a jump
CORNER_RTOL = 1e-4


@dataclass(frozen=True)
class ModeSwitch:
    """A change of the critical mode along a study axis (its onset frequency jumps).

    Attributes
    ----------
    at : float
        Where (axis unit): located between the grid points unless ``kind`` is
        ``"grid"`` (then the middle of the cell).
    cell : int
        Between the grid points ``cell`` and ``cell + 1``.
    lo, hi : float
        Those grid points (axis unit).
    kind : {"corner", "jump", "grid"}
        ``corner``: the two modes cross at the same speed there (a Hopf-Hopf point),
        located by :func:`scipy.optimize.brentq` on the difference of their crossing
        speeds; the critical speed is continuous, with a corner. ``jump``: the
        critical speed jumps there (located by bisection on which mode is
        critical). ``grid``: not located (a point the engine cannot resolve, or no
        crossing function given).
    speed_before_m_s, speed_after_m_s : float
        Critical speed just before and after it along the grid [m/s] (equal to
        :data:`CORNER_RTOL` at a corner; the grid points' for ``grid``).
    frequency_before_hz, frequency_after_hz : float
        Onset frequency of the modes critical before and after [Hz].
    """

    at: float
    cell: int
    lo: float
    hi: float
    kind: str
    speed_before_m_s: float
    speed_after_m_s: float
    frequency_before_hz: float
    frequency_after_hz: float

    @property
    def speed_m_s(self) -> float:
        """The critical speed at a corner [m/s] (the mean of the two sides)."""
        return 0.5 * (self.speed_before_m_s + self.speed_after_m_s)

    def text(self, name: str, unit: str) -> str:
        """Where the critical mode changes, in words.

        Parameters
        ----------
        name : str
            The parameter's name.
        unit : str
            Its unit (none shown for a dimensionless one).
        """
        freqs = f"{self.frequency_before_hz:.1f} to {self.frequency_after_hz:.1f} Hz"
        where = _with_unit(f"{self.at:.4g}", unit)
        if self.kind == "corner":
            return f"{name} = {where}, {self.speed_m_s:.1f} m/s ({freqs}; a corner)"
        if self.kind == "jump":
            return (f"{name} = {where}, the critical speed jumping from "
                    f"{self.speed_before_m_s:.1f} to {self.speed_after_m_s:.1f} m/s ({freqs})")
        return (f"between the grid points {name} = {self.lo:.4g} and "
                f"{_with_unit(f'{self.hi:.4g}', unit)} ({self.speed_before_m_s:.1f} and "
                f"{self.speed_after_m_s:.1f} m/s, {freqs}; not located)")


def mode_crossings(gear: Gear, axis: StudyAxis, *, vmin: float,
                   vmax: float) -> Callable[[float], tuple[np.ndarray, np.ndarray] | None]:
    """Axis value -> the destabilizing crossings up to :data:`SWITCH_SEARCH` x vmax.

    Returns their speeds [m/s] and frequencies [Hz] (None where the engine cannot
    resolve the point), by :func:`one_parameter`'s route.

    Parameters
    ----------
    gear : Gear
        The gear studied.
    axis : StudyAxis
        The axis.
    vmin, vmax : float
        Speed range of the study [m/s].
    """
    batch = _axis_batch(gear, axis, vmin=vmin, vmax=SWITCH_SEARCH * vmax)

    def crossings(p: float) -> tuple[np.ndarray, np.ndarray] | None:
        found = batch(p)[1]
        if not found.resolved[0]:
            return None
        up = np.isfinite(found.speed[0]) & (found.slope[0] > 0)
        return found.speed[0][up], found.frequency[0][up]

    return crossings


def _midpoint(lo: float, hi: float, log: bool) -> float:
    return float(np.sqrt(lo * hi)) if log and lo > 0 and hi > 0 else 0.5 * (lo + hi)


def mode_switches(x: np.ndarray, y: np.ndarray, freq: np.ndarray,
                  crossings: Callable[[float], tuple[np.ndarray, np.ndarray] | None]
                  | None = None,
                  critical: Callable[[float], tuple[float, float]] | None = None, *,
                  top: float = float("inf"), log: bool = False) -> list[ModeSwitch]:
    """Where the critical mode changes along a study axis, located between the grid points.

    A change is where the onset frequency jumps by more than :data:`MODE_JUMP`
    between two grid points, and still jumps across the located point (else it is
    one mode whose frequency moves fast over a coarse step: no change). Each mode's
    crossing speed is the lowest destabilizing
    crossing nearer in frequency to that mode's onset frequency at its grid point;
    where the two are equal the critical speed has a corner (the two modes cross
    there): :func:`scipy.optimize.brentq` on their difference, to :data:`EXTREME_XTOL`
    of the grid step. If that finds no corner, bisection on which mode is critical
    locates a jump.

    Parameters
    ----------
    x, y, freq : ndarray
        Axis values, critical speeds [m/s] and onset frequencies [Hz] (NaN: none).
    crossings : callable, optional
        :func:`mode_crossings`; without it (or ``critical``) nothing is located (kind
        ``"grid"``, at the middle of the cell).
    critical : callable, optional
        Axis value -> (critical speed, frequency) in the study's speed range.
    top : float
        Top of the search of ``crossings`` [m/s] (a mode without a crossing counts as
        crossing there).
    log : bool
        A log-spaced axis (the middle of a cell is geometric).
    """
    x, y, f = (np.asarray(a, dtype=float) for a in (x, y, freq))
    with np.errstate(invalid="ignore"):
        jump = np.abs(np.diff(f)) > MODE_JUMP * np.fmax(np.abs(f[1:]), np.abs(f[:-1]))
    out = []
    for k in (int(i) for i in np.flatnonzero(jump)):
        lo, hi, fa, fb = float(x[k]), float(x[k + 1]), float(f[k]), float(f[k + 1])
        switch = ModeSwitch(_midpoint(lo, hi, log), k, lo, hi, "grid", float(y[k]),
                            float(y[k + 1]), fa, fb)
        if crossings is not None and critical is not None:
            try:
                found = _locate_switch(switch, crossings, critical, top)
            except _Unlocated:
                found = switch
            if found is None:  # one mode whose frequency moves fast: no change at all
                continue
            switch = found
        out.append(switch)
    return out


def _locate_switch(grid: ModeSwitch, crossings: Callable[[float], Any],
                   critical: Callable[[float], tuple[float, float]],
                   top: float) -> ModeSwitch | None:
    """``grid`` located: a corner by brentq, else a jump by bisection (:func:`mode_switches`).

    None where the onset frequency is continuous across the located point: one mode
    whose frequency changes by more than :data:`MODE_JUMP` over a coarse grid step,
    not a change of the critical mode.
    """
    lo, hi, fa, fb = grid.lo, grid.hi, grid.frequency_before_hz, grid.frequency_after_hz
    xtol = EXTREME_XTOL * abs(hi - lo)
    toward = np.sign(hi - lo)

    def mode_speed(p: float, ref: float, other: float) -> float:
        found = crossings(p)
        if found is None:
            return float("nan")
        speeds, freqs = found
        mine = speeds[np.abs(freqs - ref) < np.abs(freqs - other)]
        return float(mine.min()) if mine.size else top

    def is_before(f: float) -> bool:
        return bool(abs(f - fa) < abs(f - fb))

    def sides(at: float) -> tuple[tuple[float, float], tuple[float, float]]:
        inside = (min(lo, hi), max(lo, hi))
        return (critical(float(np.clip(at - toward * 2.0 * xtol, *inside))),
                critical(float(np.clip(at + toward * 2.0 * xtol, *inside))))

    try:
        at = _root(lambda p: mode_speed(p, fa, fb) - mode_speed(p, fb, fa), lo, hi, xtol=xtol)
        (vb, f1), (va, f2) = sides(at)
        located = (np.isfinite(vb) and np.isfinite(va) and is_before(f1) and not is_before(f2))
    except _Unlocated:
        located = False
    if not located:  # bisection on which mode is critical
        a, b = lo, hi
        for _ in range(200):
            if abs(b - a) <= xtol:
                break
            mid = 0.5 * (a + b)
            v, fm = critical(mid)
            if not np.isfinite(v):
                raise _Unlocated
            a, b = (mid, b) if is_before(fm) else (a, mid)
        at = 0.5 * (a + b)
        (vb, f1), (va, f2) = sides(at)
        if not (np.isfinite(vb) and np.isfinite(va)):
            raise _Unlocated
    if not abs(f2 - f1) > MODE_JUMP * max(abs(f1), abs(f2)):
        return None
    corner = abs(va - vb) <= CORNER_RTOL * max(abs(va), abs(vb))
    return ModeSwitch(float(at), grid.cell, lo, hi, "corner" if corner else "jump", float(vb),
                      float(va), float(f1), float(f2))


def located_attrs(edges: Sequence[Edge], switches: Sequence[ModeSwitch]) -> dict[str, Any]:
    """Dataset attributes holding located edges and mode switches (:func:`located`).

    Parameters
    ----------
    edges : sequence of Edge
        From :func:`no_crossing_edges`.
    switches : sequence of ModeSwitch
        From :func:`mode_switches`.
    """
    def arr(values: Any, dtype: Any = float) -> np.ndarray:
        return np.asarray(list(values), dtype=dtype)

    return {
        "no_crossing_edge_at": arr(e.at for e in edges),
        "no_crossing_edge_cell": arr((e.cell for e in edges), np.int32),
        "no_crossing_edge_refined": arr((e.refined for e in edges), np.int8),
        "no_crossing_edge_speed_m_s": arr(e.speed_m_s for e in edges),
        "no_crossing_edge_frequency_hz": arr(e.frequency_hz for e in edges),
        "mode_switch_at": arr(s.at for s in switches),
        "mode_switch_cell": arr((s.cell for s in switches), np.int32),
        "mode_switch_kind": " ".join(s.kind for s in switches),
        "mode_switch_speed_before_m_s": arr(s.speed_before_m_s for s in switches),
        "mode_switch_speed_after_m_s": arr(s.speed_after_m_s for s in switches),
        "mode_switch_frequency_before_hz": arr(s.frequency_before_hz for s in switches),
        "mode_switch_frequency_after_hz": arr(s.frequency_after_hz for s in switches),
    }


def located(ds: xr.Dataset, name: str) -> tuple[list[Edge], list[ModeSwitch]] | None:
    """The edges and mode switches :func:`one_parameter` located, from ``ds``'s attributes.

    None if ``ds`` has none (made otherwise, or by an older version).

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`one_parameter` (or read back from its netCDF file).
    name : str
        The axis (the dimension of ``ds``).
    """
    a = ds.attrs
    if "mode_switch_at" not in a or "no_crossing_edge_at" not in a:
        return None

    def arr(key: str, dtype: Any = float) -> np.ndarray:
        return np.atleast_1d(np.asarray(a[key], dtype=dtype))

    x = np.asarray(ds[name].values, dtype=float)
    edges = [Edge(float(at), int(c), bool(r), float(v), float(f)) for at, c, r, v, f in zip(
        arr("no_crossing_edge_at"), arr("no_crossing_edge_cell", int),
        arr("no_crossing_edge_refined", int), arr("no_crossing_edge_speed_m_s"),
        arr("no_crossing_edge_frequency_hz"), strict=True)]
    kinds = str(a["mode_switch_kind"]).split()
    switches = [ModeSwitch(float(at), int(c), float(x[c]), float(x[c + 1]), kind, float(vb),
                           float(va), float(fb), float(fa))
                for at, c, kind, vb, va, fb, fa in zip(
                    arr("mode_switch_at"), arr("mode_switch_cell", int), kinds,
                    arr("mode_switch_speed_before_m_s"), arr("mode_switch_speed_after_m_s"),
                    arr("mode_switch_frequency_before_hz"),
                    arr("mode_switch_frequency_after_hz"), strict=True)]
    return edges, switches


def locate(gear: Gear, axis: StudyAxis, x: np.ndarray, y: np.ndarray, freq: np.ndarray,
           stable: np.ndarray | None, *, vmin: float,
           vmax: float) -> tuple[list[Edge], list[ModeSwitch]]:
    """The edges without a crossing and the mode switches of a study, located.

    Parameters
    ----------
    gear : Gear
        The gear studied.
    axis : StudyAxis
        The axis.
    x, y, freq : ndarray
        Axis values, critical speeds [m/s] and frequencies [Hz] (NaN: none).
    stable : ndarray or None
        ``stable_at_vmin`` at the points.
    vmin, vmax : float
        Speed range [m/s].
    """
    critical = _critical_pair(gear, axis, vmin=vmin, vmax=vmax)
    edges = no_crossing_edges(x, y, stable, edge_indicator(gear, axis, vmin=vmin, vmax=vmax),
                              critical)
    switches = mode_switches(x, y, freq, mode_crossings(gear, axis, vmin=vmin, vmax=vmax),
                             critical, top=SWITCH_SEARCH * vmax, log=axis.log)
    return edges, switches


@dataclass(frozen=True)
class StudyRow(Result):
    """One axis of a study: the nominal sensitivity and what the whole curve does.

    Attributes
    ----------
    parameter, label, unit : str
        The axis (name, words, SI unit).
    nominal : float
        Its value in the gear.
    critical_speed_m_s : float
        Critical speed at the nominal point [m/s].
    dVcr_dp : float
        Sensitivity at the nominal point [m/s per axis unit] (implicit function theorem).
    elasticity : float
        ``(p/Vcr) dVcr/dp`` [-].
    direction : str
        What a small increase does at the nominal point.
    effect : str
        What the critical speed does over the whole range (:func:`curve_effect`).
    range_start, range_stop : float
        The range studied.
    critical_speed_min_m_s, critical_speed_max_m_s : float
        Extremes of the critical speed over the points that have one; an
        interior extreme refined between its grid neighbours (:func:`curve_extremes`).
        NaN where the extreme is outside the speed range: the maximum where some
        point has no crossing up to vmax (``max_above_vmax``), the minimum where
        some point is unstable at vmin without one (``min_below_vmin``). Next to a
        grid point without a critical speed the value is a bound (``max_at_least``,
        ``min_at_most``).
    critical_speed_min_at, critical_speed_max_at : float
        Where they are (axis unit; refined as the values; NaN with them).
    no_crossing : str
        Where there is no crossing up to vmax, stable at vmin (safe), and where the gear
        is unstable at vmin without one (:func:`coverage`; "" if neither), each end
        located between its grid points (``(grid)``: a grid point).
    note : str
        How the other parameters follow the axis.
    max_above_vmax : bool
        Some point is stable at vmin with no crossing up to vmax: the critical speed
        there is above vmax (censored), so the largest is "> vmax", not a value.
    min_below_vmin : bool
        Some point is unstable at vmin with no crossing: its critical speed is at or
        below vmin, so the smallest is "<= vmin".
    nominal_above_vmax : bool
        No crossing up to vmax at the nominal point, stable at vmin (Vcr > vmax).
    mode_changes : str
        Where the critical mode changes along the axis, located between the grid
        points (:func:`mode_switches`, :meth:`ModeSwitch.text`; "" if nowhere).
    max_at_least, min_at_most : bool
        The maximum (minimum) is at a grid point next to one without a critical speed
        (unresolved, or censored): the true one may lie in between, so the value is a
        bound, ">= value" (``<= value``), not the extreme (:attr:`Extreme.bound`).
    """

    parameter: str
    label: str
    unit: str
    nominal: float
    critical_speed_m_s: float
    dVcr_dp: float
    elasticity: float
    direction: str
    effect: str
    range_start: float
    range_stop: float
    critical_speed_min_m_s: float
    critical_speed_max_m_s: float
    no_crossing: str
    note: str
    critical_speed_min_at: float = float("nan")
    critical_speed_max_at: float = float("nan")
    max_above_vmax: bool = False
    min_below_vmin: bool = False
    nominal_above_vmax: bool = False
    mode_changes: str = ""
    max_at_least: bool = False
    min_at_most: bool = False


def summary_table(gear: Gear, axes: Sequence[StudyAxis], studies: Sequence[xr.Dataset], *,
                  vmin: float | None = None, vmax: float | None = None) -> list[StudyRow]:
    """One row per axis: nominal sensitivity, whole-curve effect, where the data stops.

    Parameters
    ----------
    gear : Gear
        The gear.
    axes : sequence of StudyAxis
        The axes studied.
    studies : sequence of xarray.Dataset
        :func:`one_parameter` of each axis.
    vmin, vmax : float, optional
        Speed range [m/s].

    Returns
    -------
    list of StudyRow
    """
    vmin, vmax = speed_range(gear, vmin, vmax)
    rows = []
    for axis, ds in zip(axes, studies, strict=True):
        s = sensitivity(gear, axis, vmin=vmin, vmax=vmax)
        x, crit = ds[axis.name].values, ds.critical_speed.values
        d = s.derivative
        some = bool(np.isfinite(crit).any())
        stable = (ds.stable_at_vmin.values if "stable_at_vmin" in ds
                  else np.ones(crit.shape))
        # censored: no crossing up to vmax (stable at vmin: Vcr > vmax), or unstable at
        # vmin without one (Vcr <= vmin); no extreme of the resolved points is then one
        above = ~np.isfinite(crit) & (stable == 1)
        below = ~np.isfinite(crit) & (stable == 0)
        found = located(ds, axis.name) if list(ds.attrs.get("speed_range_m_s", [])) == \
            [vmin, vmax] else None
        edges, switches = found if found is not None else locate(
            gear, axis, x, crit, ds.critical_frequency.values, stable, vmin=vmin, vmax=vmax)
        # interior extremes refined between their grid neighbours (a grid point is not the
        # optimum); the ends of the range are where the grid says
        extremes = {e.kind: e for e in curve_extremes(
            x, crit, axis_critical_speed(gear, axis, vmin=vmin, vmax=vmax), above=above,
            below=below)}
        # (value, where, a bound: next to a grid point without a critical speed)
        ends: dict[str, tuple[float, float, bool]] = {}
        for kind, pick, censored in (("maximum", np.nanargmax, above.any()),
                                     ("minimum", np.nanargmin, below.any())):
            if kind in extremes:
                e = extremes[kind]
                ends[kind] = (e.critical_speed_m_s, e.at, e.bound)
            elif some and not censored:
                k = int(pick(crit))
                ends[kind] = (float(crit[k]), float(x[k]), _next_to_gap(crit, k))
            else:
                ends[kind] = (float("nan"), float("nan"), False)
        nominal = _axis_batch(gear, axis, vmin=vmin, vmax=vmax)(axis.nominal)[1]
        rows.append(StudyRow(
            parameter=axis.name, label=axis.label, unit=axis.unit, nominal=axis.nominal,
            critical_speed_m_s=s.critical_speed_m_s, dVcr_dp=d, elasticity=s.elasticity,
            direction="n/a" if not np.isfinite(d) else
                      ("raises" if d > 0 else "lowers") + " the critical speed",
            effect=curve_effect(x, crit, axis.unit, axis.name,
                                extremes=list(extremes.values()), above=above, vmax=vmax,
                                edges=edges),
            range_start=axis.start, range_stop=axis.stop,
            critical_speed_min_m_s=ends["minimum"][0], critical_speed_max_m_s=ends["maximum"][0],
            no_crossing=coverage(x, crit, vmax, axis.unit, axis.name, edges=edges,
                                 stable=stable, vmin=vmin),
            note=axis.note,
            critical_speed_min_at=ends["minimum"][1], critical_speed_max_at=ends["maximum"][1],
            max_above_vmax=bool(above.any()), min_below_vmin=bool(below.any()),
            nominal_above_vmax=bool(nominal.resolved[0] and nominal.stable_at_vmin[0]
                                    and not np.isfinite(nominal.critical_speed[0])),
            mode_changes="; ".join(w.text(axis.name, axis.unit) for w in switches),
            max_at_least=ends["maximum"][2], min_at_most=ends["minimum"][2]))
    return rows


@dataclass(frozen=True)
class StudySummary(Result):
    """The summary table of a study, with what it was computed for.

    Attributes
    ----------
    title, source, model : str
        The gear.
    speed_range_m_s : (float, float)
        The speeds searched [m/s].
    rows : list of StudyRow
        One per axis.
    rules : dict of str -> str
        The model's rules in force.
    """

    title: str
    source: str
    model: str
    speed_range_m_s: tuple[float, float]
    rows: list[StudyRow]
    rules: dict[str, str]

    #: units of the :meth:`to_pandas` columns; a row's axis values are in its ``unit``
    _UNITS = {"parameter": "", "label": "", "unit": "", "nominal": f"{PER_ROW}unit",
              "critical_speed_m_s": "m/s", "dVcr_dp": f"{PER_ROW}m/s per unit",
              "elasticity": "1", "direction": "", "effect": "", "range_start": f"{PER_ROW}unit",
              "range_stop": f"{PER_ROW}unit", "critical_speed_min_m_s": "m/s",
              "critical_speed_max_m_s": "m/s", "no_crossing": "", "note": "",
              "critical_speed_min_at": f"{PER_ROW}unit", "critical_speed_max_at": f"{PER_ROW}unit",
              "max_above_vmax": "", "min_below_vmin": "", "nominal_above_vmax": "",
              "mode_changes": "", "max_at_least": "", "min_at_most": ""}

    def to_pandas(self) -> Any:
        """One row per axis, as a :class:`pandas.DataFrame`.

        The columns of :class:`StudyRow` (named as in :meth:`StudyRow.to_dict`, the unit
        in the name: ``critical_speed_m_s``). The axes differ in unit from row to row, so
        the axis values (``nominal``, ``range_start``, ``range_stop``, ``*_at``) carry no
        suffix: ``attrs["units"]`` gives them as ``"per row: unit"`` (the row's ``unit``
        column) and ``dVcr_dp`` as ``"per row: m/s per unit"`` (docs/conventions.md).
        """
        import pandas as pd

        frame = pd.DataFrame([r.to_dict() for r in self.rows],
                             columns=[f.name for f in fields(StudyRow)])
        return unit_frame(frame, self._UNITS)

    def nominal_speed_text(self, row: StudyRow) -> str:
        """A row's critical speed at the nominal point, as the table shows it [m/s]:
        ``> 200`` where there is no crossing up to vmax (stable at vmin).

        Parameters
        ----------
        row : StudyRow
            One of :attr:`rows`.
        """
        if row.nominal_above_vmax:
            return f"> {self.speed_range_m_s[1]:g}"
        return _number(row.critical_speed_m_s, ".2f")

    def speed_range_text(self, row: StudyRow) -> str:
        """A row's critical speeds over the range, as the table shows them [m/s]:
        ``151.6 to > 200`` where some point has no crossing up to vmax (censored above),
        ``<= 0.5 to ...`` where some point is unstable at vmin without one; ``>= 19.0``
        (``<= 7.8``) where the maximum (minimum) is a bound next to a grid point
        without a critical speed.

        Parameters
        ----------
        row : StudyRow
            One of :attr:`rows`.
        """
        vmin, vmax = self.speed_range_m_s
        low = f"<= {vmin:g}" if row.min_below_vmin else \
            ("<= " if row.min_at_most else "") + _number(row.critical_speed_min_m_s, ".1f")
        high = f"> {vmax:g}" if row.max_above_vmax else \
            (">= " if row.max_at_least else "") + _number(row.critical_speed_max_m_s, ".1f")
        return f"{low} to {high}"

    def to_markdown(self) -> str:
        """The table as Markdown, with the notes and rules under it."""
        f = _number
        vmin, vmax = self.speed_range_m_s
        lines = [f"# Parameter study: {self.title or self.source}", "",
                 f"Model `{self.model}`, speed range {vmin:g} to {vmax:g} m/s. Critical speed "
                 "= lowest destabilizing crossing; elasticity = (p/Vcr) dVcr/dp at the "
                 "nominal point (implicit-function theorem at the crossing); effect = what "
                 f"the critical speed does over the whole range (> {vmax:g}: no crossing up "
                 f"to {vmax:g} m/s); extremes and the ends of the stretches without a "
                 "crossing are located between the grid points ((grid): a grid point; "
                 ">= or <= a value: a bound next to a grid point without a critical speed).",
                 "",
                 "| parameter | nominal | unit | Vcr [m/s] | dVcr/dp | elasticity | effect "
                 "| Vcr over range [m/s] | range | no crossing |",
                 "|---|---|---|---|---|---|---|---|---|---|"]
        for r in self.rows:
            lines.append(f"| {r.label} | {f(r.nominal)} | {r.unit} | "
                         f"{self.nominal_speed_text(r)} | {f(r.dVcr_dp)} | "
                         f"{f(r.elasticity, '.3g')} | {r.effect} | "
                         f"{self.speed_range_text(r)} | "
                         f"{f(r.range_start)} to {f(r.range_stop)} | {r.no_crossing or '-'} |")
        switched = [r for r in self.rows if r.mode_changes]
        if switched:
            lines += ["", "Where the critical mode changes (located between the grid points; at "
                      "a corner the two modes cross at the same speed and the critical speed "
                      "is continuous):", ""]
            lines += [f"* {r.label}: {r.mode_changes}." for r in switched]
        notes = [r for r in self.rows if r.note]
        if notes:
            lines += ["", "How other parameters follow each axis:", ""]
            lines += [f"* {r.label}: {r.note}." for r in notes]
        if self.rules:
            lines += ["", "Rules in force (model options):", ""]
            lines += [f"* {text}." for text in self.rules.values()]
        return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class StudyResult(Result):
    """Everything the paper's parameter study computes for one gear.

    Attributes
    ----------
    axes : list of StudyAxis
        The axes studied.
    studies : list of xarray.Dataset
        Critical speed and frequency along each axis (:func:`one_parameter`).
    summary : StudySummary
        The summary table.
    maps : list of (StudyAxis, xarray.Dataset, HopfCurves)
        (V, axis) stability maps and their boundaries: the curves and their HH,
        GH and ZH points (empty if not asked for).
    """

    axes: list[StudyAxis]
    studies: list[xr.Dataset]
    summary: StudySummary
    maps: list[tuple[StudyAxis, xr.Dataset, HopfCurves]]

    def to_dict(self) -> dict[str, Any]:
        """The summary as a JSON-ready dict (the datasets: :meth:`to_xarray` of each)."""
        return self.summary.to_dict()


def check_study_grid(points: int, map_speeds: int, *, maps: bool = True,
                     allow_large: bool = False, liftable: bool = True) -> None:
    """Refuse, before any work, the grid sizes of a study (:func:`run_study`).

    The one rule for ``points`` and ``map_speeds`` wherever a study is asked
    for (:func:`run_study`, ``shimmylab study``, the report): each an integer
    (not a bool, not a float such as ``11.0``) of at least 3, and the largest
    piece, a map of ``points x map_speeds`` (``points`` alone without maps),
    within the size limits of :func:`shimmylab.studies.sweeps.check_size`.

    Parameters
    ----------
    points : int
        Points per study axis.
    map_speeds : int
        Speeds per map (checked even without maps: a bad value is refused, not ignored).
    maps : bool
        Whether the maps are drawn (they set the largest piece).
    allow_large : bool
        Lift :data:`shimmylab.studies.sweeps.MAX_POINTS` (``--allow-large``); the
        memory the results need must still be available.
    liftable : bool
        Whether the caller offers ``allow_large`` (the report does not: the
        refusal then does not suggest it).

    Raises
    ------
    InputError
        Naming the argument: ``points: at least 3 (got 2)``, ``map_speeds: must be an
        integer of at least 3 (got 5.5)``, ``points/map_speeds: ... points ... exceed
        the limit ...``.
    """
    for name, count in (("points", points), ("map_speeds", map_speeds)):
        if isinstance(count, bool) or not isinstance(count, numbers.Integral):
            raise InputError(f"{name}: must be an integer of at least 3 (got {count!r})")
        if count < 3:
            raise InputError(f"{name}: at least 3 (got {count})")
    size = int(points) * (int(map_speeds) if maps else 1)
    check_size(size, what="points/map_speeds" if maps else "points", allow_large=allow_large,
               liftable=liftable)


def run_study(gear: Gear, *, vmin: float | None = None, vmax: float | None = None,
              points: int = 61, maps: bool = True, map_speeds: int = 201, runner: Any = None,
              progress: Progress | None = None, allow_large: bool = False) -> StudyResult:
    """The paper's parameter study in one call: every axis, the summary, the maps.

    Parameters
    ----------
    gear : Gear
        The gear.
    vmin, vmax : float, optional
        Speed range [m/s] (default: the model's range).
    points : int
        Points per axis (an integer >= 3; 61 puts Table 1 on the grid).
    maps : bool
        Also compute the (V, axis) stability maps of the model's map axes.
    map_speeds : int
        Speeds per map (an integer >= 3).
    runner : optional
        From :func:`shimmylab.studies.sweeps.executor` (dask or in-process).
    progress : callable, optional
        ``progress(stage, done, total)``: the axes studied, then the maps drawn
        (:data:`shimmylab._io.Progress`).
    allow_large : bool
        Run maps of more than :data:`shimmylab.studies.sweeps.MAX_POINTS` points
        (``points x map_speeds``; ``--allow-large``).

    Returns
    -------
    StudyResult

    Raises
    ------
    InputError
        Bad grid sizes (:func:`check_study_grid`) or speed range, before any work.
    """
    check_study_grid(points, map_speeds, maps=maps, allow_large=allow_large)
    vmin, vmax = speed_range(gear, vmin, vmax)
    axes = study_axes(gear, count=points)
    studies = []
    for i, a in enumerate(axes):
        report(progress, "one-parameter studies", i, len(axes))
        studies.append(one_parameter(gear, a, vmin=vmin, vmax=vmax, runner=runner))
    report(progress, "one-parameter studies", len(axes), len(axes))
    rows = summary_table(gear, axes, studies, vmin=vmin, vmax=vmax)
    summary = StudySummary(title=gear.title, source=gear.source, model=gear.model.name,
                           speed_range_m_s=(vmin, vmax), rows=rows, rules=gear.rules())
    drawn = study_maps(gear, map_axes(gear, axes, rows), vmin=vmin, vmax=vmax,
                       speeds=map_speeds, runner=runner, progress=progress,
                       allow_large=allow_large) if maps else []
    return StudyResult(axes=axes, studies=studies, summary=summary, maps=drawn)


def study_maps(gear: Gear, axes: Sequence[StudyAxis], *, vmin: float, vmax: float,
               speeds: int = 201, runner: Any = None, progress: Progress | None = None,
               allow_large: bool = False):
    """(V, axis) stability maps and their continued boundaries, per axis.

    ``progress(stage, done, total)`` (optional) is told the maps done.

    Parameters
    ----------
    gear : Gear
        The gear studied.
    axes : sequence of StudyAxis
        The axes mapped against the speed.
    vmin, vmax : float
        Speed range [m/s].
    speeds : int
        Number of speeds on the V axis.
    runner : optional
        Where the chunks run (:func:`shimmylab.studies.sweeps.executor`); default in-process.
    progress : callable, optional
        ``progress(stage, done, total)``, told the maps done.
    allow_large : bool
        Lift :data:`shimmylab.studies.sweeps.MAX_POINTS` for each map (``--allow-large``).

    Returns
    -------
    list of tuple
        ``(axis, dataset, boundary)`` per axis: the :class:`StudyAxis`, its
        :func:`stability_map` and its :class:`HopfCurves` (the curves, each
        with l1 and criticality, and their HH, GH and ZH points).
    """
    out = []
    for i, axis in enumerate(axes):
        report(progress, "stability maps", i, len(axes))
        v = GridAxis(SPEED, vmin, vmax, speeds)
        grid = GridAxis(axis.name, axis.start, axis.stop, axis.count)
        mapper = axis.mapper(gear)
        ds = stability_map(gear, [v, grid], mapper=mapper, runner=runner,
                           allow_large=allow_large)
        # the curves with l1 and criticality and their HH/GH/ZH points, as every other
        # map's (hopf_curves)
        boundary = hopf_curves(gear, v, grid, grid=ds, mapper=mapper)
        ds[axis.name].attrs.update(units=axis.unit, long_name=axis.label)
        ds.attrs.update(axis_note=axis.note, **rule_attrs(gear))
        out.append((axis, ds, boundary))
    report(progress, "stability maps", len(axes), len(axes))
    return out
