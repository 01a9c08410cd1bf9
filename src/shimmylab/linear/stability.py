"""Linear stability: eigenvalues, and every stability-boundary crossing, exactly.

The engine works on the linearisation ``A(V) = sum_k V**k A_k`` of any model
(:class:`shimmylab.models.PolyMatrix`), for a whole batch of parameter sets at
once. An eigenvalue crosses the imaginary axis at speed V only if

* ``det A(V) = 0`` (a real eigenvalue through zero: static divergence), or
* ``det(2 A(V) (.) I) = 0`` (two eigenvalues summing to zero; a complex pair
  on the imaginary axis is one such case: a Hopf crossing, shimmy onset).

``2A (.) I`` is the bialternate product, whose eigenvalues are
``lambda_i + lambda_j`` (i < j). Both conditions are polynomial eigenvalue
problems in V, solved exactly (no speed grid) by a shifted companion
linearisation and batched eigenvalue solves. Candidates are then checked
(a real pair ``+-mu`` also sums to zero and is rejected), refined by Newton's
method on the crossing eigenvalue, and classified by the sign of
``d Re(lambda)/dV`` from left and right eigenvectors.

An independent route, ``method="hurwitz"``, finds the same speeds as the real
roots of the Hurwitz determinant ``H_{n-1}(V)`` and of ``a_n(V)``, built from
the model's symbolic characteristic polynomial (Orlando's formula: ``H_{n-1}``
is proportional to ``prod_{i<j} (lambda_i + lambda_j)``). The fastest route for a
batch, ``method="routh"`` (:mod:`shimmylab.linear.routh`, :func:`model_crossings`),
works on the same polynomials elementwise over the batch, checks every answer
against eigenvalues of A(V) and hands what it cannot decide to the bialternate route.

Conventions: speeds in m/s, eigenvalues in 1/s, frequencies in Hz
(``Im(lambda) / 2 pi``), damping ratio ``-Re(lambda)/|lambda|``. Crossings
are reported in the half-open range ``(vmin, vmax]``; ``stable_at_vmin`` is
the stability just above ``vmin``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal, cast, get_args

import numpy as np

from shimmylab.errors import InputError, check_number
from shimmylab.linear.eigen import (
    ModeShapes,
    eigen_derivative,
    equilibrium,
    linearisation,
    mode_shapes,
    modes,
)
from shimmylab.linear.hopf import criticality
from shimmylab.linear.routh import (
    charpoly_at,
    clear_count,
    routh_crossings,
    trim_degree,
    unstable_count,
)
from shimmylab.models import Gear, Model, PolyMatrix, load_source
from shimmylab.results import Result, unit_frame

__all__ = [
    "Crossing",
    "CriticalSpeedResult",
    "CriticalBatch",
    "EigenResult",
    "bialternate",
    "critical_speeds",
    "critical_speeds_batch",
    "model_crossings",
    "eigenvalues",
    "check_speed_range",
    "speed_range",
    "balance",
    "linearise",
    "check_precision",
    "UnresolvedError",
    "MAX_SPEED",
    "MAX_ENTRY",
    "GENERAL_BUDGET",
    "PANEL_RATIO",
    "SPEED_RTOL",
    "AXIS_RTOL",
]

Method = Literal["bialternate", "hurwitz", "general", "routh"]

#: candidate roots of the pencil are kept when the eigenvalue at that speed has
#: ``|Re(lambda)| / |lambda|`` below this: loose, since a pencil root is only as accurate
#: as the companion's conditioning; a genuine crossing is then refined, not judged here
_CANDIDATE_TOL = 1e-4
#: after the Newton refinement a crossing must sit on the imaginary axis to this relative
#: accuracy (``|Re(lambda)| / |lambda|``), a few hundred eps of a well-conditioned solve
_ACCEPT_TOL = 1e-8
#: and the last Newton step must have moved it by at most this fraction of its speed (a
#: tenth of SPEED_RTOL): a residual on the axis alone is no speed accuracy at a low speed
_NEWTON_RTOL = 1e-6
#: shifts ``s`` of the pencil's companion linearisation, as fractions of the panel
#: ``vmin + frac * (vmax - vmin)``: irrational fractions, so that no gear's special speeds
#: (0, a round number, the middle) make ``Q(s)`` singular; the next is tried for the
#: configurations whose ``Q(s)`` is badly conditioned, and the last is always used
_PENCIL_SHIFTS = (0.5 + 0.5 / math.pi, 0.5 - 0.5 / math.e, 0.5 / math.sqrt(2.0))
#: largest 1-norm condition number of ``Q(s)`` accepted for a shift (the companion is
#: built from ``Q(s)^-1 Q_j``; the roots are refined afterwards, so a few digits suffice;
#: the 1-norm one comes from an LU factorisation, the 2-norm one from an SVD that cost
#: more than the solve itself, and they agree within a factor of the size)
_PENCIL_MAX_COND = 1e10
#: two crossings are one (a root found twice, by two panels or two routes) when their
#: speeds agree to this fraction of max(1 m/s, the speed), their frequencies to
#: ``_DEDUPE_FREQ_RTOL * (1 + |frequency|)``, and they are of the same kind
_DEDUPE_SPEED_RTOL = 1e-7
_DEDUPE_FREQ_RTOL = 1e-6

#: speed [m/s] at which the exact routes start a new panel of the speed axis, and the
#: ratio of consecutive panel edges (1e4, 1e8, 1e12, ... m/s): every pencil, Hurwitz
#: and bracketing solve works on a range at most this wide, so root accuracy is
#: relative to the speed itself, not to ``vmax`` (a range up to 1e4 m/s is one panel)
PANEL_RATIO = 1e4
#: a reported crossing speed must be resolvable in double precision to this relative
#: accuracy (``eps * ||A|| * cond(lambda) / |dRe/dV|``), or the engine refuses
SPEED_RTOL = 1e-5
#: post-check: ``|Re(lambda)|`` of the crossing eigenvalue, computed directly at the
#: reported speed, relative to ``||A(V)||`` (balanced, 1-norm)
AXIS_RTOL = 1e-9
#: unstable-mode counts are checked just above vmin at these fractions of the way
#: to the first crossing (and half way, and between crossings, and at vmax)
_LOW_PROBES = (1e-6, 1e-3)
#: the sign of Re(lambda) counts only where ``|Re(lambda)| > _SIGN_GUARD * eps * ||A||``
_SIGN_GUARD = 1e3
#: largest |entry| of ``A_k V**k`` the engine accepts (products such as the bialternate
#: and the pencil solves must stay far from overflow)
MAX_ENTRY = 1e150
#: highest speed [m/s] a range may reach (``V**k`` of the linearisation stays far from
#: overflow; the panels keep every crossing resolved relative to its own speed)
MAX_SPEED = 1e15


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class Crossing:
    """One crossing of the imaginary axis by an eigenvalue (pair).

    Attributes
    ----------
    speed_m_s : float
        Speed of the crossing [m/s].
    frequency_hz : float
        ``Im(lambda)/(2 pi)`` of the crossing eigenvalue [Hz]; 0 for divergence.
    direction : {"destabilizing", "stabilizing"}
        Whether the eigenvalue moves into (``d Re/dV > 0``) or out of the right
        half plane as speed increases.
    kind : {"hopf", "divergence"}
        A complex pair (oscillatory shimmy) or a real eigenvalue through zero.
    slope_1_m : float
        ``d Re(lambda)/dV`` at the crossing [1/m].
    unstable_after : int
        Number of eigenvalues with positive real part just above the crossing.
    criticality : {"supercritical", "subcritical"} or None
        Of a Hopf crossing, from the sign of the first Lyapunov coefficient
        (:mod:`shimmylab.nonlinear`); None for divergence crossings, for
        models without nonlinear terms, and from the batch engine.
    lyapunov_coefficient : float or None
        The first Lyapunov coefficient l1 (normalisation <q, q> = 1 over the
        states in their SI units): state-scaled, so only its sign (< 0
        supercritical) and zeros compare across models and parameters.
    mode : str or None
        What the crossing mode is ("torsion", "lateral bending", "tire", ...):
        the dominant degree of freedom of its shape at the crossing
        (:func:`shimmylab.linear.eigen.mode_shapes`); None from the batch engine.
    """

    speed_m_s: float
    frequency_hz: float
    direction: str
    kind: str
    slope_1_m: float
    unstable_after: int
    criticality: str | None = None
    lyapunov_coefficient: float | None = None
    mode: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields."""
        return asdict(self)


