"""Model-test correlation: modal identification, damping extrapolation, calibration.

* :func:`identify_modes` - frequencies and damping ratios of the decaying
  modes in a free-decay record (after an impact), by the matrix-pencil method
  (Hua and Sarkar 1990): a Hankel matrix of the samples, its rank-``order``
  truncated SVD, and the eigenvalues ``z = exp(s dt)`` of the reduced pencil.
  Only the ``order`` leading singular triplets are computed (ARPACK, through
  :func:`scipy.sparse.linalg.svds`); ``svd="full"`` is the full-SVD route
  they are tested against.
* :func:`extrapolate_damping` - the critical speed predicted from subcritical
  runs by fitting the damping ratio against speed and extrapolating to zero,
  as flutter testing does; the uncertainty follows from the fit's covariance.
  A fit that reaches zero inside the tested range, where the measured damping
  is still positive, is not used: the trend of the two highest speeds is
  extrapolated instead, labelled as such (``method``, ``note``).
* :func:`calibrate` - least-squares estimates of model parameters that the
  test leaves unknown, from identified frequencies and damping ratios, with
  95 % confidence intervals from the Jacobian at the optimum.
* :func:`correlate` - all of it on the impact runs of a campaign, with the
  critical speeds of the model and of the calibrated model.

Long steps report to an optional ``progress(stage, done, total)`` callable
(``total`` None when unknown); the command line draws it as a progress bar.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from shimmylab.errors import InputError
from shimmylab.linear.stability import critical_speeds, eigenvalues
from shimmylab.models import Gear
from shimmylab.results import PER_ROW, jsonable, unit_frame
from shimmylab.testbench._checks import OptionError, band, choice, esc, integer, number
from shimmylab.testbench.files import Channel, Run

__all__ = ["Mode", "ModeSet", "identify_modes", "DampingExtrapolation", "extrapolate_damping",
           "Calibration", "CalibratedParameter", "calibrate", "ModeTrack", "track_mode",
           "CorrelationRow", "CorrelationResult", "correlate", "MAX_RATIO", "Progress"]

Progress = Callable[[str, int, "int | None"], None]


def _tell(progress: Progress | None, stage: str, done: int, total: int | None) -> None:
    if progress is not None:
        progress(stage, done, total)


# ----------------------------------------------------------------- identification
@dataclass(frozen=True)
class Mode:
    """An identified mode.

    Attributes
    ----------
    frequency_hz : float
        Damped frequency [Hz].
    damping_ratio : float
        ``-Re(s)/|s|`` [-].
    amplitude : float
        Initial amplitude of its sinusoid, SI units of the record.
    """

    frequency_hz: float
    damping_ratio: float
    amplitude: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields."""
        return jsonable(asdict(self))


@dataclass(frozen=True)
class ModeSet:
    """Modes identified in one record, strongest first (iterable like a list of Mode).

    Attributes
    ----------
    modes : tuple of Mode
    source : str
        The record.
    order : int
        Poles asked for.
    rank : int
        Poles kept: ``order``, or the numerical rank of the Hankel matrix if lower.
    samples : int
        Samples analysed.
    svd : {"truncated", "full"}
        Route to the singular triplets.
    unit : str
        SI unit of the record, so of the modes' amplitudes ("" if not known).
    """

    modes: tuple[Mode, ...]
    source: str
    order: int
    rank: int
    samples: int
    svd: str
    unit: str = ""

    def __iter__(self):
        return iter(self.modes)

    def __len__(self) -> int:
        return len(self.modes)

    def __getitem__(self, i):
        return self.modes[i]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: settings and ``modes``."""
        d = asdict(self)
        d["modes"] = [m.to_dict() for m in self.modes]
        return jsonable(d)

    def to_pandas(self):
        """A :class:`pandas.DataFrame`, one row per mode: ``frequency_hz``,
        ``damping_ratio``, ``amplitude`` with the suffix of :attr:`unit`
        (``amplitude_m_s``); ``attrs["units"]`` maps every column to its unit
        (docs/conventions.md)."""
        import pandas as pd

        frame = pd.DataFrame([asdict(m) for m in self.modes],
                             columns=["frequency_hz", "damping_ratio", "amplitude"])
        return unit_frame(frame, {"frequency_hz": "Hz", "damping_ratio": "1",
                                  "amplitude": self.unit})


def _leading_svd(y: np.ndarray, k: int, how: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The k leading singular triplets of y, singular values descending."""
    if how == "truncated" and k < min(y.shape) - 1:
        from scipy.sparse.linalg import ArpackNoConvergence, svds

        try:
            u, s, vh = svds(np.ascontiguousarray(y), k=k, solver="arpack", random_state=0)
        except ArpackNoConvergence:
            pass
        else:
            i = np.argsort(-s)
            return u[:, i], s[i], vh[i]
    u, s, vh = np.linalg.svd(y, full_matrices=False)
    return u[:, :k], s[:k], vh[:k]


