"""The Python API: load a gear, then ask it questions.

>>> import shimmylab as sl
>>> gear = sl.load("xiao2025-table1", Csh=80.0)
>>> res = gear.critical(vmax=200)
>>> round(res.critical_speed_m_s, 3)
117.653

A :class:`Gear` is immutable: :meth:`Gear.replace` gives a new one. Every
method returns a typed result (see :mod:`shimmylab.results`): named fields with
units in their docstrings, ``to_dict()``, and ``to_pandas()`` / ``to_xarray()``
where the result is a table, and ``plot()`` where it has a standard figure.
Errors in what you pass raise :class:`shimmylab.InputError`, whose message
names the argument. Units are SI throughout (docs/conventions.md).

This module is the facade over the layers below it (models, linear,
nonlinear, studies); it adds no numerics of its own.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, cast

from shimmylab._io import Progress, write_dataset
from shimmylab.errors import InputError, check_number
from shimmylab.linear.stability import (
    CriticalSpeedResult,
    EigenResult,
    Method,
    critical_speeds,
    eigenvalues,
)
from shimmylab.models import Gear as _GearData
from shimmylab.models import load_source
from shimmylab.models.parameters import batch_arrays
from shimmylab.results import DatasetResult, jsonable
from shimmylab.studies.boundary import BoundaryCurve, CodimTwoPoint, HopfCurves, hopf_curves
from shimmylab.studies.maps import stability_map
from shimmylab.studies.sweeps import GridAxis, check_output_path, executor, finish_chunks
from shimmylab.studies.sweeps import sweep as _sweep

if TYPE_CHECKING:  # imported where used: each pulls in SymPy, SciPy's stats or the
    #               integrators, which a command that does not need them must not pay for
    from shimmylab.linear.analytic import RouthHurwitz
    from shimmylab.linear.batch import CriticalTable
    from shimmylab.nonlinear.orbits import BifurcationResult
    from shimmylab.nonlinear.simulation import Runway, SimulationResult
    from shimmylab.studies.gsa import SensitivityResult
    from shimmylab.studies.reliability import ReliabilityResult
    from shimmylab.studies.uncertainty import MonteCarloResult, UncertaintySpec

__all__ = ["Gear", "load", "Span", "linspace", "logspace", "sweep", "SweepResult",
           "stability_map_of", "MapResult", "uncertainty", "sensitivity", "reliability"]


# --------------------------------------------------------------------------- axes
@dataclass(frozen=True)
class Span:
    """Values of one sweep axis: ``count`` points from ``start`` to ``stop``.

    Attributes
    ----------
    start, stop : float
        End values, SI units of the parameter they are given for.
    count : int
        Number of points (>= 1).
    log : bool
        Geometric spacing (``numpy.geomspace``) instead of linear.
    """

    start: float
    stop: float
    count: int
    log: bool = False

    def axis(self, name: str) -> GridAxis:
        """The grid axis of parameter ``name``.

        Parameters
        ----------
        name : str
            Parameter name (or ``V``).

        Returns
        -------
        GridAxis
        """
        return GridAxis(name, float(self.start), float(self.stop), int(self.count), log=self.log)


def linspace(start: float, stop: float, count: int) -> Span:
    """``count`` evenly spaced values from ``start`` to ``stop`` (both included).

    Parameters
    ----------
    start, stop : float
        End values (SI units of the parameter).
    count : int
        Number of values, >= 1.

    Returns
    -------
    Span
    """
    return _span(start, stop, count, log=False)


def logspace(start: float, stop: float, count: int) -> Span:
    """``count`` geometrically spaced values from ``start`` to ``stop``.

    Unlike :func:`numpy.logspace`, ``start`` and ``stop`` are the values
    themselves, not their exponents (as :func:`numpy.geomspace`).

    Parameters
    ----------
    start, stop : float
        End values, both positive (SI units of the parameter).
    count : int
        Number of values, >= 1.

    Returns
    -------
    Span
    """
    start, stop = check_number("start", start), check_number("stop", stop)
    if not (start > 0 and stop > 0):
        raise InputError(f"logspace: start and stop must be positive (got {start}, {stop})")
    return _span(start, stop, count, log=True)


def _span(start: float, stop: float, count: int, *, log: bool) -> Span:
    start, stop = check_number("start", start), check_number("stop", stop)
    if check_number("count", count, integer=True) < 1:
        raise InputError(f"count: must be an integer >= 1 (got {count!r})")
    return Span(start, stop, int(count), log)


def _speed(speed: float | None) -> float | None:
    """A fixed speed given (None: not given) as a float, by the library's number rule."""
    return None if speed is None else check_number("speed", speed)


