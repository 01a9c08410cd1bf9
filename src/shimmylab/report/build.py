"""The design-review report: every analysis of one gear, with the command behind each number.

:func:`build_report` runs the analyses a design review reads, each by the
same library call as the command that the report names next to its numbers:

=====================================  =========================================
section                                command (SRC: source, --set, --option)
=====================================  =========================================
the gear, derived values, consistency  ``shimmylab params show SRC``
critical speeds, V-g-f diagram         ``shimmylab critical SRC``, ``analyze``
margin against the requirement         ``shimmylab design margin SRC --speed S``
minimum damper, maximum strut height   ``shimmylab design damper|strut SRC --speed S``
one-parameter studies, stability maps  ``shimmylab study SRC --out DIR``
time histories below/above Vcr         ``shimmylab simulate SRC --speed V``
uncertainty summary                    ``shimmylab uncertainty SRC --spec SPEC``
=====================================  =========================================

The result is a typed :class:`Report` (numbers and PNG figures);
:func:`shimmylab.report.render_html` turns it into one self-contained HTML file.
"""

from __future__ import annotations

import io
import math
import shlex
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

import shimmylab
from shimmylab import api
from shimmylab.errors import InputError
from shimmylab.linear.stability import CriticalSpeedResult, speed_range
from shimmylab.models import Gear
from shimmylab.nonlinear.simulation import (
    MAX_ROWS,
    ResponseSummary,
    default_interval,
    output_rows,
)
from shimmylab.plots.nonlinear import time_history_figure
from shimmylab.plots.stability import vgf_figure
from shimmylab.plots.studies import limit_figure, map_figure, margin_figure, study_figure
from shimmylab.report.gear import GearDescription, command, describe_gear, source_arguments
from shimmylab.results import Result, jsonable
from shimmylab.studies.design import (
    LimitResult,
    MarginResult,
    margin,
    maximum_strut,
    minimum_damper,
)
from shimmylab.studies.oneparam import StudySummary, check_study_grid, run_study
from shimmylab.studies.uncertainty import MonteCarloResult, load_spec, monte_carlo

__all__ = ["EmbeddedFigure", "TimeHistory", "MapSummary", "ReportSettings", "Report",
           "build_report"]

#: defaults of ``shimmylab study`` (the report uses the same grids unless told otherwise)
STUDY_POINTS, STUDY_MAP_SPEEDS = 61, 201
#: duration of the time histories [s] (the default of ``shimmylab simulate``)
T_END = 5.0
#: the time histories are run at these fractions of the critical speed
BELOW, ABOVE = 0.9, 1.1
#: resolution of the embedded figures [dots per inch]
DPI = 110
#: Monte Carlo samples per case of the uncertainty summary (the default of shimmylab uncertainty)
UNCERTAINTY_SAMPLES = 4096


def _flag(name: str) -> Any:
    """Field metadata: the ``shimmylab report`` flag of a setting."""
    return {"flag": name}


@dataclass(frozen=True)
class ReportSettings(Result):
    """What a report was asked for: every option that changes its content.

    Each field is one ``shimmylab report`` flag (its metadata ``flag``), so
    :meth:`arguments` gives back the command line of any report: a new setting
    is a new field here, and the header's "made by" line carries it.

    Attributes
    ----------
    required : float or None
        Required speed [m/s] (``--required``; None: not given).
    uncertainty : str or None
        Path of the uncertainty spec (``--uncertainty``; None: no summary).
    points : int
        Points per study axis (``--points``).
    map_speeds : int
        Speeds per stability map (``--map-speeds``).
    t_end : float
        Duration of the time histories [s] (``--t-end``).
    """

    required: float | None = field(default=None, metadata=_flag("--required"))
    uncertainty: str | None = field(default=None, metadata=_flag("--uncertainty"))
    points: int = field(default=STUDY_POINTS, metadata=_flag("--points"))
    map_speeds: int = field(default=STUDY_MAP_SPEEDS, metadata=_flag("--map-speeds"))
    t_end: float = field(default=T_END, metadata=_flag("--t-end"))

    def arguments(self) -> list[str]:
        """The ``shimmylab report`` arguments of every setting that differs from its default.

        Returns
        -------
        list of str
            Flag and value pairs, in field order (floats as ``repr``: read back exactly).

        Examples
        --------
        >>> ReportSettings(required=120.0, points=11).arguments()
        ['--required', '120.0', '--points', '11']
        """
        out: list[str] = []
        for f in fields(self):
            value = getattr(self, f.name)
            if value == f.default:
                continue
            text = repr(float(value)) if isinstance(value, float) else str(value)
            out += [f.metadata["flag"], text]
        return out