def identify_modes(channel: Channel, *, order: int = 8, fmin: float = 0.5,
                   fmax: float | None = None, skip: float = 0.0,
                   length: float | None = None, max_samples: int = 3000,
                   svd: str = "truncated") -> ModeSet:
    """Decaying modes of a free-decay record (matrix pencil), strongest first.

    Parameters
    ----------
    channel : Channel
        Free decay (any quantity: the poles do not depend on it).
    order : int
        Number of complex exponentials kept (>= 2; twice the modes sought, or
        more to absorb noise). Lowered to the numerical rank of the Hankel
        matrix when that is smaller (``ModeSet.rank``).
    fmin, fmax : float
        Band of the modes reported [Hz]; ``fmax`` None or ``inf``: up to the
        Nyquist frequency.
    skip : float
        Start of the analysed window [s] (>= 0).
    length : float, optional
        Length of the analysed window [s] (> 0; default: the rest of the record).
    max_samples : int
        At most this many samples from the window start are used (a free
        decay carries its information early; the Hankel matrix has a third
        of them as columns).
    svd : {"truncated", "full"}
        ``"truncated"`` computes only the ``order`` leading singular triplets
        (ARPACK); ``"full"`` the whole SVD (the reference route, slower).

    Returns
    -------
    ModeSet
    """
    order = integer("order", order, minimum=2)
    lo, hi = band(fmin, fmax)
    skip = number("skip", skip, minimum=0.0)
    max_samples = integer("max_samples", max_samples, minimum=8)
    choice("svd", svd, ("truncated", "full"))
    x = np.asarray(channel.data, dtype=float)
    start = int(round(skip / channel.dt))
    if start >= x.size:
        raise OptionError(f"{{skip}}: {skip:g} s is past the end of {esc(channel.source)}",
                          "skip")
    if length is None:
        stop = x.size
    else:
        length = number("length", length, positive=True)
        stop = min(x.size, start + int(round(length / channel.dt)))
    x = x[start:stop][:max_samples]  # no detrend: a decay ends at rest
    n = x.size
    if n < 4 * order:
        raise OptionError(f"{{order}} {order}: too few samples ({n}) in {esc(channel.source)} "
                          f"to identify {order} poles (at least 4 per pole)", "order")
    if not np.any(x):
        raise InputError(f"{channel.source}: the record is all zeros: no mode to identify")
    rows = n // 3
    hank = np.lib.stride_tricks.sliding_window_view(x, rows)  # (n - rows + 1, rows)
    y0, y1 = hank[:-1], hank[1:]
    u, sv, vh = _leading_svd(y0, order, svd)
    rank = int(np.sum(sv > sv[0] * max(y0.shape) * np.finfo(float).eps))
    if rank < 2:
        raise InputError(f"{channel.source}: the record has no oscillation to identify "
                         f"(its Hankel matrix has rank {rank})")
    u, sv, v = u[:, :rank], sv[:rank], vh[:rank].conj().T
    reduced = (u.conj().T @ y1 @ v) / sv[:, None]
    z = np.linalg.eigvals(reduced)
    s = np.log(z.astype(complex)) / channel.dt
    # amplitudes by least squares on the Vandermonde basis
    t = np.arange(n)
    with np.errstate(over="ignore", invalid="ignore"):
        basis = z[None, :] ** t[:, None]
    if not np.isfinite(basis).all():  # LAPACK hangs or fails on inf/NaN
        raise InputError(f"{channel.source}: a pole grows {np.max(np.abs(z)):.4g} times per "
                         f"sample, its {n}-sample basis overflows: the record is not a free "
                         "decay (a spike or a jump in it?)")
    amp = np.linalg.lstsq(basis, x.astype(complex), rcond=None)[0]
    modes = []
    top = min(hi, 0.5 / channel.dt)
    for si, ai in zip(s, amp, strict=True):
        f = si.imag / (2 * np.pi)
        if f <= 0 or not lo <= f <= top:
            continue
        zeta = -si.real / abs(si)
        modes.append(Mode(float(f), float(zeta), float(2 * abs(ai))))
    return ModeSet(tuple(sorted(modes, key=lambda m: -m.amplitude)), channel.source, order,
                   rank, n, svd, channel.unit)


# ----------------------------------------------------------------- extrapolation
EXTRAPOLATION_METHODS = ("fit", "highest speeds", "interpolated", "none")