def _chunk(chunk: int) -> int:
    """``chunk``: an integer >= 1."""
    if check_number("chunk", chunk, integer=True) < 1:
        raise InputError(f"chunk: must be at least 1 (got {chunk})")
    return int(chunk)


def _axes(axes: Mapping[str, Any]) -> list[GridAxis]:
    out = []
    for name, span in axes.items():
        if not isinstance(span, Span):
            raise InputError(f"{name}: give the axis as shimmylab.linspace(...) or "
                             f"shimmylab.logspace(...) (got {type(span).__name__})")
        out.append(span.axis(name))
    if not out:
        raise InputError("give at least one axis, for example Csh=shimmylab.linspace(0, 300, 31)")
    return out


# --------------------------------------------------------------------------- results
@dataclass(frozen=True)
class SweepResult(DatasetResult):
    """Critical speed and frequency over a grid of parameters.

    Attributes
    ----------
    dataset : xarray.Dataset
        One dimension per axis (coordinates in the parameters' SI units);
        ``critical_speed`` [m/s] and ``critical_frequency`` [Hz] (NaN: no
        destabilizing crossing up to vmax), ``stable_at_vmin`` (float: 1.0
        stable, 0.0 unstable, NaN where ``unresolved``: no result; ``null``
        in :meth:`to_dict`), ``n_crossings`` (-1 where ``unresolved``: no
        result), ``unresolved`` (bool); the gear, options and speed range in
        the attributes.
    """

    dataset: Any
    _figure = "shimmylab.plots.studies:sweep_figure"


@dataclass(frozen=True)
class MapResult(DatasetResult):
    """A stability map (least stable mode over a grid) and its boundary curves.

    Attributes
    ----------
    dataset : xarray.Dataset
        ``growth_rate`` [1/s] (largest real part of the eigenvalues),
        ``damping_ratio`` [-], ``frequency`` [Hz] of the least stable mode.
    boundary : HopfCurves or None
        The stability-boundary curves by continuation with the first Lyapunov
        coefficient along them and their codimension-two points
        (:func:`shimmylab.studies.boundary.hopf_curves` seeded by the map: the
        curves ``shimmylab map --boundary`` writes); None when not traced
        (``boundary=False`` or a :func:`logspace` axis).
    curves : list of BoundaryCurve
        ``boundary.curves`` (empty when not traced); each with ``l1`` (state-scaled: only
        its sign is comparable, ``shimmylab.studies.boundary.L1_NOTE``),
        ``criticality`` and ``others_unstable`` per point.
    points : list of CodimTwoPoint
        ``boundary.points``: the HH, GH and ZH points (empty when not traced).
    """

    dataset: Any
    boundary: HopfCurves | None = None
    _figure = "shimmylab.plots.studies:map_result_figure"

    @property
    def curves(self) -> list[BoundaryCurve]:
        """The boundary curves (``boundary.curves``; empty when not traced)."""
        return [] if self.boundary is None else self.boundary.curves

    @property
    def points(self) -> list[CodimTwoPoint]:
        """The codimension-two points (``boundary.points``; empty when not traced)."""
        return [] if self.boundary is None else self.boundary.points

    def to_dict(self) -> dict[str, Any]:
        """The dataset as a JSON-ready dict (``xarray.Dataset.to_dict``) and, under the key
        ``"boundary"``, the curves and points (:meth:`HopfCurves.to_dict`; None if not
        traced). ``xarray.Dataset.from_dict`` reads it back, ignoring ``"boundary"``."""
        return {**super().to_dict(),
                "boundary": None if self.boundary is None else jsonable(self.boundary.to_dict())}