@dataclass(frozen=True)
class EmbeddedFigure:
    """One figure of the report, as PNG.

    Attributes
    ----------
    key : str
        Identifier in the page (``fig-<key>``).
    title, caption : str
        What it shows.
    command : str
        The command that draws it.
    png : bytes
        The image.
    """

    key: str
    title: str
    caption: str
    command: str
    png: bytes = field(repr=False)


@dataclass(frozen=True)
class TimeHistory(Result):
    """A time history of the report.

    Attributes
    ----------
    speed_m_s : float
        Forward speed [m/s].
    t_end_s : float
        Duration [s].
    relation : str
        Where the speed is: "below the critical speed", "above the critical speed",
        or "at the top of the speed range".
    summary : ResponseSummary
        What the response did.
    command : str
    """

    speed_m_s: float
    t_end_s: float
    relation: str
    summary: ResponseSummary
    command: str


@dataclass(frozen=True)
class MapSummary(Result):
    """One (V, parameter) stability map of the study.

    Attributes
    ----------
    parameter, label, unit : str
        The map's second axis.
    start, stop : float
        Its range.
    speeds : int
        Speeds on the map.
    unstable_fraction : float
        Share of the resolved grid points with a growing mode [-].
    curves : list of str
        The boundary curves, each "kind (mode)".
    unresolved : int
        Grid points double precision cannot resolve (flagged, not counted above).
    """

    parameter: str
    label: str
    unit: str
    start: float
    stop: float
    speeds: int
    unstable_fraction: float
    curves: list[str]
    unresolved: int = 0


@dataclass(frozen=True)
class Report(Result):
    """Everything the design-review report shows, with the commands behind it.

    Attributes
    ----------
    gear : GearDescription
        Parameters with unit, meaning and provenance; derived values; consistency.
    source_args : list of str
        SOURCE, ``--set`` and ``--option`` arguments that load the gear.
    critical : CriticalSpeedResult
        Every crossing in the model's speed range.
    required_speed_m_s : float or None
        The requirement: stable up to this speed [m/s] (None: not given).
    margin : MarginResult or None
        Critical speed over the required speed; PASS or FAIL.
    damper, strut : LimitResult or None
        Minimum damper, maximum strut height for the requirement.
    damper_note, strut_note : str
        Why a design answer is missing ("" when it is there).
    study : StudySummary
        The one-parameter studies.
    maps : list of MapSummary
        The (V, parameter) stability maps.
    time_histories : list of TimeHistory
    uncertainty : MonteCarloResult or None
        The uncertainty summary: P(Vcr < required) and quantiles of the critical
        speed per case (None: no spec given).
    uncertainty_markdown : str
        Its summary in words and tables (:meth:`MonteCarloResult.to_markdown`).
    commands : dict of str -> str
        Section -> the command that reproduces its numbers.
    figures : list of EmbeddedFigure
    version : str
        shimmylab's version.
    elapsed_s : float
        Time to compute the report [s].
    settings : ReportSettings
        What the report was asked for (:meth:`invocation` is its command line).
    """

    gear: GearDescription
    source_args: list[str]
    critical: CriticalSpeedResult
    required_speed_m_s: float | None
    margin: MarginResult | None
    damper: LimitResult | None
    damper_note: str
    strut: LimitResult | None
    strut_note: str
    study: StudySummary
    maps: list[MapSummary]
    time_histories: list[TimeHistory]
    uncertainty: MonteCarloResult | None
    uncertainty_markdown: str
    commands: dict[str, str]
    figures: list[EmbeddedFigure] = field(repr=False)
    version: str = ""
    elapsed_s: float = math.nan
    settings: ReportSettings = field(default_factory=ReportSettings)

    def invocation(self, out: str) -> str:
        """The ``shimmylab report`` command that makes this report again, as one shell line.

        Built from :attr:`source_args` and :attr:`settings` (every setting that
        differs from its default), so it carries every option that changed the content.

        Parameters
        ----------
        out : str
            The ``--out`` file.

        Returns
        -------
        str
            Quoted for a POSIX shell.
        """
        return shlex.join(["shimmylab", "report", *self.source_args, "--out", out,
                           *self.settings.arguments()])

    def to_dict(self) -> dict[str, Any]:
        """The numbers as a JSON-ready dict (the figures left out)."""
        return {f.name: jsonable(getattr(self, f.name)) for f in fields(self)
                if f.name != "figures"}

    def figure(self, key: str) -> EmbeddedFigure:
        """The figure ``key``.

        Parameters
        ----------
        key : str
            The figure's name.
        """
        return next(f for f in self.figures if f.key == key)