@dataclass(frozen=True)
class DampingExtrapolation:
    """Critical speed estimated from the damping of the test runs.

    ``method`` says how (see :func:`extrapolate_damping`): ``"fit"``, the zero
    of the fit of all runs beyond the highest tested speed; ``"highest
    speeds"``, the zero of the line through the two highest tested speeds
    (when the fit of all runs reaches zero inside the tested range, where the
    measured damping is still positive: the damping does not fall as the fit
    assumes); ``"interpolated"``, between two tested speeds where the measured
    damping changes sign; ``"none"``, no estimate (``note`` says why).

    Attributes
    ----------
    critical_speed_m_s : float
        The estimate [m/s]; NaN with method ``"none"``.
    std_m_s : float
        Its 1-sigma statistical uncertainty [m/s] (first order, from the
        covariance of the fit used); NaN when the fit has no residual degree
        of freedom (a line through two points) or there is no estimate.
    coefficients : tuple of float
        Polynomial in V of the damping ratio fitted to all runs, highest power
        first (units 1/(m/s)^k for the power k).
    degree : int
        Its degree.
    speeds_m_s : tuple of float
        Speeds fitted [m/s].
    damping_ratios : tuple of float
        Damping ratios fitted [-].
    method : {"fit", "highest speeds", "interpolated", "none"}
    note : str
        One line on the estimate: what it rests on, its bound, or why there is none.
    trend_coefficients : tuple of float
        The polynomial whose zero is the estimate (highest power first; the
        fit of all runs with ``"fit"``, the least-squares line of the runs at
        the two highest speeds with ``"highest speeds"``, whose covariance
        also gives :attr:`std_m_s`, and the line between the two bracketing
        speeds with ``"interpolated"``); empty with ``"none"``.
    fit_zero_m_s : float
        First zero of the fit of all runs at or above the lowest tested speed
        [m/s] (NaN when none); equals the estimate with ``"fit"``.
    lower_bound : bool
        The estimate is a lower bound of the critical speed if the damping
        keeps falling as convexly as it does over the three highest tested
        speeds (``"highest speeds"`` only).
    """

    critical_speed_m_s: float
    std_m_s: float
    coefficients: tuple[float, ...]
    degree: int
    speeds_m_s: tuple[float, ...] = ()
    damping_ratios: tuple[float, ...] = ()
    method: str = "fit"
    note: str = ""
    trend_coefficients: tuple[float, ...] = ()
    fit_zero_m_s: float = math.nan
    lower_bound: bool = False

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (tuples as lists)."""
        return jsonable({"critical_speed_m_s": self.critical_speed_m_s, "std_m_s": self.std_m_s,
                         "method": self.method, "note": self.note,
                         "lower_bound": self.lower_bound, "fit_zero_m_s": self.fit_zero_m_s,
                         "coefficients": list(self.coefficients), "degree": self.degree,
                         "trend_coefficients": list(self.trend_coefficients),
                         "speeds_m_s": list(self.speeds_m_s),
                         "damping_ratios": list(self.damping_ratios)})

    def to_pandas(self):
        """A :class:`pandas.DataFrame` of the fitted points and the fit at each:
        ``speed_m_s``, ``damping_ratio``, ``fitted_damping_ratio``; ``attrs["units"]``
        maps every column to its unit (docs/conventions.md)."""
        import pandas as pd

        v = np.asarray(self.speeds_m_s, dtype=float)
        frame = pd.DataFrame({"speed_m_s": v, "damping_ratio": list(self.damping_ratios),
                              "fitted_damping_ratio": np.polyval(self.coefficients, v)})
        return unit_frame(frame, {"speed_m_s": "m/s", "damping_ratio": "1",
                                  "fitted_damping_ratio": "1"})


def _zero_std(coef: np.ndarray, cov: np.ndarray, vc: float) -> float:
    """1-sigma of the zero ``vc`` of polynomial ``coef`` (implicit-function theorem)."""
    powers = vc ** np.arange(coef.size - 1, -1, -1)
    grad = -powers / np.polyval(np.polyder(coef), vc)      # d vc / d coef
    return float(np.sqrt(grad @ cov @ grad))


def extrapolate_damping(speeds: Sequence[float], damping: Sequence[float], *,
                        degree: int = 1) -> DampingExtrapolation:
    """Critical speed from the damping of the test runs, with its uncertainty.

    The rule, in order (the speeds sorted; repeated runs at one speed
    averaged where the rule uses single speeds):

    1. Where the measured damping reaches zero or below at a tested speed,
       the critical speed is interpolated linearly between the last speed of
       positive damping and the first of non-positive damping (``method
       "interpolated"``; none when already non-positive at the lowest speed).
    2. Otherwise a polynomial of ``degree`` in V is fitted to all runs by
       least squares. Its first zero beyond the highest tested speed is the
       estimate (``"fit"``), with the 1-sigma uncertainty propagated from the
       covariance of the coefficients (first order, implicit-function theorem).
    3. When that fit reaches zero at or below the highest tested speed, where
       the measured damping is still positive, the fit is a poor model there
       (the damping falls convexly, levelling off). The trend of the two
       highest tested speeds is extrapolated instead: the zero of the line
       through them (``"highest speeds"``): the least-squares line of every run at
       those two speeds (it passes through their two mean dampings), whose zero is
       the estimate and whose covariance gives its 1-sigma uncertainty (one fit,
       ``trend_coefficients``; no uncertainty with a single run at each of the two
       speeds, a line through two points); when the three highest speeds fall
       convexly it is a lower bound, as long as the damping keeps falling
       convexly (a convex curve lies above its secant beyond it), and the
       test gives no upper bound.
    4. A fit that does not reach zero at or above the tested speeds (damping
       rising), or falling damping that stops falling at the two highest
       speeds, gives no estimate (``"none"``, ``note`` says why).

    Parameters
    ----------
    speeds : sequence of float
        Taxi speeds of the runs [m/s], finite.
    damping : sequence of float
        Damping ratio identified at each [-], finite.
    degree : int
        Degree of the polynomial (>= 1). The fit needs at least ``degree + 1``
        distinct speeds and ``degree + 2`` runs (one residual degree of
        freedom for the covariance).

    Returns
    -------
    DampingExtrapolation
    """
    degree = integer("degree", degree, minimum=1)
    v, z = np.asarray(speeds, float), np.asarray(damping, float)
    if v.shape != z.shape or v.ndim != 1:
        raise OptionError("{speeds}, {damping}: one damping ratio per speed", "speeds",
                          "damping")
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(z))):
        raise OptionError("{speeds}, {damping}: must be finite", "speeds", "damping")
    if v.size < degree + 2:
        raise InputError(f"need at least {degree + 2} subcritical runs to extrapolate "
                         f"(got {v.size})")
    distinct = np.unique(v)
    if distinct.size < degree + 1:
        listed = ", ".join(f"{s:g}" for s in distinct)
        raise InputError(f"the runs are at {distinct.size} distinct speed(s) ({listed} m/s): "
                         f"a degree-{degree} fit of damping against speed needs at least "
                         f"{degree + 1}")
    coef, cov = np.polyfit(v, z, degree, cov=True)
    coefficients = tuple(float(c) for c in coef)
    fitted = (tuple(float(s) for s in v), tuple(float(s) for s in z))
    mean = np.array([z[v == s].mean() for s in distinct])     # damping per distinct speed

    def result(vc: float, std: float, method: str, note: str,
               trend: Sequence[float] | np.ndarray = (), fit_zero: float = math.nan,
               lower: bool = False) -> DampingExtrapolation:
        return DampingExtrapolation(vc, std, coefficients, degree, *fitted, method, note,
                                    tuple(float(c) for c in trend), fit_zero, lower)

    nan = math.nan
    if np.any(mean <= 0):
        k = int(np.argmax(mean <= 0))
        if k == 0:
            return result(nan, nan, "none", f"the measured damping is {mean[0]:.4g} already "
                          f"at the lowest tested speed ({distinct[0]:g} m/s): the critical "
                          "speed lies below the tested speeds")
        a, b = distinct[k - 1], distinct[k]
        line = np.polyfit([a, b], mean[k - 1:k + 1], 1)
        return result(float(np.roots(line)[0].real), nan, "interpolated",
                      f"the measured damping changes sign between {a:g} and {b:g} m/s "
                      f"({mean[k - 1]:.4g} to {mean[k]:.4g}): interpolated linearly", line)
    roots = np.roots(coef)
    real = np.sort(roots[np.abs(roots.imag) < 1e-9 * (1 + np.abs(roots))].real)
    real = real[real >= distinct[0]]
    top = distinct[-1]
    fit_zero = float(real[0]) if real.size else nan
    if real.size and real[0] > top:
        return result(fit_zero, _zero_std(coef, cov, fit_zero), "fit",
                      f"degree-{degree} fit of the damping of all {v.size} runs, "
                      "extrapolated to zero", coef, fit_zero)
    if not real.size:
        return result(nan, nan, "none", f"the degree-{degree} fit of the damping does not "
                      f"fall to zero above the lowest tested speed ({distinct[0]:g} m/s): "
                      "no critical speed can be extrapolated from these runs")
    # the fit reaches zero inside the tested range while the damping measured there is > 0
    why = (f"the degree-{degree} fit of all runs reaches zero at {fit_zero:.4g} m/s, inside "
           f"the tested range, where the measured damping is still positive "
           f"({mean[-1]:.4g} at {top:g} m/s): the damping does not fall as the fit assumes")
    a = distinct[-2]
    last2 = (v == a) | (v == top)
    # one fit gives the estimate and its spread: the least-squares line of the runs at the
    # two highest speeds (a residual degree of freedom, so a covariance, with >= 3 runs)
    if np.count_nonzero(last2) >= 3:
        line, line_cov = np.polyfit(v[last2], z[last2], 1, cov=True)
    else:
        line, line_cov = np.polyfit(v[last2], z[last2], 1), None
    slope = float(line[0])
    if not mean[-1] < mean[-2]:     # decided on the data, not on a rounded slope
        return result(nan, nan, "none", f"{why}, and it does not fall between the two highest "
                      f"speeds ({mean[-2]:.4g} at {a:g}, {mean[-1]:.4g} at {top:g} m/s)",
                      fit_zero=fit_zero)
    vc = float(-line[1] / slope)
    std = nan if line_cov is None else _zero_std(line, line_cov, vc)
    lower = distinct.size >= 3 and bool(
        (mean[-2] - mean[-3]) / (a - distinct[-3]) < slope)   # slopes flatten: convex
    bound = ("a lower bound while the damping keeps falling as convexly as at the three "
             "highest speeds; the test gives no upper bound" if lower else
             "no bound: the three highest speeds do not fall convexly")
    spread = ("1-sigma from the repeated runs there" if math.isfinite(std) else
              "no statistical uncertainty (a line through two points)")
    return result(vc, std, "highest speeds",
                  f"{why}; extrapolated with the trend of the two highest speeds ({a:g} and "
                  f"{top:g} m/s): {bound}; {spread}", line, fit_zero, lower)


# ----------------------------------------------------------------- calibration
MAX_LOG_STD = 1.0
"""Largest 1-sigma of a calibrated parameter's logarithm: beyond it (the value known only
to within a factor e = 2.7 at 1 sigma, its 95 % interval spanning a factor 50) the
parameter is not identifiable from the runs and no value is returned."""

@dataclass(frozen=True)
class CalibratedParameter:
    """One calibrated parameter.

    Attributes
    ----------
    name : str
    value : float
        Estimate, in ``unit``.
    std : float
        Standard error, in ``unit``.
    ci95 : tuple of float
        ``value +- 1.96 std``, in ``unit``.
    unit : str
        SI unit of the parameter.
    """

    name: str
    value: float
    std: float
    ci95: tuple[float, float]
    unit: str

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``ci95`` as a list)."""
        d = asdict(self)
        d["ci95"] = list(self.ci95)
        return jsonable(d)