# --------------------------------------------------------------------------- the gear
@dataclass(frozen=True)
class Gear(_GearData):
    """A gear (model, validated parameters, options) with its analyses as methods.

    Obtain one with :func:`load`. Immutable: :meth:`replace` returns a new gear.
    See :class:`shimmylab.models.Gear` for the fields.
    """

    def replace(self, **values: float) -> Gear:
        """A new gear with some parameters replaced (SI units), validated again.

        Parameters
        ----------
        **values : float
            Parameter name -> new value: a real number (numpy's scalars too; not a
            bool or a string).

        Returns
        -------
        Gear
        """
        return self.with_values(**values)  # type: ignore[return-value]

    def critical(self, *, vmin: float | None = None, vmax: float | None = None,
                 method: Method | None = None, nonlinear: bool = True,
                 **values: Any) -> CriticalSpeedResult | CriticalTable:
        """Every stability-boundary crossing in ``(vmin, vmax]``, exactly.

        Parameters
        ----------
        vmin, vmax : float, optional
            Speed range [m/s] (default: the model's range).
        method : {"bialternate", "hurwitz", "general", "routh"}, optional
            Route to the crossings (they agree; see docs/stability.md). Default:
            ``"bialternate"`` for one gear, ``"routh"`` (the fastest, handing what
            it cannot decide to ``"bialternate"``) for arrays.
        nonlinear : bool
            Classify each Hopf crossing as super- or subcritical (first
            Lyapunov coefficient); single gears only.
        **values : float or array_like
            Parameters to replace. Arrays (one shape, any number of dimensions;
            scalars broadcast; or pass a whole table as ``gear.critical(**dataframe)``)
            make a batch: every element at once.

        Returns
        -------
        CriticalSpeedResult
            For scalar values: each crossing with speed [m/s], frequency [Hz],
            direction and criticality; ``critical_speed_m_s``.
        CriticalTable
            For arrays: critical speed and frequency per element, in the arrays'
            shape (``critical_speed_m_s``; the dataset is the flat table, dimension
            ``config``).

        Raises
        ------
        InputError
            ``values``: a value that is not numbers, or arrays of different shapes
            (naming the parameters and their shapes); a value out of its bounds.
        """
        arrays, _ = batch_arrays(values, where="values")   # the rule of every batch route
        if any(a.ndim > 0 for a in arrays.values()):
            from shimmylab.linear.batch import critical_speeds_table

            return critical_speeds_table(self, arrays, vmin=vmin, vmax=vmax,
                                         method=method or "routh")
        gear = self.replace(**{k: float(a) for k, a in arrays.items()}) if arrays else self
        return critical_speeds(gear, vmin=vmin, vmax=vmax, method=method or "bialternate",
                               nonlinear=nonlinear)

    def modes(self, speed: float) -> EigenResult:
        """Eigenvalues at one speed, one row per mode, least stable first.

        Parameters
        ----------
        speed : float
            Forward speed [m/s], >= 0.

        Returns
        -------
        EigenResult
            Eigenvalues [1/s], frequencies [Hz], damping ratios [-].

        Raises
        ------
        InputError
            ``speed``: not a number (:func:`shimmylab.errors.check_number`), negative,
            beyond MAX_SPEED, or 0 on a model with 1/V terms.
        """
        return eigenvalues(self, check_number("speed", speed))

    def formula(self) -> RouthHurwitz:
        """The Routh-Hurwitz critical-speed conditions of this gear's model, symbolically.

        Returns
        -------
        RouthHurwitz
        """
        from shimmylab.linear.analytic import routh_hurwitz

        return routh_hurwitz(self.model, self.options)

    def simulate(self, speed: float, t_end: float = 5.0, *, dt: float | None = None,
                 x0: Mapping[str, float] | None = None,
                 impulse: Mapping[str, float] | None = None,
                 runway: Runway | str | None = None,
                 rtol: float = 1e-9, atol: float = 1e-9) -> SimulationResult:
        """Time response of the nonlinear model at one speed.

        Parameters
        ----------
        speed : float
            Forward speed [m/s].
        t_end : float
            Duration [s].
        dt : float, optional
            Output interval [s] (default: 1/40 of the least damped period).
        x0, impulse : mapping of state name -> value, optional
            Initial offsets from the equilibrium, and jumps at t = 0 (SI units).
        runway : Runway or str, optional
            Lateral runway input, or its spec ``sine:AMPLITUDE:WAVELENGTH`` /
            ``bump:AMPLITUDE:LENGTH`` [m] as ``--runway`` takes it.
        rtol, atol : float
            Integrator tolerances, at most ``MAX_RTOL`` (1e-4) and ``MAX_ATOL`` (1e-6,
            relative to the disturbance; :func:`shimmylab.nonlinear.simulation.simulate`).

        Returns
        -------
        SimulationResult
            Times [s], states [SI], and the classification of the response.
        """
        from shimmylab.nonlinear.simulation import simulate

        return simulate(self, speed=speed, t_end=t_end, dt=dt, x0=x0, impulse=impulse,
                        runway=runway, rtol=rtol, atol=atol)

    def bifurcation(self, param: str = "V", start: float | None = None,
                    stop: float | None = None, *, speed: float | None = None,
                    amplitude_max: float = 0.3, steps: int = 60,
                    method: str = "collocation") -> BifurcationResult:
        """Limit-cycle branches from every Hopf point in a range of speed or a parameter.

        Parameters
        ----------
        param : str
            ``"V"`` (the speed) or a parameter name.
        start, stop : float, optional
            The range of ``param`` (default for V: the model's speed range).
        speed : float, optional
            Fixed speed [m/s] when ``param`` is a parameter.
        amplitude_max : float
            Stop a branch past this amplitude of the shimmy angle [rad], at most
            pi; a stopping rule only (it sets no step of the continuation).
        steps : int
            Largest number of orbits per branch.
        method : {"collocation", "shooting"}
            Orthogonal collocation (the default, as AUTO-07p) or single
            shooting (the independent check).

        Returns
        -------
        BifurcationResult
            Orbits (amplitude [rad], frequency [Hz], Floquet multipliers,
            stability) per branch, and why each branch ended.
        """
        from shimmylab.nonlinear.orbits import bifurcation

        return bifurcation(self, param=param, start=start, stop=stop, speed=speed,
                           amplitude_max=amplitude_max, steps=steps, method=method)

    def sweep(self, *, vmin: float | None = None, vmax: float | None = None,
              **axes: Span) -> SweepResult:
        """Critical speed over a grid: ``gear.sweep(Csh=linspace(0, 300, 31))``.

        In-process; for a cluster or a resumable run use :func:`sweep`.

        Parameters
        ----------
        vmin, vmax : float, optional
            Speed range [m/s].
        **axes : Span
            Parameter name -> :func:`linspace` or :func:`logspace`.

        Returns
        -------
        SweepResult
        """
        # the axes are Spans only: they never fill sweep's other keyword options
        return sweep(self, vmin=vmin, vmax=vmax, **cast(dict[str, Any], axes))

    def stability_map(self, *, speed: float | None = None, boundary: bool = True,
                      **axes: Span) -> MapResult:
        """Least stable mode over two axes (``V`` and/or parameters), with boundary curves.

        See :func:`stability_map_of`.

        Parameters
        ----------
        speed : float, optional
            Fixed speed [m/s] when no axis is ``V``.
        boundary : bool
            Also trace the stability-boundary curves.
        **axes : Span
            Axis name (``V`` or a parameter) -> :func:`linspace` or :func:`logspace`.

        Returns
        -------
        MapResult
        """
        return stability_map_of(self, speed=speed, boundary=boundary,
                                **cast(dict[str, Any], axes))

    def hopf_curves(self, *, speed: float | None = None, lines: int = 25,
                    lyapunov: bool = True, **axes: Span) -> HopfCurves:
        """Hopf curves in a plane without a map, criticality along them, HH/GH/ZH points.

        See :func:`shimmylab.studies.boundary.hopf_curves`.

        Parameters
        ----------
        speed : float, optional
            Fixed speed [m/s] when no axis is ``V``.
        lines : int
            Parameter lines whose exact crossings start the curves.
        lyapunov : bool
            Compute the first Lyapunov coefficient along the curves (and the GH points).
        **axes : Span
            The plane: two axes, ``V`` and/or parameters. Only the ends are used
            (the curves are continued, not sampled; ``lines`` sets the seed lines):
            give ``linspace(start, stop, 2)``; any other count is not used, and a
            ``UserWarning`` naming the axis says so (as ``shimmylab boundary``'s
            note on a ``--grid`` COUNT).

        Returns
        -------
        HopfCurves
        """
        grid = _axes(cast(dict[str, Any], axes))
        if len(grid) != 2:
            raise InputError(f"axes: a plane needs exactly two axes (got {len(grid)})")
        for a in grid:
            if a.count != 2:  # said, not dropped in silence
                warnings.warn(f"{a.name}: the count {a.count} is not used (the curves are "
                              "continued, not sampled; lines= sets the seed lines): give "
                              f"linspace({a.start:g}, {a.stop:g}, 2)", UserWarning, stacklevel=2)
        if speed is None and "V" not in (grid[0].name, grid[1].name):
            raise InputError("speed: a plane of two parameters needs a fixed speed")
        return hopf_curves(self, grid[0], grid[1], speed=_speed(speed), lines=lines,
                           lyapunov=lyapunov)

    def uncertainty(self, spec: str | UncertaintySpec, **kwargs: Any) -> MonteCarloResult:
        """Monte Carlo of the first critical speed under a spec: see :func:`uncertainty`.

        Parameters
        ----------
        spec : str or UncertaintySpec
            The uncertainty spec: a TOML file name or a parsed spec.
        **kwargs
            The options of :func:`uncertainty`.

        Returns
        -------
        MonteCarloResult
        """
        return uncertainty(self, spec, **kwargs)

    def sensitivity(self, spec: str | UncertaintySpec, **kwargs: Any) -> SensitivityResult:
        """Sobol' indices or Morris screening of the critical speed: see :func:`sensitivity`.

        Parameters
        ----------
        spec : str or UncertaintySpec
            The uncertainty spec: a TOML file name or a parsed spec.
        **kwargs
            The options of :func:`sensitivity`.

        Returns
        -------
        SensitivityResult
        """
        return sensitivity(self, spec, **kwargs)

    def reliability(self, spec: str | UncertaintySpec, **kwargs: Any) -> ReliabilityResult:
        """FORM and importance sampling of P(Vcr < V): see :func:`reliability`.

        Parameters
        ----------
        spec : str or UncertaintySpec
            The uncertainty spec: a TOML file name or a parsed spec.
        **kwargs
            The options of :func:`reliability`.

        Returns
        -------
        ReliabilityResult
        """
        return reliability(self, spec, **kwargs)


