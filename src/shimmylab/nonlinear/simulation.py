"""Time-domain simulation of any model in its nonlinear form.

Two integrators:

* :func:`simulate` - one run with :func:`scipy.integrate.solve_ivp` (LSODA,
  which switches to a stiff method where the smoothed non-smooth laws need it),
  a terminal event that stops a run that blows up, and output on a uniform
  time grid;
* :func:`integrate_ensemble` - many runs at once (speeds x initial conditions):
  a vectorised Dormand-Prince 5(4) method with one adaptive step for the
  whole ensemble (error norm = the worst member), dense output by cubic Hermite
  interpolation. It is the brute-force route to limit cycles.

Disturbances: initial state offsets from the equilibrium (``x0``), an ideal
impulse (a jump of a rate state at t = 0, ``impulse``), and a lateral runway
input (the runway under the tire moves sideways, :class:`Runway`) for models
that take one.

A run *diverges* when a state is not finite, an angle (a state in rad)
exceeds pi/2, or any state exceeds ``blowup`` (1e3 in SI units); it stops
there, cleanly, with the time recorded. A start at or beyond these limits is
refused (``InputError`` naming ``x0`` or ``impulse``): it would be no result.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from shimmylab._io import Progress, report
from shimmylab.errors import InputError, check_number, suggest
from shimmylab.linear.stability import MAX_SPEED, eigenvalues, has_inverse_speed, linearise
from shimmylab.models import Gear, parse_number
from shimmylab.results import Result, unit_frame

if TYPE_CHECKING:  # imported where used (not needed by the limit-cycle solvers)
    import xarray as xr

__all__ = ["Runway", "SimulationResult", "simulate", "classify", "integrate_ensemble",
           "primary_state", "parse_runway", "modal_fit", "Mode", "default_interval",
           "output_rows"]

BLOWUP = 1e3
#: smallest integration step, as a fraction of the run's duration; a run that needs
#: smaller steps (rates of 1e300 from a huge runway input) has diverged
MIN_STEP = 1e-12
MAX_ROWS = 1_000_000
#: smallest disturbance (largest |x0|, |impulse| or runway amplitude, SI units) a run
#: resolves: the integrator's absolute tolerance is ``atol`` times the disturbance, and
#: below this the tolerance and the decaying response reach the subnormal range of
#: double precision (below 2.2e-308), where LSODA stops at once and the arithmetic
#: loses its digits; 1e-200 leaves 100 decades of decay above that range
MIN_DISTURBANCE = 1e-200
#: a runway must take at least this many of the integrator's smallest steps
#: (``MIN_STEP`` of the run) to pass one wavelength (sine) or the bump under the tire
RUNWAY_MIN_STEPS = 100
#: work budget of a run with a runway input, in evaluations of the vector field: at most
#: ``RUNWAY_WORK_ALLOWANCE`` plus ``RUNWAY_WORK_PER_PERIOD`` per period of the model's
#: fastest mode (``max |lambda| / 2 pi`` at the speed) of the simulated time reached.
#: Measured on the seed gear at 100 m/s (fastest mode 23 Hz): a sine runway forcing at
#: 20 Hz takes 165 evaluations per period of that mode, at 1 kHz about 4200, at 2 kHz
#: about 6400: the budget admits runway content up to about 100 times the fastest mode
#: (2 kHz there: a 5 cm wavelength at 100 m/s, shorter than the tire's contact patch,
#: filtered by the gear), about a minute of work for a 5 s run; content faster than that
#: is refused after the allowance (half a second of work), not integrated for hours
RUNWAY_WORK_PER_PERIOD = 1e4
#: evaluations a runway run may spend before the budget per period applies: the start, the
#: edges of a bump or a step in the runway velocity (a few hundred each)
RUNWAY_WORK_ALLOWANCE = 10_000
#: smallest ``atol`` (relative to the disturbance): a smaller one asks LSODA for error
#: control far below what double precision resolves of the response, and it crawls
#: (1e-320 never finishes)
MIN_ATOL = 1e-20
#: loosest ``rtol``. Measured on the seed gear (xiao2025-table1, from 0.01 rad) against the
#: eigenvalues of A(V), with ``atol`` at MAX_ATOL too: at this bound every growth rate is
#: within 2 % and every frequency within 0.05 % (60, 100, 148, 155 m/s: -5.590 for -5.503
#: 1/s, -3.788 for -3.772, -0.2473 for -0.2456, 0.2189 for 0.2212; somieski1997 at 80 m/s
#: -0.690 for -0.678). Looser, the error grows: 1e-3 gives 0.2380 at 155 m/s (8 %), 1e-2
#: gives 0.3135 (42 %), and 1 calls the decaying gear at 60 m/s growing
MAX_RTOL = 1e-4
#: loosest ``atol`` (relative to the disturbance, as ``atol`` is: the integrator's absolute
#: tolerance is ``atol`` times the largest |x0|, |impulse| or runway amplitude). The rate
#: is fitted to peaks down to NOISE_FLOOR (1e-6) of the largest, and an absolute error
#: control coarser than that reaches into them: on the seed gear at 60 m/s (-5.503 1/s),
#: 1e-6 gives -5.503 over 3 s and -5.458 over 6 s, 1e-5 gives -4.790 (13 %), 1e-4 and
#: looser no rate or frequency at all (the fit rejected; 1 gave 7.6 Hz from the peaks)
MAX_ATOL = 1e-6


@dataclass(frozen=True)
class Runway:
    """Lateral runway profile under the tire, y_g(x) [m] at distance x = V t.

    ``kind = "sine"``: ``y_g = amplitude sin(2 pi x / length)``;
    ``kind = "bump"``: one lateral bump ``amplitude (1 - cos(2 pi x/length))/2``
    for ``0 <= x <= length``, zero elsewhere.

    Attributes
    ----------
    kind : {"sine", "bump"}
        Shape of the profile.
    amplitude : float
        Lateral amplitude [m].
    length : float
        Wavelength of the sine, or length of the bump [m].
    """

    kind: str
    amplitude: float
    length: float

    def velocity(self, t: Any, speed: Any) -> Any:
        """Lateral velocity of the runway under the tire, d y_g/dt [m/s].

        Parameters
        ----------
        t : float or ndarray
            Time [s].
        speed : float or ndarray
            Forward speed [m/s].
        """
        k = 2 * np.pi / self.length
        x = np.asarray(speed) * np.asarray(t)
        if self.kind == "sine":
            return self.amplitude * k * speed * np.cos(k * x)
        inside = (x >= 0) & (x <= self.length)
        return np.where(inside, self.amplitude * k / 2 * speed * np.sin(k * x), 0.0)


class RunwayInput(Protocol):
    """A lateral input under the tire: :class:`Runway`, or any object with ``velocity``."""

    def velocity(self, t: Any, speed: Any) -> Any:
        """Lateral velocity under the tire [m/s] at time ``t`` [s] and speed [m/s]."""
        ...


def parse_runway(text: str) -> Runway:
    """``sine:AMPLITUDE:WAVELENGTH`` or ``bump:AMPLITUDE:LENGTH`` (m).

    Parameters
    ----------
    text : str
        The ``--runway`` text.
    """
    parts = text.split(":")
    if len(parts) != 3 or parts[0] not in ("sine", "bump"):
        raise InputError(f"runway {text}: expected sine:AMPLITUDE:WAVELENGTH or "
                         "bump:AMPLITUDE:LENGTH (m)")
    field = _length_field(parts[0])  # the field as the user wrote it
    return _positive_length(Runway(parts[0], parse_number(parts[1], what="runway AMPLITUDE"),
                                   parse_number(parts[2], what=f"runway {field}")))


def _length_field(kind: str) -> str:
    """The name of a runway's length as its spec writes it: WAVELENGTH (sine) or LENGTH."""
    return "WAVELENGTH" if kind == "sine" else "LENGTH"


def _positive_length(runway: Runway) -> Runway:
    """``runway``, or an InputError naming its WAVELENGTH or LENGTH if that is not positive."""
    if runway.length <= 0:
        raise InputError(f"runway {_length_field(runway.kind)}: must be positive "
                         f"(got {runway.length})")
    return runway


def primary_state(gear: Gear) -> int:
    """Index of the state used to measure a response: the model's ``shimmy_state``.

    A model that declares none: its first angle (unit rad), else its first state.

    Parameters
    ----------
    gear : Gear
        The gear simulated.
    """
    if gear.model.shimmy_state is not None:
        return gear.model.state_names.index(gear.model.shimmy_state)
    units = gear.model.state_units
    return units.index("rad") if "rad" in units else 0


