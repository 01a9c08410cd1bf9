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
           "curve_extremes", "refine_extreme", "axis_critical_speed",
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
        Attributes: the gear (``param_*``, ``option_*``), ``axis_note`` and
        the model's rules in force (``rule_*``, e.g. ``rule_strut``).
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
    return xr.Dataset(data, coords={axis.name: (axis.name, values, {"units": axis.unit,
                                                                     "long_name": axis.label})},
                      attrs={**base_attrs(gear), "speed_range_m_s": [vmin, vmax],
                             "axis_note": axis.note, **rule_attrs(gear)})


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
    """

    kind: str
    critical_speed_m_s: float
    at: float
    refined: bool
    step: float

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
        if self.refined:
            return f"{self.kind} {self.critical_speed_m_s:.1f} m/s at {name} = {where}"
        return (f"{self.kind} {self.critical_speed_m_s:.1f} m/s at the grid point {name} = "
                f"{where} (grid step {_with_unit(f'{self.step:.2g}', unit)})")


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
                   refine: Callable[[float], float] | None = None) -> list[Extreme]:
    """The interior maximum and minimum of a critical-speed curve (none at the ends).

    Parameters
    ----------
    x, y : ndarray
        Axis values and critical speeds [m/s] (NaN: no crossing).
    refine : callable, optional
        Axis value -> critical speed [m/s]: an extreme whose grid neighbours both
        have a crossing is refined between them (:func:`refine_extreme`).
        Without it (or without the neighbours) the extreme is the grid point's.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.flatnonzero(np.isfinite(y))
    out = []
    for kind, pick in (("maximum", np.argmax), ("minimum", np.argmin)):
        j = int(pick(y[ok]))
        if not 0 < j < ok.size - 1:  # at an end of the points that have a crossing
            continue
        k = int(ok[j])
        step = float(max(x[k] - x[k - 1], x[k + 1] - x[k]))
        at, v, refined = float(x[k]), float(y[k]), False
        if refine is not None and np.isfinite(y[k - 1]) and np.isfinite(y[k + 1]):
            at, v, refined = refine_extreme(refine, float(x[k - 1]), float(x[k + 1]), at, v,
                                            largest=kind == "maximum")
        out.append(Extreme(kind, v, at, refined, step))
    return out


def curve_effect(x: np.ndarray, y: np.ndarray, unit: str, name: str, *,
                 extremes: Sequence[Extreme] | None = None) -> str:
    """What a critical-speed curve does over the whole range, in words.

    ``rises``/``falls`` (monotone within :data:`FLAT_TOLERANCE`), or where it
    has its maximum or minimum inside the range; computed on the points with
    a critical speed only.

    Parameters
    ----------
    x, y : ndarray
        Axis values and critical speeds [m/s] (NaN: no crossing).
    unit, name : str
        The axis unit and name, for the text.
    extremes : sequence of Extreme, optional
        The interior extremes (:func:`curve_extremes`, refined); default: the
        grid points', stated with their grid step.
    """
    ys = np.asarray(y)[np.isfinite(y)]
    if ys.size < 2:
        return "n/a (fewer than two points with a crossing)"
    scale = FLAT_TOLERANCE * max(float(np.max(np.abs(ys))), 1e-300)
    dy = np.diff(ys)
    if np.all(dy >= -scale):
        return "rises" if ys[-1] - ys[0] > scale else "flat"
    if np.all(dy <= scale):
        return "falls"
    found = curve_extremes(x, y) if extremes is None else extremes
    return "; ".join(e.text(name, unit) for e in found) or "not monotone"