def load(source: str | None = None, *, options: Mapping[str, str] | None = None,
         **values: float) -> Gear:
    """Load a gear: a preset name or a TOML file, with parameters replaced.

    Parameters
    ----------
    source : str, optional
        Preset name (``shimmylab.preset_names()``) or path of a TOML gear file;
        default ``"xiao2025-table1"``.
    options : mapping, optional
        Model options, for example ``{"tire": "stretched-string"}``.
    **values : float
        Parameters to replace (SI units), for example ``Csh=80``: real numbers
        (numpy's scalars too), checked with the file's values under the options
        (an option's parameter, ``Fmax`` for ``force = saturated``, given here).

    Returns
    -------
    Gear

    Raises
    ------
    InputError
        Unknown preset or file, malformed file, unknown or bad parameter;
        ``source`` not a string (or path), ``options`` not a mapping.
    """
    if isinstance(source, os.PathLike):
        source = os.fspath(source)
    if source is not None and not isinstance(source, str):
        raise InputError(f"source: must be a preset name or the path of a TOML gear file "
                         f"(got {source!r:.60})")
    if options is not None and not isinstance(options, Mapping):
        raise InputError(f"options: must be a mapping of option name to value, for example "
                         f"{{'tire': 'point'}} (got {type(options).__name__})")
    # the values go in with the file's, so the options' checks see them (as --set's do)
    base = load_source(source, options=options, values=values)
    return Gear(**{f.name: getattr(base, f.name) for f in fields(base)})