def _png(fig: Any) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    fig.clear()
    return buf.getvalue()


def _facade(gear: Gear) -> api.Gear:
    """The gear with its analyses as methods (:class:`shimmylab.api.Gear`)."""
    if isinstance(gear, api.Gear):
        return gear
    return api.Gear(**{f.name: getattr(gear, f.name) for f in fields(gear)})


def _speed_text(v: float) -> float:
    """A speed for a command line: four significant digits, read back exactly."""
    return float(f"{v:.4g}")


def _history_speeds(g: Gear, crit: CriticalSpeedResult) -> list[tuple[float, str]]:
    """The speeds of the time histories [m/s], each with its relation to the critical speed."""
    vcr = crit.critical_speed_m_s
    if vcr is not None:
        return [(_speed_text(BELOW * vcr), "below the critical speed"),
                (_speed_text(ABOVE * vcr), "above the critical speed")]
    return [(_speed_text(speed_range(g, None, None)[1]), "at the top of the speed range")]


def build_report(gear: Gear, *, required: float | None = None, uncertainty: str | None = None,
                 points: int = STUDY_POINTS, map_speeds: int = STUDY_MAP_SPEEDS,
                 t_end: float = T_END, source_args: Sequence[str] | None = None,
                 progress: Callable[[str], None] | None = None) -> Report:
    """Run every analysis of the design-review report for one gear.

    Parameters
    ----------
    gear : Gear
        The gear.
    required : float, optional
        Required speed [m/s]: the gear must be stable up to it. Without it the
        margin and the design answers are left out (and the report says so).
    uncertainty : str, optional
        Path of an uncertainty spec (:func:`shimmylab.studies.uncertainty.load_spec`):
        Monte Carlo of the critical speed, ``P(Vcr < required)`` per case.
    points, map_speeds : int
        Points per study axis and speeds per map (``shimmylab study --points
        --map-speeds``).
    t_end : float
        Duration of the time histories [s].
    source_args : sequence of str, optional
        The SOURCE, ``--set`` and ``--option`` arguments shown in the commands
        (default: :func:`shimmylab.report.gear.source_arguments`).
    progress : callable, optional
        Told the name of each stage as it starts.

    Returns
    -------
    Report

    Raises
    ------
    InputError
        A required speed that is not a positive number, a bad uncertainty spec
        (or a required speed above the top of its speed range), bad grid sizes
        (``points``, ``map_speeds``: :func:`shimmylab.studies.oneparam.check_study_grid`,
        with no ``allow_large``: a map within :data:`shimmylab.studies.sweeps.MAX_POINTS`),
        a ``t_end`` the time histories cannot use (shorter than their output interval,
        or a million intervals or more): all before any stage starts.
    """
    if required is not None and not (math.isfinite(required) and required > 0):
        raise InputError(f"required: must be a positive speed in m/s (got {required})")
    if not (math.isfinite(t_end) and t_end > 0):
        raise InputError(f"t_end: must be a positive duration in s (got {t_end})")
    # run_study's rule; the report has no --allow-large: MAX_POINTS binds
    check_study_grid(points, map_speeds, maps=True, allow_large=False, liftable=False)
    start = time.perf_counter()
    spec = load_spec(uncertainty, gear) if uncertainty is not None else None
    if spec is not None and required is not None:  # refused before any work, not after
        lo, hi = speed_range(gear, None, None)
        if not lo < required <= hi:
            raise InputError(f"required: {required:g} m/s must lie in ({lo:g}, {hi:g}] m/s, "
                             "the speeds the uncertainty summary searches")
    g = _facade(gear)
    # the time histories' speeds follow from the critical speed: it is computed first (the
    # quickest analysis of the report), so that a t_end the histories cannot use is
    # refused before any stage starts, not after the studies
    crit = g.critical()
    assert isinstance(crit, CriticalSpeedResult)  # one gear (scalar values), not a table
    runs = _history_speeds(g, crit)
    for speed, relation in runs:
        step = default_interval(g, speed)
        try:
            output_rows(t_end, step)
        except InputError:
            raise InputError(f"t_end: {t_end:g} s does not suit the time history at {speed:g} "
                             f"m/s ({relation}): its output interval is {step:.4g} s (1/40 of "
                             "the period of its least damped mode), so t_end must be at least "
                             f"that and below {MAX_ROWS:,} intervals ({MAX_ROWS * step:.4g} s)"
                             ) from None
    settings = ReportSettings(required=None if required is None else float(required),
                              uncertainty=uncertainty, points=points, map_speeds=map_speeds,
                              t_end=float(t_end))
    tell = progress or (lambda stage: None)
    src = list(source_args) if source_args is not None else source_arguments(g)
    commands: dict[str, str] = {}
    figures: list[EmbeddedFigure] = []

    tell("the gear")
    description = describe_gear(g)
    commands["gear"] = command("params show", src)

    tell("critical speeds")  # (computed above, with the checks of the arguments)
    commands["critical"] = command("critical", src)
    commands["vgf"] = command("analyze", src, "--plot", "vgf.png")
    figures.append(EmbeddedFigure(
        "vgf", "V-g-f diagram", "Damping ratio and frequency of every oscillatory mode against "
        "speed; the exact crossings marked.", commands["vgf"], _png(vgf_figure(g, crit))))

    unc, unc_text = None, ""
    if spec is not None:  # early: a spec the run cannot use is refused before the long part
        assert uncertainty is not None  # spec is its file's
        tell("uncertainty")
        unc = monte_carlo(g, spec, samples=UNCERTAINTY_SAMPLES, required_speed=required)
        unc_text = unc.to_markdown(spec)
        req_args = [] if required is None else ["--speed", repr(float(required))]
        commands["uncertainty"] = command("uncertainty", src, "--spec", uncertainty, *req_args,
                                          "--out", "uncertainty")
        try:
            cdf = _png(unc.plot())
        except ImportError:  # the figures of the uncertainty module are not installed
            cdf = b""
        if cdf:
            figures.append(EmbeddedFigure(
                "uncertainty", "Distribution of the critical speed", "Empirical CDF of the "
                "first critical speed per case, with its confidence band.",
                commands["uncertainty"] + "  # uncertainty/cdf.png", cdf))

    marg = damper = strut = None
    damper_note = strut_note = ""
    if required is not None:
        req = ["--speed", repr(float(required))]
        tell("margin")
        marg = margin(g, speed=required)
        commands["margin"] = command("design margin", src, *req)
        figures.append(EmbeddedFigure(
            "margin", "Margin against the requirement", f"The V-g-f diagram with the required "
            f"speed {required:g} m/s (shaded: the range that must be stable).",
            command("design margin", src, *req, "--plot", "margin.png"),
            _png(margin_figure(g, marg))))
        tell("minimum damper")
        names = g.model.Parameters.names()
        if g.model.damping_parameters:  # the model's own damper (its first declared damping)
            try:
                damper = minimum_damper(g, speed=required)
            except InputError as exc:
                damper_note = str(exc)
        else:
            damper_note = f"model {g.model.name} declares no damping parameter to size"
        commands["damper"] = command("design damper", src, *req)
        if damper is not None:
            figures.append(EmbeddedFigure(
                "damper", "Minimum damper", f"Critical speed against the damper damping "
                f"{damper.parameter}; the smallest value stable up to {required:g} m/s.",
                command("design damper", src, *req, "--plot", "damper.png"),
                _png(limit_figure(damper))))
        tell("maximum strut height")
        if "Lg" in names:
            try:
                strut = maximum_strut(g, speed=required)
            except InputError as exc:
                strut_note = str(exc)
        else:
            strut_note = f"model {g.model.name} has no strut height Lg"
        commands["strut"] = command("design strut", src, *req)
        if strut is not None:
            figures.append(EmbeddedFigure(
                "strut", "Maximum strut height", f"Critical speed against the strut height, "
                f"the strut coefficients following it ({strut.note}); the tallest strut stable "
                f"up to {required:g} m/s.",
                command("design strut", src, *req, "--plot", "strut.png"),
                _png(limit_figure(strut))))
    else:
        damper_note = strut_note = "no requirement given (--required SPEED)"

    tell("one-parameter studies and stability maps")
    study = run_study(g, points=points, maps=True, map_speeds=map_speeds)
    extra = [] if points == STUDY_POINTS else ["--points", str(points)]
    extra += [] if map_speeds == STUDY_MAP_SPEEDS else ["--map-speeds", str(map_speeds)]
    commands["study"] = command("study", src, *extra, "--out", "study")
    for axis, ds in zip(study.axes, study.studies, strict=True):
        figures.append(EmbeddedFigure(
            f"study-{axis.name}", f"Critical speed against {axis.label}",
            axis.note or "Nothing else follows this axis.",
            commands["study"] + f"  # study/study-{axis.name}.png",
            _png(study_figure(ds, axis))))
    maps = []
    for axis, ds, traced in study.maps:
        curves = traced.curves
        figures.append(EmbeddedFigure(
            f"map-{axis.name}", f"Stability map: speed and {axis.label}",
            "Growth rate of the least stable mode; lines: the stability boundary by "
            "continuation.", commands["study"] + f"  # study/map-V-{axis.name}.png",
            _png(map_figure(ds, curves, "V", axis.name, title=f"{g.source}: least stable mode "
                            f"over speed and {axis.label}", points=traced.points))))
        growth = ds.growth_rate.values
        known = np.isfinite(growth)  # unresolved points are NaN: neither stable nor not
        maps.append(MapSummary(axis.name, axis.label, axis.unit, axis.start, axis.stop,
                               int(ds.sizes["V"]),
                               float((growth[known] > 0).mean()) if known.any() else math.nan,
                               [f"{c.kind} ({c.mode or '-'})" for c in curves],
                               int((~known).sum())))

    tell("time histories")
    histories = []
    for speed, relation in runs:
        sim = g.simulate(speed, t_end=t_end)
        assert sim.summary is not None  # simulate always classifies the response
        args = ["--speed", repr(speed)] + ([] if t_end == T_END else ["--t-end", repr(t_end)])
        cmd = command("simulate", src, *args)
        histories.append(TimeHistory(speed, t_end, relation, sim.summary, cmd))
        commands[f"time history {len(histories)}"] = cmd
        figures.append(EmbeddedFigure(
            f"sim-{len(histories)}", f"Time history at {speed:g} m/s ({relation})",
            f"Response to the default initial disturbance: "
            f"{sim.summary.status.replace('_', ' ')}.",
            command("simulate", src, *args, "--plot", f"sim-{speed:g}.png"),
            _png(time_history_figure(g, sim))))

    return Report(gear=description, source_args=src, critical=crit,
                  required_speed_m_s=required, margin=marg, damper=damper,
                  damper_note=damper_note, strut=strut, strut_note=strut_note,
                  study=study.summary, maps=maps, time_histories=histories, uncertainty=unc,
                  uncertainty_markdown=unc_text, commands=commands, figures=figures,
                  version=getattr(shimmylab, "__version__", ""),
                  elapsed_s=time.perf_counter() - start, settings=settings)