@dataclass(frozen=True)
class ForcedResponse(Result):
    """The response to a persistent (sine) runway input, and what the free motion does.

    Attributes
    ----------
    forcing_frequency_hz : float
        ``V / wavelength`` [Hz]: the frequency at which the runway forces the gear.
    response_frequency_hz : float or None
        Frequency of the steady response [Hz]: the spacing of the shimmy state's
        peaks over the second half of the forced record (None where it holds fewer
        than three regular peaks); a forced record's :attr:`ResponseSummary.frequency_hz`
        is this one.
    amplitude : dict of str -> float
        Steady forced amplitude of each state over the last fifth of the record
        (SI units of the state).
    free_motion : {"decaying", "growing", "limit_cycle", "diverged", "at_rest", "no_motion", \
"too_short"}
        What the gear does once the forcing is removed: the run continued
        from its final state with a smooth runway, classified alone.
    free_growth_rate_1_s : float or None
        Growth rate of that free motion [1/s] (None where :func:`classify` gives none).
    linear_verdict : {"stable", "marginal", "unstable"}
        The linear stability of the equilibrium at this speed,
        :attr:`shimmylab.linear.stability.EigenResult.verdict`: ``marginal`` where no
        eigenvalue is right of the imaginary axis and one is on it to rounding
        (``axis_tol_1_s``: at a crossing speed), where the sign of its real part is no
        verdict.
    """

    forcing_frequency_hz: float
    response_frequency_hz: float | None
    amplitude: dict[str, float]
    free_motion: str
    free_growth_rate_1_s: float | None
    linear_verdict: str


@dataclass(frozen=True)
class Mode(Result):
    """One damped mode found in a record by :func:`modal_fit`.

    Attributes
    ----------
    growth_rate_1_s : float
        Real part of the mode's exponent [1/s] (negative: decaying).
    frequency_hz : float
        Its frequency [Hz] (0 for a non-oscillating component).
    share : float
        Its share of the shimmy state's mean square over the fitted window
        (dimensionless, 0 to about 1; the shares of modes that beat against each other
        need not sum to 1).
    """

    growth_rate_1_s: float
    frequency_hz: float
    share: float


@dataclass(frozen=True)
class ResponseSummary(Result):
    """What a simulated response did.

    Attributes
    ----------
    status : {"decaying", "growing", "limit_cycle", "diverged", "forced", "at_rest", \
"no_motion", "too_short"}
        ``too_short``: the record is too short to say whether the motion grows
        (:attr:`judge_s`: the peaks it holds are too few for a fit, and its envelope
        is no measure of a mode a few periods of which it does not hold; growth rate
        and frequency None). ``limit_cycle`` only for sustained self-excited periodic motion; a gear
        whose free motion decays but that is driven by a persistent runway input
        is ``forced`` (its forced response in :attr:`forced`); ``at_rest``: the
        motion has stopped within the record with the gear held away from its
        equilibrium (the states in :attr:`offset`); ``no_motion``: nothing moved
        (every state stays at its equilibrium: the disturbance is zero).
    growth_rate_1_s : float or None
        Growth rate [1/s] of the slowest-decaying oscillating mode the modal fit finds
        in the record, the shimmy (:attr:`modes`, the first; of the slowest mode where
        it grows or none oscillates; for a limit cycle, of its last peaks); None for
        ``at_rest``, ``no_motion``, ``diverged``, where the fitted peaks span fewer
        than :data:`MIN_FIT_PERIODS` periods (see :attr:`fit_periods`), and where the
        record is not a sum of damped modes (:attr:`fit_residual`).
    frequency_hz : float or None
        Frequency of that mode [Hz]; where the peaks span too few periods for a rate
        (and for ``diverged``: over the first half of its peaks), of the slowest-decaying
        oscillating mode of a modal fit over the peaks; for a limit cycle, from the
        spacing of its last five peaks. None where no modal fit is accepted or none of
        its modes oscillates (never the spacing of the peaks of a decaying or growing
        record: a creep the oscillation rides on, or a mode beating with it, moves them),
        and for ``at_rest`` and ``no_motion``.
    amplitude : dict of str -> float
        Largest |state - equilibrium| over the last fifth of the record (SI).
    diverged_at_s : float or None
        When the run left the model's range (:func:`divergence_limits`) [s].
    forced : ForcedResponse or None
        Under a sine runway: the forced response and the free motion.
    offset : dict of str -> float
        For ``at_rest``: each state held away from its equilibrium, and its
        final value minus the equilibrium (mean over the last fifth, SI). For a
        motion that still oscillates, but about a level away from the equilibrium
        that a persistent input holds it at (a runway drifting sideways at a
        constant velocity: the gear tracks it at a steady deflection), each state
        settled about such a level and that level (the same mean, SI); the status,
        growth rate and frequency are then of the motion about it. Empty otherwise.
    fit_periods : int or None
        Number of periods spanned by the peaks the growth rate is fitted to (the
        later half of the peaks); None where no peaks were fitted.
    modes : tuple of Mode
        The damped modes :func:`modal_fit` found in the fitted window, those with at
        least :data:`MODE_MIN_SHARE` of the shimmy state's mean square (an oscillating
        one: of its oscillating part), the reported one first (``growth_rate_1_s`` and
        ``frequency_hz`` are its), then the others slowest-decaying first. Empty where no
        growth rate was fitted (a limit cycle, a short record: its frequency may still
        come from a fit, :attr:`fit_residual`) or no fit accepted (one that leaves
        :data:`MODE_MIN_SHARE` or more of the record unexplained).
    fit_residual : float or None
        RMS of what the modal fit leaves unexplained, relative to the RMS of the window
        (all states, each scaled by its own RMS); None where no modal fit was made.
    oscillation_end_s : float or None
        For ``decaying`` and ``growing``: where the shimmy state's oscillation dies out
        within the record, the time of its last peak above the noise floor [s], when the
        record goes on for more than two periods after it (the oscillation has decayed
        below what its peaks resolve: under :data:`NOISE_FLOOR` of the record, or under a
        slower creep it rides on): a longer run adds no peaks. None where the peaks go on
        to the end of the record.
    judge_s : float or None
        For ``too_short``: the shortest record that can be judged [s],
        :data:`MIN_JUDGE_PERIODS` periods of the slowest oscillating mode of the
        linearisation at this speed (damping ratio below :data:`JUDGE_MAX_DAMPING`).
    """

    status: str
    growth_rate_1_s: float | None
    frequency_hz: float | None
    amplitude: dict[str, float]
    diverged_at_s: float | None
    forced: ForcedResponse | None = None
    offset: dict[str, float] = field(default_factory=dict)
    fit_periods: int | None = None
    modes: tuple[Mode, ...] = ()
    fit_residual: float | None = None
    oscillation_end_s: float | None = None
    judge_s: float | None = None


@dataclass
class SimulationResult(Result):
    """One simulated response.

    Attributes
    ----------
    t : ndarray
        Times [s].
    x : ndarray, shape (len(t), n)
        States (absolute, SI units), in the model's state order.
    state_names : tuple of str
    equilibrium : ndarray
        The equilibrium state the response is measured from (SI units).
    speed_m_s : float
        Forward speed [m/s].
    diverged_at_s : float or None
        Time at which the run was stopped because it blew up.
    summary : ResponseSummary
        What the response did (:func:`classify`; forced or self-excited).
    state_units : tuple of str
        SI unit of each state.
    """

    t: np.ndarray
    x: np.ndarray
    state_names: tuple[str, ...]
    equilibrium: np.ndarray
    speed_m_s: float
    diverged_at_s: float | None
    summary: ResponseSummary | None = None
    state_units: tuple[str, ...] = ()

    def to_xarray(self) -> xr.Dataset:
        """Time x state as an :class:`xarray.Dataset`: one variable per state, with units."""
        import xarray as xr

        units = self.state_units or ("",) * len(self.state_names)
        return xr.Dataset(
            {name: ("t", self.x[:, k], {"units": unit, "long_name": f"state {name}",
                                        "equilibrium": float(self.equilibrium[k])})
             for k, (name, unit) in enumerate(zip(self.state_names, units, strict=True))},
            coords={"t": ("t", self.t, {"units": "s", "long_name": "time"})},
            attrs={"speed_m_s": self.speed_m_s,
                   "status": self.summary.status if self.summary else "",
                   "diverged_at_s": np.nan if self.diverged_at_s is None
                   else self.diverged_at_s})

    def to_pandas(self) -> Any:
        """Time x state as a :class:`pandas.DataFrame` indexed by time ``t_s`` [s].

        One column per state, named with the suffix of its SI unit (``y_m``,
        ``theta_rad``, ``theta_dot_rad_s``; docs/conventions.md); ``attrs["units"]``
        maps every column and the index to its unit.
        """
        frame = self.to_xarray().to_dataframe()
        units = self.state_units or ("",) * len(self.state_names)
        return unit_frame(frame, {"t": "s", **dict(zip(self.state_names, units, strict=True))})

    def rows(self):
        """CSV rows: t, then the states."""
        for t, x in zip(self.t, self.x, strict=True):
            yield [repr(float(t)), *(repr(float(v)) for v in x)]


def _state_vector(gear: Gear, values: Mapping[str, float], what: str) -> np.ndarray:
    names = gear.model.state_names
    out = np.zeros(len(names))
    for name, v in values.items():
        if name not in names:
            raise InputError(f"{what} {name}: unknown state{suggest(name, names)}; states: "
                             f"{', '.join(names)}")
        out[names.index(name)] = v
    return out


def divergence_limits(gear: Gear) -> np.ndarray:
    """Per-state magnitude past which a simulation is called diverged (pi/2 for angles)."""
    return np.array([np.pi / 2 if u == "rad" else BLOWUP for u in gear.model.state_units])