def sweep(gear: _GearData, *, vmin: float | None = None, vmax: float | None = None,
          chunk: int = 20000, workers: int | None = None, scheduler: str | None = None,
          out: str | None = None, progress: Progress | None = None,
          **axes: Span) -> SweepResult:
    """Critical speed and frequency over the Cartesian product of axes.

    Parameters
    ----------
    gear : Gear
        The base gear.
    vmin, vmax : float, optional
        Speed range [m/s].
    chunk : int
        Grid points per task (bounds memory; the unit of resume and of distribution).
    workers : int, optional
        Run on a local dask cluster of this many worker processes.
    scheduler : str, optional
        Address of an existing dask scheduler (``tcp://host:port``).
    out : str, optional
        File the result will be written to (``.nc`` or ``.csv``): completed
        chunks are kept beside it so that a killed run resumes; the file is
        written (atomically) when the sweep completes.
    progress : callable, optional
        ``progress(stage, done, total)`` after each chunk (the library never
        prints; the command line draws this as a progress bar).
    **axes : Span
        Parameter name -> :func:`linspace` or :func:`logspace`.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> import shimmylab as sl
    >>> sw = sl.sweep(sl.load(), Csh=sl.linspace(50, 100, 2))
    >>> sw.to_pandas()["critical_speed_m_s"].round(2).tolist()
    [70.41, 151.61]
    """
    chunk = _chunk(chunk)
    with executor(scheduler=scheduler, workers=workers) as runner:
        ds = _sweep(gear, _axes(axes), vmin=vmin, vmax=vmax, chunk=chunk, out=out,
                    runner=runner, progress=progress)
    if out is not None:
        write_dataset(ds, out)
        finish_chunks(out)
    return SweepResult(ds)


