"""Design charts: margins, the smallest damper, the tallest strut.

The question each answers: is the gear stable on ``(vmin, margin * speed]``,
where ``speed`` is the highest taxi or landing speed [m/s] and ``margin`` the
required ratio of critical speed to that speed (for example 1.2)? "Stable on
the range" means stable just above vmin and no destabilizing crossing up to
``margin * speed``; it is decided by the exact engine, never by a speed grid.
A design value is found by scanning the parameter (vectorised) for the set
where the answer is yes, then bisecting each transition to 1e-9 relative.
Parameters that follow the scanned one by the model's rules (the seed model's
strut coefficients following the strut height under ``strut = geometry``)
follow it here too, and every result names the rules in force.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from shimmylab._io import Progress, report
from shimmylab.errors import InputError, check_number, suggest
from shimmylab.linear.stability import (
    MAX_SPEED,
    CriticalBatch,
    UnresolvedError,
    critical_speeds,
    critical_speeds_batch,
)
from shimmylab.models import Gear
from shimmylab.results import Result, unit_frame
from shimmylab.studies.oneparam import StudyAxis, study_axes

__all__ = ["MarginResult", "LimitResult", "check_design", "margin", "limit_value",
           "minimum_damper", "maximum_strut"]


@dataclass(frozen=True)
class MarginResult(Result):
    """Margin of a design.

    Attributes
    ----------
    speed_m_s : float
        Highest operating speed [m/s].
    critical_speed_m_s : float or None
        Lowest destabilizing crossing up to ``search_to_m_s`` (None: none).
    critical_frequency_hz : float or None
        Frequency of that crossing [Hz] (None: none).
    margin : float
        ``critical_speed / speed`` (inf with no critical speed up to
        ``search_to_m_s``: the margin is then at least ``search_to_m_s / speed``;
        0 if unstable already at vmin).
    required : float
    passes : bool
    stable_at_vmin : bool
    search_to_m_s : float
    rules : dict
        The model's rules in force (:meth:`Gear.rules`): name -> one line.
    """

    speed_m_s: float
    critical_speed_m_s: float | None
    critical_frequency_hz: float | None
    margin: float
    required: float
    passes: bool
    stable_at_vmin: bool
    search_to_m_s: float
    rules: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready dict (infinite margin as the string "inf")."""
        d = asdict(self)
        if not np.isfinite(self.margin):
            d["margin"] = "inf"
        return d


SEARCH = 3.0
"""Design searches look for crossings up to ``SEARCH * margin * speed``."""


def check_design(speed: float, margin_: float, vmin: float | None = None, *,
                 name: str = "margin_", limit: bool = True,
                 search: float | None = SEARCH) -> tuple[float, float, float | None]:
    """The speeds and margin of a design question, checked before any work; as floats.

    The command line's ``design`` commands check their options by this call
    (naming their flags).

    Parameters
    ----------
    speed : float
        Highest operating speed [m/s]: a finite number > 0.
    margin_ : float
        Required margin (the argument ``name``): a finite number >= 1.
    vmin : float, optional
        Lowest speed of interest [m/s] (None: the model's, checked by the caller once the
        gear is known): a finite number >= 0, below the speed the question reaches:
        ``margin_ * speed`` for a design limit (``limit``: :func:`minimum_damper`,
        :func:`maximum_strut`), ``speed`` itself for :func:`margin` (``limit=False``).
        Crossings below vmin are never looked at, so a vmin at or above that speed
        answers a question about speeds never examined.
    name : str
        The argument the margin was given as (``margin_``; :func:`margin`: ``required``).
    limit : bool
        A design limit (vmin below ``margin_ * speed``) or a margin (below ``speed``).
    search : float, optional
        The search runs to ``search * margin_ * speed``, which must be within
        :data:`~shimmylab.linear.stability.MAX_SPEED` (None: not checked).

    Returns
    -------
    tuple
        ``(speed, margin_, vmin)`` as floats (vmin None if not given).

    Raises
    ------
    InputError
        Naming the argument: not a number (:func:`shimmylab.errors.check_number`),
        out of range, or a vmin the question does not reach past.
    """
    speed, margin_ = check_number("speed", speed), check_number(name, margin_)
    if speed <= 0:
        raise InputError(f"speed: must be a positive speed in m/s (got {speed})")
    if margin_ < 1:
        raise InputError(f"{name}: must be at least 1 (got {margin_})")
    if vmin is not None:
        vmin = check_number("vmin", vmin)
        if vmin < 0:
            raise InputError(f"vmin: speeds must not be negative (got {vmin})")
        _check_reach(speed, margin_, vmin, name=name, limit=limit, given=True)
    if search is not None and search * margin_ * speed > MAX_SPEED:
        raise InputError(f"speed: {speed:g} m/s: the search would run to "
                         f"{search * margin_ * speed:g} m/s, beyond the {MAX_SPEED:g} m/s the "
                         "engine resolves (MAX_SPEED); use a smaller speed"
                         + (" or margin" if margin_ > 1 else ""))
    return speed, margin_, vmin