#: a trial state this many times past the divergence limits stops the run at once
_RUNAWAY = 10.0


class _Runaway(Exception):
    def __init__(self, t: float):
        super().__init__(t)
        self.t = float(t)


class _TooMuchWork(Exception):
    """A runway run spent more evaluations than its budget for the time reached."""

    def __init__(self, t: float, count: int):
        super().__init__(t, count)
        self.t = float(t)
        self.count = int(count)


class _NotFinite(Exception):
    """The vector field is not finite at a state within the divergence limits."""

    def __init__(self, t: float):
        super().__init__(t)
        self.t = float(t)


def _check_states(given: Any, what: str) -> dict[str, float] | None:
    """``x0`` or ``impulse`` as a dict of state name -> float, or an InputError naming it."""
    if given is None:
        return None
    if not isinstance(given, Mapping):
        raise InputError(f"{what}: must be a mapping of state name -> value in SI units, such "
                         f"as {{'theta': 0.01}} (got {type(given).__name__})")
    out = {}
    for name, v in given.items():
        if not isinstance(name, str):
            raise InputError(f"{what}: a state name must be a string (got {name!r})")
        out[name] = check_number(f"{what} {name}", v)
    return out


def _check_runway_input(runway: Any) -> RunwayInput | None:
    """``runway`` as a runway input: a :class:`Runway` (its fields checked), the spec string
    :func:`parse_runway` reads (as ``--runway`` gives it), or an object with ``velocity``;
    else an InputError naming ``runway``."""
    if runway is None:
        return None
    if isinstance(runway, str):
        return parse_runway(runway)
    if isinstance(runway, Runway):
        if runway.kind not in ("sine", "bump"):
            raise InputError(f"runway: kind must be 'sine' or 'bump' (got {runway.kind!r})")
        return _positive_length(Runway(
            runway.kind, check_number("runway AMPLITUDE", runway.amplitude),
            check_number(f"runway {_length_field(runway.kind)}", runway.length)))
    if not callable(getattr(runway, "velocity", None)):
        raise InputError("runway: must be a Runway, a spec sine:AMPLITUDE:WAVELENGTH or "
                         "bump:AMPLITUDE:LENGTH (m), or an object with velocity(t, speed) "
                         f"[m/s] (got {type(runway).__name__})")
    return runway


def _check_disturbance(x0: Mapping[str, float] | None, impulse: Mapping[str, float] | None,
                       runway: RunwayInput | None, size: float) -> None:
    """Refuse a non-zero disturbance below :data:`MIN_DISTURBANCE`, naming its largest entry."""
    if not 0 < size < MIN_DISTURBANCE:
        return
    entries = [(abs(v), f"{what} {name}", v) for what, given in (("x0", x0), ("impulse", impulse))
               for name, v in (given or {}).items()]
    if isinstance(runway, Runway):
        entries.append((abs(runway.amplitude), "runway AMPLITUDE", runway.amplitude))
    _, name, value = max(entries, key=lambda e: e[0])
    raise InputError(f"{name}: {value:g} is below the smallest disturbance a run resolves "
                     f"({MIN_DISTURBANCE:g} in SI units, MIN_DISTURBANCE: smaller ones reach the "
                     "subnormal range of double precision); give 0 for none")


def _check_start(gear: Gear, x0: Mapping[str, float] | None,
                 impulse: Mapping[str, float] | None, offsets: np.ndarray) -> None:
    """Refuse an initial offset at or beyond the divergence limits (:func:`divergence_limits`).

    Such a start is no result: the run would stop as diverged at t = 0. An angle is
    bounded at pi/2 rad (which also keeps it within half a turn, where it names a
    physical orientation), a displacement or rate at :data:`BLOWUP` (SI units). The
    message names the argument that gave the state (``x0``, ``impulse``, or both when
    both did: their sum is the offset), the state and its limit.
    """
    limits = divergence_limits(gear)
    for k, (name, unit) in enumerate(zip(gear.model.state_names, gear.model.state_units,
                                         strict=True)):
        if abs(offsets[k]) < limits[k]:
            continue
        given = [what for what, values in (("x0", x0), ("impulse", impulse))
                 if name in (values or {})]
        whose = ", ".join(given)
        total = " (the sum of both)" if len(given) > 1 else ""
        rule = "pi/2 for an angle" if unit == "rad" else f"BLOWUP, {BLOWUP:g} in SI units"
        raise InputError(f"{whose} {name}: an initial offset{total} of {offsets[k]:g} {unit} "
                         f"is at or beyond the divergence limit of {limits[k]:.4g} {unit} "
                         f"({rule}; divergence_limits), where a run stops as diverged at "
                         f"once; give less than {limits[k]:.4g} {unit} in magnitude")


def _check_runway(runway: Runway, field_: Any, start: np.ndarray, speed: float,
                  t_final: float, fastest: np.ndarray) -> None:
    """Refuse a runway the integrator cannot follow: too short, or too steep."""
    if runway.amplitude == 0 or speed == 0:
        return
    kind = _length_field(runway.kind)
    passing = runway.length / speed  # time to pass one wavelength, or the bump [s]
    step = MIN_STEP * t_final
    if passing < RUNWAY_MIN_STEPS * step:
        raise InputError(f"runway {kind}: the runway passes under the tire in {passing:.3g} s "
                         f"per {kind.lower()} at {speed:g} m/s, less than {RUNWAY_MIN_STEPS} of "
                         f"the integrator's smallest steps ({step:.3g} s); use a longer {kind}")
    with np.errstate(all="ignore"):
        peak = abs(runway.amplitude) * (2 if runway.kind == "sine" else 1) * np.pi \
            / runway.length * speed
        rates = [field_(start, speed, u) for u in (peak, -peak)]
    if not math.isfinite(peak) or not all(np.all(np.abs(r) < fastest) for r in rates):
        raise InputError(f"runway AMPLITUDE: the runway's lateral velocity (up to {peak:.3g} "
                         "m/s) would carry the gear past the model's range within the "
                         "integrator's smallest step; use a smaller AMPLITUDE")


def _runway_budget(gear: Gear, speed: float, t_final: float,
                   eigen: Any = None) -> tuple[float, float]:
    """The runway work budget: evaluations per second of simulated time, and the fastest
    mode's frequency [Hz] it is set by (:data:`RUNWAY_WORK_PER_PERIOD`).

    Why a budget on the work rather than a check of the runway's frequency: a runway
    input is any object with ``velocity(t, speed)`` (a user's measured profile, the
    test rig's flywheel), which declares no frequency; sampling it cannot bound its
    content (a tone at a multiple of the sampling rate aliases to a constant, and content
    may start late in the run); a floor on the step size cannot tell one sharp event (the
    edge of a bump, a step in the runway velocity: a few tiny steps) from content that is
    fast throughout (tiny steps all the way). The count of evaluations against the
    simulated time reached measures what makes a run crawl, whatever the input; it is
    deterministic (a count, not a clock), does not change a run it does not stop, and
    stops a run that cannot advance after :data:`RUNWAY_WORK_ALLOWANCE` evaluations.
    """
    e = eigen if eigen is not None else eigenvalues(gear, speed)
    fastest = float(np.max(np.abs(e.eigenvalues))) / (2 * np.pi) if e.eigenvalues.size \
        else 0.0
    fastest = max(fastest, 1.0 / t_final)  # (a model at rest everywhere: the run's own scale)
    return RUNWAY_WORK_PER_PERIOD * fastest, fastest


def _too_fast(runway: RunwayInput, speed: float, fastest: float, stop: _TooMuchWork) -> str:
    """The one-line message of a runway run stopped by its work budget."""
    work = (f"{stop.count} evaluations of the vector field had reached only t = {stop.t:.3g} "
            f"s, beyond the budget of {RUNWAY_WORK_ALLOWANCE} plus {RUNWAY_WORK_PER_PERIOD:g} "
            f"per period of the model's fastest mode ({fastest:.3g} Hz at {speed:g} m/s; "
            "RUNWAY_WORK_PER_PERIOD)")
    if isinstance(runway, Runway):
        kind = _length_field(runway.kind)
        what = (f"forcing at {speed / runway.length:.3g} Hz" if runway.kind == "sine" else
                f"the bump passes under the tire in {runway.length / speed:.3g} s")
        return (f"runway {kind}: the runway is faster than the integrator can follow in "
                f"reasonable work ({what}): {work}; use a longer {kind}")
    return (f"runway: the runway input is faster than the integrator can follow in reasonable "
            f"work: {work}; content far above the model's modes is filtered by the gear: "
            "smooth the input")


def _diverged_at_start(gear: Gear, start: np.ndarray, eq: np.ndarray, speed: float,
                       t: float = 0.0) -> SimulationResult:
    """The result of a run that diverged at once (at ``t``): only its initial state."""
    result = SimulationResult(t=np.array([0.0]), x=start[None, :].copy(),
                              state_names=gear.model.state_names, equilibrium=eq,
                              speed_m_s=float(speed), diverged_at_s=float(t),
                              state_units=tuple(gear.model.state_units))
    amp = {name: float(abs(v)) for name, v in zip(gear.model.state_names, start - eq,
                                                   strict=True)}
    result.summary = ResponseSummary("diverged", None, None, amp, float(t))
    return result