def stability_map_of(gear: _GearData, *, speed: float | None = None, boundary: bool = True,
                     chunk: int = 25000, workers: int | None = None,
                     scheduler: str | None = None, out: str | None = None,
                     allow_large: bool = False, progress: Progress | None = None,
                     **axes: Span) -> MapResult:
    """Stability map: the least stable mode over two axes, and the boundary curves.

    The command line's ``shimmylab map`` is this function (it adds only the
    files and the text).

    Parameters
    ----------
    gear : Gear
        The base gear.
    speed : float, optional
        Fixed speed [m/s] when neither axis is ``V``.
    boundary : bool
        Also trace the stability-boundary curves by continuation, with the first
        Lyapunov coefficient along them and their HH, GH and ZH points
        (:func:`shimmylab.studies.boundary.hopf_curves`, seeded by the exact crossings
        on 25 parameter lines, or a scan of 25 lines in a plane of two parameters,
        whatever the map's count; every sign change between neighbouring cells of the
        map then has a curve crossing between them, or a ``BoundaryWarning`` names the
        cells, and ``HopfCurves.missing`` holds the line). Needs
        two linear axes: none is traced on a :func:`logspace` axis, whose
        shading shows the boundary.
    chunk, workers, scheduler, progress
        As for :func:`sweep`; ``progress`` is also told
        ``("tracing the boundary curves", 0, None)`` before the tracing.
    out : str, optional
        File the map is written to (``.nc`` or ``.csv``), as for :func:`sweep`:
        completed chunks are kept beside it so that a killed run resumes; the
        file is written (atomically) once the map and its curves are done.
    allow_large : bool
        Lift the size limit :data:`shimmylab.studies.sweeps.MAX_POINTS`.
    **axes : Span
        Exactly two: ``V=linspace(0, 200, 201)`` and/or parameter axes; dimensions
        keep this order.

    Returns
    -------
    MapResult
        The map and, in ``boundary``, its curves (``curves``) and codimension-two
        points (``points``).

    Raises
    ------
    InputError
        ``axes``: not exactly two axes (one is a :func:`sweep`, or
        :meth:`Gear.modes` along V; three cannot be drawn as a map); bad axes,
        speed or output file.
    """
    grid = _axes(axes)
    if len(grid) != 2:  # one axis is a sweep (or gear.modes), three cannot be drawn
        raise InputError(f"axes: a stability map needs exactly two axes (got {len(grid)}: "
                         f"{', '.join(a.name for a in grid)}); for one axis use sweep() "
                         "(critical speed against a parameter) or Gear.modes (eigenvalues "
                         "at one speed)")
    speed, chunk = _speed(speed), _chunk(chunk)
    if out is not None:  # refused before any work
        check_output_path(out)
    with executor(scheduler=scheduler, workers=workers) as runner:
        ds = stability_map(gear, grid, speed=speed, chunk=chunk, out=out, runner=runner,
                           progress=progress, allow_large=allow_large)
    linear = not any(a.log for a in grid)  # curves trace on linear axes
    traced = None
    if boundary and linear:
        if progress is not None:
            progress("tracing the boundary curves", 0, None)
        traced = hopf_curves(gear, grid[0], grid[1], speed=speed, grid=ds)
    if out is not None:
        write_dataset(ds, out)
        finish_chunks(out)
    return MapResult(ds, traced)


