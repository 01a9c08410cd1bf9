"""Stability boundaries and Hopf curves in the plane of two axes, by continuation.

The boundary is found by pseudo-arclength continuation of the crossing
condition ``Re(lambda(x, y)) = 0`` for the eigenvalue on the axis: it follows
folds (a boundary that turns back in V) and closed loops, and starts from every
exact crossing along V on a set of parameter lines (in a plane of two
parameters, from the sign changes along as many scan lines), whatever a map's
count. When a :func:`~shimmylab.studies.maps.stability_map` is given, every
pair of neighbouring map cells whose growth rate changes sign must then have a
traced curve crossing between them (:func:`_cover_map`): where none does, a
curve is traced from the zero of the growth rate there, and where that fails
too, :attr:`HopfCurves.missed_crossings` and a :class:`BoundaryWarning` name
the cells: the curves never depend on the map's resolution in silence.
Both directions of a curve are traced together (one batch of eigenvalue
problems per Newton iteration).

:func:`hopf_curves` needs no map: it continues the Hopf curves from the exact
crossings alone, carries the first Lyapunov coefficient ``l1`` along them
(:func:`shimmylab.linear.hopf.lyapunov_coefficient`: ``l1 > 0`` subcritical,
hysteresis) and locates the codimension-two points on them by Newton's method
on their defining equations:

* ``HH`` (Hopf-Hopf): a second pair on the imaginary axis, where two Hopf
  curves cross: ``Re lambda_1 = Re lambda_2 = 0``;
* ``GH`` (generalised Hopf, Bautin): ``Re lambda = 0`` and ``l1 = 0``, where
  the onset changes from supercritical to subcritical;
* ``ZH`` (zero-Hopf): a real eigenvalue through zero on a Hopf curve.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from itertools import permutations
from typing import Any

import numpy as np
import xarray as xr

from shimmylab.errors import InputError
from shimmylab.linear.eigen import mode_shapes
from shimmylab.linear.stability import MAX_SPEED, check_speed_range, critical_speeds_batch
from shimmylab.models import Gear
from shimmylab.models.base import PolyMatrix
from shimmylab.results import Result, unit_frame
from shimmylab.studies.maps import SPEED, Mapper, _eigvals, _split_axes
from shimmylab.studies.sweeps import GridAxis

__all__ = ["BoundaryCurve", "BoundaryWarning", "CodimTwoPoint", "HopfCurves", "L1_NOTE", "L1_UNIT",
           "boundary_curves", "curve_mode", "hopf_curves"]


class BoundaryWarning(UserWarning):
    """A boundary curve may be missing: a sign change of a map's growth rate between
    neighbouring cells that no traced curve crosses, or an HH point whose second curve
    could not be traced (:attr:`HopfCurves.missing` holds the same lines)."""


#: the unit written for l1 (CSV headers, DataFrame columns): not a unit of SI, see L1_NOTE
L1_UNIT = "state-scaled"
#: what l1's numbers mean (DataFrame attrs, docs)
L1_NOTE = ("first Lyapunov coefficient by Kuznetsov's formula with the eigenvector normalised "
           "<q, q> = 1 over the model's states in their SI units (m, rad, m/s, rad/s, ...): "
           "its value depends on that scaling of the states, so only its sign (< 0 "
           "supercritical, > 0 subcritical) and its zeros (GH points) are comparable across "
           "models and parameters")


# ----------------------------------------------------------------- results
@dataclass
class BoundaryCurve:
    """One stability-boundary curve in the plane of two axes.

    Attributes
    ----------
    x, y : ndarray
        Points along the curve, in the units of the two axes.
    frequency : ndarray
        ``Im(lambda)/(2 pi)`` [Hz] of the crossing eigenvalue along the curve.
    kind : {"hopf", "divergence"}
    closed : bool
        The continuation returned to its start (a closed loop).
    mode : str
        What the crossing mode is along the curve: the labels of :attr:`modes`,
        each once, in their order along the curve, joined by ``" / "``
        (``"torsion / lateral bending"`` for a curve whose crossing mode is
        torsion-dominated at one end and lateral bending at the other).
    modes : list of str
        Per point, what the crossing mode is there ("torsion", "lateral
        bending", ...), by the rule of ``shimmylab critical``
        (:func:`shimmylab.linear.stability.crossing_mode`): the degree of
        freedom with the largest energy share in the shape of the eigenvalue
        ``i |Im lambda|`` on the axis (:func:`shimmylab.linear.eigen.mode_shapes`)
        of the gear at that point. A crossing the curve passes through gets the
        label ``critical`` gives it.
    l1 : ndarray or None
        First Lyapunov coefficient at each point [state-scaled: :data:`L1_UNIT`] (the
        normalisation of :func:`shimmylab.linear.hopf.lyapunov_coefficient`): < 0
        supercritical, > 0 subcritical. Only its sign and its zeros are comparable
        across models and parameters (:data:`L1_NOTE`). None when not computed
        (:func:`boundary_curves`), for a divergence curve or a linear model.
    others_unstable : ndarray of bool or None
        Per point: another eigenvalue already has a positive real part there
        (beyond ``OTHERS_UNSTABLE`` of the spectrum's size), so the curve is the
        boundary of this mode inside the unstable region, not of the gear's
        stability; its criticality then says nothing about hysteresis.
    """

    x: np.ndarray
    y: np.ndarray
    frequency: np.ndarray
    kind: str
    closed: bool
    mode: str = ""
    l1: np.ndarray | None = None
    others_unstable: np.ndarray | None = None
    modes: list[str] = field(default_factory=list)

    @property
    def subcritical(self) -> np.ndarray:
        """Boolean per point: this mode's Hopf onset is subcritical there (``l1 > 0``)."""
        if self.l1 is None:
            return np.zeros(len(self.x), bool)
        return np.asarray(self.l1) > 0

    @property
    def hysteresis(self) -> np.ndarray:
        """Boolean per point: subcritical on the gear's stability boundary (every other
        mode stable there): shimmy a disturbance can start on the stable side."""
        inside = (np.zeros(len(self.x), bool) if self.others_unstable is None
                  else np.asarray(self.others_unstable, bool))
        return self.subcritical & ~inside

    @property
    def point_modes(self) -> list[str]:
        """Per point, what the crossing mode is: :attr:`modes`, or :attr:`mode` at every
        point of a curve made without them."""
        return list(self.modes) if len(self.modes) == len(self.x) else [self.mode] * len(self.x)

    @property
    def criticality(self) -> list[str]:
        """Per point: "supercritical", "subcritical" or "" (l1 unknown)."""
        if self.l1 is None:
            return [""] * len(self.x)
        return ["subcritical" if v > 0 else "supercritical" if v < 0 else ""
                for v in np.asarray(self.l1)]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (arrays as lists)."""
        return {"x": self.x.tolist(), "y": self.y.tolist(),
                "frequency_hz": self.frequency.tolist(), "kind": self.kind,
                "closed": bool(self.closed), "mode": self.mode, "modes": list(self.modes),
                "l1": None if self.l1 is None else self.l1.tolist(),
                "others_unstable": None if self.others_unstable is None
                else np.asarray(self.others_unstable, bool).tolist()}


@dataclass(frozen=True)
class CodimTwoPoint:
    """A codimension-two point on the Hopf curves.

    Attributes
    ----------
    kind : {"HH", "GH", "ZH"}
        Hopf-Hopf (two pairs on the imaginary axis), generalised Hopf (Bautin:
        ``l1 = 0``), zero-Hopf (a zero eigenvalue besides the pair).
    x, y : float
        Where, in the units of the two axes.
    frequency_hz : tuple of float
        ``Im(lambda)/(2 pi)`` [Hz] of the pair(s) on the axis (two for HH).
    curves : tuple of int
        Indices of the curves (in :attr:`HopfCurves.curves`) it lies on, one per pair on
        the axis: for HH the curve of each of its two pairs, ``(i, j)``, and ``(i, i)``
        where one curve crosses itself (its two stretches through the point follow the
        two pairs). An HH point with one index is one whose second pair's curve could not
        be traced (the tracer then traces it from the point); :attr:`HopfCurves.missing`
        and a :class:`BoundaryWarning` say so.
    residual : float
        Largest ``|Re lambda|`` [1/s] of the eigenvalues on the axis there: how
        exactly it is solved (at GH, ``l1`` itself is the other residual).
    l1 : float
        First Lyapunov coefficient of the (first) pair there [state-scaled:
        :data:`L1_UNIT`; only its sign is comparable] (NaN for a linear model).
    """

    kind: str
    x: float
    y: float
    frequency_hz: tuple[float, ...]
    curves: tuple[int, ...]
    residual: float
    l1: float = float("nan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"kind": self.kind, "x": self.x, "y": self.y,
                "frequency_hz": list(self.frequency_hz), "curves": list(self.curves),
                "residual": self.residual, "l1": self.l1}


@dataclass
class HopfCurves(Result):
    """Hopf (and divergence) curves in a plane with their codimension-two points.

    :meth:`plot` draws them (:func:`shimmylab.plots.studies.hopf_curves_figure`,
    the gear named in the title from ``source``, ``model`` and ``options``).

    Attributes
    ----------
    curves : list of BoundaryCurve
        Every curve, each with ``l1`` along it for Hopf curves of nonlinear models.
    points : list of CodimTwoPoint
        HH, GH and ZH points, each once (an HH point lies on two curves).
    xname, yname : str
        The axes (``V`` or parameter names).
    xunit, yunit : str
        Their SI units (``m/s`` for V).
    speed : float or None
        The fixed speed [m/s] when neither axis is V.
    unresolved_lines : list of float
        Values of the parameter whose seed line the exact engine could not
        resolve in double precision (conditioning): no curve starts there, so
        a curve may be missing; empty when every line was resolved.
    source, model : str
        The gear the curves are of: its source (preset name or file) and model.
    options : dict of str
        Its model options.
    missed_crossings : list of ((float, float), (float, float))
        With a map: the pairs of neighbouring resolved cells (``(x, y)`` of each, in the
        axes' units) whose growth rate changes sign with no traced curve crossing between
        them, even after a curve was traced from the zero there; empty when every sign
        change of the map is explained (the normal case).
    missing : list of str
        One line for each way a curve may be missing (the ``missed_crossings``; an HH
        point whose second curve could not be traced), each also a
        :class:`BoundaryWarning`; empty normally.
    """

    curves: list[BoundaryCurve]
    points: list[CodimTwoPoint]
    xname: str
    yname: str
    xunit: str = ""
    yunit: str = ""
    speed: float | None = None
    unresolved_lines: list[float] = field(default_factory=list)
    source: str = ""
    model: str = ""
    options: dict[str, str] = field(default_factory=dict)
    missed_crossings: list[tuple[tuple[float, float], tuple[float, float]]] = field(
        default_factory=list)
    missing: list[str] = field(default_factory=list)
    _figure = "shimmylab.plots.studies:hopf_curves_figure"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"model": self.model, "source": self.source, "options": dict(self.options),
                "xname": self.xname, "yname": self.yname, "xunit": self.xunit,
                "yunit": self.yunit, "speed": self.speed,
                "unresolved_lines": list(self.unresolved_lines),
                "missed_crossings": [[list(a), list(b)] for a, b in self.missed_crossings],
                "missing": list(self.missing),
                "curves": [c.to_dict() for c in self.curves],
                "points": [p.to_dict() for p in self.points]}

    def to_pandas(self) -> Any:
        """The curves' points, one row each: curve, kind, mode, x, y, frequency, l1, criticality.

        ``mode`` is the point's own (:attr:`BoundaryCurve.modes`). Columns named by the
        frame rule (docs/conventions.md): the axes as the model names them (``V``,
        ``Csh``), ``frequency_hz``, ``l1`` (no SI unit: :data:`L1_UNIT`); ``attrs["units"]``
        maps every column to its unit and ``attrs["l1"]`` is :data:`L1_NOTE`.
        """
        import pandas as pd

        rows = [(i, c.kind, mode, x, y, f, np.nan if c.l1 is None else c.l1[k], crit)
                for i, c in enumerate(self.curves)
                for k, (x, y, f, crit, mode) in enumerate(zip(c.x, c.y, c.frequency,
                                                              c.criticality, c.point_modes,
                                                              strict=True))]
        frame = pd.DataFrame(rows, columns=["curve", "kind", "mode", self.xname, self.yname,
                                            "frequency", "l1", "criticality"])
        frame.attrs["l1"] = L1_NOTE
        return unit_frame(frame, {"curve": "1", "kind": "", "mode": "", self.xname: self.xunit,
                                  self.yname: self.yunit, "frequency": "Hz", "l1": L1_UNIT,
                                  "criticality": ""}, keep=[self.xname, self.yname])

    def points_frame(self) -> Any:
        """The codimension-two points as a DataFrame, named as :meth:`to_pandas` (``kind``,
        the axes, ``frequency_hz``, ``frequency2_hz``, ``curves``, ``l1``,
        ``residual_1_s``); ``attrs["units"]`` and ``attrs["l1"]`` as there."""
        import pandas as pd

        frame = pd.DataFrame(
            [(p.kind, p.x, p.y, p.frequency_hz[0],
              p.frequency_hz[1] if len(p.frequency_hz) > 1 else np.nan,
              " ".join(map(str, p.curves)), p.l1, p.residual) for p in self.points],
            columns=["kind", self.xname, self.yname, "frequency", "frequency2", "curves", "l1",
                     "residual"])
        frame.attrs["l1"] = L1_NOTE
        return unit_frame(frame, {"kind": "", self.xname: self.xunit, self.yname: self.yunit,
                                  "frequency": "Hz", "frequency2": "Hz", "curves": "",
                                  "l1": L1_UNIT, "residual": "1/s"},
                          keep=[self.xname, self.yname])

    def subcritical_fraction(self) -> float:
        """Fraction of the Hopf curves' points where the onset is subcritical [-].

        Of the points where ``l1`` is known (finite); 0 if there are none.
        """
        known = [np.isfinite(np.asarray(c.l1, float)) for c in self.curves
                 if c.kind == "hopf" and c.l1 is not None]
        sub = [c.subcritical for c in self.curves if c.kind == "hopf" and c.l1 is not None]
        n = sum(int(k.sum()) for k in known)
        return float(sum(int((f & k).sum()) for f, k in zip(sub, known, strict=True)) / n) \
            if n else 0.0


# ----------------------------------------------------------------- the plane
def check_linear_axes(xaxis: GridAxis, yaxis: GridAxis) -> None:
    """Refuse a log (geometric) axis: the curves are traced in linear coordinates.

    Traced linearly across decades, the seed lines and steps crowd the top
    decade and a curve can be drawn where double precision cannot tell the
    sign (seen: ``K1=log:1:1e60``), so the tracers refuse rather than draw it.
    """
    for a in (xaxis, yaxis):
        if getattr(a, "log", False):
            raise InputError(f"axes {a.name}: the boundary curves are traced on linear axes; "
                             "a log axis is not supported (its map's shading shows the "
                             "boundary; give a linear range to trace it)")


def check_plane(gear: Gear, xaxis: GridAxis, yaxis: GridAxis) -> None:
    """Refuse a plane whose axes are not two distinct increasing ranges the gear accepts.

    Parameters
    ----------
    gear : Gear
    xaxis, yaxis : GridAxis
        ``V`` (speeds in ``0 .. MAX_SPEED`` m/s) or parameters (both ends valid
        for the gear, :meth:`~shimmylab.models.Gear.check_scan`).

    Raises
    ------
    InputError
        Naming the axis (``axes NAME``).
    """
    if xaxis.name == yaxis.name:
        raise InputError(f"axes: {xaxis.name} given twice; a plane needs two axes")
    for a in (xaxis, yaxis):
        where = f"axes {a.name}"
        if not (np.isfinite(a.start) and np.isfinite(a.stop) and a.start < a.stop):
            raise InputError(f"{where}: must be finite with start < stop "
                             f"(got {a.start:g}, {a.stop:g})")
        if a.name == SPEED:
            check_speed_range(a.start, a.stop, names=(where, where))
        else:
            gear.check_scan(a.name, a.start, a.stop, name=where)


class _Plane:
    """A(V; p) on the plane of two axes, in coordinates scaled to [0, 1]."""

    def __init__(self, gear: Gear, xaxis: GridAxis, yaxis: GridAxis, speed: float | None,
                 mapper: Mapper | None = None):
        self.gear, self.names, self.speed = gear, (xaxis.name, yaxis.name), speed
        self.mapper = mapper or gear.moved
        self.lo = np.array([min(xaxis.start, xaxis.stop), min(yaxis.start, yaxis.stop)])
        self.span = np.array([abs(xaxis.stop - xaxis.start), abs(yaxis.stop - yaxis.start)])
        self.base = gear.values()
        #: seed lines (values of the parameter) the exact engine could not resolve
        self.unresolved_lines: list[float] = []
        self.seed_lines = 0
        #: neighbouring map cells (real coordinates, and their growth rates [1/s]) whose
        #: growth rate changes sign with no traced curve between them (:func:`_cover_map`)
        self.missed: list[tuple[np.ndarray, np.ndarray, float, float]] = []
        #: Chebyshev interpolant of A's coefficients in the parameter of a (V, p) plane
        #: (:meth:`build_surrogate`), used while tracing when ``exact`` is False
        self.cheb: tuple[int, list[int], np.ndarray] | None = None
        self.exact = True
        #: the axes' units, x then y
        self.units = [("m/s" if a.name == SPEED else gear.model.Parameters.unit(a.name))
                      for a in (xaxis, yaxis)]

    def params(self, z: np.ndarray) -> tuple[dict[str, Any], np.ndarray]:
        """Parameter values and speeds at real points z (K, 2)."""
        speeds = np.full(len(z), self.speed if self.speed is not None else 0.0)
        coords = {}
        for k, name in enumerate(self.names):
            if name == SPEED:
                speeds = z[:, k]
            else:
                coords[name] = z[:, k]
        return ({**self.base, **self.mapper(coords)} if coords else dict(self.base)), speeds

    def build_surrogate(self) -> bool:
        """Interpolate A's coefficients in the plane's parameter (one axis V, the other p).

        Chebyshev interpolation on the p range, the degree doubled until the last
        coefficients are below ``SURROGATE_TOL`` of the largest; tracing then
        costs no model evaluation, and every traced point is polished on the
        exact A afterwards (:func:`_polish`). False (and no surrogate) where the
        coefficients are not that smooth in p or the model cannot be evaluated.
        """
        if SPEED not in self.names or self.names[0] == self.names[1]:
            return False
        k = 1 - self.names.index(SPEED)
        for count in SURROGATE_DEGREES:
            t = np.cos(np.pi * (np.arange(count) + 0.5) / count)   # Chebyshev points in [-1, 1]
            u = np.zeros((count, 2))
            u[:, k] = 0.5 * (t + 1)
            params, _speeds = self.params(self.real(u))
            try:
                poly = self.gear.model.linear_coefficients(params, self.gear.options)
            except (ValueError, ArithmeticError, np.linalg.LinAlgError):
                return False
            powers = sorted(poly.coefficients)
            values = np.stack([np.broadcast_to(poly.coefficients[p], (count, poly.n, poly.n))
                               for p in powers], axis=1).reshape(count, -1)
            if not np.all(np.isfinite(values)):
                return False
            coef = np.polynomial.chebyshev.chebfit(t, values, count - 1)
            scale = np.abs(coef).max(axis=0)
            tail = np.abs(coef[-max(3, count // 8):]).max(axis=0)
            if np.all(tail <= SURROGATE_TOL * np.maximum(scale, 1e-300)):
                self.cheb = (k, powers, coef)
                return True
        return False

    def real(self, u: np.ndarray) -> np.ndarray:
        return self.lo + np.asarray(u) * self.span

    def eigs(self, u: np.ndarray) -> np.ndarray:
        """Eigenvalues at scaled points u (K, 2) -> (K, n)."""
        return np.linalg.eigvals(self.matrices(u))

    def gear_at(self, u: np.ndarray) -> tuple[Gear, float]:
        """The gear and speed at one scaled point."""
        z = self.real(u)
        speed = self.speed if self.speed is not None else 0.0
        coords = {}
        for k, name in enumerate(self.names):
            if name == SPEED:
                speed = float(z[k])
            else:
                coords[name] = np.array([z[k]])
        moved = {k: float(np.asarray(v).ravel()[0]) for k, v in self.mapper(coords).items()} \
            if coords else {}
        return self.gear.with_values(**moved), speed

    def matrices(self, u: np.ndarray) -> np.ndarray:
        """A(V; p) at scaled points u (K, 2) -> (K, n, n)."""
        u = np.atleast_2d(u)
        z = self.real(u)
        if self.cheb is not None and not self.exact:
            k, powers, coef = self.cheb
            speeds = z[:, 1 - k]
            vals = np.polynomial.chebyshev.chebval(2 * u[:, k] - 1, coef).T
            n = int(round(np.sqrt(vals.shape[1] / len(powers))))
            blocks = vals.reshape(len(u), len(powers), n, n)
            return PolyMatrix({p: blocks[:, i] for i, p in enumerate(powers)})(speeds)
        params, speeds = self.params(z)
        poly = self.gear.model.linear_coefficients(params, self.gear.options)
        if poly.batch == 1 and len(z) > 1:
            poly = poly.take(np.zeros(len(z), int))
        return poly(speeds)

    def residuals(self, us: np.ndarray, guesses: np.ndarray, h: float = 1e-7):
        """At K scaled points: Re(lambda) of the eigenvalue nearest each guess, its gradient
        (central differences, step h), that lambda, and all eigenvalues there (K, n)."""
        us = np.atleast_2d(us)
        offsets = np.array([[0.0, 0.0], [h, 0.0], [-h, 0.0], [0.0, h], [0.0, -h]])
        eigs = self.eigs((us[:, None, :] + offsets[None]).reshape(-1, 2)).reshape(len(us), 5, -1)
        idx = np.argmin(np.abs(eigs - np.asarray(guesses)[:, None, None]), axis=2)
        lam = np.take_along_axis(eigs, idx[..., None], axis=2)[..., 0]
        grad = np.stack([lam[:, 1].real - lam[:, 2].real,
                         lam[:, 3].real - lam[:, 4].real], axis=1) / (2 * h)
        return lam[:, 0].real, grad, lam[:, 0], eigs[:, 0]

    def residual(self, u: np.ndarray, guess: complex, h: float = 1e-7):
        """Re(lambda) of the eigenvalue nearest ``guess`` at u, its gradient, lambda."""
        g, grad, lam, _eigs = self.residuals(np.asarray(u)[None], np.array([guess]), h)
        return g[0], grad[0], lam[0]


# The boundary tracer works in the plane scaled to the unit square (each axis 0..1), so its
# lengths below are fractions of the plane's width.
#: first pseudo-arclength step: 1 % of the plane, fine enough for the first corrector to converge
TRACE_FIRST_STEP = 0.01
#: smallest step before the tracer gives up on a curve (it halves the step on each failure)
TRACE_MIN_STEP = 1e-6
#: largest step: 3 % of the plane keeps about 30 points across it, enough to draw a curve
TRACE_MAX_STEP = 0.03
#: steps per direction: bounds the work on one curve (a closed curve ends much sooner)
TRACE_MAX_STEPS = 2000
#: step growth after each accepted point (and halving after a rejected one)
TRACE_GROWTH = 1.5
#: Newton corrector: iterations, converged-update size, and residual |Re lambda| relative to
#: max(1, |lambda|) for an accepted point
TRACE_NEWTON_ITERATIONS = 10
TRACE_NEWTON_STEP = 1e-11
TRACE_NEWTON_RESIDUAL = 1e-8
#: smallest cosine between successive tangents: a sharper turn is a jump to another curve
TRACE_MIN_TURN_COSINE = 0.9
#: the followed eigenvalue stays on its branch: |Im| changes by less than this fraction of |lambda|
TRACE_BRANCH_JUMP = 0.2
#: a curve has closed when, after travelling over 4 steps, the head of one direction comes
#: within 0.5 step of the path of the other
TRACE_CLOSE_TRAVEL = 4.0
TRACE_CLOSE_DISTANCE = 0.5
#: a seed point within this distance of a traced curve lies on it (2 % of the plane)
SEED_ON_CURVE = 0.02
#: the zero of the growth rate between two map cells lies on a traced curve when one passes
#: within this distance of it (1 % of the plane: several times the polyline's chord error,
#: at most about 2e-3 for the largest step and the sharpest turn the tracer accepts) ...
EDGE_ON_CURVE = 0.01
#: ... following an eigenvalue of the same frequency there: | |Im| - |Im| | below this
#: fraction of max(1, |lambda|) (another curve near it, as at an HH point, is another mode)
EDGE_SAME_MODE = 0.01
#: bisection steps locating the zero of the growth rate between two map cells, all pairs at
#: once (2^-40 of the cell: far below EDGE_ON_CURVE)
EDGE_BISECTIONS = 40
#: at most this many curves are started from sign changes of a map that no traced curve
#: explains (each bounds the tracer's work; beyond them, the rest are reported missing)
MAX_MAP_SEEDS = 20


#: the surrogate of A in a (V, p) plane: Chebyshev degrees tried and the relative size of
#: the last coefficients taken as converged (the traced points are polished on the exact A)
SURROGATE_DEGREES = (24, 48, 96, 192)
SURROGATE_TOL = 1e-13
#: polishing a traced point on the exact A: Newton steps along the normal
POLISH_ITERATIONS = 3
#: points per line of the seed scan in a plane of two parameters (no V axis, no map)
SCAN_SAMPLES = 41
#: most seed lines (1e-4 of the plane apart, 100 to the tracer's first step): more start no
#: curve that these miss, and only cost time and memory
MAX_LINES = 10_000
#: a codimension-two point is found again (on the other curve through it, or twice on a
#: closed one) when within this distance of one already found (scaled plane)
POINT_SAME = 1e-6
#: two pairs of a codimension-two point are one when their |Im lambda| agree to this
#: fraction of max(1, |Im|) (Newton's solutions agree to about 1e-10)
POINT_SAME_PAIR = 1e-6
#: Newton's method on a codimension-two point's equations: iterations and converged update
POINT_NEWTON_ITERATIONS = 30
POINT_NEWTON_STEP = 1e-13
#: finite-difference step of l1's gradient (scaled plane)
L1_STEP = 1e-6
#: a growth rate below this fraction of the largest |growth| on a seed line or map counts as
#: zero (no sign): V = 0 of the point-contact tire is marginal, 0 +- rounding
GROWTH_DEAD_BAND = 1e-9
#: a codimension-two point's Newton iterate may leave the scaled plane [0, 1]^2 by this much
PLANE_SLACK = 1e-9


class _Lane:
    """One direction of a curve being traced."""

    def __init__(self, u0: np.ndarray, lam0: complex, eig0: np.ndarray, tangent: np.ndarray,
                 h: float):
        self.u, self.lam, self.t, self.h = u0.copy(), lam0, tangent, h
        self.pts, self.lams, self.eigs = [u0.copy()], [lam0], [eig0]
        self.travelled, self.done = 0.0, False
        self.z = self.pred = self.grad = u0
        self.guess, self.eig, self.ok, self.iterating = lam0, eig0, False, False


def _trace_pair(plane: _Plane, u0: np.ndarray, lam0: complex, *,
                h0: float = TRACE_FIRST_STEP, hmin: float = TRACE_MIN_STEP,
                hmax: float = TRACE_MAX_STEP, steps: int = TRACE_MAX_STEPS):
    """Follow Re(lambda) = 0 from u0 both ways at once (pseudo-arclength).

    Returns the points (scaled, in order along the curve), the followed
    eigenvalue and all eigenvalues at each point, and whether it closed.
    """
    g, grad, lam, eig0 = plane.residuals(u0[None], np.array([lam0]))
    t0 = np.array([-grad[0, 1], grad[0, 0]]) / np.linalg.norm(grad[0])
    lanes = [_Lane(u0, lam[0], eig0[0], s * t0, h0) for s in (1.0, -1.0)]
    closed = False
    for _ in range(steps):
        act = [ln for ln in lanes if not ln.done]
        if not act or closed:
            break
        for ln in act:
            ln.pred = ln.u + ln.h * ln.t
            ln.z, ln.guess, ln.ok, ln.iterating = ln.pred.copy(), ln.lam, False, True
        for _it in range(TRACE_NEWTON_ITERATIONS):
            it = [ln for ln in act if ln.iterating]
            if not it:
                break
            g, grad, lamv, eigv = plane.residuals(np.array([ln.z for ln in it]),
                                                  np.array([ln.guess for ln in it]))
            for k, ln in enumerate(it):
                ln.guess, ln.grad, ln.eig = lamv[k], grad[k], eigv[k]
                jac = np.array([grad[k], ln.t])
                rhs = -np.array([g[k], ln.t @ (ln.z - ln.pred)])
                try:
                    dz = np.linalg.solve(jac, rhs)
                except np.linalg.LinAlgError:
                    ln.iterating = False
                    continue
                ln.z = ln.z + dz
                if np.linalg.norm(dz) < TRACE_NEWTON_STEP:
                    ln.ok = abs(g[k]) < TRACE_NEWTON_RESIDUAL * max(1.0, abs(lamv[k]))
                    ln.iterating = False
        for ln in act:
            new_t = np.array([-ln.grad[1], ln.grad[0]]) / max(np.linalg.norm(ln.grad), 1e-300)
            new_t = new_t if new_t @ ln.t >= 0 else -new_t
            same_branch = (abs(abs(ln.guess.imag) - abs(ln.lam.imag))
                           < TRACE_BRANCH_JUMP * abs(ln.lam) + 1e-9)
            if not ln.ok or new_t @ ln.t < TRACE_MIN_TURN_COSINE or not same_branch:
                ln.h /= 2
                ln.done = ln.h < hmin
                continue
            if np.any(ln.z < 0) or np.any(ln.z > 1):
                # left the plane: end on its edge, solved there exactly like every other point
                end = _edge_point(plane, ln.u, ln.z, ln.guess)
                if end is not None:
                    ln.pts.append(end[0])
                    ln.lams.append(end[1])
                    ln.eigs.append(plane.eigs(end[0])[0])
                ln.done = True
                continue
            ln.travelled += float(np.linalg.norm(ln.z - ln.u))
            ln.u, ln.lam, ln.t = ln.z, ln.guess, new_t
            ln.pts.append(ln.u.copy())
            ln.lams.append(ln.lam)
            ln.eigs.append(ln.eig)
            other = lanes[1] if ln is lanes[0] else lanes[0]
            if ln.travelled + other.travelled > TRACE_CLOSE_TRAVEL * ln.h:
                d = np.linalg.norm(np.array(other.pts) - ln.u, axis=1)
                j = int(np.argmin(d))
                if d[j] < TRACE_CLOSE_DISTANCE * ln.h and j > 0:
                    # closed: the other direction is cut where this one met it
                    del other.pts[j + 1:], other.lams[j + 1:], other.eigs[j + 1:]
                    closed = True
                    break
            ln.h = min(ln.h * TRACE_GROWTH, hmax)
    plus, minus = lanes
    pts = minus.pts[::-1] + plus.pts[1:]
    lams = minus.lams[::-1] + plus.lams[1:]
    eigs = minus.eigs[::-1] + plus.eigs[1:]
    if closed:
        pts, lams, eigs = pts + [pts[0]], lams + [lams[0]], eigs + [eigs[0]]
    return np.array(pts), np.array(lams), np.array(eigs), closed


def _edge_point(plane: _Plane, u: np.ndarray, z: np.ndarray, guess: complex,
                *, iters: int = 20, tol: float = 1e-12):
    """Where the curve from u (inside) to z (outside) meets the edge of the plane.

    The crossed edge fixes one scaled coordinate at 0 or 1; Newton's method on
    the other solves ``Re(lambda) = 0`` there. Returns (point, lambda), or None
    if Newton does not converge on the edge (the curve then ends at its last
    exact point rather than at an interpolated one).
    """
    step = z - u
    with np.errstate(divide="ignore", invalid="ignore"):
        limits = np.where(step > 0, (1 - u) / step, np.where(step < 0, -u / step, np.inf))
    k = int(np.argmin(limits))
    e = u + min(1.0, float(limits[k])) * step
    e[k] = 1.0 if step[k] > 0 else 0.0
    free = 1 - k
    lam = guess
    for _ in range(iters):
        g, grad, lam = plane.residual(e, lam)
        if grad[free] == 0 or not np.isfinite(grad[free]):
            return None
        de = -g / grad[free]
        e[free] += de
        if abs(de) < tol:
            g, _grad, lam = plane.residual(e, lam)
            ok = abs(g) < TRACE_NEWTON_RESIDUAL * max(1.0, abs(lam)) and 0.0 <= e[free] <= 1.0
            return (e.copy(), lam) if ok else None
    return None


def _exact_seeds(plane: _Plane, xaxis: GridAxis, yaxis: GridAxis, lines: int):
    """Start points: the exact crossings along V on ``lines`` parameter lines."""
    names = plane.names
    if SPEED not in names:
        return
    k = names.index(SPEED)
    other, v = (yaxis, xaxis) if k == 0 else (xaxis, yaxis)
    values = np.linspace(other.start, other.stop, lines)
    poly = plane.gear.model.linear_coefficients(
        {**plane.base, **plane.mapper({other.name: values})}, plane.gear.options)
    # a line the engine cannot resolve seeds nothing (its crossings are NaN; the map
    # flags those points unresolved)
    batch = critical_speeds_batch(poly, vmin=max(min(v.start, v.stop), 0.0),
                                  vmax=max(v.start, v.stop), on_unresolved="flag")
    plane.unresolved_lines = [float(x) for x in values[~batch.resolved]]
    plane.seed_lines = lines
    for i, p in enumerate(values):
        speeds = batch.speed[i][np.isfinite(batch.speed[i])]
        for s, tol in zip(speeds, _seed_tolerances((speeds - plane.lo[k]) / plane.span[k]),
                          strict=True):
            z = np.array([s, p]) if k == 0 else np.array([p, s])
            u = (z - plane.lo) / plane.span
            yield u, None, tol


def _seed_tolerances(t: np.ndarray) -> np.ndarray:
    """How near a traced curve each seed at t (scaled, along one line) must be to lie on it:
    SEED_ON_CURVE, or less than half the way to the next crossing on its line (two crossings
    of one line are two points of the boundary: a curve through one is not through both)."""
    gaps = np.abs(np.subtract.outer(t, t)) + np.diag(np.full(len(t), np.inf))
    return np.minimum(SEED_ON_CURVE, 0.5 * gaps.min(axis=1, initial=np.inf))


def _signs(growth: np.ndarray) -> np.ndarray:
    """Signs of growth rates, 0 within the dead band (:data:`GROWTH_DEAD_BAND` of the largest)."""
    scale = np.nanmax(np.abs(growth)) if growth.size else 1.0
    return np.sign(np.where(np.abs(growth) < GROWTH_DEAD_BAND * scale, 0.0, growth))


def _scan_seeds(plane: _Plane, lines: int, samples: int = SCAN_SAMPLES):
    """Start points in a plane of two parameters (no exact V-crossings there): along
    ``lines`` lines of the first axis, the sign changes of the largest real part on
    ``samples`` points, solved by Brent's method (one batch of eigenvalue problems)."""
    xs, ys = np.linspace(0.0, 1.0, lines), np.linspace(0.0, 1.0, samples)
    u = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    sign = _signs(plane.eigs(u).real.max(axis=1).reshape(lines, samples))
    for i in range(lines):
        found = []
        for j in np.flatnonzero(np.abs(np.diff(sign[i])) == 2):
            u0 = _on_edge(plane, np.array([xs[i], ys[j]]), np.array([xs[i], ys[j + 1]]))
            if u0 is not None:
                found.append(u0)
        for u0, tol in zip(found, _seed_tolerances(np.array([u[1] for u in found])),
                           strict=True):
            eigs = plane.eigs(u0)[0]
            yield u0, eigs[np.argmax(eigs.real)], tol


def _map_edges(plane: _Plane, grid: xr.Dataset):
    """Pairs of neighbouring resolved map cells whose growth rate changes sign (a marginal
    or unresolved cell has no sign): (a, b) scaled, (K, 2) each, and their growth rates."""
    names = plane.names
    growth = grid.growth_rate.transpose(*names).values
    sign = _signs(growth)
    xs = (grid[names[0]].values - plane.lo[0]) / plane.span[0]
    ys = (grid[names[1]].values - plane.lo[1]) / plane.span[1]
    a, b, ga, gb = [], [], [], []
    for axis in (0, 1):
        for i, j in np.argwhere(np.abs(np.diff(sign, axis=axis)) == 2):
            k, m = (i + 1, j) if axis == 0 else (i, j + 1)
            a.append((xs[i], ys[j]))
            b.append((xs[k], ys[m]))
            ga.append(growth[i, j])
            gb.append(growth[k, m])
    return (np.array(a, float).reshape(-1, 2), np.array(b, float).reshape(-1, 2),
            np.array(ga, float), np.array(gb, float))


def _edge_zeros(plane: _Plane, a: np.ndarray, b: np.ndarray, sa: np.ndarray):
    """The zero of the largest real part on each segment a-b (K, 2 scaled; ``sa`` its sign
    at a): bisection, all segments at once. Returns the points and the eigenvalue of the
    largest real part there (the one on the axis)."""
    lo, hi = a.copy(), b.copy()
    with np.errstate(all="ignore"):  # a matrix that cannot be solved: NaN, no sign
        for _ in range(EDGE_BISECTIONS):
            mid = 0.5 * (lo + hi)
            same = np.sign(_eigvals(plane.matrices(mid)).real.max(axis=1)) == sa
            lo = np.where(same[:, None], mid, lo)
            hi = np.where(same[:, None], hi, mid)
        u = 0.5 * (lo + hi)
        eigs = _eigvals(plane.matrices(u))
        lam = eigs[np.arange(len(u)), np.argmax(np.nan_to_num(eigs.real, nan=-np.inf), axis=1)]
    return u, lam


def _cut(pts: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Which segments a-b (K, 2) each polyline segment of ``pts`` cuts or touches: (K, M)."""
    p, q = pts[:-1][None], pts[1:][None]
    a, b = a[:, None], b[:, None]

    def orient(u, v, w):
        return ((v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1])
                - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0]))

    return (orient(a, b, p) * orient(a, b, q) <= 0) & (orient(p, q, a) * orient(p, q, b) <= 0)


def _on_curve(raw: _Raw, u: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Which points u (K, 2) lie on the traced curve: within :data:`EDGE_ON_CURVE` of its
    polyline where it follows an eigenvalue of their ``lam``'s frequency
    (:data:`EDGE_SAME_MODE`)."""
    if len(raw.pts) < 2:
        return np.zeros(len(u), bool)
    a, ab = raw.pts[:-1][None], (raw.pts[1:] - raw.pts[:-1])[None]
    t = np.clip(((u[:, None] - a) * ab).sum(axis=2)
                / np.maximum((ab * ab).sum(axis=2), 1e-300), 0.0, 1.0)
    dist = np.linalg.norm(a + t[..., None] * ab - u[:, None], axis=2)
    im = np.abs(raw.lams.imag)
    freq = im[:-1][None] + t * (im[1:] - im[:-1])[None]
    same = (np.abs(freq - np.abs(lam.imag)[:, None])
            < EDGE_SAME_MODE * np.maximum(1.0, np.abs(lam))[:, None])
    return np.any((dist < EDGE_ON_CURVE) & same, axis=1)


def _boundary_points(raw: _Raw) -> np.ndarray:
    """Per point of a traced curve: every other eigenvalue is stable there (the curve is
    the gear's stability boundary, not a mode's inside the unstable region)."""
    return ~_others_unstable(raw)


def _cover_map(plane: _Plane, grid: xr.Dataset, raws: list[_Raw], follow) -> None:
    """Every sign change of the map's growth rate between neighbouring cells has a traced
    curve crossing between the two cells; where none does, one is traced from the zero
    there, and where that fails too the pair is recorded (``plane.missed``).

    A pair is explained by a curve segment that cuts the segment between the cells where
    the curve is the gear's stability boundary (every other mode stable), else by a curve
    through the zero of the largest real part between them (bisection) that follows a mode
    of that frequency (:func:`_on_curve`).
    """
    a, b, ga, gb = _map_edges(plane, grid)
    if not len(a):
        return
    ok = np.zeros(len(a), bool)
    for r in raws:
        if len(r.pts) >= 2:
            edge = _boundary_points(r)
            ok |= np.any(_cut(r.pts, a, b) & (edge[:-1] | edge[1:])[None], axis=1)
    rest = np.flatnonzero(~ok)
    if not len(rest):
        return
    u, lam = _edge_zeros(plane, a[rest], b[rest], np.sign(ga[rest]))
    for r in raws:
        ok[rest] |= _on_curve(r, u, lam)
    seeds = 0
    for n, k in enumerate(rest):
        if ok[k]:
            continue
        if any(_on_curve(r, u[n:n + 1], lam[n:n + 1])[0] for r in raws):
            ok[k] = True
            continue
        if seeds >= MAX_MAP_SEEDS:
            continue
        seeds += 1
        u0 = _on_edge(plane, a[k], b[k])
        if u0 is None:
            u0 = u[n]
        eigs = plane.eigs(u0)[0]
        count = len(raws)
        follow(u0, eigs[np.argmax(eigs.real)], 0.0)
        ok[k] = len(raws) > count and bool(_on_curve(raws[-1], u[n:n + 1], lam[n:n + 1])[0])
    plane.missed = [(plane.real(a[k]), plane.real(b[k]), float(ga[k]), float(gb[k]))
                    for k in np.flatnonzero(~ok)]


def _on_edge(plane: _Plane, a: np.ndarray, b: np.ndarray):
    """The point between a and b where the largest real part is zero (Brent)."""
    from scipy.optimize import brentq

    def f(t: float) -> float:
        return float(plane.eigs(a + t * (b - a))[0].real.max())

    try:
        t = brentq(f, 0.0, 1.0, xtol=1e-12)
    except ValueError:
        return None
    return a + t * (b - a)


def _near(curve: np.ndarray, u: np.ndarray, tol: float) -> bool:
    if len(curve) < 2:
        return bool(np.linalg.norm(curve - u, axis=1).min() < tol)
    a, b = curve[:-1], curve[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", u - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab),
                                                              1e-300), 0, 1)
    return bool(np.linalg.norm(a + t[:, None] * ab - u, axis=1).min() < tol)


@dataclass
class _Raw:
    """A traced curve in the scaled plane, with every eigenvalue along it."""

    pts: np.ndarray
    lams: np.ndarray
    eigs: np.ndarray
    closed: bool

    @property
    def hopf(self) -> bool:
        return bool(np.median(np.abs(self.lams.imag)) > 1e-9 * (1 + np.median(np.abs(self.lams))))


def _trace_all(plane: _Plane, xaxis: GridAxis, yaxis: GridAxis, grid: xr.Dataset | None,
               lines: int) -> list[_Raw]:
    """Every curve: from the exact seeds (or the scan's, in a plane of two parameters), then
    from the sign changes of the map that no curve crosses between their cells."""
    raws: list[_Raw] = []
    plane.exact = not (plane.cheb is not None or plane.build_surrogate())

    def follow(u0: np.ndarray, lam0: complex | None, tol: float = SEED_ON_CURVE) -> None:
        if any(_near(r.pts, u0, tol) for r in raws):
            return
        if lam0 is None:
            eigs = plane.eigs(u0)[0]
            lam0 = eigs[np.argmin(np.abs(eigs.real))]
        pts, lams, eigs, closed = _trace_pair(plane, u0, lam0)
        if len(pts) >= 2:
            raws.append(_Raw(pts, lams, eigs, closed))

    for u0, lam0, tol in _exact_seeds(plane, xaxis, yaxis, lines):
        follow(u0, lam0, tol)
    if SPEED not in plane.names:  # with a map or not: the lines do not depend on its count
        for u0, lam0, tol in _scan_seeds(plane, lines):
            follow(u0, lam0, tol)
    if grid is not None:
        _cover_map(plane, grid, raws, follow)
    if not plane.exact:
        plane.exact = True
        raws = [piece for r in raws for piece in _polish(plane, r)]
    return raws


def _polish(plane: _Plane, raw: _Raw) -> list[_Raw]:
    """The traced points moved onto the exact curve (Newton steps along the normal, all
    points in one batch; a point on the plane's edge moves along the edge).

    Every point must end as a traced one does: on the exact boundary, inside the plane.
    Where some do not, the plane is refused (so wide that the difference step of the scaled
    plane spans its features), unless seed lines were unresolved (the warning says a curve
    may be missing there): then the runs of good points are kept as curves.
    """
    u, lams = raw.pts.copy(), raw.lams.copy()
    on_edge = (u <= 0) | (u >= 1)
    eigs = raw.eigs
    for _ in range(POLISH_ITERATIONS):
        g, grad, lams, eigs = plane.residuals(u, lams)
        grad = np.where(on_edge, 0.0, grad)  # an edge coordinate stays on its edge
        norm2 = np.maximum(np.einsum("ij,ij->i", grad, grad), 1e-300)
        u = u - (g / norm2)[:, None] * grad
    g, grad, lams, eigs = plane.residuals(u, lams)
    good = ((np.abs(g) < TRACE_NEWTON_RESIDUAL * np.maximum(1.0, np.abs(lams)))
            & np.all((u >= -1e-12) & (u <= 1 + 1e-12), axis=1))
    if good.all():
        return [_Raw(u, lams, eigs, raw.closed)]
    if not plane.unresolved_lines:
        k = plane.names.index(SPEED)
        raise InputError(f"axes {SPEED}: the curves in this plane ({plane.lo[k]:g} to "
                         f"{plane.lo[k] + plane.span[k]:g} m/s) cannot be traced: a point "
                         "does not stay on the exact boundary; narrow the range")
    runs = np.split(np.arange(len(u)), np.flatnonzero(np.diff(good)) + 1)
    return [_Raw(u[r], lams[r], eigs[r], False) for r in runs if good[r[0]] and len(r) >= 2]


#: another eigenvalue counts as unstable at a curve point when its real part exceeds this
#: fraction of max(1, the largest |eigenvalue|) there
OTHERS_UNSTABLE = 1e-9


def _others_unstable(raw: _Raw) -> np.ndarray:
    """Per point of a traced curve: another eigenvalue is unstable there (OTHERS_UNSTABLE)."""
    hopf = raw.hopf
    return np.array([bool(np.any(_others(row, lam, hopf).real > OTHERS_UNSTABLE
                                 * max(1.0, float(np.abs(row).max()))))
                     for row, lam in zip(raw.eigs, raw.lams, strict=True)], bool)


def _make_curve(plane: _Plane, raw: _Raw, l1: np.ndarray | None = None) -> BoundaryCurve:
    z = plane.real(raw.pts)
    hopf = raw.hopf
    others = _others_unstable(raw)
    frequency = np.abs(raw.lams.imag) / (2 * np.pi)
    modes = _point_modes(plane, raw.pts, frequency)
    return BoundaryCurve(x=z[:, 0], y=z[:, 1], frequency=frequency,
                         kind="hopf" if hopf else "divergence", closed=raw.closed,
                         mode=curve_mode(modes), l1=l1, others_unstable=others, modes=modes)


def _point_modes(plane: _Plane, us: np.ndarray, frequency: np.ndarray) -> list[str]:
    """What the crossing mode is at each scaled point: the rule of
    :func:`shimmylab.linear.stability.crossing_mode` (the shape of ``2 pi i f`` in A(V) of
    the gear there, its dominant energy share), A at every point in one batch."""
    a = plane.matrices(us)
    return [mode_shapes(plane.gear_at(u)[0], a[k], np.array([2j * np.pi * f])).labels[0]
            for k, (u, f) in enumerate(zip(us, frequency, strict=True))]


def curve_mode(modes: list[str]) -> str:
    """A curve's :attr:`BoundaryCurve.mode`: its points' labels, each once, in order, joined
    by ``" / "``.

    Parameters
    ----------
    modes : list of str
        The labels of the curve's points, in order along it.

    Returns
    -------
    str
    """
    return " / ".join(dict.fromkeys(m for m in modes if m))


def boundary_curves(gear: Gear, xaxis: GridAxis, yaxis: GridAxis, *,
                    speed: float | None = None, grid: xr.Dataset | None = None,
                    lines: int = 25, mapper: Mapper | None = None) -> list[BoundaryCurve]:
    """Stability-boundary curves in the plane of two axes, by continuation.

    Parameters
    ----------
    gear : Gear
    xaxis, yaxis : GridAxis
        The plane: ``V`` and/or parameters; their ranges bound the curves.
    speed : float, optional
        Fixed speed [m/s] if neither axis is ``V``.
    grid : xarray.Dataset, optional
        A :func:`~shimmylab.studies.maps.stability_map` over the same plane: every
        sign change of its growth rate between neighbouring cells gets a curve
        crossing between them (traced from the zero there where no seed found it);
        one that cannot be traced is named in a :class:`BoundaryWarning`.
    lines : int
        Parameter lines along which the exact V-crossings seed the
        continuation (when one axis is V).
    mapper : callable, optional
        As for :func:`~shimmylab.studies.maps.stability_map`.

    Returns
    -------
    list of BoundaryCurve
        See :func:`hopf_curves` for the first Lyapunov coefficient along them
        and their codimension-two points.
    """
    check_linear_axes(xaxis, yaxis)
    plane = _Plane(gear, xaxis, yaxis, speed, mapper)
    curves = [_make_curve(plane, r) for r in _trace_all(plane, xaxis, yaxis, grid, lines)]
    units = plane.units
    for line in _missed_lines(plane, units):
        warnings.warn(line, BoundaryWarning, stacklevel=2)
    return curves


# ----------------------------------------------------------------- codimension two
def _l1_batch(plane: _Plane, us: np.ndarray, lams: np.ndarray) -> tuple[np.ndarray, bool]:
    """l1 of the pair nearest each ``lams[k]`` at the scaled points ``us[k]``, in one batch.

    Kuznetsov's formula (eq. 3.20) exactly as
    :func:`shimmylab.linear.hopf.lyapunov_coefficient` evaluates it at one
    point (same normalisation; the tests compare the two), vectorised over the
    points with the model's compiled second and third derivatives. Returns
    (l1, linear model).
    """
    model, options = plane.gear.model, plane.gear.options
    d = model.derivatives(options)
    n, count = d.n, len(us)
    params, speeds = plane.params(plane.real(np.atleast_2d(us)))
    values = [np.broadcast_to(np.asarray(v, float), (count,)).copy()
              for v in model.quantity_values(params, options)[0]]
    eq = np.broadcast_to(model.equilibrium(params, options), (count, n))
    args = [*eq.T, np.asarray(speeds, float), *values]
    inv = np.linalg.inv(d.mass(values, (count,)).reshape(count, n, n))
    a = plane.matrices(us)   # the linearisation at the equilibrium: df/dx there
    d2 = d.d2(args, (count,)).reshape(count, n, -1)
    d3 = d.d3(args, (count,)).reshape(count, n, -1)
    b = np.zeros((count, n, n, n))
    for c, (j, k) in enumerate(d.pairs):
        b[:, :, j, k] = b[:, :, k, j] = d2[:, :, c]
    t3 = np.zeros((count, n, n, n, n))
    for c, idx in enumerate(d.triples):
        for perm in set(permutations(idx)):
            index: tuple[slice | int, ...] = (slice(None), slice(None), *perm)
            t3[index] = d3[:, :, c]
    bt = np.einsum("kir,krjl->kijl", inv, b)
    ct = np.einsum("kir,krjlm->kijlm", inv, t3)
    lam_all, vecs = np.linalg.eig(a)
    target = np.asarray(lams).real + 1j * np.abs(np.asarray(lams).imag)
    rows = np.arange(count)
    i = np.argmin(np.abs(lam_all - target[:, None]), axis=1)
    lam, q = lam_all[rows, i], vecs[rows, :, i]
    omega = np.abs(lam.imag)
    q = q / np.linalg.norm(q, axis=1)[:, None]
    lam_t, vecs_t = np.linalg.eig(np.swapaxes(a, 1, 2))
    pv = vecs_t[rows, :, np.argmin(np.abs(lam_t - np.conj(lam)[:, None]), axis=1)]
    pv = pv / np.conj(np.einsum("ki,ki->k", np.conj(pv), q))[:, None]   # <p, q> = 1

    def bf(u, w):
        return np.einsum("kijl,kj,kl->ki", bt, u, w)

    def dot(x, y):
        return np.einsum("ki,ki->k", np.conj(x), y)

    qb = np.conj(q)
    eye = np.eye(n)[None]
    r1 = np.linalg.solve(a, bf(q, qb)[..., None])[..., 0]
    r2 = np.linalg.solve(2j * omega[:, None, None] * eye - a, bf(q, q)[..., None])[..., 0]
    term = (dot(pv, np.einsum("kijlm,kj,kl,km->ki", ct, q, q, qb))
            - 2 * dot(pv, bf(q, r1)) + dot(pv, bf(qb, r2)))
    with np.errstate(divide="ignore", invalid="ignore"):
        # omega = 0 (a pair that has met the real axis, as at a Bogdanov-Takens end): NaN
        l1 = np.where(omega > 0, np.real(term) / np.where(omega > 0, 2 * omega, 1.0), np.nan)
    return l1, bool(d.linear)


def _l1_points(plane: _Plane, us: np.ndarray, lams: np.ndarray) -> tuple[np.ndarray, bool]:
    """:func:`_l1_batch`, point by point (NaN where singular) if the batch is singular."""
    try:
        return _l1_batch(plane, us, lams)
    except np.linalg.LinAlgError:
        out, linear = np.full(len(us), np.nan), False
        for k in range(len(us)):
            try:
                v, linear = _l1_batch(plane, us[k:k + 1], lams[k:k + 1])
                out[k] = v[0]
            except np.linalg.LinAlgError:
                pass
        return out, linear


def _l1_at(plane: _Plane, u: np.ndarray, lam: complex) -> tuple[float, bool]:
    """(l1, linear model) of the pair nearest ``lam`` at the scaled point u."""
    l1, linear = _l1_points(plane, np.asarray(u)[None], np.array([lam]))
    return float(l1[0]), linear


def _others(row: np.ndarray, lam: complex, hopf: bool) -> np.ndarray:
    """The eigenvalues at a point other than the followed one (and its conjugate)."""
    keep = np.ones(len(row), bool)
    keep[np.argmin(np.abs(row - lam))] = False
    if hopf:
        keep[np.argmin(np.where(keep, np.abs(row - np.conj(lam)), np.inf))] = False
    return row[keep]


def _crossing_other(a: np.ndarray, b: np.ndarray) -> complex | None:
    """Of the other eigenvalues at two neighbouring points, the one whose Re changes sign."""
    best, score = None, np.inf
    for e in a:
        if e.imag < -1e-12 * max(1.0, abs(e)):
            continue  # each pair once: its member with Im >= 0
        f = b[np.argmin(np.abs(b - e))]
        if np.sign(e.real) != np.sign(f.real) and abs(e.real) + abs(f.real) < score:
            best, score = complex(e), abs(e.real) + abs(f.real)
    return best


def _solve_two(plane: _Plane, u: np.ndarray, g1: complex, g2: complex):
    """Newton's method on Re lambda_1 = Re lambda_2 = 0 (the eigenvalues nearest g1, g2)."""
    u = u.copy()
    for _ in range(POINT_NEWTON_ITERATIONS):
        g, grad, lam, _eigs = plane.residuals(np.array([u, u]), np.array([g1, g2]))
        try:
            du = np.linalg.solve(grad, -g)
        except np.linalg.LinAlgError:
            return None
        u, g1, g2 = u + du, lam[0], lam[1]
        if not np.all(np.isfinite(u)) or np.any(np.abs(u - 0.5) > 0.5 + PLANE_SLACK):
            return None
        if np.linalg.norm(du) < POINT_NEWTON_STEP:
            g, _grad, lam, _eigs = plane.residuals(np.array([u, u]), np.array([g1, g2]))
            return u, lam, float(np.abs(g).max())
    return None


def _solve_gh(plane: _Plane, u: np.ndarray, lam: complex):
    """Newton's method on Re lambda = 0, l1 = 0 (l1's gradient by forward differences)."""
    u, du = u.copy(), np.full(2, np.inf)
    for _ in range(POINT_NEWTON_ITERATIONS):
        g, grad, lamv, _eigs = plane.residuals(u[None], np.array([lam]))
        lam = lamv[0]
        l1s = _l1_points(plane, u + L1_STEP * np.array([[0, 0], [1, 0], [0, 1]]),
                         np.full(3, lam))[0]
        l1, dl = l1s[0], (l1s[1:] - l1s[0]) / L1_STEP
        if not np.all(np.isfinite(l1s)):
            return None
        try:
            du = np.linalg.solve(np.array([grad[0], dl]), -np.array([g[0], l1]))
        except np.linalg.LinAlgError:
            return None
        u = u + du
        if not np.all(np.isfinite(u)) or np.any(np.abs(u - 0.5) > 0.5 + PLANE_SLACK):
            return None
        if np.linalg.norm(du) < POINT_NEWTON_STEP:
            break
    if np.linalg.norm(du) > 1e3 * POINT_NEWTON_STEP:
        return None
    g, _grad, lamv, _eigs = plane.residuals(u[None], np.array([lam]))
    return u, lamv[0], abs(float(g[0])), _l1_at(plane, u, lamv[0])[0]


def _on_surrogate_first(solve, plane: _Plane, u: np.ndarray, *guesses):
    """Solve on the surrogate of A (cheap), then on the exact A from there."""
    if plane.cheb is not None:
        plane.exact = False
        try:
            first = solve(plane, u, *guesses)
        finally:
            plane.exact = True
        if first is not None:
            u, guesses = first[0], tuple(np.atleast_1d(first[1]))
    return solve(plane, u, *guesses)


def _codim_two(plane: _Plane, raw: _Raw, l1: np.ndarray | None, index: int):
    """(kind, u, eigenvalues on the axis, residual, l1) of the points found on one curve."""
    found = []
    hopf = raw.hopf
    for k in range(len(raw.pts) - 1):
        if np.linalg.norm(raw.pts[k + 1] - raw.pts[k]) == 0:
            continue
        a = _others(raw.eigs[k], raw.lams[k], hopf)
        b = _others(raw.eigs[k + 1], raw.lams[k + 1], hopf)
        if np.sum(a.real > 0) != np.sum(b.real > 0):
            e = _crossing_other(a, b)
            if e is not None and hopf:
                mid = 0.5 * (raw.pts[k] + raw.pts[k + 1])
                sol = _on_surrogate_first(_solve_two, plane, mid, raw.lams[k], e)
                if sol is not None:
                    u, lam, res = sol
                    kind = "HH" if abs(lam[1].imag) > 1e-9 * max(1.0, abs(lam[1])) else "ZH"
                    l1u = _l1_at(plane, u, lam[0])[0] if l1 is not None else float("nan")
                    found.append((kind, u, lam, res, l1u))
        if l1 is not None and np.isfinite(l1[k]) and np.isfinite(l1[k + 1]) \
                and l1[k] * l1[k + 1] < 0:
            t = l1[k] / (l1[k] - l1[k + 1])
            sol = _on_surrogate_first(_solve_gh, plane,
                                      raw.pts[k] + t * (raw.pts[k + 1] - raw.pts[k]),
                                      raw.lams[k])
            if sol is not None:
                u, lam, res, l1u = sol
                found.append(("GH", u, np.array([lam]), res, l1u))
    return found


def hopf_curves(gear: Gear, xaxis: GridAxis, yaxis: GridAxis, *, speed: float | None = None,
                lines: int = 25, mapper: Mapper | None = None,
                grid: xr.Dataset | None = None, lyapunov: bool = True) -> HopfCurves:
    """Hopf curves in a plane without a map, with l1 along them and their codim-2 points.

    The curves start from the exact V-crossings on ``lines`` parameter lines
    (:func:`shimmylab.linear.stability.critical_speeds_batch`; in a plane of
    two parameters at a fixed speed, from the sign changes of the largest real
    part along ``lines`` lines of the first axis, solved by Brent's method) and
    are continued as by :func:`boundary_curves`. Along every Hopf curve the first
    Lyapunov coefficient is computed at each point (``l1 > 0``: subcritical,
    shimmy that can start below the critical speed), and between neighbouring
    points where

    * another eigenvalue crosses the axis, Newton's method on
      ``Re lambda_1 = Re lambda_2 = 0`` locates the Hopf-Hopf (``HH``: a
      second pair) or zero-Hopf (``ZH``: a real eigenvalue) point;
    * ``l1`` changes sign, Newton's method on ``Re lambda = 0, l1 = 0`` locates
      the generalised Hopf (Bautin, ``GH``) point.

    Parameters
    ----------
    gear : Gear
    xaxis, yaxis : GridAxis
        The plane (``V`` and/or parameters; the counts are not used).
    speed : float, optional
        Fixed speed [m/s] if neither axis is ``V`` (required then; refused with a
        ``V`` axis), ``0 .. MAX_SPEED``.
    lines : int
        Parameter lines whose exact crossings seed the curves (when one axis is V),
        or along which the scan seeds them; 2 to :data:`MAX_LINES`.
    mapper : callable, optional
        As for :func:`~shimmylab.studies.maps.stability_map`.
    grid : xarray.Dataset, optional
        A stability map of the same plane: every sign change of its growth rate between
        neighbouring cells is checked to have a curve crossing between them, and gets
        one traced from the zero there where none does; one that still has none is
        listed in :attr:`HopfCurves.missed_crossings` (and :attr:`HopfCurves.missing`,
        a :class:`BoundaryWarning`). Not needed: the seeds do not depend on it.
    lyapunov : bool
        Compute ``l1`` along the curves and the GH points (False: HH and ZH only).

    Returns
    -------
    HopfCurves
        An HH point found on one curve only gets the curve of its second pair traced
        from the point (:attr:`CodimTwoPoint.curves`).

    Warns
    -----
    BoundaryWarning
        One line for each entry of :attr:`HopfCurves.missing`: a curve may be missing.
    """
    _split_axes([xaxis, yaxis], speed)  # a speed given iff no V axis, finite and >= 0
    if speed is not None and speed > MAX_SPEED:
        raise InputError(f"speed: {speed:g} m/s is beyond the {MAX_SPEED:g} m/s the engine "
                         "resolves (MAX_SPEED)")
    if isinstance(lines, bool) or not isinstance(lines, (int, np.integer)) \
            or not 2 <= lines <= MAX_LINES:
        raise InputError(f"lines: must be an integer from 2 to {MAX_LINES:,} (got {lines!r})")
    check_linear_axes(xaxis, yaxis)
    if grid is None:  # a map's axes are its own (checked by stability_map)
        check_plane(gear, xaxis, yaxis)
    plane = _Plane(gear, xaxis, yaxis, speed, mapper)
    raws = _trace_all(plane, xaxis, yaxis, grid, lines)
    # alone, a plane none of whose seed lines resolves would say "no curve" wrongly
    if grid is None and plane.seed_lines and len(plane.unresolved_lines) == plane.seed_lines:
        other = next(a for a in (xaxis, yaxis) if a.name != SPEED)
        raise InputError(f"axes {other.name}: none of the {plane.seed_lines} seed lines "
                         f"({other.start:g} to {other.stop:g}) can be resolved in double "
                         "precision (conditioning); narrow the range")
    curves: list[BoundaryCurve] = []
    points: list[CodimTwoPoint] = []
    where: list[np.ndarray] = []
    pairs: list[list[tuple[float, int]]] = []   # per point: (|Im| of a pair, its curve)
    pair_lams: list[np.ndarray] = []            # per point: the eigenvalues on the axis
    tried: set[int] = set()
    units = plane.units
    i = 0
    while i < len(raws):
        raw = raws[i]
        l1 = None
        if lyapunov and raw.hopf:
            values, linear = _l1_points(plane, raw.pts, raw.lams)
            l1 = None if linear else values
        curves.append(_make_curve(plane, raw, l1))
        for kind, u, lam, res, l1u in _codim_two(plane, raw, l1, i):
            followed = float(abs(lam[0].imag))
            same = [j for j, p in enumerate(points) if p.kind == kind
                    and np.linalg.norm(where[j] - u) < POINT_SAME]
            if same:
                j = same[0]
                pairs[j] = _point_pairs(pairs[j], followed, i)
                points[j] = replace(points[j], curves=tuple(c for _f, c in pairs[j]))
                continue
            z = plane.real(u)
            freq = tuple(float(abs(x.imag) / (2 * np.pi)) for x in lam if abs(x.imag) > 0)
            points.append(CodimTwoPoint(kind, float(z[0]), float(z[1]), freq, (i,),
                                        float(res), float(l1u)))
            where.append(u)
            pairs.append([(followed, i)])
            pair_lams.append(np.asarray(lam))
        i += 1
        if i == len(raws):  # every curve done: an HH point on one curve lies on another
            for j in [j for j, p in enumerate(points) if p.kind == "HH"
                      and len(pairs[j]) == 1 and j not in tried]:
                tried.add(j)
                _second_curve(plane, raws, j, where[j], pairs, pair_lams[j])
                points[j] = replace(points[j], curves=tuple(c for _f, c in pairs[j]))
    missing = _missed_lines(plane, units)
    for j, p in enumerate(points):
        if p.kind == "HH" and len(pairs[j]) == 1:
            second = next(float(abs(x.imag) / (2 * np.pi)) for x in pair_lams[j][1:])
            missing.append(f"the HH point at {_where(plane, where[j], units)} "
                           f"({' and '.join(f'{f:.4g} Hz' for f in p.frequency_hz)}) lies on "
                           f"curve {p.curves[0]} only: the curve of its {second:.4g} Hz pair "
                           "could not be traced, so a boundary curve may be missing there")
    for line in missing:
        warnings.warn(line, BoundaryWarning, stacklevel=2)
    order = sorted(range(len(points)), key=lambda j: (points[j].kind, points[j].x))
    return HopfCurves(curves=curves, points=[points[j] for j in order], xname=xaxis.name,
                      yname=yaxis.name, xunit=units[0], yunit=units[1], speed=speed,
                      unresolved_lines=plane.unresolved_lines, source=gear.source,
                      model=gear.model.name, options=dict(gear.options),
                      missed_crossings=[((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
                                        for a, b, _ga, _gb in plane.missed],
                      missing=missing)


def _point_pairs(pairs: list[tuple[float, int]], followed: float,
                 curve: int) -> list[tuple[float, int]]:
    """The pairs of a codimension-two point, found again on ``curve`` following the pair of
    frequency ``followed`` (|Im lambda| [1/s]).

    A pair already listed (the same point found twice on a closed curve, at its seam, or on
    a curve traced twice) is not listed again; the other pair of an HH point is, with its
    curve, which is the first pair's curve again where one curve crosses itself (its two
    stretches through the point follow the two pairs): ``curves == (i, i)``.
    """
    if any(abs(f - followed) <= POINT_SAME_PAIR * max(1.0, followed) for f, _c in pairs):
        return pairs
    return [*pairs, (followed, curve)]


def _second_curve(plane: _Plane, raws: list[_Raw], j: int, u: np.ndarray,
                  pairs: list[list[tuple[float, int]]], lams: np.ndarray) -> None:
    """The curve of the second pair of an HH point found on one curve only: a traced curve
    through the point following that pair, else one traced from the point (appended to
    ``raws``); ``pairs[j]`` gets it. Nothing where it cannot be traced (said by the caller).
    """
    followed = pairs[j][0][0]
    other = next((x for x in lams if abs(abs(x.imag) - followed)
                  > POINT_SAME_PAIR * max(1.0, followed)), None)
    if other is None:
        return
    other = complex(other.real, abs(other.imag))
    hit = [k for k, r in enumerate(raws) if _on_curve(r, u[None], np.array([other]))[0]]
    if not hit:
        pts, lams_, eigs, closed = _trace_pair(plane, u, other)
        if len(pts) < 2:
            return
        raws.append(_Raw(pts, lams_, eigs, closed))
        hit = [len(raws) - 1]
    pairs[j] = _point_pairs(pairs[j], float(abs(other.imag)), hit[0])


def _where(plane: _Plane, u: np.ndarray, units: list[str]) -> str:
    """A scaled point as text: ``Csh = 100 N m s/rad, Lg = 0.65 m``."""
    z = plane.real(u)
    return ", ".join(f"{n} = {v:.6g} {unit}".rstrip()
                     for n, v, unit in zip(plane.names, z, units, strict=True))


#: pairs of neighbouring map cells a warning names (the rest are counted)
MISSED_SHOWN = 3


def _missed_lines(plane: _Plane, units: list[str]) -> list[str]:
    """One line naming the map cells between which no traced curve crosses (or none)."""
    if not plane.missed:
        return []
    shown = "; ".join(
        f"{_where(plane, (a - plane.lo) / plane.span, units)} ({ga:+.4g} 1/s) and "
        f"{_where(plane, (b - plane.lo) / plane.span, units)} ({gb:+.4g} 1/s)"
        for a, b, ga, gb in plane.missed[:MISSED_SHOWN])
    more = len(plane.missed) - MISSED_SHOWN
    return [f"the map's growth rate changes sign between {len(plane.missed)} pair(s) of "
            "neighbouring cells with no traced curve crossing between them, so a boundary "
            f"curve may be missing there: {shown}" + (f"; and {more} more" if more > 0 else "")]