def default_interval(gear: Gear, speed: float, eigen: Any = None) -> float:
    """The output interval :func:`simulate` takes by default [s].

    1/40 of the period of the least damped oscillatory mode at ``speed`` (of a
    10 Hz mode where there is none, or at V = 0).

    Parameters
    ----------
    gear : Gear
    speed : float
        Forward speed [m/s].
    eigen : optional
        The eigenvalues at ``speed`` (:func:`shimmylab.linear.stability.eigenvalues`),
        if already computed.

    Returns
    -------
    float
        The interval [s].
    """
    if eigen is None and speed > 0:
        eigen = eigenvalues(gear, speed)
    osc = eigen.frequency_hz[eigen.frequency_hz > 0] if eigen is not None else np.array([])
    f = float(osc[0]) if osc.size else 10.0
    return 1.0 / (40 * max(f, 1e-3))


def output_rows(t_end: float, dt: float) -> int:
    """Rows of the output grid of a run of ``t_end`` [s] at interval ``dt`` [s].

    Parameters
    ----------
    t_end : float
        Duration [s].
    dt : float
        Output interval [s].

    Returns
    -------
    int
        ``int(t_end / dt) + 1``: the rows from t = 0.

    Raises
    ------
    InputError
        ``dt`` not a positive interval, :data:`MAX_ROWS` rows or more, or a run
        shorter than one interval (fewer than two rows).
    """
    if not math.isfinite(dt) or dt <= 0:
        raise InputError(f"dt: must be a positive interval in s (got {dt})")
    ratio = t_end / dt
    if ratio >= MAX_ROWS:
        raise InputError(f"t_end/dt: {ratio + 1:.3g} output rows (limit {MAX_ROWS}); "
                         "shorten the run or lengthen the output interval")
    rows = int(ratio) + 1
    if rows < 2:
        raise InputError(f"t_end/dt: the duration {t_end:g} s is shorter than one output "
                         f"interval, {dt:g} s")
    return rows


def simulate(gear: Gear, *, speed: float, t_end: float = 5.0, dt: float | None = None,
             x0: Mapping[str, float] | None = None, impulse: Mapping[str, float] | None = None,
             runway: RunwayInput | str | None = None, rtol: float = 1e-9,
             atol: float = 1e-9,
             progress: Progress | None = None) -> SimulationResult:
    """Simulate one response of the nonlinear model.

    Parameters
    ----------
    gear : Gear
    speed : float
        Forward speed [m/s].
    t_end : float
        Duration [s].
    dt : float, optional
        Output interval [s]; default 1/40 of the period of the least damped
        oscillatory mode at this speed (at most 1e6 rows).
    x0 : mapping, optional
        Initial offsets from the equilibrium, state name -> value (SI). Default:
        ``{primary torsion angle: 0.01 rad}`` when no other disturbance is given.
    impulse : mapping, optional
        Jumps of states at t = 0 (an ideal impulse on a rate state, e.g.
        ``{"theta_dot": 0.5}`` rad/s).
    runway : Runway or str, optional
        Lateral runway input: a :class:`Runway`, its spec ``sine:AMPLITUDE:WAVELENGTH``
        or ``bump:AMPLITUDE:LENGTH`` [m] (:func:`parse_runway`, as ``--runway`` takes
        it), or any object with ``velocity(t, speed)`` [m/s], such as the test rig's
        flywheel.
    rtol, atol : float
        Integrator tolerances (``atol`` relative to the size of the disturbance: the
        largest |x0|, |impulse| or runway amplitude), at most :data:`MAX_RTOL` (1e-4)
        and :data:`MAX_ATOL` (1e-6): looser ones give growth rates, frequencies and
        verdicts the eigenvalues do not bear out.
    progress : callable, optional
        ``progress(stage, t, t_end)``: the simulated time reached [s], at most
        every 1 % of the run (:data:`shimmylab._io.Progress`).

    Raises
    ------
    InputError
        For bad input (a number that is no finite real number, a bool among them; ``x0``
        or ``impulse`` not a mapping; a ``runway`` that is no runway input; tolerances
        beyond :data:`MAX_RTOL`, :data:`MAX_ATOL`), an initial offset at or beyond the
        divergence limits
        (``x0``, ``impulse``; :func:`divergence_limits`: pi/2 rad for an angle,
        :data:`BLOWUP` for any other state), a runway given to a model without a runway input, a
        non-zero disturbance below :data:`MIN_DISTURBANCE`, a
        runway the integrator cannot follow (too short, too steep, or content too
        fast to integrate in reasonable work: the work budget of
        :data:`RUNWAY_WORK_PER_PERIOD`, see :func:`_runway_budget`), and a failed
        integration (LSODA's message, naming the input: a failure is not a divergence).
    """
    speed, t_end, rtol, atol = (check_number(name, value) for name, value in (
        ("speed", speed), ("t_end", t_end), ("rtol", rtol), ("atol", atol)))
    if dt is not None:
        dt = check_number("dt", dt)
    x0, impulse = _check_states(x0, "x0"), _check_states(impulse, "impulse")
    runway = _check_runway_input(runway)
    if speed < 0:
        raise InputError(f"speed: must be a finite speed >= 0 (got {speed})")
    if speed > MAX_SPEED:
        raise InputError(f"speed: {speed:g} m/s is beyond the {MAX_SPEED:g} m/s the engine "
                         "resolves in double precision (MAX_SPEED); use a smaller speed")
    if not math.isfinite(t_end) or t_end <= 0:
        raise InputError(f"t_end: must be a positive duration in s (got {t_end})")
    model, p, opts = gear.model, gear.values(), gear.options
    if speed == 0 and has_inverse_speed(linearise(gear)):
        raise InputError("speed: the model has 1/V terms and is not defined at V = 0; "
                         "use V > 0")
    for what, tol in (("rtol", rtol), ("atol", atol)):
        if tol <= 0:
            raise InputError(f"{what}: must be a positive tolerance (got {tol})")
    if atol < MIN_ATOL:
        raise InputError(f"atol: must be at least {MIN_ATOL:g} (MIN_ATOL, relative to the "
                         f"disturbance; got {atol:g})")
    if rtol > MAX_RTOL:
        raise InputError(f"rtol: {rtol:g} is looser than {MAX_RTOL:g} (MAX_RTOL), the loosest "
                         "tolerance whose growth rates and frequencies agree with the "
                         "eigenvalues; a looser one can give a wrong verdict (rtol 1 calls a "
                         "decaying gear growing): give at most MAX_RTOL")
    if atol > MAX_ATOL:
        raise InputError(f"atol: {atol:g} is looser than {MAX_ATOL:g} (MAX_ATOL, relative to "
                         "the disturbance, the largest |x0|, |impulse| or runway amplitude), "
                         "the loosest whose growth rates and frequencies agree with the "
                         "eigenvalues; a looser one lets the integration error into the "
                         "decayed record the rate is fitted to: give at most MAX_ATOL")
    if runway is not None and not model.system_info(opts).ground:
        raise InputError(f"runway: the model {model.name} has no runway input (its equations "
                         "have no lateral velocity of the runway under the tire); a runway "
                         "cannot disturb it: give x0 or impulse")
    offsets = _state_vector(gear, x0 or {}, "x0") + _state_vector(gear, impulse or {},
                                                                   "impulse")
    _check_start(gear, x0, impulse, offsets)
    eq = model.equilibrium(p, opts, speed=max(speed, 1e-3))[0]
    start = eq + offsets
    if not x0 and not impulse and runway is None:
        start[primary_state(gear)] += 0.01
    # the eigenvalues set the default output interval and a runway run's work budget
    e = eigenvalues(gear, speed) if speed > 0 and (dt is None or runway is not None) else None
    if dt is None:
        dt = default_interval(gear, speed, e)
    rows = output_rows(t_end, dt)
    limits = divergence_limits(gear)
    field_ = model.field_function(p, opts)
    fastest = limits / (MIN_STEP * float(dt * (rows - 1) or t_end))
    stage = "simulating [s]"
    told = [0.0]
    t_final = float(dt * (rows - 1))
    size = max(float(np.max(np.abs(start - eq))),
               abs(runway.amplitude) if isinstance(runway, Runway) else 0.0)
    _check_disturbance(x0, impulse, runway, size)
    if isinstance(runway, Runway):
        _check_runway(runway, field_, start, float(speed), t_final, fastest)
    # work budget of a runway run (_runway_budget): evaluations, and the time reached
    per_second, fastest_mode = _runway_budget(gear, speed, t_final, e) if runway is not None \
        else (math.inf, 0.0)
    count, reached = [0], [0.0]

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        count[0] += 1
        reached[0] = max(reached[0], t)
        if count[0] > RUNWAY_WORK_ALLOWANCE + per_second * reached[0]:
            raise _TooMuchWork(reached[0], count[0])
        if progress is not None and t >= told[0] + 0.01 * t_final:
            told[0] = t
            progress(stage, round(t, 6), t_final)
        # a trial state far past the limits (10x) or a non-finite rate: the run has
        # diverged; stop now rather than let the integrator crawl through 1e300-sized
        # rates (the event below finds the time the limits were first crossed)
        if not np.all(np.abs(x - eq) < _RUNAWAY * limits):
            raise _Runaway(t)
        with np.errstate(all="ignore"):
            dx = field_(x, speed, runway.velocity(t, speed) if runway is not None else 0.0)
        # a non-finite rate at a state within the limits: the input or the model failed
        # there, the gear did not diverge
        if not np.all(np.isfinite(dx)) and np.all(np.abs(x - eq) < limits):
            raise _NotFinite(t)
        # a rate that would carry a state past its limit within the smallest step
        if not np.all(np.abs(dx) < fastest):
            raise _Runaway(t)
        return dx

    def blowup(t: float, x: np.ndarray) -> float:
        if not np.all(np.isfinite(x)):
            return -1.0
        return float(np.min(1.0 - np.abs(x - eq) / limits))

    blowup.terminal = True  # type: ignore[attr-defined]  # solve_ivp's event attribute
    t_eval = np.linspace(0.0, dt * (rows - 1), rows)
    scaled_atol = atol * (size or 1.0)
    # the input a failure is blamed on: the disturbance given (the tolerances are checked)
    culprit = "runway" if runway is not None else "x0" if x0 else "impulse" if impulse \
        else "speed"
    from scipy.integrate import solve_ivp

    with warnings.catch_warnings(record=True) as caught:  # LSODA's own words, for the error
        warnings.simplefilter("always")
        try:
            sol = solve_ivp(rhs, (0.0, float(t_eval[-1])), start, method="LSODA",
                            t_eval=t_eval, events=blowup, rtol=rtol, atol=scaled_atol,
                            min_step=MIN_STEP * float(t_eval[-1]))
        except _Runaway as stop:
            return _diverged_at_start(gear, start, eq, speed, t=stop.t)
        except _TooMuchWork as stop:
            assert runway is not None  # only a runway run has a budget
            raise InputError(_too_fast(runway, float(speed), fastest_mode, stop)) from None
        except _NotFinite as stop:
            raise InputError(f"{culprit}: the integration failed at t = {stop.t:.4g} s (the "
                             "vector field is not finite at a state within the model's "
                             "range); the gear did not diverge") from None
    diverged = float(sol.t_events[0][0]) if sol.t_events and len(sol.t_events[0]) else None
    if sol.success or diverged is not None:
        for w in caught:  # pass on any warning of a run that went through
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if not sol.success and diverged is None:
        # within the limits (no event): the integrator failed, the gear did not diverge
        told_ = "; ".join(dict.fromkeys(str(w.message).strip().rstrip(".") for w in caught))
        where = float(np.asarray(sol.t)[-1]) if np.size(sol.t) else 0.0
        raise InputError(f"{culprit}: the integration failed at t = {where:.4g} s (LSODA: "
                         f"{str(sol.message).strip().rstrip('.')}"
                         f"{'; ' + told_ if told_ else ''}); the gear did not diverge")
    x = sol.y.T
    result = SimulationResult(t=sol.t, x=x, state_names=model.state_names, equilibrium=eq,
                              speed_m_s=float(speed), diverged_at_s=diverged,
                              state_units=tuple(model.state_units))
    result.summary = classify(sol.t, x - eq, model.state_names, primary=primary_state(gear),
                              diverged_at=diverged, equilibrium=eq)
    if speed > 0:
        result.summary = _judged(result.summary, (e or eigenvalues(gear, speed)).eigenvalues,
                                 float(sol.t[-1] - sol.t[0]))
    if isinstance(runway, Runway) and runway.kind == "sine" and diverged is None and speed > 0 \
            and result.summary.status != "no_motion":
        result.summary = _forced(gear, result, runway, dt=dt, rtol=rtol, atol=atol,
                                 progress=progress)
    return result