def _spec(gear: _GearData, spec: str | UncertaintySpec) -> UncertaintySpec:
    from shimmylab.studies.uncertainty import UncertaintySpec, load_spec

    if isinstance(spec, UncertaintySpec):
        return spec
    return load_spec(spec, gear)


def uncertainty(gear: _GearData, spec: str | UncertaintySpec, *, samples: int = 4096,
                speed: float | None = None, scenarios: Any = None, sampler: str = "sobol",
                seed: int = 0, vmin: float | None = None, vmax: float | None = None,
                confidence: float = 0.95, interval: str = "clopper-pearson",
                chunk: int = 16384, workers: int | None = None, scheduler: str | None = None,
                out: str | None = None) -> MonteCarloResult:
    """Distribution of the first critical speed of an uncertain gear, and P(Vcr < speed).

    Parameters
    ----------
    gear : Gear
    spec : str or UncertaintySpec
        The uncertainty specification (a TOML file, docs/uncertainty.md).
    samples : int
        Samples per case (a power of 2 for Sobol' sampling).
    speed : float, optional
        Required speed [m/s] of ``P(Vcr < speed)`` (default: the spec's).
    scenarios : list of str, optional
        Cases besides the tolerances (``"A+B"``: together); default every
        scenario of the spec on its own.
    sampler : {"sobol", "random"}
    seed : int
    vmin, vmax : float, optional
        Speed range [m/s]; samples with no crossing up to vmax are censored there.
    confidence : float
    interval : {"clopper-pearson", "wilson"}
    chunk : int
        Samples per task.
    workers, scheduler
        Run on dask (as :func:`sweep`).
    out : str, optional
        Keep completed chunks in ``<out>.partial/`` so that a killed run resumes
        (removed when the run completes).

    Returns
    -------
    MonteCarloResult
    """
    spec = _spec(gear, spec)
    from shimmylab.studies.uncertainty import monte_carlo
    speed = _speed(speed)

    with executor(scheduler=scheduler, workers=workers) as runner:
        res = monte_carlo(gear, spec, samples=samples, required_speed=speed,
                          scenarios=scenarios, sampler=sampler, seed=seed, vmin=vmin, vmax=vmax,
                          confidence=confidence, interval=interval, chunk=chunk, out=out,
                          runner=runner)
    finish_chunks(out)
    return res