def coverage(x: np.ndarray, y: np.ndarray, vmax: float, unit: str, name: str) -> str:
    """Where along the axis there is no crossing up to ``vmax``, in words ("" if none).

    Parameters
    ----------
    x, y : ndarray
        Axis values and critical speeds [m/s] (NaN: no destabilizing crossing).
    vmax : float
        Top of the speed range searched [m/s].
    unit, name : str
        The axis unit and name, for the text (a dimensionless unit is not written).
    """
    none = ~np.isfinite(np.asarray(y))
    if not none.any():
        return ""
    x = np.asarray(x)
    if none.all():
        return f"no crossing up to {vmax:g} m/s anywhere in the range"
    runs, start = [], None
    for i, flag in enumerate(none):
        if flag and start is None:
            start = i
        if not flag and start is not None:
            runs.append((start, i - 1))
            start = None
    if start is not None:
        runs.append((start, len(x) - 1))
    texts = []
    for a, b in runs:
        if b == len(x) - 1 and a > 0:
            texts.append(_with_unit(f"{name} >= {x[a]:.4g}", unit))
        elif a == 0 and b < len(x) - 1:
            texts.append(_with_unit(f"{name} <= {x[b]:.4g}", unit))
        else:
            texts.append(_with_unit(f"{name} = {x[a]:.4g} to {x[b]:.4g}", unit))
    return f"no crossing up to {vmax:g} m/s for " + " and ".join(texts)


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
    base = gear.values()

    def critical(p: float) -> float:
        params = {**base, **axis.params(gear, np.array([float(p)]))}
        with np.errstate(all="ignore"):
            poly = gear.model.linear_coefficients(params, gear.options)
            batch = critical_speeds_batch(poly, vmin=vmin, vmax=vmax, on_unresolved="flag")
        return float(batch.critical_speed[0]) if batch.resolved[0] else float("nan")

    return critical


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
    critical_speed_min_at, critical_speed_max_at : float
        Where they are (axis unit; refined as the values).
    no_crossing : str
        Where there is no crossing up to vmax (:func:`coverage`; "" if everywhere).
    note : str
        How the other parameters follow the axis.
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
        # interior extremes refined between their grid neighbours (a grid point is not the
        # optimum); the ends of the range are where the grid says
        extremes = {e.kind: e for e in curve_extremes(
            x, crit, axis_critical_speed(gear, axis, vmin=vmin, vmax=vmax))}
        ends = {}
        for kind, pick in (("maximum", np.nanargmax), ("minimum", np.nanargmin)):
            if kind in extremes:
                ends[kind] = (extremes[kind].critical_speed_m_s, extremes[kind].at)
            elif some:
                k = int(pick(crit))
                ends[kind] = (float(crit[k]), float(x[k]))
            else:
                ends[kind] = (float("nan"), float("nan"))
        rows.append(StudyRow(
            parameter=axis.name, label=axis.label, unit=axis.unit, nominal=axis.nominal,
            critical_speed_m_s=s.critical_speed_m_s, dVcr_dp=d, elasticity=s.elasticity,
            direction="n/a" if not np.isfinite(d) else
                      ("raises" if d > 0 else "lowers") + " the critical speed",
            effect=curve_effect(x, crit, axis.unit, axis.name,
                                extremes=list(extremes.values())),
            range_start=axis.start, range_stop=axis.stop,
            critical_speed_min_m_s=ends["minimum"][0], critical_speed_max_m_s=ends["maximum"][0],
            no_crossing=coverage(x, crit, vmax, axis.unit, axis.name), note=axis.note,
            critical_speed_min_at=ends["minimum"][1], critical_speed_max_at=ends["maximum"][1]))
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
              "critical_speed_min_at": f"{PER_ROW}unit", "critical_speed_max_at": f"{PER_ROW}unit"}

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

    def to_markdown(self) -> str:
        """The table as Markdown, with the notes and rules under it."""
        def f(x: float, spec: str = ".4g") -> str:
            return "-" if not np.isfinite(x) else format(x, spec)

        vmin, vmax = self.speed_range_m_s
        lines = [f"# Parameter study: {self.title or self.source}", "",
                 f"Model `{self.model}`, speed range {vmin:g} to {vmax:g} m/s. Critical speed "
                 "= lowest destabilizing crossing; elasticity = (p/Vcr) dVcr/dp at the "
                 "nominal point (implicit-function theorem at the crossing); effect = what "
                 "the critical speed does over the whole range.", "",
                 "| parameter | nominal | unit | Vcr [m/s] | dVcr/dp | elasticity | effect "
                 "| Vcr over range [m/s] | range | no crossing |",
                 "|---|---|---|---|---|---|---|---|---|---|"]
        for r in self.rows:
            lines.append(f"| {r.label} | {f(r.nominal)} | {r.unit} | "
                         f"{f(r.critical_speed_m_s, '.2f')} | {f(r.dVcr_dp)} | "
                         f"{f(r.elasticity, '.3g')} | {r.effect} | "
                         f"{f(r.critical_speed_min_m_s, '.1f')} to "
                         f"{f(r.critical_speed_max_m_s, '.1f')} | "
                         f"{f(r.range_start)} to {f(r.range_stop)} | {r.no_crossing or '-'} |")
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