@dataclass
class Calibration:
    """Least-squares calibration result.

    Attributes
    ----------
    names : list of str
    values, std : ndarray
        Estimates and their standard errors (SI units of each parameter).
    ci95 : ndarray, shape (k, 2)
        95 % confidence intervals (SI units).
    residual_rms : float
        RMS of the relative residuals at the optimum [-].
    gear : Gear
        The calibrated gear.
    units : list of str
        SI unit of each parameter.
    evaluations : int
        Model evaluations of the least-squares search.
    """

    names: list
    values: np.ndarray
    std: np.ndarray
    ci95: np.ndarray
    residual_rms: float
    gear: Gear
    units: list = field(default_factory=list)
    evaluations: int = 0

    @property
    def parameters(self) -> list[CalibratedParameter]:
        """One :class:`CalibratedParameter` per name."""
        units = self.units or [""] * len(self.names)
        return [CalibratedParameter(n, float(v), float(s), (float(a), float(b)), u)
                for n, v, s, (a, b), u in zip(self.names, self.values, self.std, self.ci95,
                                              units, strict=True)]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: ``parameters``, ``residual_rms``, ``evaluations``."""
        return jsonable({"parameters": [p.to_dict() for p in self.parameters],
                         "residual_rms": self.residual_rms, "evaluations": self.evaluations})

    def to_pandas(self):
        """A :class:`pandas.DataFrame`, one row per parameter: ``name``, ``value``,
        ``std``, ``ci95_low``, ``ci95_high``, ``unit``. The parameters differ in unit
        from row to row, so the values carry no suffix: ``attrs["units"]`` gives them
        as ``"per row: unit"`` (the row's ``unit`` column; docs/conventions.md)."""
        import pandas as pd

        rows = [{**asdict(p), "ci95_low": p.ci95[0], "ci95_high": p.ci95[1]}
                for p in self.parameters]
        for r in rows:
            del r["ci95"]
        frame = pd.DataFrame(rows, columns=["name", "value", "std", "ci95_low", "ci95_high",
                                            "unit"])
        row = f"{PER_ROW}unit"
        return unit_frame(frame, {"name": "", "value": row, "std": row, "ci95_low": row,
                                  "ci95_high": row, "unit": ""})


def _speeds_text(speeds: Iterable[float]) -> str:
    return ", ".join(f"{v:g}" for v in sorted(set(float(v) for v in speeds)))


def _model_mode(gear: Gear, speed: float, target_hz: float) -> tuple[float, float]:
    e = eigenvalues(gear, speed)
    osc = e.frequency_hz > 0
    i = np.argmin(np.where(osc, np.abs(e.frequency_hz - target_hz), np.inf))
    return float(e.frequency_hz[i]), float(e.damping_ratio[i])


def _check_names(gear: Gear, names: Sequence[str], what: str = "names") -> list[str]:
    """Refuse names to calibrate that are repeated, unknown, not positive, or not used.

    ``what`` is the caller's parameter (``names`` of :func:`calibrate`, ``fit`` of
    :func:`correlate`), named in the errors.
    """
    from shimmylab.errors import suggest

    names = list(names)
    if not names:
        raise OptionError(f"{{{what}}}: name at least one parameter to calibrate", what)
    known = gear.model.Parameters.names()
    base = gear.values()
    used = gear.model.used_parameters(base, gear.options)
    options = ", ".join(f"{k} = {v}" for k, v in gear.options.items())
    for n in names:
        if names.count(n) > 1:
            raise OptionError(f"{{{what}}}: '{esc(n)}' is given {names.count(n)} times", what)
        if n not in known:
            raise OptionError(f"{{{what}}}: unknown parameter '{esc(n)}'{esc(suggest(n, known))}",
                              what)
        if not base.get(n, 0) > 0:
            raise OptionError(f"{{{what}}} {esc(n)}: needs a positive starting value (got "
                              f"{esc(base.get(n))})", what)
        if n not in used:
            raise OptionError(f"{{{what}}} {esc(n)}: not used by the equations of model "
                              f"{esc(gear.model.name)} with {esc(options)}: the test data "
                              "cannot calibrate it", what)
    return names


def calibrate(gear: Gear, speeds: Sequence[float], modes: Sequence[Mode],
              names: Sequence[str], *, damping_weight: float = 1.0,
              progress: Progress | None = None) -> Calibration:
    """Fit parameters ``names`` to identified modes (frequency and damping ratio).

    Residuals: relative frequency errors, and damping-ratio errors scaled by
    ``damping_weight / max(zeta_measured, 0.01)``; the model mode is the one
    nearest in frequency at each speed. Parameters are fitted in log space
    (they stay positive). 95 % intervals: ``value +- 1.96 std`` with ``std``
    from ``s^2 (J^T J)^-1`` (``s^2`` the residual variance).

    Parameters
    ----------
    gear : Gear
        The model, at its starting values.
    speeds : sequence of float
        Speed of each identified mode [m/s].
    modes : sequence of Mode
        The identified modes, one per speed.
    names : sequence of str
        Parameters to fit, each once, with positive starting values.
    damping_weight : float
        Weight of the damping residuals (>= 0; 0 fits frequencies only).
    progress : callable, optional
        ``progress(stage, done, total)`` after each model evaluation.

    Returns
    -------
    Calibration

    Raises
    ------
    InputError
        A name repeated, unknown, without a positive starting value, or not
        used by the equations under the gear's options; or a parameter the
        modes do not identify, "not identifiable from these runs": the modes do
        not change with it (a zero column of the Jacobian, an infinite
        interval), or the 1-sigma of its logarithm exceeds
        :data:`MAX_LOG_STD` (1: known only to within a factor 2.7), as when
        parameters with proportional effects are fitted together.
    """
    return _calibrate(gear, speeds, modes, names, damping_weight, progress, "names")


def _calibrate(gear: Gear, speeds: Sequence[float], modes: Sequence[Mode],
               names: Sequence[str], damping_weight: float, progress: Progress | None,
               what: str) -> Calibration:
    """:func:`calibrate`, its errors naming the caller's parameter ``what``."""
    from scipy.optimize import least_squares

    names = _check_names(gear, names, what)
    damping_weight = number("damping_weight", damping_weight, minimum=0.0)
    if len(speeds) != len(modes):
        raise OptionError("{speeds}, {modes}: one mode per speed", "speeds", "modes")
    base = gear.values()
    x0 = np.log([base[n] for n in names])
    calls = [0]

    def residuals(logp: np.ndarray) -> np.ndarray:
        calls[0] += 1
        _tell(progress, "calibrating", calls[0], None)
        try:
            g = gear.with_values(**dict(zip(names, np.exp(logp), strict=True)))
        except InputError:
            return np.full(2 * len(modes), 1e3)
        out = []
        for v, m in zip(speeds, modes, strict=True):
            f, z = _model_mode(g, v, m.frequency_hz)
            out += [(f - m.frequency_hz) / m.frequency_hz,
                    damping_weight * (z - m.damping_ratio) / max(m.damping_ratio, 0.01)]
        return np.array(out)

    sol = least_squares(residuals, x0, x_scale=1.0, diff_step=1e-6)
    dof = max(1, sol.fun.size - len(names))
    s2 = float(sol.fun @ sol.fun) / dof
    jac = np.asarray(sol.jac, dtype=float)
    # an interval exists only where the modes change with the parameters: a zero column of
    # the Jacobian (no sensitivity) or proportional columns make it infinite, nearly
    # proportional ones make it huge (MAX_LOG_STD)
    rank = int(np.linalg.matrix_rank(jac)) if np.all(np.isfinite(jac)) else 0
    cov_log = np.full((len(names), len(names)), np.inf)
    if rank == len(names):
        try:
            cov_log = s2 * np.linalg.inv(jac.T @ jac)
        except np.linalg.LinAlgError:
            pass
    values = np.exp(sol.x)
    sd_log = np.sqrt(np.diag(cov_log))
    std = values * sd_log                          # delta method from log space
    loose = [n for n, sd in zip(names, sd_log, strict=True) if not sd <= MAX_LOG_STD]
    if loose:
        flat = [n for n, col in zip(names, jac.T, strict=True)
                if not np.any(col != 0) or not np.all(np.isfinite(col))]
        if flat:
            loose = flat
            why = ("the identified frequencies and damping ratios do not change with "
                   f"{'it' if len(flat) == 1 else 'them'}")
        else:
            spread = float(np.exp(np.max(sd_log)))
            why = (f"known only to within a factor {spread:.3g} at 1 sigma" if
                   math.isfinite(spread) else "an infinite confidence interval")
            if len(names) > 1:
                why += ("; the effects of the parameters fitted together on the identified "
                        "modes may be nearly proportional: fit fewer at once")
        listed = esc(", ".join(loose))
        raise OptionError(f"{{{what}}} {listed}: not identifiable from these runs ({why}; "
                          f"{len(modes)} run(s) at {esc(_speeds_text(speeds))} m/s)", what)
    ci = np.column_stack([values - 1.96 * std, values + 1.96 * std])
    return Calibration(list(names), values, std, ci,
                       float(np.sqrt(np.mean(sol.fun ** 2))),
                       gear.with_values(**dict(zip(names, values, strict=True))),
                       [gear.model.Parameters.unit(n) for n in names], calls[0])


# ----------------------------------------------------------------- tracking
@dataclass(frozen=True)
class ModeTrack:
    """One mode followed through the impact runs.

    Attributes
    ----------
    speeds_m_s : tuple of float
        Speed of each run [m/s].
    modes : tuple of Mode
        The tracked mode at each speed.
    files : tuple of str
        The run files.
    units : tuple of str
        SI unit of each run's record, so of its mode's amplitude (empty if not known).
    """

    speeds_m_s: tuple[float, ...]
    modes: tuple[Mode, ...]
    files: tuple[str, ...]
    units: tuple[str, ...] = ()

    def __iter__(self):
        return iter(self.modes)

    def __len__(self) -> int:
        return len(self.modes)

    def __getitem__(self, i):
        return self.modes[i]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: one entry per run."""
        return jsonable({"runs": [{"speed_m_s": v, "file": f, **m.to_dict()}
                                  for v, m, f in zip(self.speeds_m_s, self.modes, self.files,
                                                     strict=True)]})

    def to_pandas(self):
        """A :class:`pandas.DataFrame`, one row per run: ``speed_m_s``, ``file``,
        ``frequency_hz``, ``damping_ratio`` and ``amplitude`` with the suffix of the
        records' unit (``amplitude_m_s``; records of different units: ``amplitude``
        and a ``unit`` column, its unit ``"per row: unit"``); ``attrs["units"]`` maps
        every column to its unit (docs/conventions.md)."""
        import pandas as pd

        runs = [{"speed_m_s": v, "file": f, **asdict(m)}
                for v, m, f in zip(self.speeds_m_s, self.modes, self.files, strict=True)]
        frame = pd.DataFrame(runs, columns=["speed_m_s", "file", "frequency_hz",
                                            "damping_ratio", "amplitude"])
        units = {"speed_m_s": "m/s", "file": "", "frequency_hz": "Hz", "damping_ratio": "1"}
        if len(set(self.units)) > 1:
            frame["unit"] = list(self.units)
            return unit_frame(frame, {**units, "amplitude": f"{PER_ROW}unit", "unit": ""})
        return unit_frame(frame, {**units, "amplitude": self.units[0] if self.units else ""})


def track_mode(runs: Sequence[Run], *, order: int = 8, fmin: float = 0.5,
               fmax: float | None = None, svd: str = "truncated",
               progress: Progress | None = None) -> ModeTrack:
    """Identify one mode through the impact runs.

    The strongest mode of the first run, then at each further run the
    identified mode nearest in frequency to the last one tracked.

    Parameters
    ----------
    runs : sequence of Run
        Impact runs, in the order to follow (by speed).
    order, fmin, fmax, svd
        As for :func:`identify_modes`.
    progress : callable, optional
        ``progress(stage, done, total)`` after each run.

    Returns
    -------
    ModeTrack
    """
    track: list[Mode] = []
    units: list[str] = []
    for i, run in enumerate(runs):
        modes = identify_modes(run.load(), order=order, fmin=fmin, fmax=fmax, svd=svd)
        units.append(modes.unit)
        if not modes:
            raise InputError(f"{run.file}: no decaying mode identified in the band")
        if not track:
            track.append(modes[0])
        else:
            track.append(min(modes, key=lambda m: abs(m.frequency_hz - track[-1].frequency_hz)))
        _tell(progress, "identifying modes", i + 1, len(runs))
    return ModeTrack(tuple(r.speed_m_s for r in runs), tuple(track), tuple(r.file for r in runs),
                     tuple(units))


# ----------------------------------------------------------------- correlation
@dataclass(frozen=True)
class CorrelationRow:
    """Test and model at one impact run.

    Attributes
    ----------
    speed_m_s : float
        [m/s].
    test_frequency_hz, test_damping_ratio : float
        Identified from the run [Hz], [-].
    model_frequency_hz, model_damping_ratio : float
        The model's mode nearest in frequency [Hz], [-].
    file : str
        The run.
    matched : bool
        The test mode is near the model mode (their frequency ratio, the larger
        over the smaller, at most ``max_ratio`` of :func:`correlate`): the run
        is used by the damping trend and the calibration. False: a different
        mode (or none) was identified; the run is excluded.
    """

    speed_m_s: float
    test_frequency_hz: float
    test_damping_ratio: float
    model_frequency_hz: float
    model_damping_ratio: float
    file: str = ""
    matched: bool = True

    @property
    def frequency_ratio(self) -> float:
        """Larger over smaller of the test and model frequencies [-] (1: equal)."""
        a, b = sorted((abs(self.test_frequency_hz), abs(self.model_frequency_hz)))
        return b / a if a > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the fields and ``frequency_ratio``."""
        return jsonable({**asdict(self), "frequency_ratio": self.frequency_ratio})