def sensitivity(gear: _GearData, spec: str | UncertaintySpec, *, method: str = "sobol",
                samples: int | None = None, scenarios: Any = (), seed: int = 0,
                vmin: float | None = None, vmax: float | None = None,
                confidence: float = 0.95, resamples: int = 200, chunk: int = 16384,
                workers: int | None = None, scheduler: str | None = None,
                out: str | None = None) -> SensitivityResult:
    """Which parameter must I control? Sobol' indices or Morris screening of the critical speed.

    Parameters
    ----------
    gear : Gear
    spec : str or UncertaintySpec
    method : {"sobol", "morris"}
    samples : int, optional
        Sobol': base samples (a power of 2, default 1024); Morris: trajectories (64).
    scenarios : list of str
        Scenarios applied together (default: the tolerances alone).
    seed, vmin, vmax, confidence, resamples, chunk, workers, scheduler, out
        As :func:`uncertainty`.

    Returns
    -------
    SensitivityResult
        Indices with bootstrap intervals and the local elasticities.
    """
    spec = _spec(gear, spec)
    from shimmylab.studies.gsa import global_sensitivity

    with executor(scheduler=scheduler, workers=workers) as runner:
        res = global_sensitivity(gear, spec, method=method, samples=samples,
                                 scenarios=scenarios, vmin=vmin, vmax=vmax, seed=seed,
                                 confidence=confidence, resamples=resamples, chunk=chunk,
                                 out=out, runner=runner)
    finish_chunks(out)
    return res


def reliability(gear: _GearData, spec: str | UncertaintySpec, *, speed: float | None = None,
                scenarios: Any = (), samples: int = 4096, mc_samples: int | None = None,
                subset_samples: int | None = None, seed: int = 0, vmin: float | None = None,
                vmax: float | None = None,
                confidence: float = 0.95, workers: int | None = None,
                scheduler: str | None = None) -> ReliabilityResult:
    """Rare events: FORM, importance sampling and (if asked) Monte Carlo of P(Vcr < speed).

    Parameters
    ----------
    gear : Gear
    spec : str or UncertaintySpec
    speed : float, optional
        Required speed [m/s] (default: the spec's).
    scenarios : list of str
        Scenarios applied together.
    samples : int
        Importance samples.
    mc_samples : int, optional
        Also plain Monte Carlo with this many (pseudo-random) samples.
    subset_samples : int, optional
        Also subset simulation with this many samples per level.
    seed, vmin, vmax, confidence, workers, scheduler
        As :func:`uncertainty`.

    Returns
    -------
    ReliabilityResult
    """
    spec = _spec(gear, spec)
    from shimmylab.studies.reliability import reliability as _reliability
    speed = _speed(speed)

    with executor(scheduler=scheduler, workers=workers) as runner:
        return _reliability(gear, spec, required_speed=speed, scenarios=scenarios,
                            samples=samples, mc_samples=mc_samples,
                            subset_samples=subset_samples, seed=seed, vmin=vmin,
                            vmax=vmax, confidence=confidence, runner=runner)