def _check_reach(speed: float, margin_: float, vmin: float, *, name: str, limit: bool,
                 given: bool) -> None:
    """vmin below the speed the question reaches (see :func:`check_design`); ``given``:
    the user's vmin, else the model's lowest speed (then ``speed`` is named)."""
    reach = margin_ * speed if limit else speed
    if vmin < reach:
        return
    what = (f"margin x speed = {reach:g} m/s, the speed the design must reach" if limit
            else f"the speed asked about, {reach:g} m/s")
    if given:
        raise InputError(f"vmin: must be below {what} (got {vmin:g}): no speed below vmin "
                         "is examined")
    raise InputError(f"speed: {what}, is not above the model's lowest speed {vmin:g} m/s "
                     "(the default vmin), below which no speed is examined")


def margin(gear: Gear, *, speed: float, required: float = 1.0, vmin: float | None = None,
           search: float = SEARCH) -> MarginResult:
    """Critical speed over the highest operating speed.

    Parameters
    ----------
    gear : Gear
    speed : float
        Highest taxi or landing speed [m/s].
    required : float
        Required margin (>= 1).
    vmin : float, optional
        Lowest speed of interest [m/s] (default: the model's), below ``speed``:
        crossings below it are never looked at.
    search : float
        Crossings are looked for up to ``search * required * speed`` (>= 1).

    Raises
    ------
    InputError
        Naming the argument (:func:`check_design`): ``speed``, ``required``,
        ``vmin`` or ``search`` not a number or out of range; a ``vmin`` (or the
        model's lowest speed) not below ``speed``.
    """
    if check_number("search", search) < 1:
        raise InputError(f"search: must be at least 1 (got {search}): the search must reach "
                         "required x speed")
    speed, required, vmin = check_design(speed, required, vmin, name="required", limit=False,
                                         search=search)
    lo = _lowest(gear, vmin, speed, required, name="required", limit=False)
    top = float(search) * required * speed
    r = critical_speeds(gear, vmin=lo, vmax=top)
    if not r.stable_at_vmin:
        m = 0.0
    elif r.critical_speed_m_s is None:
        m = float("inf")
    else:
        m = r.critical_speed_m_s / speed
    return MarginResult(speed_m_s=speed, critical_speed_m_s=r.critical_speed_m_s,
                        critical_frequency_hz=r.critical_frequency_hz, margin=m,
                        required=required, passes=r.stable_at_vmin and m >= required,
                        stable_at_vmin=r.stable_at_vmin, search_to_m_s=top,
                        rules=gear.rules())


