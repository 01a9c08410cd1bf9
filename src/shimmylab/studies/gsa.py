"""Global sensitivity of the critical speed: Sobol' indices, Morris screening, local elasticities.

*Which parameter must I control?* Sobol' indices split the variance of the
first critical speed over the uncertain variables of a spec
(:mod:`shimmylab.studies.uncertainty`): the first-order index ``S1_i`` is the
share that ``x_i`` explains alone, the total index ``ST_i`` the share it takes
part in (alone or with others); a variable with a small ``ST`` can be left
uncontrolled. They are estimated with SALib (Saltelli's sampling on Sobol'
sequences, ``N (d + 2)`` evaluations with ``N`` a power of 2; Jansen's and
Saltelli's estimators) with bootstrap confidence intervals. Morris screening
(elementary effects, ``r (d + 1)`` evaluations) ranks many variables cheaply.
Beside them stand the local elasticities ``(p / Vcr) dVcr/dp`` at the nominal
gear that parameter studies already compute
(:func:`shimmylab.studies.oneparam.sensitivity`), and the first-order
variance shares ``(dVcr/dx_i sd_i)^2 / sum`` they imply.

The samples are drawn in the unit hypercube and mapped through each
variable's inverse CDF, so that the same code path serves any response: the
gear's critical speed, or a function whose indices are known (the Ishigami
function, :func:`ishigami`, the check of this route). The indices assume
independent inputs: a spec's correlations are not used here (the result says
so). Samples censored at vmax (no crossing) count at vmax.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from shimmylab._io import base_attrs
from shimmylab.errors import InputError
from shimmylab.models import Gear
from shimmylab.results import DatasetResult
from shimmylab.studies.oneparam import StudyAxis, sensitivity
from shimmylab.studies.sweeps import check_size, run_chunks
from shimmylab.studies.uncertainty import UncertaintySpec, gear_response

__all__ = ["METHODS", "SensitivityResult", "sobol", "morris", "check_samples", "ishigami",
           "ishigami_indices",
           "local_elasticities", "global_sensitivity", "MORRIS_RANGE"]

METHODS = ("sobol", "morris")
#: Morris trajectories move on probability levels from this quantile to its complement
#: (the inverse CDF of an unbounded law is infinite at 0 and 1)
MORRIS_RANGE = (0.01, 0.99)


def ishigami(params: Mapping[str, np.ndarray], a: float = 7.0, b: float = 0.1) -> np.ndarray:
    """The Ishigami function ``sin x1 + a sin^2 x2 + b x3^4 sin x1`` (x_i uniform on [-pi, pi]).

    A standard test of global sensitivity methods: its Sobol' indices are known
    in closed form (:func:`ishigami_indices`).

    Parameters
    ----------
    params : mapping of str -> ndarray
        ``x1``, ``x2``, ``x3``.
    a, b : float
        The function's constants (7 and 0.1 by convention).

    Returns
    -------
    ndarray
    """
    x1, x2, x3 = (np.asarray(params[k]) for k in ("x1", "x2", "x3"))
    return np.sin(x1) + a * np.sin(x2) ** 2 + b * x3 ** 4 * np.sin(x1)


def ishigami_indices(a: float = 7.0, b: float = 0.1) -> dict[str, dict[str, float]]:
    """Exact first-order and total Sobol' indices of :func:`ishigami`.

    Parameters
    ----------
    a, b : float
        The function's constants.

    Returns
    -------
    dict
        ``{"S1": {"x1": ..., ...}, "ST": {...}}``.
    """
    pi = math.pi
    v1 = 0.5 * (1 + b * pi ** 4 / 5) ** 2
    v2 = a ** 2 / 8
    v13 = b ** 2 * pi ** 8 * (1 / 18 - 1 / 50)
    var = v1 + v2 + v13
    return {"S1": {"x1": v1 / var, "x2": v2 / var, "x3": 0.0},
            "ST": {"x1": (v1 + v13) / var, "x2": v2 / var, "x3": v13 / var}}


def _unit_task(task: dict) -> dict[str, np.ndarray]:
    """Evaluate one chunk of a sensitivity design (a dask task)."""
    spec: UncertaintySpec = task["spec"]
    u = task["u"]
    full = np.full((u.shape[0], spec.dimension), 0.5)
    full[:, task["columns"]] = u
    x = _marginals(spec, full)
    params = spec.parameters(x, task["scenarios"], task["base"])
    res = task["response"](params, first=task["first"], what="sensitivity sample")
    return {"y": res[task["response"].output], "censored": res["censored"]}


def _marginals(spec: UncertaintySpec, u: np.ndarray) -> np.ndarray:
    """Independent marginals (no copula) of uniforms ``u``."""
    u = np.clip(u, 2.0 ** -54, 1 - 2.0 ** -54)
    return np.column_stack([v.distribution.ppf(u[:, j]) for j, v in enumerate(spec.variables)])


def _evaluate(spec: UncertaintySpec, response: Any, u: np.ndarray, columns: list[int],
              scenarios: Sequence[str], base: Mapping[str, float] | None, chunk: int,
              out: str | None, runner: Any, job: Mapping[str, Any],
              progress: Any = None) -> tuple[np.ndarray, int]:
    tasks = [{"spec": spec, "response": response, "u": u[i:i + chunk], "columns": columns,
              "scenarios": tuple(scenarios), "base": dict(base or {}), "first": i}
             for i in range(0, u.shape[0], chunk)]
    parts = run_chunks(_unit_task, tasks, out=out, spec=job, runner=runner,
                       label=f"{job['kind']} samples", progress=progress)
    y = np.concatenate([p["y"] for p in parts])
    censored = int(np.concatenate([p["censored"] for p in parts]).sum())
    if not np.all(np.isfinite(y)):
        raise InputError("response: not finite at some samples")
    if np.ptp(y) == 0:
        raise InputError("samples: the response is the same at every sample (every critical "
                         "speed censored at vmax?): raise vmax or widen the spec")
    return y, censored


@dataclass(frozen=True)
class SensitivityResult(DatasetResult):
    """Global and local sensitivity indices of the critical speed.

    Attributes
    ----------
    dataset : xarray.Dataset
        On dimension ``variable``: Sobol' ``S1``, ``S1_conf``, ``ST``,
        ``ST_conf`` [-] (half-widths of the bootstrap intervals) or Morris
        ``mu_star``, ``mu_star_conf``, ``mu``, ``sigma`` [response units per
        unit of probability]; ``elasticity`` [-] and ``local_share`` [-] at
        the nominal gear when a gear is given. Attributes: method, samples,
        evaluations, confidence, correlations used (none).
    method : str
        ``"sobol"`` or ``"morris"``.
    """

    dataset: xr.Dataset
    method: str
    _figure = "shimmylab.plots.uncertainty:indices_figure"

    def ranking(self) -> list[str]:
        """The variables, most influential first (by ST, or mu*)."""
        key = "ST" if self.method == "sobol" else "mu_star"
        v = self.dataset[key].values
        return [str(self.dataset.variable.values[i]) for i in np.argsort(-np.nan_to_num(v))]

    def to_markdown(self) -> str:
        """A table of the indices with their intervals."""
        ds = self.dataset

        def f(x: float, spec: str = ".3f") -> str:
            return "-" if not np.isfinite(x) else format(x, spec)

        local = "elasticity" in ds
        if self.method == "sobol":
            head = "| variable | S1 | S1 interval | ST | ST interval |"
            rule = "|---|---|---|---|---|"
        else:
            head = "| variable | mu* [m/s] | mu* interval | mu | sigma |"
            rule = "|---|---|---|---|---|"
        if local:
            head += " elasticity | local share |"
            rule += "---|---|"
        lines = [head, rule]
        for name in self.ranking():
            r = ds.sel(variable=name)
            if self.method == "sobol":
                row = (f"| {name} | {f(float(r.S1))} | {f(float(r.S1 - r.S1_conf))} to "
                       f"{f(float(r.S1 + r.S1_conf))} | {f(float(r.ST))} | "
                       f"{f(float(r.ST - r.ST_conf))} to {f(float(r.ST + r.ST_conf))} |")
            else:
                row = (f"| {name} | {f(float(r.mu_star), '.3g')} | "
                       f"{f(float(r.mu_star - r.mu_star_conf), '.3g')} to "
                       f"{f(float(r.mu_star + r.mu_star_conf), '.3g')} | "
                       f"{f(float(r.mu), '.3g')} | {f(float(r.sigma), '.3g')} |")
            if local:
                row += f" {f(float(r.elasticity), '.3g')} | {f(float(r.local_share))} |"
            lines.append(row)
        return "\n".join(lines) + "\n"


def _problem(spec: UncertaintySpec, columns: list[int], bounds: tuple[float, float]) -> dict:
    return {"num_vars": len(columns), "names": [spec.variables[j].name for j in columns],
            "bounds": [list(bounds)] * len(columns)}


def _check_common(samples: int, confidence: float, resamples: int, chunk: int) -> None:
    for name, v, low in (("samples", samples, 2), ("resamples", resamples, 10),
                         ("chunk", chunk, 1)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < low:
            raise InputError(f"{name}: must be an integer >= {low} (got {v!r})")
    if not (isinstance(confidence, int | float) and 0 < confidence < 1):
        raise InputError(f"confidence: must lie in (0, 1) (got {confidence!r})")


def check_samples(method: str, samples: int | None, confidence: float = 0.95,
                  resamples: int = 200, chunk: int = 16384) -> None:
    """Refuse, naming the argument, settings :func:`sobol` or :func:`morris` cannot run with.

    Parameters
    ----------
    method : {"sobol", "morris"}
    samples : int or None
        Base samples (Sobol': a power of 2) or trajectories; None: the default.
    confidence : float
        Level of the intervals, in (0, 1).
    resamples : int
        Bootstrap resamples, >= 10.
    chunk : int
        Evaluations per task, >= 1.
    """
    n = (1024 if method == "sobol" else 64) if samples is None else samples
    _check_common(n, confidence, resamples, chunk)
    if method == "sobol" and n & (n - 1):
        lower = 1 << (int(n).bit_length() - 1)
        raise InputError(f"samples: Sobol' indices need a power of 2 (got {n}; use "
                         f"{lower} or {lower * 2})")


def sobol(spec: UncertaintySpec, response: Any, *, samples: int = 1024,
          scenarios: Sequence[str] = (), base: Mapping[str, float] | None = None, seed: int = 0,
          confidence: float = 0.95, resamples: int = 200, chunk: int = 16384,
          out: str | None = None, runner: Any = None,
          progress: Any = None) -> SensitivityResult:
    """First-order and total Sobol' indices with bootstrap intervals (SALib).

    Parameters
    ----------
    spec : UncertaintySpec
    response : GearResponse or FunctionResponse
        What is analysed (its ``output``).
    samples : int
        Base samples ``N``, a power of 2; ``N (d + 2)`` evaluations.
    scenarios : sequence of str
        Scenarios applied (their random changes are variables; the others not).
    base : mapping, optional
        The gear's values (scenarios changing a parameter without a tolerance).
    seed : int
        Seed of the Sobol' sequence's scrambling and of the bootstrap.
    confidence : float
        Level of the intervals.
    resamples : int
        Bootstrap resamples.
    chunk : int
        Evaluations per task.
    out : str, optional
        Keep completed chunks in ``<out>.partial/`` (resume).
    runner : optional
        From :func:`shimmylab.studies.sweeps.executor`.
    progress : callable, optional
        ``progress(stage, done, total)`` in chunks (:data:`shimmylab._io.Progress`).

    Returns
    -------
    SensitivityResult
    """
    from SALib.analyze import sobol as sobol_analyze
    from SALib.sample import sobol as sobol_sample

    check_samples("sobol", samples, confidence, resamples, chunk)
    columns = spec.active(scenarios)
    problem = _problem(spec, columns, (0.0, 1.0))
    check_size(samples * (len(columns) + 2), what="samples", liftable=False)
    u = sobol_sample.sample(problem, samples, calc_second_order=False, scramble=True,
                            seed=seed)
    job = {"kind": "sobol", "spec": repr(spec), "response": repr(response), "samples": samples,
           "seed": seed, "scenarios": list(scenarios), "chunk": chunk}
    y, censored = _evaluate(spec, response, u, columns, scenarios, base, chunk, out, runner, job,
                           progress)
    # SALib's sobol.analyze seeds its bootstrap only for a truthy seed (`if seed:`): seed 0,
    # the default, drew from numpy's global state and gave other intervals on every call. A
    # Generator is always truthy and SALib uses it as given (np.random.default_rng(gen) is gen).
    res = sobol_analyze.analyze(problem, y, calc_second_order=False, num_resamples=resamples,
                                conf_level=confidence, seed=np.random.default_rng(seed))
    data = {
        "S1": ("variable", np.asarray(res["S1"]), {"units": "1", "long_name":
                                                   "first-order Sobol' index"}),
        "S1_conf": ("variable", np.asarray(res["S1_conf"]),
                    {"units": "1", "long_name": f"half-width of the {confidence:g} bootstrap "
                     "interval of S1"}),
        "ST": ("variable", np.asarray(res["ST"]), {"units": "1", "long_name":
                                                   "total Sobol' index"}),
        "ST_conf": ("variable", np.asarray(res["ST_conf"]),
                    {"units": "1", "long_name": f"half-width of the {confidence:g} bootstrap "
                     "interval of ST"}),
    }
    ds = _dataset(spec, columns, data, method="sobol", samples=samples, evaluations=y.size,
                  confidence=confidence, censored=censored, response=response)
    ds.attrs["variance"] = float(np.var(y))
    ds.attrs["variance_units"] = f"({response.unit})^2"
    return SensitivityResult(ds, "sobol")


def morris(spec: UncertaintySpec, response: Any, *, samples: int = 64, levels: int = 4,
           scenarios: Sequence[str] = (), base: Mapping[str, float] | None = None, seed: int = 0,
           confidence: float = 0.95, resamples: int = 200, chunk: int = 16384,
           out: str | None = None, runner: Any = None,
          progress: Any = None) -> SensitivityResult:
    """Morris screening: mean absolute elementary effect ``mu*`` per variable (SALib).

    Trajectories move on ``levels`` probability levels between the quantiles
    :data:`MORRIS_RANGE` of each variable; ``r (d + 1)`` evaluations for
    ``samples = r`` trajectories. ``mu*`` is in response units (m/s) per unit of
    that probability range.

    Parameters
    ----------
    spec, response, scenarios, base, seed, confidence, resamples, chunk, out, runner, progress
        As :func:`sobol`.
    samples : int
        Trajectories ``r``.
    levels : int
        Grid levels (even, >= 4).

    Returns
    -------
    SensitivityResult
    """
    from SALib.analyze import morris as morris_analyze
    from SALib.sample import morris as morris_sample

    _check_common(samples, confidence, resamples, chunk)
    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 4 or levels % 2:
        raise InputError(f"levels: must be an even integer >= 4 (got {levels!r})")
    columns = spec.active(scenarios)
    problem = _problem(spec, columns, MORRIS_RANGE)
    check_size(samples * (len(columns) + 1), what="samples", liftable=False)
    u = morris_sample.sample(problem, samples, num_levels=levels, seed=seed)
    job = {"kind": "morris", "spec": repr(spec), "response": repr(response), "samples": samples,
           "levels": levels, "seed": seed, "scenarios": list(scenarios), "chunk": chunk}
    y, censored = _evaluate(spec, response, u, columns, scenarios, base, chunk, out, runner, job,
                           progress)
    res = morris_analyze.analyze(problem, u, y, num_resamples=resamples, conf_level=confidence,
                                 num_levels=levels, seed=seed)
    unit = response.unit
    data = {
        "mu_star": ("variable", np.asarray(res["mu_star"], dtype=float),
                    {"units": unit, "long_name": "mean absolute elementary effect (per unit "
                     "of the probability range)"}),
        "mu_star_conf": ("variable", np.asarray(res["mu_star_conf"], dtype=float),
                         {"units": unit, "long_name": f"half-width of the {confidence:g} "
                          "bootstrap interval of mu_star"}),
        "mu": ("variable", np.asarray(res["mu"], dtype=float),
               {"units": unit, "long_name": "mean elementary effect"}),
        "sigma": ("variable", np.asarray(res["sigma"], dtype=float),
                  {"units": unit, "long_name": "standard deviation of the elementary effects "
                   "(interactions, nonlinearity)"}),
    }
    ds = _dataset(spec, columns, data, method="morris", samples=samples, evaluations=y.size,
                  confidence=confidence, censored=censored, response=response)
    ds.attrs["levels"] = levels
    return SensitivityResult(ds, "morris")


def _dataset(spec: UncertaintySpec, columns: list[int], data: dict, *, method: str,
             samples: int, evaluations: int, confidence: float, censored: int,
             response: Any) -> xr.Dataset:
    names = [spec.variables[j].name for j in columns]
    labels = [f"{spec.variables[j].label}: {spec.variables[j].distribution.describe()}"
              for j in columns]
    coords = {"variable": ("variable", np.array(names, dtype=object),
                           {"units": "1", "long_name": "uncertain variable"}),
              "law": ("variable", np.array(labels, dtype=object),
                      {"units": "1", "long_name": "its distribution"})}
    return xr.Dataset(data, coords=coords, attrs={
        "method": method, "samples": samples, "evaluations": evaluations,
        "confidence": confidence, "censored_evaluations": censored,
        "output": response.output, "output_units": response.unit,
        "correlations": "not used (the indices assume independent inputs)"
        if spec.correlated else "none", "spec": spec.source or "in code"})


def local_elasticities(gear: Gear, spec: UncertaintySpec, *, scenarios: Sequence[str] = (),
                       vmin: float | None = None,
                       vmax: float | None = None) -> dict[str, tuple[float, float]]:
    """Elasticity of the critical speed and first-order variance share, per variable.

    At the nominal gear: ``(p / Vcr) dVcr/dp`` of the parameter each variable
    acts on (:func:`shimmylab.studies.oneparam.sensitivity`; the model's rules
    apply), and ``(dVcr/dx_i sd_i)^2 / sum_j (...)^2``, the share of the
    variance a linearisation gives each variable (independent inputs).

    Parameters
    ----------
    gear : Gear
    spec : UncertaintySpec
    scenarios : sequence of str
        Scenarios in play (their random changes are variables).
    vmin, vmax : float, optional
        Speed range [m/s].

    Returns
    -------
    dict of str -> (elasticity, local share)
    """
    values = gear.values()
    unit = gear.model.Parameters.unit
    out, contrib = {}, {}
    for j in spec.active(scenarios):
        v = spec.variables[j]
        p0 = values.get(v.parameter)
        if p0 is None:
            out[v.name] = (math.nan, math.nan)
            continue
        axis = StudyAxis(v.parameter, v.parameter, unit(v.parameter), p0, 0.5 * p0, 1.5 * p0)
        s = sensitivity(gear, axis, vmin=vmin, vmax=vmax)
        sd = float(v.distribution.frozen().std())
        # d Vcr / d x: a value moves p one for one, a factor by p0, an offset one for one
        dx = s.derivative * (p0 if v.role == "factor" else 1.0)
        out[v.name] = (s.elasticity, math.nan)
        contrib[v.name] = (dx * sd) ** 2
    total = sum(c for c in contrib.values() if math.isfinite(c))
    return {k: (e, contrib.get(k, math.nan) / total if total > 0 else math.nan)
            for k, (e, _s) in out.items()}


def global_sensitivity(gear: Gear, spec: UncertaintySpec, *, method: str = "sobol",
                       samples: int | None = None, scenarios: Sequence[str] = (),
                       vmin: float | None = None, vmax: float | None = None, seed: int = 0,
                       confidence: float = 0.95, resamples: int = 200, chunk: int = 16384,
                       out: str | None = None, runner: Any = None,
                       local: bool = True, progress: Any = None) -> SensitivityResult:
    """Sobol' indices or Morris screening of a gear's critical speed, with local elasticities.

    Parameters
    ----------
    gear : Gear
    spec : UncertaintySpec
    method : {"sobol", "morris"}
    samples : int, optional
        Sobol': base samples N (power of 2, default 1024); Morris: trajectories
        (default 64).
    scenarios : sequence of str
        Scenarios applied together (default: the tolerances alone).
    vmin, vmax : float, optional
        Speed range [m/s].
    seed, confidence, resamples, chunk, out, runner
        As :func:`sobol`.
    local : bool
        Add the local elasticities and variance shares (:func:`local_elasticities`).
    progress : callable, optional
        ``progress(stage, done, total)`` in chunks (:data:`shimmylab._io.Progress`).

    Returns
    -------
    SensitivityResult
    """
    if method not in METHODS:
        raise InputError(f"method: must be one of {', '.join(METHODS)} (got {method!r})")
    case = spec.check_scenarios(scenarios)
    response = gear_response(gear, vmin=vmin, vmax=vmax)
    kw = dict(scenarios=case, base=gear.values(), seed=seed, confidence=confidence,
              resamples=resamples, chunk=chunk, out=out, runner=runner, progress=progress)
    if method == "sobol":
        res = sobol(spec, response, samples=1024 if samples is None else samples, **kw)
    else:
        res = morris(spec, response, samples=64 if samples is None else samples, **kw)
    ds = res.dataset
    if local:
        loc = local_elasticities(gear, spec, scenarios=case, vmin=response.vmin,
                                 vmax=response.vmax)
        names = [str(n) for n in ds.variable.values]
        ds["elasticity"] = ("variable", np.array([loc[n][0] for n in names]),
                            {"units": "1", "long_name": "(p/Vcr) dVcr/dp at the nominal gear"})
        ds["local_share"] = ("variable", np.array([loc[n][1] for n in names]),
                             {"units": "1", "long_name": "first-order variance share "
                              "(dVcr/dx sd)^2 / sum, at the nominal gear"})
    ds.attrs.update({**base_attrs(gear), "case": "+".join(case) or "tolerances",
                     "speed_range_m_s": [response.vmin, response.vmax]})
    return SensitivityResult(ds, res.method)