#: a record is judged (growing or decaying) from its envelope or from fewer than three peaks
#: only where it holds at least this many periods of the linearisation's slowest
#: oscillating mode: over less, the start and end of a beat or of one swing decide
#: (Table 1 at 100 m/s over 0.02 s read "growing 96.9 1/s", over 0.05 s "decaying
#: -34.2 1/s", for modes of -3.77 and -4.88 1/s; at 155 m/s over 0.05 s "decaying",
#: unstable at +0.22 1/s); 3 periods still let a fit over two peaks decide (148 m/s over
#: 0.25 s from theta = y = 0.01 read "growing"), 5 gave no wrong verdict in 252 runs
MIN_JUDGE_PERIODS = 5
#: the modes that set that time: oscillating ones with a damping ratio below this (a more
#: damped mode is gone within about a period and shapes no verdict)
JUDGE_MAX_DAMPING = 0.5


def _judged(s: ResponseSummary, eigs: np.ndarray, span: float) -> ResponseSummary:
    """``s``, or ``too_short`` where the record cannot show whether the motion grows.

    Only a verdict from the envelope or from fewer than three peaks (``fit_periods``
    None or below 2) is checked: against :data:`MIN_JUDGE_PERIODS` periods of the
    slowest oscillating mode of ``eigs`` (the linearisation at the run's speed) whose
    damping ratio is below :data:`JUDGE_MAX_DAMPING`. A record long enough for that,
    whose shimmy state still shows no peaks to fit, keeps its verdict but no envelope
    rate where such a mode exists (the envelope of an oscillation is no mode's rate).
    """
    if s.status not in ("growing", "decaying") or (s.fit_periods or 0) >= 2:
        return s
    mag = np.abs(eigs)
    slow = (eigs.imag > 1e-6 * mag) & (-eigs.real < JUDGE_MAX_DAMPING * mag)
    if not slow.any():
        return s  # no oscillating mode to miss: the envelope is the motion's own
    need = MIN_JUDGE_PERIODS * 2 * np.pi / float(np.min(eigs.imag[slow]))
    if span >= need:
        return replace(s, growth_rate_1_s=None) if s.fit_periods is None else s
    return replace(s, status="too_short", growth_rate_1_s=None, frequency_hz=None, modes=(),
                   fit_residual=None, fit_periods=None, oscillation_end_s=None,
                   judge_s=float(need))


def _forced(gear: Gear, result: SimulationResult, runway: Runway, *, dt: float, rtol: float,
            atol: float, progress: Progress | None = None) -> ResponseSummary:
    """Separate the forced response from the free motion (sine runway only).

    The run is continued from its final state with the forcing removed, for
    as long again; that free motion alone decides between ``forced`` (it
    decays) and self-excited shimmy (``limit_cycle``, ``growing``, ``diverged``).
    """
    s = result.summary
    assert s is not None
    end = result.x[-1] - result.equilibrium
    if np.max(np.abs(end)) < MIN_DISTURBANCE:  # nothing left to resolve: no free motion
        end = np.zeros_like(end)
    names = gear.model.state_names
    def told(_stage: str, done: float, total: float | None) -> None:
        report(progress, "free motion, forcing removed [s]", done, total)

    free = simulate(gear, speed=result.speed_m_s, t_end=float(result.t[-1]), dt=dt,
                    x0={n: float(v) for n, v in zip(names, end, strict=True)}, rtol=rtol,
                    atol=atol, progress=told if progress is not None else None).summary
    assert free is not None
    steady = _steady_frequency(result.t, result.x[:, primary_state(gear)])
    forced = ForcedResponse(
        forcing_frequency_hz=result.speed_m_s / runway.length,
        response_frequency_hz=steady, amplitude=dict(s.amplitude),
        free_motion=free.status, free_growth_rate_1_s=free.growth_rate_1_s,
        linear_verdict=eigenvalues(gear, result.speed_m_s).verdict)
    # a free motion that dies out (to the equilibrium or at rest) is not self-excited
    status = "forced" if free.status in ("decaying", "at_rest", "no_motion") else free.status
    # a forced record's frequency is its steady response's, not the start's transient
    return replace(s, status=status, forced=forced,
                   frequency_hz=steady if status == "forced" else s.frequency_hz)


def _steady_frequency(t: np.ndarray, x: np.ndarray) -> float | None:
    """Frequency of the steady part of a forced record [Hz]: the spacing of the peaks of
    ``x`` over the record's second half, about its mean there; None where that half holds
    fewer than three peaks or they are irregular (spacings more than 5 % apart). The
    modal fit over the whole record gives the transient's mode instead (a 0.1 Hz forcing
    at 100 m/s read 11.49 Hz, a mode dead after about 1 s)."""
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    tail = x[half] - np.mean(x[half])
    tp, _ = _peaks(t[half], tail)
    if tp.size < 3:
        return None
    gaps = np.diff(tp)
    if gaps.max() > 1.05 * gaps.min():
        return None
    return _spacing(tp)


def _peaks(t: np.ndarray, s: np.ndarray):
    """Positive local maxima of s, refined by a parabola through 3 samples."""
    i = np.nonzero((s[1:-1] > s[:-2]) & (s[1:-1] >= s[2:]) & (s[1:-1] > 0))[0] + 1
    if not i.size:
        return np.zeros(0), np.zeros(0)
    y0, y1, y2 = s[i - 1], s[i], s[i + 1]
    den = y0 - 2 * y1 + y2
    off = np.where(den != 0, 0.5 * (y0 - y2) / np.where(den != 0, den, 1), 0.0)
    h = t[1] - t[0]
    return t[i] + off * h, y1 - 0.25 * (y0 - y2) * off