@dataclass(frozen=True)
class LimitResult(Result):
    """The smallest or largest value of a parameter that keeps the gear stable.

    Attributes
    ----------
    parameter, unit : str
    kind : {"minimum", "maximum"}
    value : float or None
        The limit (None: no value in the range passes).
    target_m_s : float
        ``margin * speed``: stable on (vmin, target].
    passing_intervals : list of (float, float)
        Every interval of the scanned range in which the gear passes.
    range : (float, float)
    critical_speed_at_value_m_s : float or None
        Critical speed with the parameter at the limit (searched to 3 x target).
    note : str
        How the other parameters follow the scanned one.
    rules : dict
        The model's rules in force (:meth:`Gear.rules`): name -> one line.
    scan : ndarray
        The scanned values of the parameter (its SI unit).
    scan_critical_speed_m_s : ndarray
        Critical speed at each scanned value, searched to 3 x target [m/s]
        (NaN: none, or unstable already at vmin; see ``scan_stable_at_vmin``).
    scan_stable_at_vmin : ndarray of bool
        Stable just above vmin at each scanned value.
    at_range_end : bool
        The limit is the end of the scanned range (the gear still passes there, and the
        model accepts values beyond it): the true limit lies at or beyond ``value``, a
        bound, not the answer (widen the range).
    label : str
        The parameter in words, as figures label it (``"Shimmy damper damping"``,
        ``"strut height Lg"``; "": the name alone).
    """

    parameter: str
    unit: str
    kind: str
    value: float | None
    target_m_s: float
    passing_intervals: list
    range: tuple
    critical_speed_at_value_m_s: float | None
    note: str
    rules: dict = field(default_factory=dict)
    scan: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scan_critical_speed_m_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scan_stable_at_vmin: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    at_range_end: bool = False
    label: str = ""
    _figure = "shimmylab.plots.studies:limit_figure"

    @property
    def relation(self) -> str:
        """How ``value`` relates to the limit: ``"="``, or a bound at the end of the scan
        (``"at least"`` for a maximum, ``"at most"`` for a minimum)."""
        if not self.at_range_end:
            return "="
        return "at least" if self.kind == "maximum" else "at most"

    def to_dict(self) -> dict:
        """JSON-ready dict (the scan arrays left out: see :meth:`to_pandas`)."""
        d = {k: v for k, v in asdict(self).items() if not k.startswith("scan")}
        d["range"] = list(self.range)
        d["passing_intervals"] = [list(i) for i in self.passing_intervals]
        return d

    def to_pandas(self) -> Any:
        """The scan, one row per scanned value: the parameter (column named as it,
        ``Csh``), ``critical_speed_m_s`` [m/s], ``stable_at_vmin``; ``attrs["units"]``
        maps every column to its unit (docs/conventions.md)."""
        import pandas as pd

        frame = pd.DataFrame({self.parameter: self.scan,
                              "critical_speed_m_s": self.scan_critical_speed_m_s,
                              "stable_at_vmin": self.scan_stable_at_vmin})
        return unit_frame(frame, {self.parameter: self.unit, "critical_speed_m_s": "m/s",
                                  "stable_at_vmin": ""}, keep=[self.parameter])


def _scan(gear: Gear, axis: StudyAxis, values: np.ndarray, vmin: float,
          vmax: float) -> CriticalBatch:
    """The crossings at every scanned value; a value the engine cannot resolve is named."""
    poly = gear.model.linear_coefficients({**gear.values(), **axis.params(gear, values)},
                                          gear.options)
    try:
        return critical_speeds_batch(poly, vmin=vmin, vmax=vmax)
    except UnresolvedError as exc:
        raise InputError(f"{axis.name} = {values[exc.rows[0]]:g} (in the scanned range "
                         f"{axis.start:g} to {axis.stop:g} {axis.unit}): {exc.problems[0]}; "
                         "scan a range without it") from None


def _lowest(gear: Gear, vmin: float | None, speed: float, margin_: float, *, name: str,
            limit: bool) -> float:
    """The lowest speed examined: ``vmin`` (checked by :func:`check_design`) or the model's,
    which must be below the speed the question reaches too."""
    if vmin is not None:
        return vmin
    lo = float(gear.model.speed_range[0])
    _check_reach(speed, margin_, lo, name=name, limit=limit, given=False)
    return lo