@dataclass(frozen=True)
class CorrelationResult:
    """Model against test on the impact runs of a campaign.

    Attributes
    ----------
    rows : tuple of CorrelationRow
        Per speed: identified and model frequency and damping ratio.
    track : ModeTrack
        The identified mode at each speed.
    extrapolation : DampingExtrapolation
        Critical speed extrapolated from the identified damping.
    model_critical_speed_m_s : float or None
        The model's critical speed (exact engine, linear) [m/s]; None when
        none lies in the searched range.
    search_range_m_s : tuple of float
        Range searched for the model's critical speeds [m/s].
    calibration : Calibration or None
        With ``fit``: the calibrated parameters.
    calibrated_rows : tuple of CorrelationRow
        Model columns from the calibrated gear (empty without ``fit``);
        ``matched`` as in :attr:`rows` (the runs the calibration used).
    calibrated_critical_speed_m_s : float or None
        Critical speed of the calibrated gear [m/s].
    max_ratio : float
        Largest frequency ratio of a matched pair (see :attr:`CorrelationRow.matched`).
    """

    rows: tuple[CorrelationRow, ...]
    track: ModeTrack
    extrapolation: DampingExtrapolation
    model_critical_speed_m_s: float | None
    search_range_m_s: tuple[float, float]
    calibration: Calibration | None = None
    calibrated_rows: tuple[CorrelationRow, ...] = ()
    calibrated_critical_speed_m_s: float | None = None
    max_ratio: float = 1.5

    @property
    def excluded(self) -> tuple[CorrelationRow, ...]:
        """Rows whose test mode is not near the model mode (left out of the fits)."""
        return tuple(r for r in self.rows if not r.matched)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (the ``test correlate --json`` object).

        ``rows`` (each with ``file``, ``matched`` and ``frequency_ratio``);
        ``max_ratio``; ``extrapolation`` (the fit of the matched rows, with
        ``model_critical_speed_m_s`` and ``search_range_m_s``); with a
        calibration, ``calibration`` (``parameters``, ``residual_rms``,
        ``evaluations``, ``rows`` and ``critical_speed_m_s`` of the calibrated gear).
        """
        out: dict[str, Any] = {
            "rows": [r.to_dict() for r in self.rows], "max_ratio": self.max_ratio,
            "extrapolation": {**self.extrapolation.to_dict(),
                              "model_critical_speed_m_s": self.model_critical_speed_m_s,
                              "search_range_m_s": list(self.search_range_m_s)}}
        if self.calibration is not None:
            out["calibration"] = {**self.calibration.to_dict(),
                                  "rows": [r.to_dict() for r in self.calibrated_rows],
                                  "critical_speed_m_s": self.calibrated_critical_speed_m_s}
        return jsonable(out)

    def to_pandas(self):
        """A :class:`pandas.DataFrame` of the rows (calibrated model columns added), named
        as :class:`CorrelationRow`'s fields (``speed_m_s``, ``test_frequency_hz``, ...);
        ``attrs["units"]`` maps every column to its unit (docs/conventions.md)."""
        import pandas as pd

        df = pd.DataFrame([asdict(r) for r in self.rows],
                          columns=[f.name for f in fields(CorrelationRow)])
        units = {"speed_m_s": "m/s", "test_frequency_hz": "Hz", "test_damping_ratio": "1",
                 "model_frequency_hz": "Hz", "model_damping_ratio": "1", "file": "",
                 "matched": "1"}
        if self.calibrated_rows:
            df["calibrated_frequency_hz"] = [r.model_frequency_hz for r in self.calibrated_rows]
            df["calibrated_damping_ratio"] = [r.model_damping_ratio
                                              for r in self.calibrated_rows]
            units |= {"calibrated_frequency_hz": "Hz", "calibrated_damping_ratio": "1"}
        return unit_frame(df, units)


MAX_RATIO = 1.5
"""Default largest frequency ratio (larger over smaller) of a test mode and its model mode."""


def correlate(gear: Gear, runs: Iterable[Run], *, fit: Sequence[str] = (), order: int = 8,
              fmin: float = 0.5, fmax: float | None = None, svd: str = "truncated",
              max_ratio: float = MAX_RATIO,
              progress: Progress | None = None) -> CorrelationResult:
    """Model against test on the impact runs of a campaign.

    Each run's identified mode is compared with the model's mode nearest in
    frequency (so no other model mode is nearer). A pair whose frequencies
    differ by more than a factor ``max_ratio`` is not the same mode (a forced
    response, a record that is not a free decay, a tracked mode that jumped):
    the row is flagged (``matched`` False) and left out of the damping trend
    and the calibration.

    Parameters
    ----------
    gear : Gear
        The model.
    runs : iterable of Run
        A campaign (its impact runs are used; at least 3, at 2 or more speeds,
        matching a model mode).
    fit : sequence of str
        Parameters to calibrate (each once, used by the equations under the
        gear's options); none: no calibration.
    order : int
        Poles of the matrix pencil (>= 2).
    fmin, fmax : float
        Band of the identified modes [Hz].
    svd : {"truncated", "full"}
        See :func:`identify_modes`.
    max_ratio : float
        Largest ratio, larger over smaller, of the test and model frequencies
        of a pair used (finite, > 1; default 1.5). A frequency goes as the
        square root of a stiffness over an inertia: 1.5 admits a model whose
        stiffness or inertia is off by a factor up to 2.25, which a
        calibration can start from, and rejects a mode a factor 1.5 or more
        away.
    progress : callable, optional
        ``progress(stage, done, total)`` after each step.

    Returns
    -------
    CorrelationResult

    Raises
    ------
    InputError
        Bad options; fewer than 3 impact runs or 2 speeds, in the campaign or
        left after the runs not matching a model mode are excluded (the message
        names them); a ``fit`` parameter the equations do not use or the runs
        do not identify.
    """
    order = integer("order", order, minimum=2)
    fmin, fmax = band(fmin, fmax)
    max_ratio = number("max_ratio", max_ratio)
    if not max_ratio > 1:
        raise OptionError(f"{{max_ratio}}: must be greater than 1 (got {max_ratio:g})",
                          "max_ratio")
    if fit:
        _check_names(gear, fit, "fit")
    impacts = [r for r in runs if r.test == "impact"]
    if len(impacts) < 3:
        raise InputError(f"correlate: needs at least 3 impact runs (got {len(impacts)}); "
                         "the virtual rig writes them when given an impact rate")
    speeds = [r.speed_m_s for r in impacts]
    if len(set(speeds)) < 2:
        raise InputError(f"correlate: the {len(impacts)} impact runs are all at {speeds[0]:g} "
                         "m/s; the damping extrapolation needs at least 2 distinct speeds")
    track = track_mode(impacts, order=order, fmin=fmin, fmax=fmax, svd=svd, progress=progress)
    modes = list(track.modes)
    files = [r.file for r in impacts]

    def table(g: Gear) -> tuple[CorrelationRow, ...]:
        rows = []
        for v, m, file in zip(speeds, modes, files, strict=True):
            f, z = _model_mode(g, v, m.frequency_hz)
            row = CorrelationRow(v, m.frequency_hz, m.damping_ratio, f, z, file)
            rows.append(replace(row, matched=bool(row.frequency_ratio <= max_ratio)))
        return tuple(rows)

    rows = table(gear)
    used = [i for i, r in enumerate(rows) if r.matched]
    left = [speeds[i] for i in used]
    if len(used) < 3 or len(set(left)) < 2:
        bad = "; ".join(f"{esc(r.file)} at {r.speed_m_s:g} m/s: test {r.test_frequency_hz:.4g} "
                        f"Hz, model {r.model_frequency_hz:.4g} Hz"
                        for r in rows if not r.matched)
        n = len(rows) - len(used)
        raise OptionError(f"correlate: {n} of the {len(rows)} impact runs "
                          f"identif{'ies' if n == 1 else 'y'} no mode within a factor "
                          f"{{max_ratio}} {max_ratio:g} of a model mode ({bad}); "
                          f"{len(used)} run(s) at "
                          f"{len(set(left))} speed(s) left: the damping extrapolation needs "
                          "at least 3 at 2 or more distinct speeds", "max_ratio")
    ext = extrapolate_damping(left, [modes[i].damping_ratio for i in used])
    lo = min(speeds) * 0.5
    hi = max(3 * max(speeds), 2 * np.nan_to_num(ext.critical_speed_m_s, nan=0.0))
    if not hi > lo:
        hi = lo + 1.0
    steps = 2 if fit else 1
    _tell(progress, "model critical speed", 0, steps)
    model = critical_speeds(gear, vmin=lo, vmax=hi, nonlinear=False)
    _tell(progress, "model critical speed", 1, steps)
    if not fit:
        return CorrelationResult(rows, track, ext, model.critical_speed_m_s, (lo, hi),
                                 max_ratio=max_ratio)
    cal = _calibrate(gear, left, [modes[i] for i in used], fit, 1.0, progress, "fit")
    _tell(progress, "calibrated critical speed", 1, steps)
    calibrated = critical_speeds(cal.gear, vmin=lo, vmax=hi, nonlinear=False)
    _tell(progress, "calibrated critical speed", 2, steps)
    after = tuple(replace(c, matched=r.matched) for c, r in zip(table(cal.gear), rows,
                                                                 strict=True))
    return CorrelationResult(rows, track, ext, model.critical_speed_m_s, (lo, hi), cal,
                             after, calibrated.critical_speed_m_s, max_ratio)