@dataclass(frozen=True)
class CriticalSpeedResult(Result):
    """All stability-boundary crossings of one gear in a speed range.

    Attributes
    ----------
    model : str
        Model name.
    source : str
        Preset name or file the gear came from.
    options : dict
        Model options used (for example the tire law).
    speed_range_m_s : tuple of float
        ``(vmin, vmax)`` [m/s].
    stable_at_vmin : bool
        All eigenvalues in the left half plane just above vmin.
    crossings : list of Crossing
        Ordered by speed.
    critical_speed_m_s, critical_frequency_hz : float or None
        The lowest destabilizing crossing, or None if there is none.
    method : str
        Which route found the crossings.
    equilibrium : dict
        State name -> equilibrium value (SI) about which the model is linearised.
    note : str
        Set when the requested route failed its post-checks and the general
        route (direct eigenvalues) answered instead ("" otherwise).
    """

    model: str
    source: str
    options: dict[str, str]
    speed_range_m_s: tuple[float, float]
    stable_at_vmin: bool
    crossings: list[Crossing]
    critical_speed_m_s: float | None
    critical_frequency_hz: float | None
    method: str = "bialternate"
    equilibrium: dict[str, float] = field(default_factory=dict)
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the ``shimmylab critical --json`` object)."""
        d = asdict(self)
        d["speed_range_m_s"] = list(self.speed_range_m_s)
        return d

    #: units of the :meth:`to_pandas` columns ("" for text); the names carry them too
    _UNITS = {"speed_m_s": "m/s", "frequency_hz": "Hz", "direction": "", "kind": "",
              "slope_1_m": "1/m", "unstable_after": "1", "criticality": "",
              "lyapunov_coefficient": "state-scaled", "mode": ""}

    def to_pandas(self) -> Any:
        """The crossings as a :class:`pandas.DataFrame`, one row per crossing.

        Returns
        -------
        pandas.DataFrame
            Index ``crossing`` (1, 2, ... in speed order); one column per
            :class:`Crossing` field, named as in :meth:`to_dict` with the unit
            in the name: ``speed_m_s`` [m/s], ``frequency_hz`` [Hz],
            ``direction``, ``kind``, ``slope_1_m`` [1/m], ``unstable_after``,
            ``criticality`` (None where there is none), ``lyapunov_coefficient``
            (state-scaled, NaN where there is none), ``mode``. The other fields
            (model, source, speed range, critical speed, ...) are in ``attrs``
            as in :meth:`to_dict`, and ``attrs["units"]`` maps every column and
            the index to its unit ("1" when unitless; docs/conventions.md). No
            crossing: an empty frame with these columns.
        """
        import pandas as pd

        names = list(self._UNITS)
        frame = pd.DataFrame([[getattr(c, n) for n in names] for c in self.crossings],
                             columns=names,
                             index=pd.RangeIndex(1, len(self.crossings) + 1, name="crossing"))
        frame = frame.astype({"speed_m_s": float, "frequency_hz": float, "slope_1_m": float,
                              "unstable_after": int, "lyapunov_coefficient": float})
        frame.attrs = {k: v for k, v in self.to_dict().items() if k != "crossings"}
        return unit_frame(frame, {"crossing": "1", **self._UNITS})

    def to_xarray(self) -> Any:
        """The crossings as an :class:`xarray.Dataset` over dimension ``crossing``.

        Returns
        -------
        xarray.Dataset
            The variables of :meth:`to_pandas` (``to_dataframe()`` gives it
            back), each with its ``units`` attribute; as attributes the fields
            of :meth:`to_dict` but the crossings, under the same names, as netCDF
            holds them (:func:`_netcdf_attrs`): ``model``, ``source``,
            ``speed_range_m_s`` ``[vmin, vmax]``, ``stable_at_vmin`` 0 or 1,
            ``critical_speed_m_s`` and ``critical_frequency_hz`` (NaN if there is
            no critical speed), ``method``, ``note``, ``options`` as
            ``option_NAME`` and ``equilibrium`` as ``equilibrium_STATE`` [SI].
            ``to_netcdf`` writes it as it is.
        """
        return _frame_dataset(self.to_pandas(), self._UNITS)


def _frame_dataset(frame: Any, units: Mapping[str, str]) -> Any:
    """``frame`` (a result's ``to_pandas``) as an xarray Dataset, each column with its unit,
    and the frame's ``attrs`` (but ``units``, which each variable carries) as the dataset's,
    in their netCDF form (:func:`_netcdf_attrs`)."""
    import xarray as xr

    ds = xr.Dataset.from_dataframe(frame)
    for name, unit in units.items():
        if unit and name in ds:
            ds[name].attrs["units"] = unit
    ds.attrs = _netcdf_attrs({k: v for k, v in frame.attrs.items() if k != "units"})
    return ds


#: netCDF attribute prefix of each entry of a dict-valued field (the study datasets' base
#: attributes name the gear's options ``option_NAME``: shimmylab._io.base_attrs)
_ATTR_PREFIX = {"options": "option", "equilibrium": "equilibrium"}


def _netcdf_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    """A result's metadata (the ``to_dict`` fields) as netCDF attributes, which hold no bool,
    None or dict: a bool as 0 or 1, None as NaN, a tuple as a list, a dict as one attribute
    per entry (``options`` -> ``option_tire``, ``equilibrium`` -> ``equilibrium_y``)."""
    def value(v: Any) -> Any:
        if isinstance(v, bool | np.bool_):
            return int(v)
        if v is None:
            return math.nan
        return list(v) if isinstance(v, tuple) else v

    out: dict[str, Any] = {}
    for key, v in attrs.items():
        if isinstance(v, Mapping):
            out |= {f"{_ATTR_PREFIX.get(key, key)}_{k}": value(x) for k, x in v.items()}
        else:
            out[key] = value(v)
    return out


@dataclass(frozen=True)
class EigenResult(Result):
    """Eigenvalues at one speed, one row per mode.

    A mode is a real eigenvalue or a complex-conjugate pair (listed once, with
    positive imaginary part). Sorted by real part, least stable first.

    Attributes
    ----------
    speed_m_s : float
    eigenvalues : ndarray of complex
        One per mode [1/s].
    frequency_hz : ndarray
        Damped frequency ``Im/(2 pi)`` [Hz].
    damping_ratio : ndarray
        ``-Re/|lambda|`` [-]; negative for a growing mode; 0 for an eigenvalue on
        the imaginary axis to rounding (``|Re| <= axis_tol_1_s``, whose sign is
        not a verdict), as the stability map gives at a marginal point.
    equilibrium : dict
        State name -> equilibrium value (SI).
    shapes : ModeShapes or None
        Each mode's shape in the displacement states, its dominant degree of
        freedom and its label.
    axis_tol_1_s : float
        Real parts within this of zero are on the imaginary axis to rounding
        (``1000 eps ||A||``, balanced; the engine's sign floor) [1/s]: their
        sign is not a verdict.
    """

    speed_m_s: float
    eigenvalues: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    equilibrium: dict[str, float] = field(default_factory=dict)
    shapes: ModeShapes | None = None
    axis_tol_1_s: float = 0.0

    @property
    def labels(self) -> tuple[str, ...]:
        """What each mode is (its dominant degree of freedom: "torsion", "tire", ...)."""
        return self.shapes.labels if self.shapes is not None else ()

    @property
    def stable(self) -> bool:
        """True if every eigenvalue has a negative real part (beyond rounding)."""
        return bool(np.all(self.eigenvalues.real < -self.axis_tol_1_s))

    @property
    def verdict(self) -> str:
        """``"stable"``, ``"unstable"`` (a real part above rounding) or ``"marginal"`` (none
        above, one on the axis to rounding: e.g. the zero eigenvalue of a gear at rest)."""
        if np.any(self.eigenvalues.real > self.axis_tol_1_s):
            return "unstable"
        return "stable" if self.stable else "marginal"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "speed_m_s": self.speed_m_s,
            "stable": self.stable,
            "verdict": self.verdict,
            "axis_tol_1_s": self.axis_tol_1_s,
            "equilibrium": dict(self.equilibrium),
            "modes": [
                {"real_1_s": float(ev.real), "imag_rad_s": float(ev.imag),
                 "frequency_hz": float(f), "damping_ratio": float(z), **self._shape(i)}
                for i, (ev, f, z) in enumerate(zip(self.eigenvalues, self.frequency_hz,
                                                   self.damping_ratio, strict=True))
            ],
        }

    #: units of the :meth:`to_pandas` columns ("" for text); the names carry them too
    _UNITS = {"real_1_s": "1/s", "imag_rad_s": "rad/s", "frequency_hz": "Hz",
              "damping_ratio": "1", "label": "", "dominant": ""}

    def to_pandas(self) -> Any:
        """The modes as a :class:`pandas.DataFrame`, one row per eigenvalue (mode).

        Returns
        -------
        pandas.DataFrame
            Index ``mode`` (1, 2, ... as ``shimmylab eig`` numbers them, least
            stable first); columns named as the modes of :meth:`to_dict`, the
            unit in the name: ``real_1_s`` [1/s], ``imag_rad_s`` [rad/s],
            ``frequency_hz`` [Hz], ``damping_ratio`` [-], and with mode shapes
            ``label`` and ``dominant`` (the shapes themselves: :attr:`shapes`).
            ``attrs``: ``speed_m_s``, ``stable``, ``verdict``, ``axis_tol_1_s``,
            ``equilibrium`` and ``units`` (column or index -> unit, "1" when unitless).
        """
        import pandas as pd

        columns: dict[str, Any] = {"real_1_s": self.eigenvalues.real,
                                   "imag_rad_s": self.eigenvalues.imag,
                                   "frequency_hz": self.frequency_hz,
                                   "damping_ratio": self.damping_ratio}
        if self.shapes is not None:
            columns |= {"label": list(self.shapes.labels),
                        "dominant": list(self.shapes.dominant)}
        frame = pd.DataFrame(columns, index=pd.RangeIndex(1, len(self.eigenvalues) + 1,
                                                          name="mode"))
        frame.attrs = {"speed_m_s": self.speed_m_s, "stable": self.stable,
                       "verdict": self.verdict, "axis_tol_1_s": self.axis_tol_1_s,
                       "equilibrium": dict(self.equilibrium)}
        return unit_frame(frame, {"mode": "1", **self._UNITS})

    def to_xarray(self) -> Any:
        """The modes as an :class:`xarray.Dataset` over dimension ``mode``.

        Returns
        -------
        xarray.Dataset
            The variables of :meth:`to_pandas` (``to_dataframe()`` gives it
            back), each with its ``units`` attribute; as attributes those of
            :meth:`to_pandas` as netCDF holds them (:func:`_netcdf_attrs`):
            ``speed_m_s``, ``stable`` (0 or 1), ``verdict``, ``axis_tol_1_s`` and
            ``equilibrium`` as ``equilibrium_STATE`` [SI]. ``to_netcdf`` writes it
            as it is.
        """
        return _frame_dataset(self.to_pandas(), self._UNITS)

    def _shape(self, i: int) -> dict[str, Any]:
        if self.shapes is None:
            return {}
        sh = self.shapes
        return {"label": sh.labels[i], "dominant": sh.dominant[i],
                "shape": {name: {"unit": f"{unit} per {sh.units[sh.states.index(sh.dominant[i])]}",
                                 "magnitude": float(abs(c)), "phase_deg": float(np.degrees(
                                     np.angle(c))), "participation": float(p)}
                          for name, unit, c, p in zip(sh.states, sh.units, sh.shapes[i],
                                                      sh.participation[i], strict=True)}}


@dataclass
class CriticalBatch:
    """Crossings for a batch of B parameter sets (arrays, NaN-padded).

    Attributes
    ----------
    speed, frequency, slope : ndarray, shape (B, K)
        Crossing speeds [m/s], frequencies [Hz] and ``d Re/dV`` [1/m], sorted by
        speed; NaN where a configuration has fewer than K crossings.
    hopf : ndarray of bool, shape (B, K)
        Complex-pair (True) or real (False) crossing.
    stable_at_vmin : ndarray of bool, shape (B,)
    unstable_after : ndarray of int, shape (B, K)
        Unstable eigenvalues just above each crossing.
    vmin, vmax : float
    resolved : ndarray of bool, shape (B,)
        The crossings passed every post-check (see :func:`critical_speeds_batch`);
        False only with ``on_unresolved="flag"``, and then :attr:`problem` says why.
    problem : ndarray of str, shape (B,)
        Why a configuration is unresolved ("" if resolved).
    fallback : ndarray of bool, shape (B,)
        The requested route failed its checks and the general route (direct
        eigenvalues) answered instead, and passed them.
    by_routh : ndarray of bool, shape (B,)
        ``method="routh"`` only: answered by the characteristic-polynomial route
        (the others by the bialternate route).
    """

    speed: np.ndarray
    frequency: np.ndarray
    slope: np.ndarray
    hopf: np.ndarray
    stable_at_vmin: np.ndarray
    unstable_after: np.ndarray
    vmin: float
    vmax: float
    resolved: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    problem: np.ndarray = field(default_factory=lambda: np.zeros(0, object))
    fallback: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    by_routh: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))

    @property
    def critical_speed(self) -> np.ndarray:
        """Lowest destabilizing crossing per configuration [m/s] (NaN if none)."""
        return self._first_destabilizing(self.speed)

    @property
    def critical_frequency(self) -> np.ndarray:
        """Frequency at :attr:`critical_speed` [Hz] (NaN if none)."""
        return self._first_destabilizing(self.frequency)

    def _first_destabilizing(self, values: np.ndarray) -> np.ndarray:
        mask = self.slope > 0
        if not mask.shape[1]:
            return np.full(mask.shape[0], np.nan)
        first = np.argmax(mask, axis=1)
        return np.where(mask.any(axis=1), values[np.arange(len(values)), first], np.nan)

    def crossings(self, index: int) -> list[Crossing]:
        """The crossings of configuration ``index`` as objects.

        Parameters
        ----------
        index : int
            Configuration (batch index).
        """
        rows = []
        for k in range(self.speed.shape[1]):
            v = self.speed[index, k]
            if np.isnan(v):
                break
            rows.append(Crossing(
                speed_m_s=float(v), frequency_hz=float(self.frequency[index, k]),
                direction="destabilizing" if self.slope[index, k] > 0 else "stabilizing",
                kind="hopf" if self.hopf[index, k] else "divergence",
                slope_1_m=float(self.slope[index, k]),
                unstable_after=int(self.unstable_after[index, k])))
        return rows


# --------------------------------------------------------------------------- helpers
def check_speed_range(vmin: float, vmax: float,
                      names: tuple[str, str] = ("vmin", "vmax")) -> tuple[float, float]:
    """``(vmin, vmax)`` as floats; :class:`InputError` unless ``0 <= vmin < vmax <= MAX_SPEED``.

    Each end must be a number (:func:`shimmylab.errors.check_number`: a real
    number, numpy's scalars too, finite; not a bool, a string or an array).

    ``names`` are the arguments the two ends were given as (``("start", "stop")``
    for a function that takes a range), so the message names them; the command
    line shows them as its options.

    Parameters
    ----------
    vmin, vmax : float
        Speed range [m/s].
    names : tuple of str
        The options (or parameters) the two ends were given as.

    Returns
    -------
    tuple of float
    """
    vmin, vmax = (check_number(name, v) for name, v in zip(names, (vmin, vmax), strict=True))
    for name, v in zip(names, (vmin, vmax), strict=True):
        if v < 0:
            raise InputError(f"{name}: speeds must not be negative (got {v})")
        if v > MAX_SPEED:
            raise InputError(f"{name}: {v:g} m/s is beyond the {MAX_SPEED:g} m/s the "
                             "engine resolves in double precision (MAX_SPEED); "
                             "use a smaller speed")
    if vmin >= vmax:
        same = names[0].split()[0] == names[1].split()[0]
        label = names[0].split()[0] if same else f"{names[0]}/{names[1]}"
        raise InputError(f"{label}: the lowest speed ({vmin:g}) must be less than the "
                         f"highest ({vmax:g})")
    return vmin, vmax


def _panels(vmin: float, vmax: float) -> list[tuple[float, float]]:
    """The speed range cut at 1e4, 1e8, ... m/s (:data:`PANEL_RATIO`)."""
    edges = [vmin]
    e = PANEL_RATIO
    while e < vmax:
        if e > vmin:
            edges.append(e)
        e *= PANEL_RATIO
    edges.append(vmax)
    return list(zip(edges[:-1], edges[1:], strict=True))


def balance(poly: PolyMatrix, speed: float) -> PolyMatrix:
    """Diagonal similarity scaling ``D^-1 A_k D`` of every power, the same D for all.

    D (powers of two, so the scaling itself is exact) balances the row and column
    norms of ``sum_k |A_k| speed**k`` off the diagonal (Osborne's iteration, as
    LAPACK ``gebal`` without permutations), batched. The eigenvalues of A(V) are
    unchanged at every V; badly scaled states and equations (a stiffness of 1e20
    N/m next to one of 1e3) no longer dominate the norms the engine's tolerances
    and conditioning estimates use.

    Parameters
    ----------
    poly : PolyMatrix
        The matrix polynomial (a batch).
    speed : float
        Speed [m/s] at which the norms are balanced.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        m = sum(np.abs(a) * float(speed) ** k for k, a in poly.coefficients.items())
    m = np.where(np.isfinite(m), m, 0.0)
    n = poly.n
    diag = np.arange(n)
    m[:, diag, diag] = 0.0
    logd = np.zeros((poly.batch, n))
    # a matrix that a whole sweep leaves unchanged is balanced (the next sweep would
    # compute the same factors): only the others are swept again (same result, faster)
    active = np.arange(poly.batch)
    sub, lsub = m, logd.copy()
    for _ in range(60):
        changed = np.zeros(active.size, bool)
        for i in range(n):
            c = sub[:, :, i].sum(axis=1)
            r = sub[:, i, :].sum(axis=1)
            ok = (c > 0) & (r > 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                f = np.where(ok, np.round(0.5 * np.log2(np.where(ok, r / c, 1.0))), 0.0)
            g = 2.0 ** f
            f = np.where(ok & (c * g + r / g < 0.95 * (c + r)), f, 0.0)
            moved = f != 0
            if not moved.any():
                continue
            changed |= moved
            g = 2.0 ** f
            sub[:, :, i] *= g[:, None]
            sub[:, i, :] /= g[:, None]
            lsub[:, i] += f
        logd[active] = lsub
        if not changed.all():
            active, sub, lsub = active[changed], sub[changed], lsub[changed]
        if not active.size:
            break
    if not logd.any():
        return poly
    d = 2.0 ** logd
    with np.errstate(all="ignore"):
        return PolyMatrix({k: a * d[:, None, :] / d[:, :, None]
                           for k, a in poly.coefficients.items()})


def bialternate(a: np.ndarray) -> np.ndarray:
    """Bialternate product ``2A (.) I`` of a batch of square matrices.

    Parameters
    ----------
    a : ndarray, shape (..., n, n)

    Returns
    -------
    ndarray, shape (..., n(n-1)/2, n(n-1)/2)
        Its eigenvalues are ``lambda_i + lambda_j`` for ``i < j``. Built as the
        action ``X -> A X + X A^T`` on antisymmetric matrices X.
    """
    n = a.shape[-1]
    if not np.isfinite(a).all():  # entry by entry (a product would spread inf * 0 = NaN)
        p, q = np.tril_indices(n, -1)
        eye = np.eye(n)
        pp, qq, rr, ss = p[:, None], q[:, None], p[None, :], q[None, :]
        return (a[..., pp, rr] * eye[qq, ss] - a[..., pp, ss] * eye[qq, rr]
                + eye[pp, rr] * a[..., qq, ss] - eye[pp, ss] * a[..., qq, rr])
    # each entry is a sum of at most two entries of A, signed: one product with a 0/+-1
    # matrix, the same numbers as entry by entry, without its (B, m, m) temporaries
    m = n * (n - 1) // 2
    return (a.reshape(*a.shape[:-2], n * n) @ _bialternate_map(n)).reshape(*a.shape[:-2], m, m)


_BIALTERNATE_MAPS: dict[int, np.ndarray] = {}


def _bialternate_map(n: int) -> np.ndarray:
    """The (n*n, m*m) matrix of entries 0 and +-1 taking vec(A) to vec(2A (.) I)."""
    if n not in _BIALTERNATE_MAPS:
        basis = np.eye(n * n).reshape(n * n, n, n)
        p, q = np.tril_indices(n, -1)
        eye = np.eye(n)
        pp, qq, rr, ss = p[:, None], q[:, None], p[None, :], q[None, :]
        b = (basis[:, pp, rr] * eye[qq, ss] - basis[:, pp, ss] * eye[qq, rr]
             + eye[pp, rr] * basis[:, qq, ss] - eye[pp, ss] * basis[:, qq, rr])
        _BIALTERNATE_MAPS[n] = b.reshape(n * n, -1)
    return _BIALTERNATE_MAPS[n]


def _shift_powers(coeffs: Mapping[int, np.ndarray]) -> list[np.ndarray]:
    """Coefficients P_0..P_d of V**(-kmin) * sum_k V**k A_k (clears 1/V terms)."""
    kmin, kmax = min(coeffs), max(coeffs)
    shape = next(iter(coeffs.values())).shape
    return [coeffs.get(k, np.zeros(shape)) for k in range(kmin, kmax + 1)]


def _pencil_roots(coeffs: Mapping[int, np.ndarray], vmin: float, vmax: float) -> np.ndarray:
    """All V in [vmin, vmax] with ``det(sum_k V**k C_k) = 0``, panel by panel.

    One panel (:func:`_pencil_panel`) for a range up to 1e4 m/s; a wider range is
    cut at 1e4, 1e8, ... m/s and each panel keeps only its own roots, so a root is
    found to a precision relative to its own speed however wide the range.
    """
    panels = _panels(vmin, vmax)
    if len(panels) == 1:
        return _pencil_panel(coeffs, vmin, vmax)
    parts = []
    for lo, hi in panels:
        r = _pencil_panel(coeffs, lo, hi)
        inside = (r.real >= lo * (1 - 1e-6)) & (r.real <= hi * (1 + 1e-6))
        parts.append(np.where(inside, r, np.nan))
    return np.concatenate(parts, axis=1)


def _pencil_panel(coeffs: Mapping[int, np.ndarray], vmin: float, vmax: float) -> np.ndarray:
    """All finite V with ``det(sum_k V**k C_k) = 0``, for a batch.

    Shifted companion linearisation: with V = s + 1/mu the matrix polynomial
    becomes monic in mu after multiplying by ``Q(s)^-1``; the eigenvalues mu of
    its block companion give every root (infinite roots map to mu = 0). Two
    shifts are tried so that Q(s) is well conditioned.

    Returns
    -------
    ndarray of complex, shape (B, d*N)
        Roots, NaN for infinite ones (or ones far outside the range).
    """
    p = _shift_powers(coeffs)
    d = len(p) - 1
    batch, size = p[0].shape[0], p[0].shape[-1]
    if d == 0:
        return np.full((batch, 0), np.nan + 0j)
    span = vmax - vmin
    out = np.empty((batch, d * size), dtype=complex)
    todo = np.arange(batch)
    for frac in _PENCIL_SHIFTS:
        s = vmin + frac * span
        pk = p if todo.size == batch else [x[todo] for x in p]  # (all rows: no copies)
        q = [cast(np.ndarray, sum(math.comb(k, j) * s ** (k - j) * pk[k]
                                  for k in range(j, d + 1)))
             for j in range(d + 1)]
        if frac == _PENCIL_SHIFTS[-1]:
            good = np.ones(todo.size, bool)
            solved = None
        else:
            good, solved = _conditioned(q)
        idx = todo[good]
        if idx.size:
            if solved is not None:
                r = solved if good.all() else [x[good] for x in solved]
            else:
                q0 = q[0][good]
                try:
                    r = [np.linalg.solve(q0, qj[good]) for qj in q[1:]]
                except np.linalg.LinAlgError:
                    # Q(s) exactly singular at every shift: the determinant vanishes at
                    # every speed (an undamped mode, Re(lambda) = 0 for all V, or a structural
                    # zero eigenvalue); no isolated root, so none is reported and the
                    # post-check's counts decide (a sign on the axis refuses: conditioning)
                    with np.errstate(all="ignore"):
                        fine = np.isfinite(np.linalg.cond(q0, 1))
                    out[idx[~fine]] = np.nan
                    kept = np.flatnonzero(good)[fine]
                    idx = idx[fine]
                    r = [np.linalg.solve(q0[fine], qj[kept]) for qj in q[1:]]
            if d == 1:
                comp = -r[0]
            else:
                comp = np.zeros((idx.size, d * size, d * size))
                for j in range(d):
                    comp[:, :size, j * size:(j + 1) * size] = -r[j]
                for j in range(1, d):
                    comp[:, j * size:(j + 1) * size, (j - 1) * size:j * size] = np.eye(size)
            mu = np.linalg.eigvals(comp)
            reach = max(abs(vmin - s), abs(vmax - s), 1e-12 * max(1.0, vmax))
            with np.errstate(divide="ignore", invalid="ignore"):
                roots = s + 1.0 / mu
            roots[np.abs(mu) < 0.25 / reach] = np.nan
            out[idx] = roots
        todo = todo[~good]
        if not todo.size:
            break
    return out


def _conditioned(q: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray] | None]:
    """Rows whose ``q[0]`` has a 1-norm condition number below :data:`_PENCIL_MAX_COND`.

    The same numbers as ``numpy.linalg.cond(q[0], 1)`` and ``numpy.linalg.solve(q[0], q[j])``,
    from one LU factorisation per matrix: ``q[0]`` is solved against ``[q[1] .. q[d] | I]``,
    whose last block is the inverse ``cond`` computes (LAPACK solves each right-hand side
    column with the same factors, so every column is the one a separate solve gives; the
    test compares them). Returns the mask and the solves ``q[0]^-1 q[j]`` for every row, or
    None for the solves when some ``q[0]`` is exactly singular (``solve`` refuses the stack;
    the caller then solves the well-conditioned rows alone, as before).
    """
    q0 = q[0]
    n = q0.shape[-1]
    rhs = np.concatenate([*q[1:], np.broadcast_to(np.eye(n), q0.shape)], axis=-1)
    try:
        with np.errstate(all="ignore"):
            x = np.linalg.solve(q0, rhs)
    except np.linalg.LinAlgError:
        return np.linalg.cond(q0, 1) < _PENCIL_MAX_COND, None
    with np.errstate(all="ignore"):
        cond = _norm1_stack(q0) * _norm1_stack(x[..., -n:])
    return cond < _PENCIL_MAX_COND, [x[..., j * n:(j + 1) * n] for j in range(len(q) - 1)]


def _norm1_stack(a: np.ndarray) -> np.ndarray:
    """``numpy.linalg.norm(a, 1, axis=(-2, -1))`` of a stack (B, n, n), the same numbers.

    The column sums are added row by row, in the order of numpy's reduction over the
    row axis, from contiguous row slices (a strided reduction costs twice as much).
    """
    mag = np.abs(a)
    total = mag[:, 0, :].copy()
    for i in range(1, a.shape[-2]):
        total += mag[:, i, :]
    return total.max(axis=-1)


def _eig_at(poly: PolyMatrix, speed: np.ndarray) -> np.ndarray:
    return np.linalg.eigvals(poly(speed))


def _crossing_eigenvalue(eigs: np.ndarray, hopf: bool) -> np.ndarray:
    """The eigenvalue on the imaginary axis (best candidate), per row.

    Complex ones are told from real ones by their own magnitude
    (``Im > 1e-6 |lambda|``), never by the largest eigenvalue's: a stiff mode of
    1e10 1/s must not hide a 9 rad/s pair on the axis.
    """
    mag = np.abs(eigs)
    if hopf:
        score = np.where(eigs.imag > 1e-6 * mag, np.abs(eigs.real) / np.maximum(mag, 1e-300),
                         np.inf)
    else:
        score = mag / np.maximum(mag.max(axis=-1, keepdims=True), 1e-300)
    return np.take_along_axis(eigs, np.argmin(score, axis=-1)[..., None], axis=-1)[..., 0]


def _residual(eigs: np.ndarray, lam: np.ndarray, hopf: bool) -> np.ndarray:
    """Distance of the crossing eigenvalue from the imaginary axis, relative."""
    scale = np.abs(lam) if hopf else np.abs(eigs).max(axis=-1)
    return np.abs(lam.real) / np.maximum(scale, 1e-300)


def _classify(poly: PolyMatrix, cand: np.ndarray, hopf: bool, vmin: float, vmax: float,
              refine: bool):
    """Validate candidate speeds (B, K); returns per-candidate arrays (NaN = rejected).

    A candidate is kept if an eigenvalue of A(V) lies on the imaginary axis there
    (to ``_CANDIDATE_TOL``); with ``refine`` one Newton step on Re(lambda)(V)
    polishes it (the pencil roots are already accurate to ~1e-11 of the range), up
    to three more where the result is not on the axis to ``_ACCEPT_TOL`` or the last
    step moved it by more than ``_NEWTON_RTOL`` of itself; one still off or moving
    is dropped.

    Returns speed, frequency and slope (B, K), and the eigenvalues of A at each kept
    speed: ``index`` (B, K) into the rows of ``eigs`` (-1 where none), the very
    eigenvalues the last step computed at that speed (the post-check reuses them).
    """
    batch, k = cand.shape
    speed = np.full((batch, k), np.nan)
    freq = np.full((batch, k), np.nan)
    slope = np.full((batch, k), np.nan)
    # a root at vmin itself (V = 0 for the point-contact tire) is the range's edge
    tol_v = _end_tolerance(vmin, vmax)
    real = np.abs(cand.imag) <= 1e-6 * np.maximum(1.0, np.abs(cand.real))
    # strictly above vmin (A may be singular there: 1/V terms at V = 0)
    inrange = (cand.real > vmin + tol_v) & (cand.real < vmax * (1 + 1e-6) + 1e-9)
    rows, cols = np.nonzero(np.isfinite(cand) & real & inrange)
    v = cand[rows, cols].real
    eigs = _eig_at(poly.take(rows), v)
    lam = _crossing_eigenvalue(eigs, hopf)
    keep = _residual(eigs, lam, hopf) < _CANDIDATE_TOL
    rows, cols, v, lam, eigs = rows[keep], cols[keep], v[keep], lam[keep], eigs[keep]
    sub = poly.take(rows)
    dlam = eigen_derivative(sub, v, lam)
    if refine:
        step = np.divide(lam.real, dlam.real, out=np.zeros_like(v), where=dlam.real != 0)
        v = v - step
        eigs = _eig_at(sub, v)
        lam = _crossing_eigenvalue(eigs, hopf)
        keep = _residual(eigs, lam, hopf) < _ACCEPT_TOL
        # a step of more than _NEWTON_RTOL of the speed came from a candidate that is no root
        # of its own (the bialternate determinant vanishes near V = 0 with no eigenvalue on
        # the axis: thota-7dof's 1.2e-9 m/s stepped to 1.4e-4 short of its 6.2e-4 m/s crossing,
        # inside _ACCEPT_TOL of the axis): not converged whatever its residual
        moving = np.abs(step) > _NEWTON_RTOL * np.abs(v)
        # candidates from a less accurate solve: a few more Newton steps, each checked
        for _ in range(3):
            redo = np.nonzero((~keep | moving) & (v > vmin))[0]
            if not redo.size:
                break
            part = sub.take(redo)
            d = eigen_derivative(part, v[redo], lam[redo])
            step = np.divide(lam[redo].real, d.real, out=np.zeros(redo.size),
                             where=d.real != 0)
            new = np.where(v[redo] - step > vmin, v[redo] - step, v[redo])
            moving[redo] = np.abs(new - v[redo]) > _NEWTON_RTOL * np.abs(new)
            v[redo] = new
            e = _eig_at(part, v[redo])
            eigs[redo] = e
            lam[redo] = _crossing_eigenvalue(e, hopf)
            dlam[redo] = d
            keep[redo] = _residual(e, lam[redo], hopf) < _ACCEPT_TOL
        keep &= ~moving  # still moving after four steps: no crossing (the post-check decides)
    else:
        keep = np.ones(v.shape, bool)
    keep &= (v > vmin + tol_v) & (v <= vmax + tol_v)
    if hopf:
        keep &= lam.imag > 0
    speed[rows[keep], cols[keep]] = v[keep]
    freq[rows[keep], cols[keep]] = np.abs(lam.imag[keep]) / (2 * np.pi)
    slope[rows[keep], cols[keep]] = dlam.real[keep]
    index = np.full((batch, k), -1)
    index[rows[keep], cols[keep]] = np.arange(int(keep.sum()))
    return speed, freq, slope, index, eigs[keep]


def _end_tolerance(vmin: float, vmax: float) -> float:
    """How close to vmin [m/s] a root counts as vmin itself: 1e-9 of the lowest panel's
    scale (a range wider than 1e4 m/s is cut into panels), at most 1e-3 of the range."""
    return min(1e-9 * max(1.0, min(vmax, max(PANEL_RATIO, vmin))), 1e-3 * (vmax - vmin))


def _hurwitz_matrix(a: np.ndarray) -> np.ndarray:
    """Leading (n-1) x (n-1) Hurwitz matrices from coefficients a (..., n+1)."""
    n = a.shape[-1] - 1
    out = np.zeros((*a.shape[:-1], n - 1, n - 1))
    for i in range(n - 1):
        for j in range(n - 1):
            k = 2 * (j + 1) - (i + 1)
            if 0 <= k <= n:
                out[..., i, j] = a[..., k]
    return out


def _hurwitz_candidates(charpoly: np.ndarray, vmin: float, vmax: float):
    """Real-root candidates of H_{n-1}(V) and a_n(V) from charpoly coefficients.

    ``charpoly[b, k, j]`` is the coefficient of ``lambda**(n-k) V**j``, so
    ``H_{n-1}(V)`` is a polynomial of degree at most ``(n-1) * D``. It is
    evaluated stably (an LU determinant of the Hurwitz matrix) at Chebyshev
    points of panels that double in V, interpolated there exactly (a polynomial
    of known degree), and its roots found per panel from the colleague matrix.
    Expanding H in the monomial basis instead loses most digits for n = 7.
    """
    batch, rows, width = charpoly.shape
    n, degree = rows - 1, (rows - 2) * (width - 1)
    # the lowest panel's width is that of a 1e4 m/s range at most: a wide range gets
    # more doubling panels, never a first panel that spans most of it
    lo = vmin if vmin > 0 else min(vmax, PANEL_RATIO) / 1024
    edges = np.geomspace(lo, vmax, max(1, math.ceil(math.log2(vmax / lo))) + 1)
    if vmin == 0:
        edges = np.concatenate([[0.0], edges])
    m = 2 * degree + 1
    x = np.cos(np.pi * (np.arange(m) + 0.5) / m)
    fit = np.linalg.pinv(np.polynomial.chebyshev.chebvander(x, degree))  # (degree+1, m)
    found = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        speeds = a + (x + 1) * (b - a) / 2
        coeffs = np.einsum("bkj,mj->bmk", charpoly, speeds[:, None] ** np.arange(width))
        h = np.linalg.det(_hurwitz_matrix(coeffs))                    # (B, m)
        cheb = h @ fit.T                                              # (B, degree+1)
        roots = _series_roots(cheb, chebyshev=True)
        inside = np.abs(roots.real) <= 1 + 1e-9
        found.append(np.where(inside, a + (roots + 1) * (b - a) / 2, np.nan))
    return np.concatenate(found, axis=1), _poly_roots(charpoly[:, n, :], vmax)


def _series_roots(coeffs: np.ndarray, *, chebyshev: bool = False) -> np.ndarray:
    """Roots of a batch of polynomials (ascending coefficients), NaN-padded.

    Power basis: companion matrix; Chebyshev basis: colleague matrix (as
    ``numpy.polynomial.chebyshev.chebcompanion``), batched. Leading
    coefficients below 1e-13 of the largest are treated as zero.
    """
    batch, m = coeffs.shape
    out = np.full((batch, max(m - 1, 0)), np.nan + 0j)
    mag = np.abs(coeffs).max(axis=1, keepdims=True)
    nonzero = np.abs(coeffs) > 1e-13 * np.where(mag > 0, mag, 1)
    deg = np.where(nonzero.any(axis=1), m - 1 - np.argmax(nonzero[:, ::-1], axis=1), 0)
    for d in np.unique(deg):
        if d < 1:
            continue
        idx = np.nonzero(deg == d)[0]
        c = coeffs[idx, :d + 1]
        comp = np.zeros((idx.size, d, d))
        if not chebyshev:
            comp[:, 0, :] = -c[:, d - 1::-1] / c[:, d:d + 1]
            comp[:, np.arange(1, d), np.arange(d - 1)] = 1.0
        elif d == 1:
            comp[:, 0, 0] = -c[:, 0] / c[:, 1]
        else:
            scl = np.array([1.0] + [math.sqrt(0.5)] * (d - 1))
            off = np.full(d - 1, 0.5)
            off[0] = math.sqrt(0.5)
            comp[:, np.arange(d - 1), np.arange(1, d)] = off
            comp[:, np.arange(1, d), np.arange(d - 1)] = off
            comp[:, :, -1] -= (c[:, :-1] / c[:, -1:]) * (scl / scl[-1]) * 0.5
        out[idx, :d] = np.linalg.eigvals(comp)
    return out


def _poly_roots(coeffs: np.ndarray, vscale: float) -> np.ndarray:
    """Roots of polynomials in V (ascending coefficients), computed in V / vscale."""
    return _series_roots(coeffs * vscale ** np.arange(coeffs.shape[1])) * vscale


def _track(prev: np.ndarray, cur: np.ndarray) -> np.ndarray:
    """Reorder ``cur`` so that ``cur[i]`` continues ``prev[i]`` (nearest assignment)."""
    from scipy.optimize import linear_sum_assignment

    _, cols = linear_sum_assignment(np.abs(prev[:, None] - cur[None, :]))
    return cur[cols]


def general_crossings(afunc, vmin: float, vmax: float, *, xtol: float = 1e-10):
    """Crossings of one system from evaluations of A(V) alone.

    Every eigenvalue is followed across the range; an interval is split while
    any eigenvalue moves by more than half its distance to the imaginary axis
    (a crossing and return could hide there) or by more than a quarter of its
    distance to the nearest other eigenvalue (the tracking could be wrong),
    down to a width of 1e-7 of the range (of the speed, past 1e4 m/s). Sign
    changes of Re(lambda) are then refined by Brent's method to ``xtol`` in V.

    The tracked sign changes of an interval must agree with the unstable-mode
    counts computed directly at its ends (a tracking swap between two close
    eigenvalues fakes a sign change); where they do not, each change of the
    direct count is located by bisection on the count itself.

    Returns
    -------
    list of tuple
        ``(speed, frequency_hz, slope, hopf)`` per crossing, ordered by speed.
    """
    from scipy.optimize import brentq

    calls = [0]

    def eig(v: float) -> np.ndarray:
        calls[0] += 1
        if calls[0] > GENERAL_BUDGET:
            raise _BudgetExceeded(calls[0])
        return np.linalg.eigvals(afunc(v))

    def count(lam: np.ndarray) -> int:
        return int(np.sum(lam.real > 0))

    span = vmax - vmin
    local = min(span, PANEL_RATIO)
    start = vmin + 1e-9 * local
    grid = list(np.linspace(start, min(vmax, vmin + local), 33))
    if vmax > vmin + local:  # a wide range: geometric beyond the first 1e4 m/s
        decades = math.log10(vmax / (vmin + local))
        grid += list(np.geomspace(vmin + local, vmax, max(2, math.ceil(8 * decades) + 1))[1:])
    eigs = {v: eig(v) for v in grid}
    for v0, v1 in zip(grid[:-1], grid[1:], strict=True):
        eigs[v1] = _track(eigs[v0], eigs[v1])
    stack = list(zip(grid[:-1], grid[1:], strict=True))
    intervals = []
    while stack:
        a, b = stack.pop()
        la, lb = eigs[a], eigs[b]
        move = np.abs(lb - la)
        gap = np.array([np.min(np.abs(np.delete(la, i) - la[i])) if la.size > 1 else np.inf
                        for i in range(la.size)])
        axis = np.minimum(np.abs(la.real), np.abs(lb.real))
        same_sign = np.sign(la.real) == np.sign(lb.real)
        risky = (move > 0.25 * gap) | (same_sign & (move > 0.5 * axis))
        if risky.any() and b - a > 1e-7 * min(span, max(local, b - vmin)):
            mid = 0.5 * (a + b)
            eigs[mid] = _track(la, eig(mid))
            eigs[b] = _track(eigs[mid], lb)
            stack += [(a, mid), (mid, b)]
        else:
            intervals.append((a, b))
    out = []
    for a, b in sorted(intervals):
        la, lb = eigs[a], eigs[b]
        flips = np.nonzero(np.sign(la.real) != np.sign(lb.real))[0]
        change = count(lb) - count(la)
        signed = int(np.sum(np.where(lb[flips].real > 0, 1, -1)))
        if not flips.size and not change:
            continue
        found = []
        if flips.size == abs(change) and signed == change:
            found = _tracked_roots(eig, a, b, la, lb, flips, xtol, brentq)
        if found is None or (not found and change):
            found = _count_roots(eig, count, a, b, xtol)
        out += found
    return sorted(out)


#: eigenvalue solves the general route may spend on one configuration
GENERAL_BUDGET = 20000
_BUDGET_TEXT = (f"the general route needed more than {GENERAL_BUDGET} eigenvalue solves "
                "(eigenvalues that move too fast to follow over this range)")


class _BudgetExceeded(RuntimeError):
    """The general route needed more than GENERAL_BUDGET eigenvalue solves."""


def _tracked_roots(eig, a, b, la, lb, flips, xtol, brentq):
    """Brent refinement of tracked sign changes in (a, b); None if one is not genuine."""
    out = []
    for i in flips:
        if la[i].imag < 0:
            continue
        guide = la[i]

        def re(v: float, a=a, b=b, i=i) -> float:
            w = (v - a) / (b - a)
            target = (1 - w) * la[i] + w * lb[i]
            cand = eig(v)
            return float(cand[np.argmin(np.abs(cand - target))].real)

        v = brentq(re, a, b, xtol=xtol, rtol=4 * np.finfo(float).eps)
        cand = eig(v)
        lam = cand[np.argmin(np.abs(cand.real) + 1e-3 * np.abs(cand - guide))]
        scale = max(1.0, float(np.abs(cand).max()))
        if abs(lam.real) > 1e-6 * max(abs(lam), 1e-300) and abs(lam.real) > 1e-12 * scale:
            return None  # brentq stopped at a jump of the tracking, not on the axis
        hopf = abs(lam.imag) > 1e-6 * abs(lam)  # relative to itself: stiff modes elsewhere
        if hopf and lam.imag < 0:
            continue
        out.append((v, abs(lam.imag) / (2 * np.pi), (lb[i].real - la[i].real) / (b - a), hopf))
    return out


def _count_roots(eig, count, a: float, b: float, xtol: float):
    """Every change of the direct unstable count in (a, b), by bisection on the count."""
    out = []
    na, nb = count(eig(a)), count(eig(b))
    lo = a
    while na != nb and lo < b:
        left, right, nright = lo, b, nb
        while right - left > xtol:
            mid = 0.5 * (left + right)
            nm = count(eig(mid))
            if nm == na:
                left = mid
            else:
                right, nright = mid, nm
        v = 0.5 * (left + right)
        cand = eig(v)
        k = int(np.argmin(np.abs(cand.real)))
        lam = cand[k]
        hopf = abs(lam.imag) > 1e-6 * abs(lam)
        h = max(1e-7 * max(abs(v), 1.0), 10 * xtol)
        lp, lm = eig(v + h), eig(v - h)
        slope = (lp[np.argmin(np.abs(lp - lam))].real - lm[np.argmin(np.abs(lm - lam))].real) \
            / (2 * h)
        out.append((v, abs(lam.imag) / (2 * np.pi) if hopf else 0.0, float(slope), hopf))
        lo, na = right, nright
    return out


def _general_batch(poly, vmin: float, vmax: float):
    """The general route for each configuration; None for one over the budget."""
    rows = []
    for i in range(poly.batch):
        try:
            rows.append(general_crossings(
                lambda v, i=i: poly.take(np.array([i]))(np.array([v]))[0], vmin, vmax))
        except _BudgetExceeded:
            rows.append(None)
    return _pack(rows, poly.batch)


def _pack(rows, batch: int):
    over = np.array([r is None for r in rows], bool)
    rows = [[] if r is None else r for r in rows]
    width = max((len(r) for r in rows), default=0)
    speed, freq, slope = (np.full((batch, width), np.nan) for _ in range(3))
    hopf = np.zeros((batch, width), bool)
    for i, r in enumerate(rows):
        for k, (v, f, d, h) in enumerate(r):
            speed[i, k], freq[i, k], slope[i, k], hopf[i, k] = v, f, d, h
    return speed, freq, slope, hopf, over


class UnresolvedError(InputError):
    """The crossings of some configurations failed the engine's post-checks.

    Attributes
    ----------
    rows : list of int
        The configurations (batch indices) that could not be resolved.
    problems : list of str
        Why, one line each (the first is the exception's message).
    speeds : list of float
        Speed [m/s] near which each problem sits (NaN if none).
    """

    def __init__(self, rows, problems, speeds):
        self.rows, self.problems, self.speeds = list(rows), list(problems), list(speeds)
        super().__init__(self.problems[0])

    def __reduce__(self):  # picklable (dask workers raise it)
        return (type(self), (self.rows, self.problems, self.speeds))


def _route(poly: PolyMatrix, vmin: float, vmax: float, method: str, charpoly, refine: bool,
           known: dict | None = None):
    """Crossings (speed, freq, slope, hopf), each (B, K) and sorted, by one route.

    ``known``: a dict that receives ``"crossings"``: the eigenvalues of A the route
    computed at each returned speed (:class:`_Known`), for the post-check to reuse.
    """
    over = np.zeros(poly.batch, bool)
    index, eigs = np.full(poly.batch, -1)[:, None], np.zeros((0, poly.n), complex)
    if method == "general":
        speed, freq, slope, hopf, over = _general_batch(poly, vmin, vmax)
        index = np.full(speed.shape, -1)
    else:
        if method == "bialternate":
            hopf_c = _pencil_roots({k: bialternate(a) for k, a in poly.coefficients.items()},
                                   vmin, vmax)
            real_c = _pencil_roots(poly.coefficients, vmin, vmax)
        elif method == "hurwitz":
            if charpoly is None:
                raise ValueError("method='hurwitz' needs the charpoly coefficients")
            hopf_c, real_c = _hurwitz_candidates(charpoly, vmin, vmax)
        else:
            raise ValueError(f"unknown method {method!r}")
        parts = [(*_classify(poly, hopf_c, True, vmin, vmax, refine), True),
                 (*_classify(poly, real_c, False, vmin, vmax, refine), False)]
        speed = np.concatenate([p[0] for p in parts], axis=1)
        freq = np.concatenate([p[1] for p in parts], axis=1)
        slope = np.concatenate([p[2] for p in parts], axis=1)
        hopf = np.concatenate([np.full(p[0].shape, p[5]) for p in parts], axis=1)
        first = len(parts[0][4])
        index = np.concatenate([parts[0][3], np.where(parts[1][3] >= 0, parts[1][3] + first,
                                                      -1)], axis=1)
        eigs = np.concatenate([parts[0][4], parts[1][4]])
    speed, freq, slope, hopf, index = _dedupe(speed, freq, slope, hopf, vmax, index)
    width = int(np.max(np.sum(np.isfinite(speed), axis=1), initial=0))
    out = tuple(x[:, :width] for x in (speed, freq, slope, hopf))
    if known is not None:
        known["crossings"] = _Known(out[0], index[:, :width], eigs)
    return (*out, over)


@dataclass(frozen=True)
class _Known:
    """Eigenvalues of A(V) already computed: ``eigs[index[i, k]]`` at ``speed[i, k]``.

    A look-up hits only where the configuration and the speed are exactly those
    (``index >= 0`` and the same float), so a reused eigenvalue set is, bit for bit,
    the one a new ``numpy.linalg.eigvals`` of that matrix would give (the matrix
    ``A(V)`` is evaluated by the same operations; LAPACK treats each matrix of a stack
    alone); a miss is computed.
    """

    speed: np.ndarray
    index: np.ndarray
    eigs: np.ndarray

    def get(self, rows: np.ndarray, cols: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """Row ``j`` of the result: ``index`` of (rows[j], cols[j]) if its speed is speed[j]."""
        inside = cols < self.speed.shape[1]
        out = np.full(rows.shape, -1)
        r, c = rows[inside], cols[inside]
        idx = self.index[r, c]
        out[inside] = np.where((idx >= 0) & (self.speed[r, c] == speed[inside]), idx, -1)
        return out


def _counts(poly: PolyMatrix, speed, slope, hopf, vmin: float, vmax: float,
            known: dict | None = None):
    """Unstable count just above vmin (the half-way probe) and after each crossing.

    ``known``: a dict that receives ``"probe"``, the eigenvalues at the probe
    (:class:`_Known`), for the post-check to reuse.
    """
    width = speed.shape[1]
    first = np.where(np.isfinite(speed[:, 0]), speed[:, 0], vmax) if width else \
        np.full(poly.batch, vmax)
    probe = vmin + 0.5 * (first - vmin)
    eigs = _eig_at(poly, probe)
    unstable0 = np.sum(eigs.real > 0, axis=1)
    if known is not None:
        known["probe"] = _Known(probe[:, None], np.arange(poly.batch)[:, None], eigs)
    return unstable0, _after(unstable0, speed, slope, hopf)


def _after(unstable0: np.ndarray, speed, slope, hopf) -> np.ndarray:
    """Unstable eigenvalues just above each crossing: the count at vmin, changed by 2
    (a pair) or 1 at each crossing, up or down with the sign of ``d Re/dV``."""
    step = np.where(hopf, 2, 1) * np.where(slope > 0, 1, -1)
    return unstable0[:, None] + np.cumsum(np.where(np.isfinite(speed), step, 0), axis=1)


def _eigvals_reusing(a: np.ndarray, reuse: np.ndarray, known: _Known | None) -> np.ndarray:
    """Eigenvalues of the stack ``a`` (M, n, n): ``known.eigs[reuse[j]]`` where ``reuse[j] >= 0``
    (the eigenvalues of that very matrix, computed before), ``numpy.linalg.eigvals`` elsewhere."""
    if known is None or not (reuse >= 0).any():
        return np.linalg.eigvals(a)
    out = np.empty(a.shape[:-1], complex)
    hit = reuse >= 0
    out[hit] = known.eigs[reuse[hit]]
    if not hit.all():
        out[~hit] = np.linalg.eigvals(a[~hit])
    return out


def _norm1(a: np.ndarray) -> np.ndarray:
    return np.abs(a).sum(axis=-2).max(axis=-1)


def _balanced_norm(a: np.ndarray) -> np.ndarray:
    """1-norm of each matrix after balancing it at its own speed (as LAPACK's eig does)."""
    n = a.shape[-1]
    flat = a.reshape(-1, n, n)
    with np.errstate(all="ignore"):
        bal = balance(PolyMatrix({0: np.where(np.isfinite(flat), flat, 0.0)}), 1.0)
    return _norm1(bal.coefficients[0]).reshape(a.shape[:-2])


def _norm_bounds(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``lower <= ||A||_bal <= upper`` of the balanced 1-norm (:func:`_balanced_norm`).

    Balancing keeps the diagonal and never increases the sum of the off-diagonal
    |entries| (see :func:`_sign_floor`): ``max |a_ii|`` is below the norm and
    ``max |a_ii| + sum_{i != j} |a_ij|`` (with a margin for the rounding of the sums)
    above it. Non-finite entries count as zero, as in the balancing.
    """
    with np.errstate(all="ignore"):
        clean = np.where(np.isfinite(a), np.abs(a), 0.0)
        diag = np.diagonal(clean, axis1=-2, axis2=-1)
        lower = diag.max(axis=-1)
        upper = (lower + (clean.sum(axis=(-2, -1)) - diag.sum(axis=-1))) * (1 + 1e-12)
    return lower, upper


def _sign_floor(a: np.ndarray, smallest: np.ndarray) -> np.ndarray:
    """``_SIGN_GUARD eps ||A||`` (balanced, 1-norm) where it decides a sign, else a bound.

    Balancing keeps the diagonal and never increases the sum of the off-diagonal
    |entries| (every Osborne step lowers it), so ``max |a_ii| + sum_{i != j} |a_ij|``
    bounds the balanced 1-norm. Where the smallest |Re(lambda)| of a matrix lies
    above the floor of that bound no sign is blurred, whatever the exact norm, and
    the bound's floor is returned; elsewhere the matrix is balanced and the exact
    floor returned: the verdicts of balancing every matrix, at a fraction of the cost.
    """
    guard = _SIGN_GUARD * np.finfo(float).eps
    with np.errstate(all="ignore"):
        clean = np.where(np.isfinite(a), np.abs(a), 0.0)
        diag = np.diagonal(clean, axis1=-2, axis2=-1)
        bound = diag.max(axis=-1) + (clean.sum(axis=(-2, -1)) - diag.sum(axis=-1))
        floor = guard * bound * (1 + 1e-12)  # the margin covers the rounding of the sums
    need = ~(smallest > floor)  # NaN included
    if need.any():
        floor[need] = guard * _balanced_norm(a[need])
    return floor


def _check_points(speed: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """The speeds [m/s] at which the unstable count is checked, (P, B), NaN where a
    configuration has fewer: just above vmin (the ``_LOW_PROBES`` fractions of the way
    to the first crossing, then half way, the probe that defines ``stable_at_vmin``),
    half way between consecutive crossings, vmax after the last (unless the last is at
    vmax), and vmax where there is no crossing."""
    batch, width = speed.shape
    found = np.isfinite(speed)
    ncross = found.sum(axis=1)
    first = np.where(ncross > 0, speed[:, 0], vmax) if width else np.full(batch, vmax)
    pts = [vmin + f * (first - vmin) for f in (*_LOW_PROBES, 0.5)]
    for k in range(width):
        nxt = speed[:, k + 1] if k + 1 < width else np.full(batch, np.nan)
        end = np.where(speed[:, k] < vmax * (1 - 1e-9), vmax, np.nan)
        pts.append(np.where(found[:, k], np.where(np.isfinite(nxt), 0.5 * (speed[:, k] + nxt),
                                                  end), np.nan))
    pts.append(np.where(ncross == 0, vmax, np.nan))
    return np.stack(pts)


def _verify(poly: PolyMatrix, speed, slope, hopf, unstable0, after, vmin: float,
            vmax: float, known: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Post-check every configuration's crossings against direct eigenvalues.

    Invariants: (1) the unstable counts lie in [0, n]; (2) the count computed
    directly just above vmin, half way to the first crossing, between
    consecutive crossings and at vmax equals the count the crossings imply;
    (3) at each crossing an eigenvalue of A(V) lies on the imaginary axis to
    ``AXIS_RTOL * ||A(V)||``; (4) the crossing speed is resolvable in double
    precision: ``eps ||A|| cond(lambda) / |dRe/dV| <= SPEED_RTOL * V``.

    ``known``: eigenvalues already computed by the route (``"crossings"``) and the
    counts (``"probe"``) at exactly these speeds (:class:`_Known`); they are used
    instead of computing the same eigenvalues again (the same numbers).

    Returns
    -------
    problem : ndarray of object (B,)
        "" where every check passes, else one line saying which failed.
    near : ndarray (B,)
        Speed [m/s] of the failing crossing or check point.
    """
    batch, width = speed.shape
    n = poly.n
    problem = np.full(batch, "", dtype=object)
    near = np.full(batch, np.nan)
    found = np.isfinite(speed)
    rows = np.arange(batch)
    # (1) impossible counts
    if width:
        impossible = found & ((after < 0) | (after > n))
        col = np.argmax(impossible, axis=1)
        for i in np.nonzero(impossible.any(axis=1))[0]:
            problem[i] = (f"{int(after[i, col[i]])} unstable eigenvalues after the crossing "
                          f"at {speed[i, col[i]]:.6g} m/s, for a model with {n} states")
            near[i] = speed[i, col[i]]
    # (2) counts at check points: just above vmin, between crossings, at vmax
    # the low probes (an eigenvalue may tend to 0 with V, so a blurred sign there is
    # accepted if the count agrees), then the half-way probe that defines
    # stable_at_vmin, the points between crossings and vmax (a blurred sign refuses)
    pts_a = _check_points(speed, vmin, vmax).T
    want_a = np.stack([unstable0] * (len(_LOW_PROBES) + 1)
                      + [after[:, k] for k in range(width)] + [unstable0], axis=1)
    ok = np.isfinite(pts_a)
    # only the points that exist (a configuration with c crossings has 3 + max(c, 1)),
    # and not the half-way probe again where the counts computed it at that very speed
    pr, pc = np.nonzero(ok)
    pv = pts_a[pr, pc]
    a_pts = poly.take(pr)(pv)
    reuse = np.full(pr.shape, -1)
    probe = (known or {}).get("probe")
    if probe is not None:
        half = np.nonzero(pc == len(_LOW_PROBES))[0]
        reuse[half] = probe.get(pr[half], np.zeros(half.size, int), pv[half])
    eigs_ok = _eigvals_reusing(a_pts, reuse, probe)
    got = np.zeros(pts_a.shape, int)
    got[pr, pc] = np.sum(eigs_ok.real > 0, axis=-1)
    # a count is only as good as the sign of every Re(lambda) in it
    floor = np.full(pts_a.shape, np.nan)
    floor[pr, pc] = _sign_floor(a_pts, np.abs(eigs_ok.real).min(axis=-1))
    blur = np.zeros(pts_a.shape, bool)
    blur[pr, pc] = np.any(np.abs(eigs_ok.real) <= floor[pr, pc, None], axis=-1)
    # a blurred low probe counts only if it disagrees (then the start of the range is
    # beyond double precision); a blurred point anywhere else refuses
    blur[:, :len(_LOW_PROBES)] &= (got != want_a)[:, :len(_LOW_PROBES)]
    jb = np.argmax(blur, axis=1)
    for i in np.nonzero(blur.any(axis=1) & (problem == ""))[0]:
        problem[i] = (f"the stability at {pts_a[i, jb[i]]:.6g} m/s cannot be resolved in "
                      f"double precision: conditioning (an eigenvalue's real part is below "
                      f"{floor[i, jb[i]]:.3g} 1/s = {_SIGN_GUARD:g} eps ||A||)")
        near[i] = pts_a[i, jb[i]]
    miss = ok & (got != want_a)
    j = np.argmax(miss, axis=1)
    for i in np.nonzero(miss.any(axis=1) & (problem == ""))[0]:
        problem[i] = (f"{int(got[i, j[i]])} unstable eigenvalues at {pts_a[i, j[i]]:.6g} m/s "
                      f"computed directly, but the crossings found imply "
                      f"{int(want_a[i, j[i]])}")
        near[i] = pts_a[i, j[i]]
    if not width:
        return problem, near
    # (3), (4) at each crossing
    r, c = np.nonzero(found)
    v = speed[r, c]
    a = poly.take(r)(v)
    cross = (known or {}).get("crossings")
    e = _eigvals_reusing(a, cross.get(r, c, v) if cross is not None else np.full(r.shape, -1),
                         cross)
    is_hopf = hopf[r, c]
    mag = np.abs(e)
    upper = e.imag > 1e-6 * mag  # relative to each eigenvalue: stiff modes do not mask it
    realish = np.abs(e.imag) <= 1e-6 * mag
    score = np.where(is_hopf[:, None], np.where(upper, np.abs(e.real), np.inf),
                     np.where(realish, mag, np.inf))
    k = np.argmin(score, axis=1)
    lam = e[np.arange(len(r)), k]
    scored = np.isfinite(score[np.arange(len(r)), k])
    slope_c = np.abs(slope[r, c])
    # the balanced norm only where it can change a verdict: where the lower bound puts
    # lambda on the axis and the upper bound makes the speed resolvable even for
    # cond(lambda) = 1e3, both checks pass whatever the exact norm (no message quotes it)
    lower, upper = _norm_bounds(a)
    with np.errstate(all="ignore"):
        decided = scored & (np.abs(lam.real) <= AXIS_RTOL * np.maximum(lower, 1e-300)) & \
            (1e3 * (np.finfo(float).eps * upper / slope_c) <= SPEED_RTOL * v)
    norm = upper.copy()  # stands for the exact norm only where it decides nothing
    if not decided.all():
        norm[~decided] = _balanced_norm(a[~decided])
    on_axis = scored & (np.abs(lam.real) <= AXIS_RTOL * np.maximum(norm, 1e-300))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        dv = np.finfo(float).eps * norm / slope_c  # cond(lambda) = 1 for now
    # the eigenvalue condition number 1/|u^H v| (unit left/right null vectors of
    # A - lambda I), only where a condition number up to 1e3 could matter
    need = np.nonzero(~(1e3 * dv <= SPEED_RTOL * v))[0]
    if need.size:
        shifted = a[need].astype(complex) - lam[need, None, None] * np.eye(n)
        with np.errstate(all="ignore"):
            u_mat, _sv, vh = np.linalg.svd(np.where(np.isfinite(shifted), shifted, 0))
        cos = np.abs(np.einsum("ki,ki->k", u_mat[:, :, -1].conj(), vh[:, -1, :].conj()))
        dv[need] = dv[need] / np.maximum(cos, 1e-300)
    resolvable = np.isfinite(dv) & (dv <= SPEED_RTOL * v)
    for idx in np.nonzero(~on_axis | ~resolvable)[0]:
        i = r[idx]
        if problem[i]:
            continue
        if not on_axis[idx]:
            problem[i] = (f"no eigenvalue on the imaginary axis at the crossing reported at "
                          f"{v[idx]:.6g} m/s (closest Re = {lam[idx].real:.3g} 1/s, "
                          f"||A|| = {norm[idx]:.3g} 1/s)")
        else:
            problem[i] = (f"the crossing near {v[idx]:.6g} m/s cannot be resolved in double "
                          f"precision: conditioning (||A|| = {norm[idx]:.3g} 1/s against "
                          f"|lambda| = {abs(lam[idx]):.3g} 1/s; speed uncertain by "
                          f"+-{dv[idx]:.2g} m/s)")
        near[i] = v[idx]
    del rows
    return problem, near


# --------------------------------------------------------------------------- engine
_OVERFLOW_TEXT = (f"the linearisation A(V) is not finite or beyond {MAX_ENTRY:g} (its products "
                  "overflow): the parameters are beyond double precision: conditioning")


def _representable(poly: PolyMatrix, vmax: float) -> np.ndarray:
    """Per system of the batch: every entry of ``A_k V**k`` up to ``vmax`` finite and below
    :data:`MAX_ENTRY` (the engine computes with it in double precision)."""
    finite = np.ones(poly.batch, bool)
    reach = max(vmax, 1.0)
    with np.errstate(all="ignore"):
        for k, a in poly.coefficients.items():
            big = np.abs(a).max(axis=(-2, -1), initial=0.0) * reach ** max(k, 0)
            finite &= np.isfinite(a).all(axis=(-2, -1)) & (big < MAX_ENTRY)
    return finite


def critical_speeds_batch(poly: PolyMatrix, *, vmin: float = 0.0, vmax: float = 200.0,
                          method: Method = "bialternate", charpoly: np.ndarray | None = None,
                          refine: bool = True, check: bool = True,
                          on_unresolved: Literal["raise", "flag"] = "raise") -> CriticalBatch:
    """Every stability-boundary crossing in (vmin, vmax] for a batch of systems.

    Parameters
    ----------
    poly : PolyMatrix
        Batch of linearisations ``A(V)``.
    vmin, vmax : float
        Speed range [m/s], ``0 <= vmin < vmax <= MAX_SPEED``.
    method : {"bialternate", "hurwitz", "general", "routh"}
        Route to the crossing speeds (see module docstring). ``"general"``
        uses only evaluations of A(V) (adaptive bracketing of every
        eigenvalue, then Brent refinement to 1e-10 m/s), for models whose
        linearisation is not polynomial in V; it is slower. ``"routh"``, the
        fastest for large batches, works on the characteristic polynomial alone
        (:mod:`shimmylab.linear.routh`), checks every answer against
        eigenvalues of A(V) (see :func:`_routh_batch`) and hands the
        configurations it cannot decide to ``"bialternate"``.
    charpoly : ndarray, optional
        Characteristic-polynomial coefficients, needed for ``method="hurwitz"``
        and ``"routh"`` (:meth:`Model.charpoly_speed_coefficients`).
    refine : bool
        Newton-refine each root on the crossing eigenvalue (default). With
        False the candidate speeds are returned as the route found them, which
        lets tests compare the routes independently (the post-checks are then
        skipped). The Routh route refines its roots on the polynomial itself;
        ``refine`` applies to the configurations it hands on.
    check : bool
        Post-check every answer against direct eigenvalue computations (see
        :func:`_verify`); a configuration that fails is solved again by the
        general route (direct eigenvalues) and checked again.
    on_unresolved : {"raise", "flag"}
        A configuration that still fails: raise :class:`UnresolvedError` (an
        :class:`InputError`, the default), or return it with ``resolved``
        False, NaN crossings and the reason in ``problem``.

    Returns
    -------
    CriticalBatch

    Notes
    -----
    The coefficient matrices are balanced first (:func:`balance`); a row with
    non-finite coefficients (an overflow in the model's quantities) is
    unresolved; a range wider than 1e4 m/s is cut into panels (:data:`PANEL_RATIO`).
    """
    _check_method(method)
    check_speed_range(vmin, vmax)
    if method == "routh":
        return _routh_batch(poly, charpoly, vmin, vmax, refine=refine, check=check,
                            on_unresolved=on_unresolved)
    batch = poly.batch
    finite = _representable(poly, vmax)
    if not finite.all():  # computed on zeros, reported as unresolved
        stand_in = {k: np.zeros((poly.n, poly.n)) for k in poly.coefficients}
        stand_in[min(k for k in poly.coefficients if k >= 0) if any(
            k >= 0 for k in poly.coefficients) else 0] = -np.eye(poly.n)
        poly = PolyMatrix({k: np.where(finite[:, None, None], poly.coefficients.get(
            k, np.zeros_like(next(iter(poly.coefficients.values())))), stand_in[k])
                           for k in stand_in})
    poly = balance(poly, min(0.5 * (vmin + vmax), PANEL_RATIO))
    # eigenvalues the route and the counts compute at the speeds the post-check looks at
    known: dict | None = {} if check and refine else None
    speed, freq, slope, hopf, over = _route(poly, vmin, vmax, method, charpoly, refine,
                                            known=known)
    unstable0, after = _counts(poly, speed, slope, hopf, vmin, vmax, known=known)
    problem = np.full(batch, "", dtype=object)
    near = np.full(batch, np.nan)
    fallback = np.zeros(batch, bool)
    if check and refine:
        problem, near = _verify(poly, speed, slope, hopf, unstable0, after, vmin, vmax,
                                known=known)
        problem[over] = _BUDGET_TEXT
        retry = np.nonzero((problem != "") & finite)[0] if method != "general" else \
            np.zeros(0, int)
        if retry.size:
            sub = poly.take(retry)
            gspeed, gfreq, gslope, ghopf, gover = _general_batch(sub, vmin, vmax)
            g = _dedupe(gspeed, gfreq, gslope, ghopf, vmax)
            gwidth = int(np.max(np.sum(np.isfinite(g[0]), axis=1), initial=0))
            g = tuple(x[:, :gwidth] for x in g)
            g0, gafter = _counts(sub, g[0], g[2], g[3], vmin, vmax)
            gprob, _gnear = _verify(sub, g[0], g[2], g[3], g0, gafter, vmin, vmax)
            gprob[gover] = _BUDGET_TEXT
            good = gprob == ""
            if good.any():
                rows = retry[good]
                speed, freq, slope, hopf, after = _merged(
                    (speed, freq, slope, hopf, after), rows,
                    tuple(x[good] for x in (*g[:4], gafter)))
                unstable0[rows] = g0[good]
                problem[rows] = ""
                fallback[rows] = True
            worse = ~good & np.array(["conditioning" in str(t) for t in gprob], bool)
            problem[retry[worse]] = gprob[worse]
            near[retry[worse]] = _gnear[worse]
        problem[~finite] = _OVERFLOW_TEXT
        near[~finite] = np.nan
    resolved = problem == ""
    if not resolved.all():
        if on_unresolved == "raise":
            bad = np.nonzero(~resolved)[0]
            raise UnresolvedError(bad, [str(problem[i]) for i in bad],
                                  [float(near[i]) for i in bad])
        speed[~resolved], freq[~resolved], slope[~resolved] = np.nan, np.nan, np.nan
    width = int(np.max(np.sum(np.isfinite(speed), axis=1), initial=0))
    speed, freq, slope, hopf, after = (x[:, :width] for x in (speed, freq, slope, hopf, after))
    return CriticalBatch(speed=speed, frequency=freq, slope=slope, hopf=hopf,
                         stable_at_vmin=unstable0 == 0, unstable_after=after,
                         vmin=float(vmin), vmax=float(vmax), resolved=resolved,
                         problem=problem, fallback=fallback, by_routh=np.zeros(batch, bool))


#: ``method="routh"``: an eigenvalue of A(V) is a root of the characteristic polynomial
#: when ``|p(lambda)|`` is below this fraction of ``sum_k |a_k| |lambda|**(n-k)``
#: (measured on 3000 random gears of each preset at 0.7-150 m/s: at most 6e-9, Table 2's
#: stiff modes at 0.7 m/s; below 3e-13 for the others)
_CHARPOLY_RTOL = 1e-8
#: ``method="routh"``: a crossing speed is accepted when the eigenvalue of A at it lies
#: within this fraction of the speed (times ``|d Re/dV|``) of the axis, and its
#: frequency within this fraction of ``|lambda|`` of the one found
_ROUTH_SPEED_RTOL = 1e-10


def _routh_batch(poly: PolyMatrix, charpoly: np.ndarray | None, vmin: float, vmax: float, *,
                 refine: bool, check: bool, on_unresolved: str) -> CriticalBatch:
    """``critical_speeds_batch(method="routh")``: the characteristic-polynomial route.

    :func:`shimmylab.linear.routh.routh_crossings` finds the crossings; Routh counts
    then give the unstable count just above vmin (the half-way probe) and check the
    count the crossings imply at the low probes, between crossings and at vmax (there
    clear of the sign floor ``_SIGN_GUARD eps ||A||``). With ``check``, eigenvalues of
    A(V) check each answer by an independent route (:func:`_routh_certificate`): the
    polynomial is A's at ``D + 1`` speeds (:data:`_CHARPOLY_RTOL`), the direct counts
    at vmax (with ``D + 1`` crossings, the Routh count there) and at each crossing fix
    every count and direction, and each crossing's
    eigenvalue lies on the axis (:data:`AXIS_RTOL`, and within
    :data:`_ROUTH_SPEED_RTOL` of the speed to first order) at the frequency found,
    its speed resolvable (:data:`SPEED_RTOL`, for a condition number up to 1e3). A
    configuration that fails any of these, or that the route could not decide, is
    solved by the bialternate route with its own checks.
    """
    if charpoly is None:
        raise ValueError("method='routh' needs the charpoly coefficients")
    cp = np.asarray(charpoly, dtype=float)
    batch, n = poly.batch, poly.n
    if cp.ndim != 3 or cp.shape[:2] != (batch, n + 1):
        raise ValueError(f"charpoly has shape {cp.shape}; expected ({batch}, {n + 1}, D + 1)")
    cp = trim_degree(cp)
    certain = _representable(poly, vmax) & (vmax <= PANEL_RATIO)
    with np.errstate(all="ignore"):
        rc = routh_crossings(np.where(certain[:, None, None], cp, np.nan), vmin, vmax)
    certain &= rc.certain
    speed, freq, slope, hopf = rc.speed, rc.frequency, rc.slope, rc.hopf
    found = np.isfinite(speed)
    # a crossing within the bialternate route's end tolerance of vmin or vmax is its to
    # decide (it drops one that close to vmin): both routes then give one answer
    tol_v = _end_tolerance(vmin, vmax)
    with np.errstate(invalid="ignore"):
        certain &= ~(found & ((speed <= vmin + 10 * tol_v) | (speed >= vmax - 10 * tol_v))
                     ).any(axis=1)
    # Routh counts at the engine's check points: the low probes (an undecided one is
    # skipped: an eigenvalue may tend to 0 with V), the probe, between crossings and at
    # vmax (there no root may lie within the engine's sign floor of the axis, as for
    # eigenvalues of A: else it is not decided)
    at = _check_points(speed, vmin, vmax)                                 # (P, B)
    low = len(_LOW_PROBES)
    probe = at[low]
    ok = np.isfinite(at) & certain
    pr, pb = np.nonzero(ok)
    count, decided = (np.zeros(at.shape, int), np.zeros(at.shape, bool))
    if pr.size:
        v = at[pr, pb]
        a, size = charpoly_at(cp[pb], v)
        count[pr, pb], decided[pr, pb] = unstable_count(a, size)
        strict = pr > low
        if strict.any():
            _lower, upper = _norm_bounds(poly.take(pb[strict])(v[strict]))
            count[pr[strict], pb[strict]], decided[pr[strict], pb[strict]] = clear_count(
                a[:, strict], size[:, strict], _SIGN_GUARD * np.finfo(float).eps * upper)
    unstable0 = count[low]
    after = _after(unstable0, speed, slope, hopf)
    want = np.concatenate([np.broadcast_to(unstable0, (1 + low, batch)), after.T,
                           unstable0[None, :]])
    skip = np.zeros(at.shape, bool)
    skip[:low] = True
    bad = ok & ((decided & (count != want)) | (~decided & ~skip))
    certain &= ~bad.any(axis=0) & ~(found & ((after < 0) | (after > n))).any(axis=1)
    if check:
        passed, direct = _routh_certificate(poly, cp, certain, probe, unstable0, speed, freq,
                                            slope, hopf, after, vmin, vmax)
        certain &= passed
        freq = np.where(np.isfinite(direct), direct, freq)  # A's eigenvalue: the digits of
        #                                                     the bialternate route's
    by_routh = certain.copy()
    problem = np.full(batch, "", dtype=object)
    fallback = np.zeros(batch, bool)
    rest = np.nonzero(~certain)[0]
    if rest.size:
        try:
            other = critical_speeds_batch(poly.take(rest), vmin=vmin, vmax=vmax,
                                          method="bialternate", refine=refine, check=check,
                                          on_unresolved=on_unresolved)  # type: ignore[arg-type]
        except UnresolvedError as exc:  # the rows of the whole batch, as one route's would be
            raise UnresolvedError(rest[exc.rows], exc.problems, exc.speeds) from None
        speed, freq, slope, hopf, after = _merged(
            (speed, freq, slope, hopf, after), rest,
            (other.speed, other.frequency, other.slope, other.hopf, other.unstable_after))
        unstable0[rest] = np.where(other.stable_at_vmin, 0, 1)
        problem[rest] = other.problem
        fallback[rest] = other.fallback
    resolved = problem == ""  # only the bialternate route's rows can be unresolved
    w = int(np.max(np.sum(np.isfinite(speed), axis=1), initial=0))
    return CriticalBatch(speed=speed[:, :w], frequency=freq[:, :w], slope=slope[:, :w],
                         hopf=hopf[:, :w], stable_at_vmin=unstable0 == 0,
                         unstable_after=after[:, :w], vmin=float(vmin), vmax=float(vmax),
                         resolved=resolved, problem=problem, fallback=fallback,
                         by_routh=by_routh)


def _routh_certificate(poly: PolyMatrix, cp: np.ndarray, rows_ok: np.ndarray, probe, unstable0,
                       speed, freq, slope, hopf, after, vmin: float, vmax: float
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues of A(V) against the Routh route's answer (see :func:`_routh_batch`).

    The speeds looked at: every crossing, the probe where there is no crossing, the
    end of the range where the row has fewer than ``D + 1`` crossings, and Chebyshev
    points of the range until each row has seen ``D + 1`` speeds (D the polynomial's
    degree in V: it is then A's everywhere). The counts are checked at the end (the
    count after the last crossing; with ``D + 1`` crossings the polynomial is A's and
    its Routh count there, clear of the sign floor, is the count: :func:`_routh_batch`
    checks it) and at each crossing (the count of the other eigenvalues is the lower
    of the two sides'); from the end backwards these fix every count and direction.

    Returns, per configuration, whether every check passed (False where ``rows_ok`` is),
    and the frequency [Hz] of A's eigenvalue at each crossing (NaN where not computed).
    """
    batch, n = poly.batch, poly.n
    degree = cp.shape[2] - 1
    found = np.isfinite(speed) & rows_ok[:, None]
    ncross = found.sum(axis=1)
    last = np.where(ncross > 0, after[np.arange(batch), np.maximum(ncross - 1, 0)]
                    if speed.shape[1] else 0, unstable0)
    # speeds seen: the crossings, and the end unless there are D + 1 crossings; or the
    # probe and the end
    end = ncross < degree + 1
    short = np.maximum(degree + 1 - np.maximum(ncross, 1) - end, 0)
    m = int(short.max(initial=0))
    fill = vmin + (vmax - vmin) * (1 - np.cos(np.pi * (np.arange(m) + 0.5) / max(m, 1))) / 2
    cols = [np.where(ncross == 0, probe, np.nan)[:, None],
            np.where(end, vmax, np.nan)[:, None], speed,
            *(np.where(short > j, f, np.nan)[:, None] for j, f in enumerate(fill))]
    at = np.concatenate(cols, axis=1)
    at[~rows_ok] = np.nan
    kind = np.concatenate([np.zeros((batch, 1), int), np.ones((batch, 1), int),
                           np.full(speed.shape, 2), np.full((batch, len(fill)), 3)], axis=1)
    r, k = np.nonzero(np.isfinite(at))
    v = at[r, k]
    ok = rows_ok.copy()
    direct = np.full(speed.shape, np.nan)
    if not r.size:
        return ok, direct
    a_mat = poly.take(r)(v)
    e = np.linalg.eigvals(a_mat)                                           # (M, n)
    # (1) every eigenvalue is a root of the polynomial at that speed
    coef, _size = charpoly_at(cp[r], v)
    with np.errstate(all="ignore"):
        et = np.ascontiguousarray(e.T)  # (n, M): the batch innermost, for speed
        at_abs = np.abs(et)
        val, mag = np.zeros(et.shape, complex), np.zeros(et.shape)
        for i in range(n + 1):
            val = val * et + coef[i]
            mag = mag * at_abs + np.abs(coef[i])
        fail = ~(np.abs(val) <= _CHARPOLY_RTOL * mag).all(axis=0)
    kinds = kind[r, k]
    # (2) the direct count at the probe (= the count just above vmin) and at the end
    # (= after the last crossing), every sign clear of the rounding floor
    counted = kinds <= 1
    small = np.abs(e.real).min(axis=1)
    floor = np.full(r.size, np.inf)
    if counted.any():
        floor[counted] = _sign_floor(a_mat[counted], small[counted])
    want = np.where(kinds == 0, unstable0[r], last[r])
    fail |= counted & ((small <= floor) | (np.sum(e.real > 0, axis=1) != want))
    cross = kinds == 2
    if cross.any():
        ci = np.nonzero(cross)[0]
        rr, kk = r[ci], k[ci] - 2
        omega = 2 * np.pi * freq[rr, kk]
        ec = e[ci]
        rows_c = np.arange(ci.size)
        # (3) the count of the other eigenvalues (the crossing ones removed: the nearest
        # to i omega, and for a pair its conjugate) is the lower of the two sides'
        rest = np.ones(ec.shape, bool)
        near = np.argmin(np.abs(ec - 1j * omega[:, None]), axis=1)
        rest[rows_c, near] = False
        pair = hopf[rr, kk]
        mirror = np.argmin(np.where(rest, np.abs(ec + 1j * omega[:, None]), np.inf), axis=1)
        rest[rows_c[pair], mirror[pair]] = False
        before = np.where(kk == 0, unstable0[rr], after[rr, np.maximum(kk - 1, 0)])
        others = np.where(rest, np.abs(ec.real), np.inf).min(axis=1)
        floor_c = _sign_floor(a_mat[ci], np.where(np.isfinite(others), others, 0.0))
        fail[ci] |= (np.sum(rest & (ec.real > 0), axis=1) != np.minimum(before, after[rr, kk])) \
            | (np.isfinite(others) & (others <= floor_c))
        # (4) an eigenvalue on the axis at the frequency found, and a speed resolvable
        # in double precision
        lam = ec[rows_c, near]
        lower, upper = _norm_bounds(a_mat[ci])
        with np.errstate(all="ignore"):
            on_axis = np.abs(lam.real) <= AXIS_RTOL * np.maximum(lower, 1e-300)
            # the speed to first order from the eigenvalue's distance to the axis: as
            # accurate as the bialternate route's Newton-refined speeds
            on_axis &= np.abs(lam.real) <= _ROUTH_SPEED_RTOL * v[ci] * np.abs(slope[rr, kk])
            same = np.abs(np.abs(lam.imag) - omega) <= _ROUTH_SPEED_RTOL * np.maximum(
                np.abs(lam), 1e-300)
            dv = 1e3 * np.finfo(float).eps * upper / np.abs(slope[rr, kk])
            resolvable = np.isfinite(dv) & (dv <= SPEED_RTOL * v[ci])
        fail[ci] |= ~(on_axis & same & resolvable & (pair == (omega > 0)))
        direct[rr, kk] = np.where(pair, np.abs(lam.imag) / (2 * np.pi), 0.0)
    ok[r[fail]] = False
    return ok, direct


def model_crossings(model: Model, params: Mapping[str, Any], options: Mapping[str, str], *,
                    vmin: float, vmax: float, method: Method = "routh",
                    on_unresolved: Literal["raise", "flag"] = "raise") -> CriticalBatch:
    """Every crossing of a batch of parameter sets of one model (the studies' engine).

    Builds the linearisations (and, for ``method="routh"`` or ``"hurwitz"``, the
    characteristic polynomials) and calls :func:`critical_speeds_batch`.

    Parameters
    ----------
    model : Model
    params : mapping of str to ndarray
        Parameter name -> values (SI units), arrays of one length B.
    options : mapping of str to str
    vmin, vmax : float
        Speed range [m/s].
    method : {"routh", "bialternate", "hurwitz", "general"}
        Route (default ``"routh"``, the fastest for a batch; it hands what it cannot
        decide to ``"bialternate"``).
    on_unresolved : {"raise", "flag"}
        As :func:`critical_speeds_batch`.

    Returns
    -------
    CriticalBatch
    """
    with np.errstate(all="ignore"):  # an overflow is the engine's to flag
        poly = model.linear_coefficients(params, options)
        charpoly = (model.charpoly_speed_coefficients(params, options)
                    if method in ("routh", "hurwitz") else None)
        return critical_speeds_batch(poly, vmin=vmin, vmax=vmax, method=method,
                                     charpoly=charpoly, on_unresolved=on_unresolved)


def _check_method(method: str) -> None:
    if method not in get_args(Method):
        raise InputError(f"method: {method!r} is not a route; "
                         f"{', '.join(get_args(Method))}")


def _merged(mine: tuple[np.ndarray, ...], rows: np.ndarray, theirs: tuple[np.ndarray, ...]
            ) -> tuple[np.ndarray, ...]:
    """``(speed, frequency, slope, hopf, unstable_after)`` with ``rows`` replaced by another
    route's answers for them, both padded to the wider."""
    width = max(mine[0].shape[1], theirs[0].shape[1])
    fills = (np.nan, np.nan, np.nan, False, 0)
    out = tuple(_pad(x, width, f) for x, f in zip(mine, fills, strict=True))
    for o, t, f in zip(out, theirs, fills, strict=True):
        o[rows] = _pad(t, width, f)
    return out


def _pad(x: np.ndarray, width: int, fill) -> np.ndarray:
    if x.shape[1] >= width:
        return x.copy()
    return np.concatenate([x, np.full((x.shape[0], width - x.shape[1]), fill, x.dtype)],
                          axis=1)


def _dedupe(speed, freq, slope, hopf, vmax, *extra):
    """Sort crossings by speed and drop duplicates of the same crossing.

    ``extra``: more (B, K) arrays that follow the same order (returned after hopf).
    """
    order = np.argsort(np.where(np.isfinite(speed), speed, np.inf), axis=1, kind="stable")
    speed, freq, slope, hopf, *extra = (np.take_along_axis(x, order, axis=1)
                                        for x in (speed, freq, slope, hopf, *extra))
    scale = np.maximum(max(1.0, min(vmax, PANEL_RATIO)), np.abs(speed[:, 1:]))
    same = (np.abs(np.diff(speed, axis=1)) <= _DEDUPE_SPEED_RTOL * scale) & \
        (np.abs(np.diff(freq, axis=1)) <= _DEDUPE_FREQ_RTOL * (1 + np.abs(freq[:, 1:]))) & \
        (hopf[:, 1:] == hopf[:, :-1])
    drop = np.concatenate([np.zeros((speed.shape[0], 1), bool), same], axis=1)
    speed = np.where(drop, np.nan, speed)
    order = np.argsort(np.where(np.isfinite(speed), speed, np.inf), axis=1, kind="stable")
    return tuple(np.take_along_axis(x, order, axis=1)
                 for x in (speed, freq, slope, hopf, *extra))


def speed_range(gear: Gear, vmin: float | None = None, vmax: float | None = None, *,
                names: tuple[str, str] = ("vmin", "vmax")) -> tuple[float, float]:
    """``(vmin, vmax)`` with unset ends taken from the model's default range, checked.

    ``names``: the options the two ends were given as, for the error message.

    Parameters
    ----------
    gear : Gear
        The gear whose model gives the default range.
    vmin, vmax : float, optional
        Speed range [m/s]; None takes the model's end.
    names : tuple of str
        The options (or parameters) the two ends were given as.
    """
    lo, hi = gear.model.speed_range
    return check_speed_range(lo if vmin is None else vmin, hi if vmax is None else vmax, names)


def _where(gear: Gear) -> str:
    return f"{gear.source} (with --set)" if gear.overrides else gear.source


def suspect_parameter(gear: Gear) -> tuple[str, float]:
    """The parameter most likely to make a gear badly conditioned: (name, value).

    Among the values set on the command line, the one moved furthest (in
    orders of magnitude) from the source's own value; without any, the value
    furthest from 1 in orders of magnitude.
    """
    values = gear.values()
    ranked: list[tuple[float, str]] = []
    if gear.overrides:
        try:
            given = load_source(gear.source).values()
        except (InputError, OSError):
            given = {}
        for name, v in gear.overrides.items():
            ref = given.get(name)
            if v and ref:
                ranked.append((abs(math.log10(abs(v) / abs(ref))), name))
            else:
                ranked.append((abs(math.log10(abs(v))) if v else 0.0, name))
    if not ranked:
        ranked = [(abs(math.log10(abs(v))), k) for k, v in values.items() if v]
    name = max(ranked)[1] if ranked else next(iter(values))
    return name, float(values.get(name, gear.overrides.get(name, float("nan"))))


def linearise(gear: Gear) -> PolyMatrix:
    """The linearisation A(V) of a gear, or an :class:`InputError` saying why not.

    Extreme parameter values (``R = 1e300``, ``m = 1e-300``) overflow or make the
    mass matrix numerically singular; the error names the parameter that is the
    likeliest cause and says it is beyond double precision, instead of a
    LinAlgError or OverflowError.

    Parameters
    ----------
    gear : Gear
        The gear.
    """
    try:
        with np.errstate(all="ignore"):
            poly = linearisation(gear)
    except (np.linalg.LinAlgError, OverflowError, FloatingPointError, ZeroDivisionError) as exc:
        name, value = suspect_parameter(gear)
        raise InputError(f"{_where(gear)}: {name} = {value:g}: the linearisation cannot be "
                         f"computed in double precision: conditioning ({exc})") from None
    if not all(np.isfinite(a).all() for a in poly.coefficients.values()):
        name, value = suspect_parameter(gear)
        raise InputError(f"{_where(gear)}: {name} = {value:g}: the linearisation A(V) "
                         "overflows double precision: conditioning")
    return poly


def check_precision(gear: Gear, *, vmin: float | None = None,
                    vmax: float | None = None) -> PolyMatrix:
    """The linearisation A(V) if the engine can compute with it up to ``vmax``; else refuse.

    The double-precision checks of :func:`critical_speeds`, without computing
    any crossing: :func:`linearise`, then the entry bound of
    :func:`critical_speeds_batch` (every ``|A_k| vmax**k`` finite and below
    :data:`MAX_ENTRY`), refused with the same message (``Ks = 1e200``,
    ``m = 1e-320``: the parameters are beyond double precision).

    Parameters
    ----------
    gear : Gear
        The gear.
    vmin, vmax : float, optional
        Speed range [m/s]; unset ends come from the model's default range.

    Returns
    -------
    PolyMatrix
        The linearisation.

    Raises
    ------
    InputError
        The range is invalid, or the parameters are beyond double precision.
    """
    vmin, vmax = speed_range(gear, vmin, vmax)
    poly = linearise(gear)
    if not _representable(poly, vmax).all():
        raise _unresolved(gear, poly, UnresolvedError([0], [_OVERFLOW_TEXT], [math.nan]),
                          vmin, vmax, "bialternate")
    return poly


def has_inverse_speed(poly: PolyMatrix) -> bool:
    """True if A(V) has 1/V terms (it is then not defined at V = 0)."""
    return any(k < 0 and np.any(a != 0) for k, a in poly.coefficients.items())


def _unresolved(gear: Gear, poly: PolyMatrix, exc: UnresolvedError, vmin: float,
                vmax: float, method: str) -> InputError:
    """The one-line refusal of :func:`critical_speeds`, naming what the user should change.

    The speed range when the failure sits past the first panel (1e4 m/s) or the
    general route ran out of its budget over a wide range; otherwise the
    parameter likeliest to make the gear badly conditioned (:func:`suspect_parameter`).
    """
    problem = exc.problems[0]
    near = exc.speeds[0] if math.isfinite(exc.speeds[0]) else min(vmax, PANEL_RATIO)
    route = "" if method == "bialternate" else f"method {method!r}: "
    span = f"vmin/vmax ({vmin:g} to {vmax:g} m/s)"
    # is the gear itself badly conditioned (at a speed of its own default range)?
    lo, hi = gear.model.speed_range
    ref = 0.5 * (lo + hi) if hi > 0 else 1.0
    norm, small = _spread(poly, ref)
    ratio = norm / small if small > 0 else math.inf
    # a well-scaled gear with an oscillating mode on the axis all along: undamped, not
    # badly conditioned (thota-7dof with cbeta = 0)
    undamped = _on_axis_throughout(poly, vmin, vmax) if ratio <= _GEAR_SPREAD else None
    if undamped is not None:
        return InputError(f"{_where(gear)}: a mode stays on the imaginary axis at every speed "
                          f"({undamped:.4g} Hz, Re(lambda) = 0 to {_SIGN_GUARD:g} eps ||A|| "
                          f"across {vmin:g} to {vmax:g} m/s: a degree of freedom without "
                          f"damping?); its stability is marginal and cannot be decided")
    if problem == _BUDGET_TEXT or (ratio <= _GEAR_SPREAD and "overflow" not in problem):
        advice = "narrow the range" if vmax > PANEL_RATIO else "choose another range"
        return InputError(f"{span}: {route}the crossings cannot be resolved in double "
                          f"precision over this range ({problem}); {advice}")
    norm, small = _spread(poly, near)
    if ratio > _GEAR_SPREAD or "conditioning" in problem:
        name, value = suspect_parameter(gear)
        detail = problem if "conditioning" in problem else (
            f"the crossings cannot be resolved in double precision: conditioning "
            f"(||A|| = {norm:.3g} 1/s against eigenvalues down to {small:.3g} 1/s; {problem})")
        return InputError(f"{_where(gear)}: {route}{name} = {value:g}: {detail}")
    return InputError(f"{_where(gear)}: {route}the crossings cannot be resolved in double "
                      f"precision ({problem})")


def _on_axis_throughout(poly: PolyMatrix, vmin: float, vmax: float) -> float | None:
    """The frequency [Hz] of an eigenvalue on the imaginary axis (within the sign floor) at
    a quarter, half and three quarters of the range, the same mode at all three (its
    frequency within 1 %); None if there is none."""
    speeds = vmin + np.array([0.25, 0.5, 0.75]) * (min(vmax, PANEL_RATIO) - vmin)
    with np.errstate(all="ignore"):
        a = poly.take(np.zeros(3, int))(speeds)
        if not np.all(np.isfinite(a)):
            return None
        eigs = np.linalg.eigvals(a)
        floor = _SIGN_GUARD * np.finfo(float).eps * _balanced_norm(a)
    # oscillating modes only: a zero eigenvalue (0 Hz) is not an undamped oscillation
    on = [np.abs(e.imag[(np.abs(e.real) <= f) & (np.abs(e.imag) > f)]) / (2 * np.pi)
          for e, f in zip(eigs, floor, strict=True)]
    for freq in on[0]:
        if all(np.any(np.abs(o - freq) <= 0.01 * max(freq, 1e-12)) for o in on[1:]):
            return float(freq)
    return None


#: ``||A|| / min |lambda|`` above which a gear itself (at a speed of its default range)
#: counts as badly conditioned, and a refusal blames its parameters, not the range
_GEAR_SPREAD = 1e6


def _spread(poly: PolyMatrix, speed: float) -> tuple[float, float]:
    """(balanced ||A(V)||, smallest nonzero |lambda|) at one speed (inf, 0 if not finite)."""
    with np.errstate(all="ignore"):
        a = poly(np.array([float(speed)]))
        if not np.isfinite(a).all():
            return math.inf, 0.0
        eigs = np.abs(np.linalg.eigvals(a))[0]
    small = float(eigs[eigs > 0].min()) if np.any(eigs > 0) else 0.0
    return float(_balanced_norm(a)[0]), small


def critical_speeds(gear: Gear, *, vmin: float | None = None, vmax: float | None = None,
                    method: Method = "bialternate",
                    nonlinear: bool = True) -> CriticalSpeedResult:
    """Every stability-boundary crossing of one gear in ``(vmin, vmax]``.

    Parameters
    ----------
    gear : Gear
        A loaded source (:func:`shimmylab.load_source`).
    vmin, vmax : float, optional
        Speed range [m/s]; unset ends come from the model's default range
        (``Model.speed_range``).
    method : {"bialternate", "hurwitz", "general", "routh"}
        Route to the crossing speeds (see :func:`critical_speeds_batch`).
    nonlinear : bool
        Also classify each Hopf crossing (first Lyapunov coefficient).

    Returns
    -------
    CriticalSpeedResult

    Raises
    ------
    InputError
        The range is invalid, or the crossings fail the engine's post-checks
        (:func:`critical_speeds_batch`): the message names the parameter or the
        range to change and the cause (conditioning).

    Examples
    --------
    >>> from shimmylab import load_source, critical_speeds
    >>> r = critical_speeds(load_source("xiao2025-table1"), vmax=200)
    >>> round(r.critical_speed_m_s, 2)
    151.61
    """
    _check_method(method)
    vmin, vmax = speed_range(gear, vmin, vmax)
    poly = linearise(gear)
    charpoly = None
    if method in ("hurwitz", "routh"):
        with np.errstate(all="ignore"):
            charpoly = gear.model.charpoly_speed_coefficients(gear.values(), gear.options)
    try:
        with np.errstate(all="ignore"):
            batch = critical_speeds_batch(poly, vmin=vmin, vmax=vmax, method=method,
                                          charpoly=charpoly)
    except UnresolvedError as exc:
        raise _unresolved(gear, poly, exc, vmin, vmax, method) from None
    except np.linalg.LinAlgError as exc:
        name, value = suspect_parameter(gear)
        raise InputError(f"{_where(gear)}: {name} = {value:g}: the crossings cannot be "
                         f"computed in double precision: conditioning ({exc})") from None
    crit = batch.critical_speed[0]
    crossings = [replace(c, mode=crossing_mode(gear, poly, c)) for c in batch.crossings(0)]
    if nonlinear:
        crossings = [replace(c, **cast(dict[str, Any], dict(zip(
                         ("criticality", "lyapunov_coefficient"), criticality(gear, c.speed_m_s),
                         strict=True))))
                     if c.kind == "hopf" else c for c in crossings]
    return CriticalSpeedResult(
        model=gear.model.name, source=gear.source, options=dict(gear.options),
        speed_range_m_s=(float(vmin), float(vmax)),
        stable_at_vmin=bool(batch.stable_at_vmin[0]), crossings=crossings,
        critical_speed_m_s=None if np.isnan(crit) else float(crit),
        critical_frequency_hz=None if np.isnan(crit) else float(batch.critical_frequency[0]),
        method=method, equilibrium=equilibrium(gear),
        note=("the requested route failed its checks against direct eigenvalues; the "
              "crossings are from the general route (direct eigenvalues), which passed them")
        if batch.fallback[0] else "")


def crossing_mode(gear: Gear, poly: PolyMatrix, crossing: Crossing) -> str:
    """The label of the mode that crosses (its shape's dominant degree of freedom).

    Parameters
    ----------
    gear : Gear
        The gear.
    poly : PolyMatrix
        Its linearisation (batch of one).
    crossing : Crossing
        A crossing of this gear.

    Returns
    -------
    str
    """
    a = poly(np.array([crossing.speed_m_s]))[0]
    lam = 2j * np.pi * crossing.frequency_hz
    return mode_shapes(gear, a, np.array([lam])).labels[0]


def eigenvalues(gear: Gear, speed: float) -> EigenResult:
    """Eigenvalues of the linearised gear at one speed, per mode.

    Parameters
    ----------
    gear : Gear
    speed : float
        Forward speed [m/s], >= 0 (> 0 for a model with 1/V terms).

    Returns
    -------
    EigenResult

    Raises
    ------
    InputError
        A speed that is not finite, negative, or 0 on a model with 1/V terms;
        parameters beyond double precision.
    """
    if not math.isfinite(speed) or speed < 0:
        raise InputError(f"speed: must be a finite speed >= 0 (got {speed})")
    if speed > MAX_SPEED:
        raise InputError(f"speed: {speed:g} m/s is beyond the {MAX_SPEED:g} m/s the engine "
                         "resolves in double precision (MAX_SPEED); use a smaller speed")
    poly = linearise(gear)
    if speed == 0 and has_inverse_speed(poly):
        raise InputError("speed: the model has 1/V terms and is not defined at V = 0; "
                         "use V > 0")
    with np.errstate(all="ignore"):
        a = poly(np.array([float(speed)]))
    if not np.isfinite(a).all():
        raise InputError(f"speed: A(V) overflows double precision at V = {speed:g} m/s")
    eigs = modes(np.linalg.eigvals(a)[0])
    mag = np.abs(eigs)
    tol = _SIGN_GUARD * np.finfo(float).eps * float(_balanced_norm(a)[0])
    # on the imaginary axis to rounding (the sign floor of the verdict and of the map's
    # marginal points) a real part has no sign: damping ratio 0, as the map gives there
    on_axis = np.abs(eigs.real) <= tol
    damping = np.where(on_axis | (mag == 0), 0.0,
                       -eigs.real / np.where(mag > 0, mag, 1))
    return EigenResult(speed_m_s=float(speed), eigenvalues=eigs,
                       frequency_hz=np.abs(eigs.imag) / (2 * np.pi), damping_ratio=damping,
                       equilibrium=equilibrium(gear), shapes=mode_shapes(gear, a[0], eigs),
                       axis_tol_1_s=tol)