def _passes(gear: Gear, axis: StudyAxis, values: np.ndarray, vmin: float,
            target: float) -> np.ndarray:
    batch = _scan(gear, axis, values, vmin, target)
    return batch.stable_at_vmin & ~np.isfinite(batch.critical_speed)


def limit_value(gear: Gear, axis: StudyAxis, *, speed: float, margin_: float = 1.0,
                kind: str = "minimum", vmin: float | None = None,
                points: int = 401, progress: Progress | None = None) -> LimitResult:
    """Smallest (``kind="minimum"``) or largest value of ``axis`` that passes.

    Passing: stable on ``(vmin, margin_ * speed]``. The range of ``axis`` is
    scanned with ``points`` values and each pass/fail transition bisected.
    ``progress(stage, done, total)`` (optional) is told the scan, each
    transition bisected and the final check (:data:`shimmylab._io.Progress`).

    Parameters
    ----------
    gear : Gear
        The gear designed.
    axis : StudyAxis
        The quantity sought, over its range.
    speed : float
        Highest operating speed [m/s].
    margin_ : float
        Required margin: stable up to ``margin_ * speed``.
    kind : {"minimum", "maximum"}
        Smallest or largest passing value.
    vmin : float, optional
        Lowest speed [m/s]; default: the model's.
    points : int
        Number of values scanned.
    progress : callable, optional
        ``progress(stage, done, total)``.
    """
    speed, margin_, vmin = check_design(speed, margin_, vmin)
    if kind not in ("minimum", "maximum"):
        raise InputError(f"kind: must be 'minimum' or 'maximum' (got {kind!r})")
    points = check_number("points", points, integer=True)
    if points < 2:
        raise InputError(f"points: must be at least 2 (got {points})")
    lo = _lowest(gear, vmin, speed, margin_, name="margin_", limit=True)
    target = margin_ * speed
    values = np.linspace(axis.start, axis.stop, points)
    report(progress, f"scanning {axis.name}", 0, None)
    ok = _passes(gear, axis, values, lo, target)
    steps = int(np.count_nonzero(ok[1:] != ok[:-1])) + 1  # transitions, then the limit
    done = 0

    def refine(a: float, b: float, ok_a: bool) -> float:
        for _ in range(200):
            mid = 0.5 * (a + b)
            if _passes(gear, axis, np.array([mid]), lo, target)[0] == ok_a:
                a = mid
            else:
                b = mid
            if abs(b - a) <= 1e-9 * max(abs(a), abs(b), 1e-300):
                break
        return b if not ok_a else a

    intervals = []
    start = values[0] if ok[0] else None
    for i in range(1, points):
        if ok[i] != ok[i - 1]:
            report(progress, f"bisecting {axis.name}", done, steps)
            done += 1
        if ok[i] and not ok[i - 1]:
            start = refine(values[i - 1], values[i], False)
        elif ok[i - 1] and not ok[i]:
            assert start is not None
            intervals.append((float(start), float(refine(values[i - 1], values[i], True))))
            start = None
    if start is not None:
        intervals.append((float(start), float(values[-1])))
    value = None
    if intervals:
        value = intervals[0][0] if kind == "minimum" else intervals[-1][1]
    # a limit at the scan's end is a bound unless the model allows nothing beyond it
    end = float(axis.start) if kind == "minimum" else float(axis.stop)
    step = 1e-6 * (float(axis.stop) - float(axis.start)) * (-1 if kind == "minimum" else 1)
    at_end = value is not None and value == end and _beyond_accepted(gear, axis, end + step)
    crit = None
    report(progress, f"critical speed at the {kind} {axis.name}", done, steps)
    if value is not None:
        moved = {k: float(v[0]) for k, v in axis.params(gear, np.array([value])).items()}
        r = critical_speeds(gear.with_values(**moved), vmin=lo, vmax=SEARCH * target)
        crit = r.critical_speed_m_s
    scan = _scan(gear, axis, values, lo, SEARCH * target)
    return LimitResult(parameter=axis.name, unit=axis.unit, kind=kind, value=value,
                       target_m_s=target, passing_intervals=intervals,
                       range=(float(axis.start), float(axis.stop)),
                       critical_speed_at_value_m_s=crit, note=axis.note, rules=gear.rules(),
                       scan=values, scan_critical_speed_m_s=np.where(
                           scan.stable_at_vmin, scan.critical_speed, np.nan),
                       scan_stable_at_vmin=scan.stable_at_vmin.copy(), at_range_end=at_end,
                       label=axis.label)