def classify(t: np.ndarray, dx: np.ndarray, names, *, primary: int = 0,
             diverged_at: float | None = None,
             equilibrium: np.ndarray | None = None) -> ResponseSummary:
    """Summary of a response: status, growth rate, frequency, amplitudes.

    Parameters
    ----------
    t : ndarray
        Uniform times [s].
    dx : ndarray, shape (len(t), n)
        States minus the equilibrium.
    names : sequence of str
    primary : int
        State whose peaks measure growth and frequency.
    diverged_at : float, optional
    equilibrium : ndarray, optional
        The equilibrium (SI): a record within its round-off (:data:`NO_MOTION_ROUNDOFF`)
        is ``no_motion``; default zero (then only an exactly zero record is).

    Returns
    -------
    ResponseSummary
        ``status``, in this order: ``no_motion`` (every state stays at its
        equilibrium), ``diverged``, ``at_rest`` (no state still oscillates, by
        :data:`CYCLE_MIN_OSCILLATION`, and some state rests away from the
        equilibrium, by :data:`REST_OFFSET_RATIO`), ``limit_cycle`` (sustained
        oscillation of the primary state whose last peaks are steady), else
        ``growing`` or ``decaying``; :func:`simulate` tells forced from
        self-excited motion. A record that still moves, but oscillates about a
        level away from the equilibrium (:data:`SETTLE_MIN_CROSSINGS`), is judged
        about that level (in ``offset``), not about the equilibrium.
        ``growth_rate_1_s`` and ``frequency_hz``: of the slowest-decaying oscillating
        mode :func:`modal_fit` finds over the span of the second half of the peaks
        above the numerical noise floor (``modes``, ``fit_residual``; of the slowest
        mode where it grows or none oscillates), given only where those span at
        least :data:`MIN_FIT_PERIODS` periods and the fit explains the record (for a
        limit cycle, the rate and frequency of its last five peaks; for motion
        without oscillation, the rate from the envelope at the start and the end);
        with fewer periods, or diverged, the frequency alone, from a fit over the
        peaks (:class:`ResponseSummary`), ``amplitude`` (state -> largest |dx| over
        the last fifth of the record), ``diverged_at_s``, ``offset``, ``fit_periods``,
        ``oscillation_end_s``.
    """
    out = _classify(t, dx, names, primary=primary, diverged_at=diverged_at,
                    equilibrium=equilibrium)
    return ResponseSummary(status=out["status"], growth_rate_1_s=out["growth_rate_1_s"],
                           frequency_hz=out["frequency_hz"], amplitude=out["amplitude"],
                           diverged_at_s=out["diverged_at_s"], offset=out["offset"],
                           fit_periods=out["fit_periods"], modes=out["modes"],
                           fit_residual=out["fit_residual"],
                           oscillation_end_s=out["oscillation_end_s"])


# Thresholds of classify (all relative, so that they hold for any units and amplitude):
#: peaks below this fraction of the largest |dx| are the integrator's noise (rtol-level
#: wiggles of a decayed response), not oscillation peaks
NOISE_FLOOR = 1e-6
#: the last five peaks of a limit cycle spread by at most 1 % of the largest of them
STEADY_SPREAD = 0.01
#: a limit cycle neither grows nor decays: |growth rate| / frequency (the change of log
#: amplitude per cycle) below 2e-3, i.e. less than 0.2 % per cycle
STEADY_PER_CYCLE = 2e-3
#: ... and has converged: the rate of its last five peaks is below this fraction of the rate
#: over the later half of the peaks (an exponential keeps one rate throughout; a motion
#: settling onto a cycle slows down as it gets there) ...
CYCLE_CONVERGED = 0.2
#: ... or at the integration's round-off (a run that starts on the cycle): per cycle
CYCLE_ROUNDOFF_PER_CYCLE = 1e-6
#: and its amplitude is at least this fraction of the start's (not a decayed residue)
CYCLE_MIN_AMPLITUDE = 1e-3
#: sustained oscillation: over the last fifth of the record a state still swings about
#: its mean there by at least this fraction of its largest |dx| over the run; a limit
#: cycle needs it of the primary state (a gear come to rest at an offset has peaks that
#: are steady, but only rtol-level wiggles about that offset)
CYCLE_MIN_OSCILLATION = 1e-3
#: at rest away from the equilibrium: no state oscillates (CYCLE_MIN_OSCILLATION), and
#: some state's mean over the last fifth is at least CYCLE_MIN_OSCILLATION of its largest
#: |dx| and this many times what is left of its swing there
REST_OFFSET_RATIO = 10.0
#: the growth rate is given only where the peaks it is fitted to (the later half) span
#: at least this many periods, about twice as many periods of free motion in the record:
#: fewer are biased by the beating of modes (the seed gear at 100 m/s after a bump: 4
#: periods give -0.44 1/s, 16 give -3.69, 33 give -3.74, for a least damped mode at -3.77)
MIN_FIT_PERIODS = 10
#: settling about an offset (a level a persistent input holds the gear at, not yet at
#: rest): a state's mean over the last fifth is at least CYCLE_MIN_OSCILLATION of its
#: largest |dx| and REST_OFFSET_RATIO times its swing there, and the state crosses that
#: mean at least this many times there (it oscillates about it: a state still creeping
#: monotonically toward its equilibrium crosses it once)
SETTLE_MIN_CROSSINGS = 2
#: no motion: every |dx| within this many ulps of its equilibrium value (0 at zero)
NO_MOTION_ROUNDOFF = 4.0
#: a mode of the modal fit counts (it is listed, and may give the growth rate) where it
#: carries at least this share of the shimmy state's mean square over the window, i.e. an
#: amplitude of about 10 % of the record's: a weaker component beats the envelope by less
#: than 10 %, and below it sit the nonlinear terms of a growing record (the seed gear at
#: 155 m/s: a component at 3 times the growth rate, its cube, with a share of 2e-5) and
#: the integration noise. An oscillating mode needs this share of the oscillating part of
#: the shimmy state (less its creeping, non-oscillating components: :func:`modal_fit`). A
#: fit that leaves this share of the record unexplained is rejected: the record is then
#: not a sum of damped modes (a nonlinear motion)
MODE_MIN_SHARE = 0.01
#: the modal fit decimates its window to at most this many samples (its Gram matrix then
#: takes a few ms per state), keeping at least MODE_MIN_SAMPLES_PER_PERIOD samples per
#: period of the fastest oscillation seen in any state (its mean crossings)
MODE_MAX_SAMPLES = 2000
#: fewest samples per period a decimated window keeps (Nyquist is 2; the matrix pencil's
#: exponents are exact for any sampling above it, 20 keeps modes up to 10 times faster
#: than the crossings show clear of aliasing)
MODE_MIN_SAMPLES_PER_PERIOD = 20
#: pencil parameter (columns of the Hankel matrix, less one): a third of the window
#: (the choice least sensitive to noise, Hua and Sarkar 1990), at most this many (the
#: model order is at most half of it: 50 exponents, far more than the modes of a gear
#: and their nonlinear terms; the record's noise is far below what needs a larger one)
MODE_MAX_PENCIL = 100


