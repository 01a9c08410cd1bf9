"""Nonlinear shimmy: limit cycles and their continuation.

(The Hopf normal form, which decides whether shimmy starts softly or
suddenly, is :mod:`shimmylab.linear.hopf`.)

* :func:`continue_orbits` - periodic orbits from a Hopf point, continued by
  pseudo-arclength so that folds in speed are passed; Floquet multipliers
  decide stability; folds and other bifurcations of cycles are located. Two
  methods: orthogonal collocation (:mod:`shimmylab.nonlinear.collocation`,
  the default, as AUTO-07p) and single shooting (flow, monodromy and speed
  sensitivity from the variational equations), the independent check.
* :func:`brute_force_cycles` - many simulations at once (speeds x initial
  amplitudes) to the steady state: an independent route to the same branches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from shimmylab._io import Progress, base_attrs, report
from shimmylab.errors import InputError, suggest
from shimmylab.linear.eigen import crossing_eigenvalue, linearisation
from shimmylab.linear.hopf import lyapunov_coefficient
from shimmylab.linear.stability import critical_speeds, general_crossings, speed_range
from shimmylab.models import Gear
from shimmylab.models.field import GearField
from shimmylab.nonlinear.collocation import (
    AMPLITUDE_OVERSHOOT,
    AMPLITUDE_SCALE,
    NCOL,
    NTST,
    CycleBifurcation,
    check_amplitudes,
    continue_collocation,
    detect_bifurcations,
)
from shimmylab.nonlinear.simulation import (
    divergence_limits,
    ensemble_field,
    integrate_ensemble,
    primary_state,
)
from shimmylab.results import DatasetResult, Result, dataset_frame

if TYPE_CHECKING:  # xarray and scipy.integrate are imported where used: a branch by
    import xarray as xr  # collocation needs neither (0.5 s of a 1 s process)

__all__ = ["PeriodicBranch", "BifurcationResult", "SteadyStates", "BRANCH_ENDS", "METHODS",
           "CycleBifurcation",
           "continue_orbits", "bifurcation", "brute_force_cycles", "locate_folds",
           "hopf_points_in_parameter"]


#: how limit cycles are computed (``method`` of continue_orbits and bifurcation)
METHODS = ("collocation", "shooting")

#: why a limit-cycle branch ends (PeriodicBranch.end)
BRANCH_ENDS = ("amplitude cap", "range end", "reached the equilibrium", "step limit",
               "step size underflow", "no orbit found near the Hopf point")

# Guards of the orbit continuation (shooting route):
#: a Newton iterate whose speed moved more than this fraction of max(speed, 1 m/s) from
#: the predictor's has left the predictor's basin: give up and halve the step
NEWTON_MAX_SPEED_CHANGE = 0.5
#: likewise a period outside (0, this multiple of the predicted period): a period doubling
#: or a jump to another orbit, not a correction
NEWTON_MAX_PERIOD_RATIO = 3.0
#: the branch has reached the equilibrium (another Hopf point) when an orbit's amplitude
#: falls below this fraction of the smallest amplitude the branch starts from ...
EQUILIBRIUM_AMPLITUDE = 0.5
#: ... or, on a branch that has grown over 100 times that start, below this fraction of
#: its largest amplitude
EQUILIBRIUM_FRACTION = 0.02
EQUILIBRIUM_GROWTH = 100.0
#: largest arclength step, in the continuation's weighted units (0.3 of AMPLITUDE_SCALE of
#: the shimmy state, of the period, ...): the step doubles after each accepted orbit up to this
MAX_ARCLENGTH_STEP = 0.3


# ----------------------------------------------------------------- periodic orbits
@dataclass
class PeriodicBranch(Result):
    """A branch of periodic orbits (limit cycles) from one Hopf point.

    Attributes
    ----------
    amplitude : ndarray
        Amplitude of the torsion angle (max |x_k - x_eq_k|) [rad].
    speed : ndarray
        Forward speed [m/s] of each orbit.
    period : ndarray
        [s]; ``frequency`` = 1/period [Hz].
    multipliers : list of ndarray
        Floquet multipliers of each orbit (the trivial one near 1 included).
    stable : ndarray of bool
        All nontrivial multipliers inside the unit circle.
    folds : list of (speed, amplitude)
        Folds of limit cycles (turning points in speed).
    hopf_speed_m_s : float
        The Hopf point the branch starts from (speed [m/s] or the parameter's value).
    joins_hopf_m_s : float
        The other Hopf point the branch ends at (NaN if none): a branch that
        reaches the equilibrium next to another Hopf point is that point's
        branch too (near a nondegenerate Hopf point the branch is unique), so
        :func:`bifurcation` does not trace it again from there.
    state : str
        Name of the state whose amplitude is reported.
    end : str
        Why the branch ended: one of :data:`BRANCH_ENDS`.
    bifurcations : list of CycleBifurcation
        Folds, period doublings, torus (Neimark-Sacker) and branch points on
        the branch, each with its location, amplitude and multipliers there
        (:func:`shimmylab.nonlinear.collocation.detect_bifurcations`).
    method : str
        ``"collocation"`` or ``"shooting"``.
    """

    amplitude: np.ndarray
    speed: np.ndarray
    period: np.ndarray
    multipliers: list
    stable: np.ndarray
    folds: list = field(default_factory=list)
    hopf_speed_m_s: float = float("nan")
    joins_hopf_m_s: float = float("nan")
    state: str = ""
    end: str = ""
    bifurcations: list = field(default_factory=list)
    method: str = "shooting"

    @property
    def frequency(self) -> np.ndarray:
        """Limit-cycle frequency [Hz]."""
        return 1.0 / self.period

    def at_speed(self, speed: float) -> list[tuple[float, bool]]:
        """(amplitude, stable) of every orbit of the branch at ``speed`` (interpolated).

        Parameters
        ----------
        speed : float
            Speed [m/s] (or the continued parameter's value).
        """
        out = []
        for i in range(len(self.speed) - 1):
            v0, v1 = self.speed[i], self.speed[i + 1]
            if (v0 - speed) * (v1 - speed) <= 0 and v0 != v1:
                w = (speed - v0) / (v1 - v0)
                out.append((float((1 - w) * self.amplitude[i] + w * self.amplitude[i + 1]),
                            bool(self.stable[i] and self.stable[i + 1])))
        return out


def _flow(field_: GearField, x0: np.ndarray, period: float, v: float, *, rtol=1e-9):
    """x(T), monodromy dx(T)/dx0 and dx(T)/dV by the variational equations."""
    n = field_.n

    def rhs(t, y):
        x = y[:n]
        jac = field_.jac(x, v)
        phi = y[n:n + n * n].reshape(n, n)
        s = y[n + n * n:]
        return np.concatenate([field_.f(x, v), (jac @ phi).ravel(), jac @ s + field_.dv(x, v)])

    from scipy.integrate import solve_ivp

    y0 = np.concatenate([x0, np.eye(n).ravel(), np.zeros(n)])
    sol = solve_ivp(rhs, (0.0, period), y0, method="DOP853", rtol=rtol, atol=rtol * 1e-3)
    y = sol.y[:, -1]
    return y[:n], y[n:n + n * n].reshape(n, n), y[n + n * n:], sol


def _shooting(field_: GearField, x0: np.ndarray, period: float, v: float, k: int):
    """Residual and Jacobian of [x(T) - x0, x0_k' = 0, (last row left to the caller)]."""
    n = field_.n
    xt, mono, sv, _ = _flow(field_, x0, period, v)
    res = np.concatenate([xt - x0, [field_.f(x0, v)[k]], [0.0]])
    jac = np.zeros((n + 2, n + 2))
    jac[:n, :n] = mono - np.eye(n)
    jac[:n, n] = field_.f(xt, v)
    jac[:n, n + 1] = sv
    jac[n, :n] = field_.jac(x0, v)[k]
    jac[n, n + 1] = field_.dv(x0, v)[k]
    return res, jac


def _newton(field_: GearField, guess, amp: float, k: int, eq: np.ndarray, *, tol=1e-8, iters=10,
            speed_ref: float = 1.0):
    """Solve for a periodic orbit with x0_k - eq_k = amp and x0_k' = 0 (x0 at an extremum)."""
    n = field_.n
    x0, period, v = guess[0].copy(), float(guess[1]), float(guess[2])
    for _ in range(iters):
        # a Newton step far off the predictor means the wrong basin: give up, halve the step
        if not (0 < period < NEWTON_MAX_PERIOD_RATIO * guess[1]
                and abs(v - speed_ref) < NEWTON_MAX_SPEED_CHANGE * max(speed_ref, 1.0)):
            return None
        res, jac = _shooting(field_, x0, period, v, k)
        res[n + 1] = x0[k] - eq[k] - amp
        jac[n + 1, k] = 1.0
        try:
            step = np.linalg.solve(jac, -res)
        except np.linalg.LinAlgError:
            return None
        x0, period, v = x0 + step[:n], period + step[n], v + step[n + 1]
        if not np.all(np.isfinite(x0)) or period <= 0:
            return None
        if np.max(np.abs(step[:n])) < tol * max(amp, 1e-12) and \
                abs(step[n]) < tol * period and abs(step[n + 1]) < tol * (1 + abs(v)):
            _, mono, _, sol = _flow(field_, x0, period, v)
            peak = float(np.max(np.abs(sol.y[k] - eq[k])))
            return x0, period, v, np.linalg.eigvals(mono), peak
    return None


def _arclength_newton(field_: GearField, z_pred: np.ndarray, tangent: np.ndarray,
                      weights: np.ndarray, k: int, *, tol=1e-9, iters=8):
    """Newton on [flow - x0, x0_k' = 0, weighted tangent . (z - z_pred) = 0]."""
    n = field_.n
    z = z_pred.copy()
    for _ in range(iters):
        x0, period, v = z[:n], z[n], z[n + 1]
        if not (period > 0 and np.all(np.isfinite(z))):
            return None
        res, jac = _shooting(field_, x0, period, v, k)
        res[n + 1] = np.dot(tangent * weights, (z - z_pred) * weights)
        jac[n + 1] = tangent * weights ** 2
        try:
            step = np.linalg.solve(jac, -res)
        except np.linalg.LinAlgError:
            return None
        z = z + step
        if np.max(np.abs(step * weights)) < tol:
            _, mono, _, sol = _flow(field_, z[:n], z[n], z[n + 1])
            return z, np.linalg.eigvals(mono), sol
    return None


def continue_orbits(gear: Gear, hopf_speed: float, *, amplitude_max: float = 0.3,
                    amplitude_min: float | None = None, steps: int = 60,
                    speed_range: tuple[float, float] | None = None, param: str = "V",
                    speed: float | None = None, method: str = "collocation",
                    ntst: int = NTST, ncol: int = NCOL) -> PeriodicBranch:
    """Continue the limit cycles born at the Hopf point ``hopf_speed``.

    ``method="collocation"`` (default): orthogonal collocation with an adaptive
    mesh and pseudo-arclength continuation in (x(t), T, V), integral phase
    condition, multipliers from the collocation Jacobian
    (:func:`shimmylab.nonlinear.collocation.continue_collocation`).

    ``method="shooting"``: the first two orbits are found at fixed torsion
    amplitudes near the Hopf point (seeded by its eigenvector); the branch is
    then followed by pseudo-arclength continuation in (x0, period, V) with the
    phase condition x0_k' = 0. Both pass folds in speed and maxima of the amplitude.

    Parameters
    ----------
    gear : Gear
    hopf_speed : float
        A Hopf crossing speed [m/s] (from :func:`shimmylab.critical_speeds`).
    amplitude_max : float
        Stop once the torsion amplitude exceeds this [rad]: a stopping rule
        only (the step control's amplitude scale is
        :data:`shimmylab.nonlinear.collocation.AMPLITUDE_SCALE`); at most pi
        where the shimmy state is an angle.
    amplitude_min : float, optional
        Amplitude of the first orbit [rad]; default
        :data:`shimmylab.nonlinear.collocation.AMPLITUDE_MIN` (small, so that the
        Hopf eigenvector is a good first guess even for smoothed friction laws).
    steps : int
        Largest number of orbits on the branch.
    speed_range : (float, float), optional
        Stop when the branch leaves this range (of ``param``).
    param : str
        Continuation variable: ``"V"`` (then ``hopf_speed`` is a speed) or a
        parameter name (then ``hopf_speed`` is its value at the Hopf point, and
        the speed is fixed at ``speed``). The branch's ``speed`` field then holds
        the parameter values.
    speed : float, optional
        Fixed speed [m/s] for a parameter continuation.
    method : {"collocation", "shooting"}
    ntst, ncol : int
        Collocation only: mesh intervals and Gauss points per interval.

    Raises
    ------
    InputError
        Unknown method; an amplitude limit that is not positive, above pi for
        an angle, or below twice the first orbit's amplitude.
    """
    if method not in METHODS:
        raise InputError(f"method: must be one of {', '.join(METHODS)} (got {method!r})")
    amplitude_min = check_amplitudes(gear, amplitude_max, amplitude_min)
    if method == "collocation":
        cb = continue_collocation(gear, hopf_speed, param=param, speed=speed,
                                  amplitude_max=amplitude_max, amplitude_min=amplitude_min,
                                  steps=steps, s_range=speed_range, ntst=ntst, ncol=ncol)
        mults = [o.multipliers for o in cb.orbits]
        return PeriodicBranch(
            amplitude=cb.amplitude, speed=cb.s, period=cb.period, multipliers=mults,
            stable=np.array([o.stable for o in cb.orbits], bool),
            folds=[(b.s, b.amplitude) for b in cb.bifurcations if b.kind == "fold"],
            hopf_speed_m_s=float(hopf_speed), state=gear.model.state_names[primary_state(gear)],
            end=cb.end, bifurcations=list(cb.bifurcations), method="collocation")
    if param != "V":
        if speed is None:
            raise ValueError("a parameter continuation needs the fixed speed")
        hopf_gear, v_hopf = gear.with_values(**{param: hopf_speed}), speed
    else:
        hopf_gear, v_hopf = gear, hopf_speed
    field_ = GearField(gear, param=param, speed=speed)
    n, k = field_.n, primary_state(gear)
    eq = gear.model.equilibrium(hopf_gear.values(), gear.options, speed=v_hopf)[0]
    hopf = lyapunov_coefficient(hopf_gear, v_hopf)
    q = hopf.q * (abs(hopf.q[k]) / hopf.q[k])  # primary component real, positive
    found: list[tuple] = []
    guess = (eq + amplitude_min * np.real(q) / abs(q[k]), 2 * np.pi / hopf.omega, hopf_speed)
    for amp in (amplitude_min, 1.5 * amplitude_min):
        if found:
            _a, x2, t2, v2, *_ = found[-1]
            guess = (eq + (x2 - eq) * amp / _a, t2, v2)
        sol = _newton(field_, guess, amp, k, eq, speed_ref=guess[2])
        if sol is None:
            break
        x0, period, v, mult, peak = sol
        found.append((amp, x0, period, v, mult, peak))
    end = "no orbit found near the Hopf point" if len(found) < 2 else "step limit"
    if len(found) == 2:
        weights = np.concatenate([np.full(n, 1.0 / AMPLITUDE_SCALE), [hopf.omega / (2 * np.pi)],
                                  [1.0 / max(1.0, 0.1 * hopf_speed)]])
        z = [np.concatenate([f[1], [f[2], f[3]]]) for f in found]
        h = float(np.linalg.norm((z[1] - z[0]) * weights))
        h0 = h
        while len(found) < steps:
            if h <= 1e-4 * h0:
                end = "step size underflow"
                break
            length = float(np.linalg.norm((z[-1] - z[-2]) * weights))
            tangent = (z[-1] - z[-2]) / length
            # a stopping rule, not a scale: the step is cut only where it would pass the
            # amplitude limit by more than AMPLITUDE_OVERSHOOT (the amplitude's rate from the
            # secant)
            rate = (found[-1][5] - found[-2][5]) / length
            cap = AMPLITUDE_OVERSHOOT * amplitude_max
            if rate > 0 and found[-1][5] + rate * h > cap:
                h = max((cap - found[-1][5]) / rate, 2e-4 * h0)
            pred = z[-1] + h * tangent
            res = _arclength_newton(field_, pred, tangent, weights, k)
            if res is None:
                h /= 2
                continue
            znew, mult, sol = res
            peak = float(np.max(np.abs(sol.y[k] - eq[k])))
            largest = max(f[5] for f in found)
            if peak < EQUILIBRIUM_AMPLITUDE * amplitude_min or (
                    largest > EQUILIBRIUM_GROWTH * amplitude_min
                    and peak < EQUILIBRIUM_FRACTION * largest):
                end = "reached the equilibrium"  # the branch ends at another Hopf point
                break
            found.append((peak, znew[:n], znew[n], znew[n + 1], mult, peak))
            z.append(znew)
            h = min(2.0 * h, MAX_ARCLENGTH_STEP)
            v = znew[n + 1]
            if peak > amplitude_max:
                end = "amplitude cap"
                break
            if speed_range is not None and not speed_range[0] <= v <= speed_range[1]:
                end = "range end"
                break
    amps = np.array([f[5] for f in found])  # max |x_k - eq_k| over each orbit
    speeds = np.array([f[3] for f in found])
    mults = [f[4] for f in found]
    stable = np.array([_stable(m) for m in mults], bool)
    folds = locate_folds(speeds, amps)
    period = np.array([f[2] for f in found])
    bifs = [b for b, _i in detect_bifurcations(speeds, amps, period, mults)]
    return PeriodicBranch(amplitude=amps, speed=speeds, period=period,
                          multipliers=mults, stable=stable, folds=folds,
                          hopf_speed_m_s=float(hopf_speed),
                          state=gear.model.state_names[k], end=end, bifurcations=bifs,
                          method="shooting")


def locate_folds(speed: np.ndarray, amplitude: np.ndarray) -> list[tuple[float, float]]:
    """Turning points in speed along a branch: (speed, amplitude) of each fold.

    A fold is where the speed stops increasing and starts decreasing (or the
    reverse); its location is the vertex of the parabola V(s) through the three
    orbits around the turn (s: index along the branch).

    Parameters
    ----------
    speed : ndarray
        Speed [m/s] (or parameter value) of each orbit along the branch.
    amplitude : ndarray
        Amplitude of each orbit [rad].
    """
    folds = []
    dv = np.diff(speed)
    for i in range(1, len(dv)):
        if dv[i - 1] * dv[i] < 0:
            v0, v1, v2 = speed[i - 1:i + 2]
            den = v0 - 2 * v1 + v2
            off = 0.5 * (v0 - v2) / den if den else 0.0
            vf = v1 - 0.25 * (v0 - v2) * off
            af = float(np.interp(i + off, np.arange(len(amplitude)), amplitude))
            folds.append((float(vf), af))
    return folds


def _stable(mult: np.ndarray) -> bool:
    trivial = np.argmin(np.abs(mult - 1.0))
    others = np.delete(mult, trivial)
    return bool(np.all(np.abs(others) < 1.0))


@dataclass(frozen=True)
class SteadyStates(Result):
    """Steady-state amplitudes of an ensemble of simulations (speeds x initial amplitudes).

    Attributes
    ----------
    speeds : ndarray (S,)
        Forward speeds [m/s].
    initial_amplitudes : ndarray (A,)
        Initial offsets of the shimmy angle from the equilibrium [rad].
    amplitude : ndarray (S, A)
        Largest |shimmy angle - equilibrium| over the last periods [rad]; 0 if
        the run decayed to rest, inf if it diverged.
    frequency : ndarray (S, A)
        Frequency of the steady oscillation [Hz] (NaN at rest or diverged).
    diverged : ndarray of bool (S, A)
        The run left the model's range (:func:`divergence_limits`).
    t_end : float
        Simulated time of every run [s].
    """

    speeds: np.ndarray
    initial_amplitudes: np.ndarray
    amplitude: np.ndarray
    frequency: np.ndarray
    diverged: np.ndarray
    t_end: float

    def to_xarray(self) -> xr.Dataset:
        """As an :class:`xarray.Dataset` over (speed, initial amplitude), with units."""
        import xarray as xr

        dims = ("speed", "initial_amplitude")
        return xr.Dataset(
            {"amplitude": (dims, self.amplitude, {"units": "rad"}),
             "frequency": (dims, self.frequency, {"units": "Hz"}),
             "diverged": (dims, self.diverged)},
            coords={"speed": ("speed", self.speeds, {"units": "m/s"}),
                    "initial_amplitude": ("initial_amplitude", self.initial_amplitudes,
                                          {"units": "rad"})},
            attrs={"t_end_s": self.t_end})

    def to_pandas(self) -> Any:
        """One row per run, indexed by ``V`` [m/s] and ``initial_amplitude_rad``.

        Columns ``amplitude_rad``, ``frequency_hz``, ``diverged`` (docs/conventions.md:
        a derived quantity carries its unit as a suffix, the speed axis is ``V``);
        ``attrs["units"]`` maps every column and index level to its unit.
        """
        return dataset_frame(self.to_xarray(), keep=(), rename={"speed": "V"})


def brute_force_cycles(gear: Gear, speeds: np.ndarray, amplitudes: np.ndarray, *,
                       periods: float = 60.0, tail: float = 5.0, rtol: float = 1e-8,
                       atol: float = 1e-10) -> SteadyStates:
    """Steady-state amplitude from many simulations run together.

    Every (speed, initial torsion amplitude) pair starts from the equilibrium
    plus that amplitude in the torsion angle and is integrated for ``periods``
    periods of the least stable mode; the amplitude is the largest |x_k - x_eq_k|
    of the torsion angle over the last ``tail`` periods (0: decayed to rest).

    Parameters
    ----------
    gear : Gear
        The gear.
    speeds : ndarray
        Forward speeds [m/s].
    amplitudes : ndarray
        Initial offsets of the shimmy angle [rad].
    periods : float
        Length of each run in periods of the least stable mode.
    tail : float
        Periods at the end over which the amplitude is measured.
    rtol, atol : float
        Integrator tolerances.

    Returns
    -------
    SteadyStates
    """
    speeds, amplitudes = np.asarray(speeds, float), np.asarray(amplitudes, float)
    k = primary_state(gear)
    eq = gear.model.equilibrium(gear.values(), gear.options, speed=float(speeds.mean()))[0]
    poly = linearisation(gear)
    eigs = np.linalg.eigvals(poly(np.broadcast_to(speeds, (1, speeds.size))))[0]
    lam = crossing_eigenvalue(eigs, True)
    f0 = float(np.median(np.abs(lam.imag))) / (2 * np.pi)
    t_end = periods / f0
    samples = int(40 * periods) + 1
    t_out = np.linspace(0.0, t_end, samples)
    vv, aa = np.meshgrid(speeds, amplitudes, indexing="ij")
    x0 = np.tile(eq, (vv.size, 1))
    x0[:, k] += aa.ravel()
    out, diverged = integrate_ensemble(ensemble_field(gear, vv.ravel()), x0, t_out, rtol=rtol,
                                       atol=atol, limits=divergence_limits(gear))
    n_tail = int(40 * tail)
    seg = out[-n_tail:, :, k] - eq[k]
    finite = np.isfinite(diverged) | np.all(np.isnan(seg), axis=0)
    amp = np.where(finite, np.inf, np.nanmax(np.where(np.isnan(seg), 0.0, np.abs(seg)), axis=0))
    start = np.abs(aa.ravel())
    amp = np.where(amp < 1e-3 * np.maximum(start, 1e-12), 0.0, amp)
    # frequency from the interpolated times of the first and last zero crossings in the tail
    tt = t_out[-n_tail:]
    freq = np.full(seg.shape[1], np.nan)
    for j in range(seg.shape[1]):
        y = seg[:, j]
        idx = np.nonzero(np.signbit(y[1:]) != np.signbit(y[:-1]))[0]
        if len(idx) >= 3 and amp[j] > 0:
            tc = tt[idx] - y[idx] * (tt[idx + 1] - tt[idx]) / (y[idx + 1] - y[idx])
            freq[j] = (len(tc) - 1) / 2 / (tc[-1] - tc[0])
    shape = vv.shape
    return SteadyStates(speeds=speeds, initial_amplitudes=amplitudes,
                        amplitude=amp.reshape(shape), frequency=freq.reshape(shape),
                        diverged=np.isfinite(diverged).reshape(shape), t_end=float(t_end))


def hopf_points_in_parameter(gear: Gear, param: str, lo: float, hi: float,
                             speed: float) -> list[float]:
    """Hopf points in a parameter at a fixed speed (general bracketing route).

    Parameters
    ----------
    gear : Gear
        The gear.
    param : str
        Parameter name.
    lo, hi : float
        Range of the parameter searched.
    speed : float
        Fixed speed [m/s].
    """
    def afunc(value: float) -> np.ndarray:
        poly = gear.model.linear_coefficients({**gear.values(), param: value}, gear.options)
        return poly(np.array([speed]))[0]

    return [c[0] for c in general_crossings(afunc, lo, hi) if c[3]]


@dataclass(frozen=True)
class BifurcationResult(DatasetResult):
    """Limit-cycle branches from every Hopf point in a range.

    Attributes
    ----------
    dataset : xarray.Dataset
        One row per orbit (dimension ``orbit``): ``branch``, the continuation
        variable (``speed`` [m/s] or the parameter, SI units), ``amplitude``
        [rad] (max |shimmy angle - equilibrium| over the orbit), ``frequency``
        [Hz], ``stable``, ``max_multiplier`` (largest nontrivial |Floquet
        multiplier|); the Hopf points, folds, bifurcations of cycles, the method and
        the branch ends in the attributes. :meth:`to_pandas` names the continuation
        variable ``V`` or the parameter, the others with their units (``amplitude_rad``,
        ``frequency_hz``; docs/conventions.md).
    branches : list of PeriodicBranch
        The branches, with every orbit's Floquet multipliers and why each ended.
    hopf_points : list of float
        Hopf points in the range (speeds [m/s] or parameter values).
    parameter : str
        ``"V"`` or the continued parameter.
    speed_m_s : float or None
        The fixed speed of a parameter continuation.
    equilibrium : list of (float, float, bool)
        The equilibrium's stability along the range: ``(start, stop, stable)``
        intervals between consecutive Hopf points (checked by eigenvalues at
        each interval's middle).
    """

    dataset: xr.Dataset
    branches: list[PeriodicBranch]
    hopf_points: list[float]
    parameter: str
    speed_m_s: float | None
    equilibrium: list[tuple[float, float, bool]] = field(default_factory=list)
    _figure = "shimmylab.plots.nonlinear:bifurcation_figure"
    #: the frame names the continuation variable as the model does: ``V`` or the parameter
    _frame_rename = {"speed": "V"}

    def _frame_keep(self) -> list[str]:
        return [*map(str, self.dataset.coords), self.parameter]


def bifurcation(gear: Gear, *, param: str = "V", start: float | None = None,
                stop: float | None = None, speed: float | None = None,
                amplitude_max: float = 0.3, steps: int = 60,
                method: str = "collocation",
                progress: Progress | None = None) -> BifurcationResult:
    """Limit-cycle branches from every Hopf point in a range of speed or of a parameter.

    Parameters
    ----------
    gear : Gear
        The gear.
    param : str
        ``"V"`` (continue in speed) or a parameter name (continue in it at the
        fixed ``speed``).
    start, stop : float, optional
        The range of ``param``; for ``"V"`` unset ends come from the model's
        speed range [m/s]; a parameter range must be given.
    speed : float, optional
        Fixed speed [m/s] of a parameter continuation (required then).
    amplitude_max : float
        A branch stops once the shimmy amplitude exceeds this [rad]: a stopping
        rule only, which changes no step of the continuation; at most pi where
        the shimmy state is an angle (every built-in model).
    steps : int
        Largest number of orbits per branch.
    method : {"collocation", "shooting"}
        How the orbits are computed (:func:`continue_orbits`).
    progress : callable, optional
        ``progress(stage, done, total)``: the branches continued so far
        (:data:`shimmylab._io.Progress`).

    Returns
    -------
    BifurcationResult

    Raises
    ------
    InputError
        Unknown parameter, missing range or speed, bad values (an amplitude
        limit above pi rad, for one).
    """
    if method not in METHODS:
        raise InputError(f"method: must be one of {', '.join(METHODS)} (got {method!r})")
    check_amplitudes(gear, amplitude_max)
    names = gear.model.Parameters.names()
    if param == "V":
        if speed is not None:
            raise InputError("speed: a fixed speed is for a continuation in a parameter "
                             "(param, default 'V': the speed is then the continuation "
                             "variable)")
        lo, hi = speed_range(gear, start, stop, names=("start", "stop"))
        hopf = [c.speed_m_s for c in critical_speeds(gear, vmin=lo, vmax=hi).crossings
                if c.kind == "hopf"]
    else:
        if param not in names:
            raise InputError(f"param: unknown parameter '{param}'{suggest(param, names)}")
        if speed is None or not math.isfinite(speed) or speed <= 0:
            raise InputError("speed: a parameter continuation needs a fixed speed > 0 [m/s]")
        if start is None or stop is None or not start < stop:
            raise InputError(f"start, stop: give the range of {param} (start < stop)")
        lo, hi = float(start), float(stop)
        gear.check_scan(param, lo, hi, name="start, stop")
        hopf = hopf_points_in_parameter(gear, param, lo, hi, speed)
    if not (isinstance(steps, int) and steps >= 2):
        raise InputError(f"steps: must be an integer >= 2 (got {steps!r})")
    branches, starts, joined = [], [], set()
    for i, h in enumerate(hopf):
        report(progress, f"limit-cycle branches ({method})", i, len(hopf))
        if i in joined:
            continue  # an earlier branch ended at this Hopf point: it is this one's branch
        b = continue_orbits(gear, h, amplitude_max=amplitude_max, steps=steps,
                            speed_range=(lo, hi), param=param, speed=speed, method=method)
        j = _joined_hopf(gear, b, hopf, i, hi - lo, param, speed)
        if j is not None:
            b.joins_hopf_m_s = float(hopf[j])
            joined.add(j)
        branches.append(b)
        starts.append(i)
    report(progress, f"limit-cycle branches ({method})", len(hopf), len(hopf))
    name = "speed" if param == "V" else param
    rows: dict[str, list] = {"branch": [], name: [], "amplitude": [], "frequency": [],
                             "stable": [], "max_multiplier": []}
    for i, b in zip(starts, branches, strict=True):
        for j in range(len(b.speed)):
            m = b.multipliers[j]
            others = np.delete(m, np.argmin(np.abs(m - 1.0)))
            rows["branch"].append(i)
            rows[name].append(b.speed[j])
            rows["amplitude"].append(b.amplitude[j])
            rows["frequency"].append(b.frequency[j])
            rows["stable"].append(bool(b.stable[j]))
            rows["max_multiplier"].append(float(np.max(np.abs(others))) if others.size else 0.0)
    state = branches[0].state if branches else gear.model.shimmy_state or ""
    attrs = {"branch": {"units": "1", "long_name": "branch number: the Hopf point it starts "
                        "from, counted from 0 in the order of hopf_points (a Hopf point "
                        "that an earlier branch ends at starts none)"},
             "speed": {"units": "m/s", "long_name": "forward speed"},
             "amplitude": {"units": "rad", "long_name": f"limit-cycle amplitude of {state}: "
                           f"max |{state} - equilibrium| over the orbit"},
             "frequency": {"units": "Hz", "long_name": "limit-cycle frequency, 1/period"},
             "stable": {"units": "1", "long_name": "orbit stable: every nontrivial Floquet "
                        "multiplier inside the unit circle (1: yes, 0: no)"},
             "max_multiplier": {"units": "1", "long_name": "largest modulus of the nontrivial "
                                "Floquet multipliers"}}
    if param != "V":
        unit = gear.model.Parameters.unit(param)
        attrs[param] = {"units": "1" if unit in ("-", "") else unit,
                        "long_name": gear.model.Parameters.description(param) or param}
    import xarray as xr

    ds = xr.Dataset({k: ("orbit", np.asarray(v, dtype=bool if k == "stable" else None),
                         attrs[k])
                     for k, v in rows.items()},
                    coords={"orbit": ("orbit", np.arange(len(rows[name])),
                                      {"units": "1", "long_name": "orbit number (all branches, "
                                       "in order)"})},
                    attrs={**base_attrs(gear), "parameter": param, "range": [lo, hi],
                           "fixed_speed_m_s": speed if speed is not None else np.nan,
                           "amplitude_state": branches[0].state if branches else "",
                           "hopf_points": hopf or [np.nan],
                           "folds": [f[0] for b in branches for f in b.folds] or [np.nan],
                           "bifurcations": [f"{c.kind} at {c.s:.10g}" for b in branches
                                            for c in b.bifurcations] or [""],
                           "method": method,
                           "branch_ends": [b.end for b in branches] or [""],
                           "branch_joins_hopf": [b.joins_hopf_m_s for b in branches]
                           or [np.nan]})
    return BifurcationResult(dataset=ds, branches=branches, hopf_points=list(hopf),
                             parameter=param, speed_m_s=speed,
                             equilibrium=_equilibrium_stability(gear, param, lo, hi, hopf, speed))


#: a branch that reaches the equilibrium within this fraction of the range from another
#: Hopf point (the nearest to its end), at a frequency within JOIN_FREQUENCY (relative)
#: of that point's, ends at that point
JOIN_FRACTION = 0.01
JOIN_FREQUENCY = 0.05


def _joined_hopf(gear: Gear, branch: PeriodicBranch, hopf: Sequence[float], own: int,
                 span: float, param: str, speed: float | None) -> int | None:
    """The index of the Hopf point the branch ends at, if it reached the equilibrium there.

    Near it in the parameter and at its frequency (the pair nearest the imaginary axis
    there): a branch ending next to another mode's Hopf point is not that point's branch.
    """
    if branch.end != "reached the equilibrium" or not branch.speed.size or len(hopf) < 2:
        return None
    last = float(branch.speed[-1])
    others = [k for k in range(len(hopf)) if k != own]
    j = min(others, key=lambda k: abs(hopf[k] - last))
    if abs(hopf[j] - last) > JOIN_FRACTION * span:
        return None
    eigs = _eigenvalues_at(gear, param, hopf[j], speed)
    f_hopf = abs(eigs[np.argmin(np.abs(eigs.real))].imag) / (2 * math.pi)
    close = abs(float(branch.frequency[-1]) - f_hopf) <= JOIN_FREQUENCY * f_hopf
    return j if close else None


def _equilibrium_stability(gear: Gear, param: str, lo: float, hi: float, hopf: list[float],
                           speed: float | None) -> list[tuple[float, float, bool]]:
    """(start, stop, stable) of the equilibrium between consecutive Hopf points."""
    ends = [lo, *sorted(h for h in hopf if lo < h < hi), hi]
    out = []
    for a, b in zip(ends[:-1], ends[1:], strict=True):
        eigs = _eigenvalues_at(gear, param, 0.5 * (a + b), speed)
        out.append((float(a), float(b), bool(np.all(eigs.real < 0))))
    return out


def _eigenvalues_at(gear: Gear, param: str, value: float, speed: float | None) -> np.ndarray:
    """Eigenvalues of the linearisation at ``param = value`` (the speed if ``param`` is V,
    else at the fixed ``speed``)."""
    values = gear.values() if param == "V" else {**gear.values(), param: value}
    v = value if param == "V" else float(speed or 0.0)
    return np.linalg.eigvals(gear.model.linear_coefficients(values, gear.options)(
        np.array([v]))[0])