def _pair(range_: Any) -> tuple[float, float]:
    """``range_`` as ``(start, stop)`` floats; :class:`InputError` naming it."""
    try:
        lo, hi = range_
    except (TypeError, ValueError):  # not iterable, or not two values
        raise InputError(f"range_: must be a pair (start, stop) of numbers "
                         f"(got {range_!r:.60})") from None
    return check_number("range_", lo), check_number("range_", hi)


def _beyond_accepted(gear: Gear, axis: StudyAxis, value: float) -> bool:
    """Whether the gear can take ``value`` of the axis (a parameter: its bounds and rules)."""
    try:
        gear.model.linear_coefficients({**gear.values(), **axis.params(gear, np.array([value]))},
                                       gear.options)
    except (InputError, ValueError, ArithmeticError):
        return False
    if axis.name in gear.model.Parameters.names():
        return _accepts(gear, axis.name, value)
    return True


def _accepts(gear: Gear, param: str, value: float) -> bool:
    """Whether the gear's model accepts ``param = value`` (its bounds and rules)."""
    try:
        gear.with_values(**{param: value})
    except InputError:
        return False
    return True


def minimum_damper(gear: Gear, *, speed: float, margin_: float = 1.0, param: str | None = None,
                   range_: tuple[float, float] | None = None,
                   vmin: float | None = None, progress: Progress | None = None) -> LimitResult:
    """The smallest damping of ``param`` that keeps the gear stable up to margin x speed.

    ``param`` must be one of the viscous damping coefficients the model
    declares (:attr:`Model.damping_parameters`). A coefficient that the model's
    sign convention makes negative (Somieski's ``k``) is scanned from
    ``-5 x |nominal|`` to 0, and the smallest damping is then the *largest*
    passing value (``kind = "maximum"``, said in the result's ``note``).

    Parameters
    ----------
    gear : Gear
        The gear.
    speed : float
        Highest operating speed [m/s].
    margin_ : float
        Required ratio of critical speed to ``speed`` (>= 1).
    param : str, optional
        The damping coefficient to size, one of ``gear.model.damping_parameters``
        (default: the first of them; ``Csh``, the shimmy damper, for xiao2025).
    range_ : (float, float), optional
        Scanned range (the parameter's unit); default 0 to 5 x nominal (at least 1),
        or -5 x |nominal| to 0 for a negative coefficient.
    vmin : float, optional
        Lowest speed of interest [m/s] (default: the model's).
    progress : callable, optional
        ``progress(stage, done, total)`` (:func:`limit_value`).

    Returns
    -------
    LimitResult

    Raises
    ------
    InputError
        ``param`` unknown, not a damping coefficient of the model, not given,
        or without effect on the gear's linear equations; a range the gear does
        not accept.
    """
    speed, margin_, vmin = check_design(speed, margin_, vmin)
    model = gear.model
    names = model.Parameters.names()
    declared = tuple(model.damping_parameters)
    if param is None:
        if not declared:
            raise InputError(f"param: model {model.name} declares no damping coefficient to "
                             "size (Model.damping_parameters)")
        param = declared[0]
    if param not in names:
        raise InputError(f"param: unknown parameter '{param}'{suggest(param, names)}")
    if param not in declared:
        raise InputError(f"param: '{param}' is not a damping coefficient of model {model.name}; "
                         f"damping parameters: {', '.join(declared) or 'none declared'}")
    nominal = gear.values().get(param)
    if nominal is None:
        raise InputError(f"param: {param} is not given for this gear")
    # the model's sign convention: negative if the gear has it so, or accepts only that
    negative = nominal < 0 or (nominal == 0 and not _accepts(gear, param, 1.0)
                               and _accepts(gear, param, -1.0))
    reach = max(5 * abs(nominal), 1.0)
    default = (-reach, 0.0) if negative else (0.0, reach)
    lo, hi = _pair(range_) if range_ is not None else default
    note = (f"{param} is negative by the model's convention (more damping: more negative): the "
            "smallest damping is the largest passing value" if negative else "")
    axis = StudyAxis(param, model.Parameters.description(param) or param,
                     model.Parameters.unit(param), nominal, lo, hi, note=note)
    # a coefficient the equations ignore here (Csh under damper = coulomb, Cs with E and G)
    # first: that is the answer, whatever the range
    try:
        with np.errstate(all="ignore"):
            # the raw values, no rules applied: the question is the equations' own
            poly = model.linear_coefficients({**gear.values(), param: np.array([lo, hi])},
                                             gear.options)
        no_effect = all(np.array_equal(c[0], c[-1]) for c in poly.coefficients.values())
    except (ValueError, ArithmeticError):
        no_effect = False  # the range check below says what is wrong with the ends
    if no_effect:
        options = ", ".join(f"{k}={v}" for k, v in gear.options.items())
        raise InputError(f"param: {param} has no effect on this gear's linear equations (with "
                         f"its values{' and options ' + options if options else ''}); "
                         "nothing to size")
    gear.check_scan(param, lo, hi, default=range_ is None)
    return limit_value(gear, axis, speed=speed, margin_=margin_,
                       kind="maximum" if negative else "minimum", vmin=vmin, progress=progress)