def _fit_peaks(t: np.ndarray, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The peaks of ``s`` above the noise floor of the integration (:data:`NOISE_FLOOR`):
    the times and heights of the later half of them, which a growth rate is fitted to, and
    the times of all of them (``s`` oscillates where there are two or more)."""
    tp, yp = _peaks(t, s)
    keep = yp > NOISE_FLOOR * np.max(np.abs(s))
    tp, yp = tp[keep], yp[keep]
    return tp[len(tp) // 2:], yp[len(yp) // 2:], tp


def _spacing(tp: np.ndarray) -> float:
    """The mean frequency of peaks at the times ``tp`` (two or more) [Hz]."""
    return float((len(tp) - 1) / (tp[-1] - tp[0]))


def _reported(modes: tuple[Mode, ...]) -> tuple[Mode, ...]:
    """The modes of a fit (slowest-decaying first) with the one a summary reports first: the
    slowest-decaying oscillating mode, the shimmy (a slower creep it rides on, a real
    exponent, is listed after it); the slowest mode where it grows (the record grows,
    whether or not it oscillates) or where none oscillates."""
    shown = modes[0]
    if shown.growth_rate_1_s <= 0:
        shown = next((m for m in modes if m.frequency_hz > 0), shown)
    return (shown, *(m for m in modes if m is not shown))


def modal_fit(t: np.ndarray, dx: np.ndarray, *, primary: int = 0,
              floor: float = NOISE_FLOOR) -> tuple[tuple[Mode, ...], float]:
    """The damped modes of a record, ``dx(t) = sum_i c_i exp(lambda_i t)``: matrix pencil.

    The record of every state, each scaled by its RMS, is fitted together (one set of
    exponents, the amplitudes per state) by the matrix-pencil method (Hua and Sarkar,
    IEEE Trans. ASSP 38, 1990): the exponents are the eigenvalues of the shift of the
    dominant right singular vectors of the stacked Hankel matrices (from the Gram matrix
    of the stack), the model order the number of singular values above ``floor`` of the
    largest; the amplitudes are then least-squares. Beating modes are separated, not
    averaged as a fit to peaks averages them. Exponents closer in frequency than the
    window resolves (``1 / T``, the Rayleigh limit of a window of duration ``T``) are one
    oscillation, not separate modes: an amplitude-dependent (nonlinear) decay or growth,
    which the pencil writes as a cluster of exponents at one frequency; such a cluster is
    one mode, its rate the least-squares slope of the log of its envelope, its frequency
    that of its phase.

    Parameters
    ----------
    t : ndarray
        Uniform times [s].
    dx : ndarray, shape (len(t), n)
        States minus the equilibrium over the window to fit.
    primary : int
        State whose mean square gives each mode's share, and whose part of each mode
        gives its envelope.
    floor : float
        Relative singular value below which the record is noise.

    Returns
    -------
    modes : tuple of Mode
        The modes (conjugate exponents once, frequency >= 0) with at least
        :data:`MODE_MIN_SHARE` of the primary state's mean square, slowest-decaying first;
        an oscillating mode with that share of the primary state's oscillating part (its
        mean square less the creeping components, those of real exponents only). Its
        ``share`` is always of the whole.
    residual : float
        RMS of the fit's residual relative to the RMS of the (scaled) record.
    """
    x = np.asarray(dx, dtype=float)
    rms = np.sqrt(np.mean(x ** 2, axis=0))
    if len(t) < 8 or not rms[primary] > 0:
        return (), math.inf
    k = int(np.count_nonzero(rms[:primary] > 0))  # the primary state's column once scaled
    x = x[:, rms > 0] / rms[rms > 0]
    # decimate: at most MODE_MAX_SAMPLES, and MODE_MIN_SAMPLES_PER_PERIOD per period of the
    # fastest oscillation any state shows (its crossings of its mean)
    h = float(t[1] - t[0])
    crossings = np.count_nonzero(np.diff(np.signbit(x - x.mean(axis=0)), axis=0), axis=0)
    f_seen = float(np.max(crossings)) / (2 * h * (len(t) - 1))
    stride = max(1, min(math.ceil(len(t) / MODE_MAX_SAMPLES),
                        int(1 / (MODE_MIN_SAMPLES_PER_PERIOD * f_seen * h)) if f_seen else 1))
    x, h = x[::stride], h * stride
    n = len(x)
    pencil = min(n // 3, MODE_MAX_PENCIL)
    gram = np.zeros((pencil + 1, pencil + 1))
    for col in x.T:
        block = np.ascontiguousarray(np.lib.stride_tricks.sliding_window_view(col, pencil + 1))
        gram += block.T @ block
    w, vec = np.linalg.eigh(gram)
    w, vec = w[::-1], vec[:, ::-1]
    sv = np.sqrt(np.maximum(w, 0.0))
    order = max(1, min(int(np.count_nonzero(sv > floor * sv[0])), pencil // 2))
    v = vec[:, :order]
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:]).astype(complex)
    z = z[z != 0]
    with np.errstate(all="ignore"):
        basis = np.vander(z, n, increasing=True).T  # (n, order): z_i ** j
        coef = np.linalg.lstsq(basis, x.astype(complex), rcond=None)[0]
        parts = basis * coef[:, k]  # each exponent's part of the primary state
        fitted = (basis @ coef).real
    residual = float(np.sqrt(np.mean((x - fitted) ** 2) / np.mean(x ** 2)))
    lam = np.log(z) / h
    upper = np.nonzero(lam.imag >= 0)[0]  # each conjugate pair once, from its upper half
    upper = upper[np.argsort(lam[upper].imag)]
    freq = lam[upper].imag / (2 * np.pi)
    resolved = 1.0 / (h * (n - 1))  # [Hz]: closer exponents are one oscillation
    clusters = np.split(upper, np.nonzero(np.diff(freq) >= resolved)[0] + 1)
    tt = h * np.arange(n)
    power = float(np.mean(x[:, k] ** 2))
    # each cluster's part of the primary state, and whether it oscillates at all (real
    # exponents only: a creep); an oscillation's share is judged against the oscillating
    # motion, the record less its creeping components, which it may ride on at a small
    # fraction of their size and still be all the oscillation there is (xiao2025-table2 at
    # 100 m/s: a 118 Hz mode at 0.4 % of the mean square of a -6.3 1/s creep)
    real_parts = [(parts[:, g] * np.where(lam[g].imag > 0, 2, 1)).real.sum(axis=1)
                  for g in clusters]
    creeps = [bool(np.all(lam[g].imag == 0)) for g in clusters]
    creep = sum((r for r, c in zip(real_parts, creeps, strict=True) if c), np.zeros(n))
    oscillating = float(np.mean((x[:, k] - creep) ** 2))
    modes = []
    for group, real_part, flat in zip(clusters, real_parts, creeps, strict=True):
        analytic = parts[:, group].sum(axis=1)  # the cluster's part, upper half
        with np.errstate(all="ignore"):
            share = float(np.mean(real_part ** 2) / power)
            counted = share if flat else float(np.mean(real_part ** 2) / oscillating)
        if not (np.isfinite(counted) and counted >= MODE_MIN_SHARE):
            continue
        if len(group) == 1:
            rate, f = float(lam[group[0]].real), float(lam[group[0]].imag / (2 * np.pi))
        else:
            keep = np.abs(analytic) > 0
            rate = float(np.polyfit(tt[keep], np.log(np.abs(analytic[keep])), 1)[0])
            f = float(np.polyfit(tt, np.unwrap(np.angle(analytic)), 1)[0] / (2 * np.pi))
        # under one cycle over the window is no oscillation the record shows (a cluster of
        # exponents about 0 Hz fitted 1.3e-16 Hz): a creep, frequency 0
        modes.append(Mode(rate, f if f >= resolved else 0.0, share))
    return tuple(sorted(modes, key=lambda m: -m.growth_rate_1_s)), residual


def _fit_modes(out: dict[str, Any], t: np.ndarray, dx: np.ndarray, tp: np.ndarray,
               primary: int, *, rate: bool = True) -> None:
    """The modal fit of a decaying, growing or diverging record over the span of the peak
    times ``tp`` (into ``out``): :func:`modal_fit`, accepted where it explains all but
    :data:`MODE_MIN_SHARE` of the record. The status of a decaying or growing record then
    follows the sign of the slowest mode's rate (a mode that grows makes the record grow;
    the slope of a few peaks of beating modes can have either sign). With ``rate``, the
    growth rate and frequency are those of the mode :func:`_reported` picks, and the modes
    are listed (that one first); else only the frequency, of the slowest-decaying
    oscillating mode. No frequency where the fit is rejected or finds no oscillating mode
    (never the spacing of the peaks: a creep under the oscillation, or another mode beating
    with it, moves them)."""
    inside = (t >= tp[0]) & (t <= tp[-1])
    modes, residual = modal_fit(t[inside], dx[inside], primary=primary)
    out["fit_residual"] = residual
    out["frequency_hz"] = None
    if not (modes and residual ** 2 < MODE_MIN_SHARE):
        return
    if out["status"] in ("growing", "decaying"):  # not a diverged record's
        out["status"] = "growing" if modes[0].growth_rate_1_s > 0 else "decaying"
    if rate:
        shown = _reported(modes)
        out.update(modes=shown, growth_rate_1_s=shown[0].growth_rate_1_s,
                   frequency_hz=shown[0].frequency_hz)
    else:
        out["frequency_hz"] = next((m.frequency_hz for m in modes if m.frequency_hz > 0),
                                   None)


def _classify(t: np.ndarray, dx: np.ndarray, names, *, primary: int = 0,
              diverged_at: float | None = None,
              equilibrium: np.ndarray | None = None) -> dict[str, Any]:
    n_tail = max(2, len(t) // 5)
    tail = dx[-n_tail:]
    amp = {name: float(np.max(np.abs(tail[:, k]))) for k, name in enumerate(names)}
    out: dict[str, Any] = {"status": "diverged", "growth_rate_1_s": None, "frequency_hz": None,
           "amplitude": amp, "diverged_at_s": diverged_at, "offset": {}, "fit_periods": None,
           "modes": (), "fit_residual": None, "oscillation_end_s": None}
    eq = np.zeros(dx.shape[1]) if equilibrium is None else np.asarray(equilibrium, float)
    if diverged_at is None and np.all(np.abs(dx) <= NO_MOTION_ROUNDOFF * np.spacing(np.abs(eq))
                                      * (eq != 0)):
        out["status"] = "no_motion"
        return out
    tp, yp, peaks = _fit_peaks(t, dx[:, primary])
    if diverged_at is not None:
        # the frequency of a diverging record: the modal fit over the first half of its
        # peaks, before it runs into the nonlinear range it leaves (the later half is no
        # sum of damped modes); no growth rate
        if len(peaks) >= 2:
            _fit_modes(out, t, dx, peaks[: max(2, (len(peaks) + 1) // 2)], primary,
                       rate=False)
        return out
    # what is left of the motion over the last fifth: the swing about the mean there
    largest = np.max(np.abs(dx), axis=0)
    mean = np.mean(tail, axis=0)
    swing = np.max(np.abs(tail - mean), axis=0)
    still = swing < CYCLE_MIN_OSCILLATION * largest
    held = still & (np.abs(mean) >= CYCLE_MIN_OSCILLATION * largest) \
        & (np.abs(mean) >= REST_OFFSET_RATIO * swing)
    if np.all(still | (largest == 0)) and np.any(held):
        out.update(status="at_rest", frequency_hz=None,
                   offset={name: float(mean[k]) for k, name in enumerate(names) if held[k]})
        return out
    # still moving, but about a level away from the equilibrium, which a persistent input
    # holds it at (a runway drifting sideways at a constant velocity: the gear tracks it at
    # a steady deflection): the motion is measured about that level. About the equilibrium,
    # a decaying oscillation on a large offset has peaks that barely change: a slow decay or
    # a limit cycle, where the motion about the level decays at the least damped rate
    crossings = np.count_nonzero(np.diff(np.signbit(tail - mean), axis=0), axis=0)
    settled = (np.abs(mean) >= CYCLE_MIN_OSCILLATION * largest) \
        & (np.abs(mean) >= REST_OFFSET_RATIO * swing) & (crossings >= SETTLE_MIN_CROSSINGS)
    if np.any(settled):
        dx = dx - np.where(settled, mean, 0.0)
        out["offset"] = {name: float(mean[k]) for k, name in enumerate(names) if settled[k]}
        tp, yp, peaks = _fit_peaks(t, dx[:, primary])
    sustained = not still[primary]
    oscillates = len(peaks) >= 2
    # the oscillation has died out within the record where its peaks end more than two of
    # its periods before the record does: a longer run adds no peaks
    ended = float(peaks[-1]) if oscillates and t[-1] - peaks[-1] > 2 / _spacing(peaks) \
        else None
    if len(tp) >= 3:
        sigma = float(np.polyfit(tp, np.log(yp), 1)[0])
        out["fit_periods"] = len(tp) - 1
        # a limit cycle: the last peaks are steady (1 %) and no longer grow or decay
        last_t, last_y = tp[-5:], yp[-5:]
        tail_sigma = float(np.polyfit(last_t, np.log(last_y), 1)[0]) if len(last_t) >= 3 \
            else sigma
        steady = np.ptp(last_y) <= STEADY_SPREAD * np.max(last_y)
        per_cycle = abs(tail_sigma) / _spacing(tp)
        scale = np.max(np.abs(dx[: max(2, len(t) // 20), primary])) + 1e-300
        # ... and have stopped changing: the amplitude has converged (the last peaks' rate is
        # a small part of the later half's, or at round-off), not an exponential that is
        # merely slow (Table 1 at 151.5 m/s, just below its supercritical crossing, decays
        # at -0.00714 1/s, 5.6e-4 per cycle, the same rate over the whole record: it was
        # called a limit cycle)
        converged = per_cycle < CYCLE_ROUNDOFF_PER_CYCLE \
            or abs(tail_sigma) < CYCLE_CONVERGED * abs(sigma)
        if sustained and per_cycle < STEADY_PER_CYCLE and steady and converged \
                and last_y[-1] > CYCLE_MIN_AMPLITUDE * scale:
            # a periodic motion: its frequency, the spacing of its last (steady) peaks
            out.update(status="limit_cycle", growth_rate_1_s=tail_sigma,
                       frequency_hz=_spacing(last_t))
            return out
        out["status"] = "growing" if sigma > 0 else "decaying"
        out["oscillation_end_s"] = ended
        if out["fit_periods"] >= MIN_FIT_PERIODS:
            _fit_modes(out, t, dx, tp, primary)
        else:  # too few periods for a rate: the frequency, from a fit over every peak
            _fit_modes(out, t, dx, peaks, primary, rate=False)
        return out
    # too few oscillations: compare the envelope at the start and at the end
    start = np.max(np.abs(dx[: max(2, len(t) // 5)]), axis=0)
    end = np.max(np.abs(tail), axis=0)
    k = int(np.argmax(start))
    ratio = end[k] / max(start[k], 1e-300)
    out["status"] = "growing" if ratio > 1 else "decaying"
    span = t[-1] - t[0]
    if oscillates:  # an oscillation too short to fit: no rate (its envelope would bias it)
        out["fit_periods"] = max(len(tp) - 1, 0)
        out["oscillation_end_s"] = ended
        _fit_modes(out, t, dx, peaks, primary, rate=False)
    elif span:
        out["growth_rate_1_s"] = float(np.log(max(ratio, 1e-300)) / (0.8 * span))
    return out


# ----------------------------------------------------------------- ensembles
_DP_C = np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1])
_DP_A = [[], [1 / 5], [3 / 40, 9 / 40], [44 / 45, -56 / 15, 32 / 9],
         [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729],
         [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656],
         [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]]
_DP_B = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
_DP_E = _DP_B - np.array([5179 / 57600, 0, 7571 / 16695, 393 / 640, -92097 / 339200,
                          187 / 2100, 1 / 40])


def integrate_ensemble(func, x0: np.ndarray, t_out: np.ndarray, *, rtol: float = 1e-8,
                       atol: float = 1e-10, limits: np.ndarray | None = None,
                       max_steps: int = 2_000_000):
    """Integrate an ensemble of ODEs together (vectorised Dormand-Prince 5(4)).

    Parameters
    ----------
    func : callable
        ``func(t, X) -> dX/dt`` for X of shape (M, n), vectorised.
    x0 : ndarray, shape (M, n)
    t_out : ndarray
        Increasing output times, starting at the initial time.
    rtol, atol : float
        Tolerances; one step size for all members, set by the worst one.
    limits : ndarray (n,), optional
        |x - x0_reference| bounds beyond which a member is frozen as diverged.
    max_steps : int
        Largest number of steps (accepted or rejected); output times not reached
        by then stay NaN.

    Returns
    -------
    x : ndarray, shape (len(t_out), M, n)
        States at the output times (NaN after a member diverged).
    diverged_at : ndarray (M,)
        Time of divergence, NaN if none.
    """
    x = np.array(x0, dtype=float)
    m = x.shape[0]
    out = np.full((len(t_out), *x.shape), np.nan)
    out[0] = x
    alive = np.ones(m, bool)
    diverged = np.full(m, np.nan)
    ref = x.copy()
    t, t_end = float(t_out[0]), float(t_out[-1])
    f = func(t, x)
    scale = atol + rtol * np.abs(x)
    d0, d1 = np.max(np.abs(x) / scale), np.max(np.abs(f) / scale)
    h = 0.01 * d0 / d1 if d0 > 1e-5 and d1 > 1e-5 else 1e-6
    h = min(h, (t_end - t) / 10 or 1.0)
    k_out = 1
    for _ in range(max_steps):
        if t >= t_end or k_out >= len(t_out) or not alive.any():
            break
        h = min(h, t_end - t)
        k = [f]
        for i in range(1, 7):
            xi = x + h * sum(a * kk for a, kk in zip(_DP_A[i], k, strict=False))
            k.append(func(t + _DP_C[i] * h, xi))
        x_new = x + h * sum(b * kk for b, kk in zip(_DP_B, k, strict=True) if b)
        err_vec = h * sum(e * kk for e, kk in zip(_DP_E, k, strict=True) if e)
        sc = atol + rtol * np.maximum(np.abs(x), np.abs(x_new))
        err_m = np.sqrt(np.mean((err_vec / sc) ** 2, axis=1))
        err = float(np.max(np.where(alive & np.isfinite(err_m), err_m, 0.0)))
        if err <= 1.0:
            f_new = k[6]
            # cubic Hermite dense output for the output times in (t, t + h]
            while k_out < len(t_out) and t_out[k_out] <= t + h * (1 + 1e-12):
                s = (t_out[k_out] - t) / h
                h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
                h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
                out[k_out] = h00 * x + h10 * h * f + h01 * x_new + h11 * h * f_new
                out[k_out, ~alive] = np.nan
                k_out += 1
            t, x, f = t + h, x_new, f_new
            bad = ~np.all(np.isfinite(x), axis=1)
            if limits is not None:
                bad |= np.any(np.abs(x - ref) > limits, axis=1)
            newly = bad & alive
            diverged[newly] = t
            alive &= ~bad
            x[~alive] = ref[~alive]  # frozen: keep finite so the step control is unaffected
            f[~alive] = 0.0
            h *= min(5.0, max(0.2, 0.9 * err ** -0.2)) if err > 0 else 5.0
        else:
            h *= max(0.2, 0.9 * err ** -0.2)
            if h < 1e-14 * max(1.0, abs(t)):
                raise RuntimeError("ensemble step size underflow")
    return out, diverged


def ensemble_field(gear: Gear, speeds: np.ndarray, runway: Runway | None = None):
    """Vectorised f(t, X) for members at ``speeds`` (one parameter set)."""
    f = gear.model.field_function(gear.values(), gear.options)
    speeds = np.asarray(speeds, dtype=float)

    def func(t: float, x: np.ndarray) -> np.ndarray:
        ug = runway.velocity(t, speeds) if runway is not None else 0.0
        return f(x.T, speeds, ug).T

    return func