def maximum_strut(gear: Gear, *, speed: float, margin_: float = 1.0,
                  range_: tuple[float, float] | None = None,
                  vmin: float | None = None, progress: Progress | None = None) -> LimitResult:
    """The tallest strut (strut height ``Lg``) that keeps the gear stable up to margin x speed.

    The strut coefficients follow ``Lg`` by the gear's strut rule (the model's
    own strut-height axis).

    Parameters
    ----------
    gear : Gear
        The gear (a model with a strut height ``Lg``).
    speed : float
        Highest operating speed [m/s].
    margin_ : float
        Required ratio of critical speed to ``speed`` (>= 1).
    range_ : (float, float), optional
        Scanned strut heights [m]; default a quarter to four times the nominal.
    vmin : float, optional
        Lowest speed of interest [m/s].
    progress : callable, optional
        ``progress(stage, done, total)`` (:func:`limit_value`).

    Returns
    -------
    LimitResult
    """
    speed, margin_, vmin = check_design(speed, margin_, vmin)
    if "Lg" not in gear.model.Parameters.names():
        raise InputError(f"design strut: model {gear.model.name} has no strut height Lg "
                         "(use the xiao2025 model)")
    lg = gear.values()["Lg"]
    lo, hi = _pair(range_) if range_ is not None else (lg / 4, 4 * lg)
    if lo <= 0:
        raise InputError(f"range_: strut heights must be positive (got {lo:g})")
    gear.check_scan("Lg", lo, hi, default=range_ is None)
    declared = next((a for a in study_axes(gear) if a.name == "Lg"),
                    StudyAxis("Lg", "strut height Lg", "m", lg, lo, hi))
    axis = replace(declared, nominal=lg, start=lo, stop=hi)
    return limit_value(gear, axis, speed=speed, margin_=margin_, kind="maximum", vmin=vmin,
                       progress=progress)
