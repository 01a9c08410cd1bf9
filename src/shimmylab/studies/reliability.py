"""Rare events: FORM and importance sampling of ``P(Vcr < V_required)``.

Certification asks for probabilities such as 1e-5 that plain Monte Carlo
cannot afford. Both routes work in the standard normal space ``z`` of the
uncertainty specification (:mod:`shimmylab.studies.uncertainty`): the
variables are ``x = F^-1(Phi(L z))`` (the Gaussian copula, exactly), and the
limit state is ``g(z) = Vcr(x) - V_required`` (failure ``g < 0``).

* **FORM** finds the design point ``z*``, the most likely failure point, by
  the improved Hasofer-Lind-Rackwitz-Fiessler iteration with a line search on
  the merit ``|z|^2/2 + c |g|``. The gradient of the critical speed is exact
  from eigenvalue sensitivities: at the crossing eigenvalue ``lambda``,
  ``dVcr/dp = -Re(dlambda/dp) / Re(dlambda/dV)``, with ``dlambda = u^H dA v /
  u^H v`` and ``dA/dp`` a central difference of ``A(V; p)`` at fixed V (the
  model's rules applied, so that the strut rule moves what follows ``Lg``).
  It is chained through the transformation: ``dg/dz = L^T (dx/dw) J^T dg/dp``.
  The reliability index is ``beta = sign(g(0)) |z*|`` and ``P_FORM =
  Phi(-beta)``; the squared direction cosines ``alpha_i^2`` rank the variables.
* **Importance sampling** draws ``z ~ N(z*, I)`` and weights each failure by
  ``phi(z)/phi(z - z*)``; its coefficient of variation says how far to trust
  it. It corrects FORM's linearisation (curvature, several failure modes).

Where plain Monte Carlo is affordable (P around 1e-2 to 1e-3) the three are
shown side by side (:func:`reliability`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats

from shimmylab.errors import InputError, check_number
from shimmylab.linear.eigen import crossing_eigenvalue, eigen_derivative, eigen_sensitivity
from shimmylab.linear.stability import critical_speeds_batch
from shimmylab.models import Gear, PolyMatrix
from shimmylab.models.registry import resolve_model
from shimmylab.results import Result
from shimmylab.studies.sweeps import run_chunks
from shimmylab.studies.uncertainty import (
    GearResponse,
    MonteCarloResult,
    UncertaintySpec,
    _UnitTasks,
    gear_response,
    monte_carlo,
    sample_unit,
)

__all__ = ["CriticalSpeedLimit", "LinearLimit", "FormResult", "form", "ImportanceResult",
           "importance_sampling", "SubsetResult", "subset_simulation", "ReliabilityResult",
           "reliability", "critical_speed_gradient"]


# --------------------------------------------------------------------------- limit states
def critical_speed_gradient(response: GearResponse,
                            changed: Mapping[str, float]) -> tuple[float, dict[str, float], bool]:
    """The first critical speed and its exact gradient in the changed parameters.

    Parameters
    ----------
    response : GearResponse
        The gear and speed range.
    changed : mapping of str -> float
        The parameters that differ from the gear (SI units).

    Returns
    -------
    (vcr, gradient, crossed)
        ``vcr`` [m/s] (``vmax`` if censored, ``vmin`` if unstable at vmin);
        ``gradient``: ``dVcr/dp`` [m/s per unit of p] for every changed
        parameter, by the implicit-function theorem at the crossing (NaN if
        there is none); ``crossed``: whether a destabilizing crossing exists
        in ``(vmin, vmax]``.
    """
    model = resolve_model(response.model)
    names = list(changed)
    point = {k: np.array([float(v)]) for k, v in changed.items()}
    # the point and each parameter +- h, the model's rules applied (validated together)
    steps = {k: 1e-6 * max(abs(float(v)), 1e-3) for k, v in changed.items()}
    rows = []
    for k in names:
        for sign in (1.0, -1.0):
            rows.append({**point, k: point[k] + sign * steps[k]})
    stacked = {k: np.concatenate([r[k] for r in [point, *rows]]) for k in names}
    try:
        full = model.Parameters.validate_batch(response.full(stacked), where="design point")
    except InputError:
        response(point, what="design point")  # names the parameter the model refuses
        raise
    size = 1 + 2 * len(names)
    flat = {k: np.broadcast_to(v, (size,)) if v.ndim else np.full(size, float(v))
            for k, v in full.items()}
    poly = model.linear_coefficients(flat, response.options)
    p0 = poly.take(np.array([0]))
    with np.errstate(all="ignore"):
        batch = critical_speeds_batch(p0, vmin=response.vmin, vmax=response.vmax)
    if not batch.stable_at_vmin[0]:
        return response.vmin, {k: math.nan for k in names}, False
    vcr = float(batch.critical_speed[0])
    if not math.isfinite(vcr):
        return response.vmax, {k: math.nan for k in names}, False
    first = int(np.argmax(batch.slope[0] > 0))
    hopf = bool(batch.hopf[0, first])
    v = np.array([vcr])
    lam = crossing_eigenvalue(np.linalg.eigvals(p0(v)), hopf)
    dlam_dv = eigen_derivative(p0, v, lam)[0]
    a_v = _at(poly, vcr)
    a0 = a_v[0]
    grad = {}
    for i, k in enumerate(names):
        da = (a_v[1 + 2 * i] - a_v[2 + 2 * i]) / (2 * steps[k])
        dlam = eigen_sensitivity(a0[None], lam, da[None])[0]
        grad[k] = float(-dlam.real / dlam_dv.real)
    return vcr, grad, True


def _at(poly: PolyMatrix, speed: float) -> np.ndarray:
    return poly(np.full(poly.batch, speed))


@dataclass(frozen=True)
class CriticalSpeedLimit:
    """``g = Vcr - V_required`` of a gear (failure: the gear shimmies below V_required).

    Attributes
    ----------
    response : GearResponse
    required_speed : float
        ``V_required`` [m/s], inside the response's speed range.
    """

    response: GearResponse
    required_speed: float

    def values(self, changed: Mapping[str, np.ndarray], *, first: int = 0) -> np.ndarray:
        """``g`` of a batch [m/s].

        Parameters
        ----------
        changed : mapping of str -> ndarray
            Parameter values (SI) that differ from the gear.
        first : int
            Index of the first row (named in refusals).
        """
        res = self.response(changed, first=first)
        return res["critical_speed"] - self.required_speed

    def gradient(self, changed: Mapping[str, float]) -> tuple[float, dict[str, float], bool]:
        """``g`` and ``dg/dp`` at one point, and whether g is smooth there (a crossing).

        Parameters
        ----------
        changed : mapping of str -> float
            Parameter values (SI) that differ from the gear.
        """
        vcr, grad, ok = critical_speed_gradient(self.response, changed)
        return vcr - self.required_speed, grad, ok


@dataclass(frozen=True)
class LinearLimit:
    """A linear limit state ``g = a0 + sum_p a_p p`` (the closed-form check of FORM).

    Attributes
    ----------
    a0 : float
        The constant.
    a : dict of str -> float
        The coefficient of each parameter.
    """

    a0: float
    a: dict[str, float]

    def values(self, changed: Mapping[str, np.ndarray], *, first: int = 0) -> np.ndarray:
        """``g`` of a batch.

        Parameters
        ----------
        changed : mapping of str -> ndarray
            The parameters' values.
        first : int
            Unused (the interface of :class:`CriticalSpeedLimit`).
        """
        n = len(next(iter(changed.values())))
        return self.a0 + sum((c * np.asarray(changed[k]) for k, c in self.a.items()),
                             np.zeros(n))

    def gradient(self, changed: Mapping[str, float]) -> tuple[float, dict[str, float], bool]:
        """``g`` and its gradient (exact).

        Parameters
        ----------
        changed : mapping of str -> float
            The parameters' values.
        """
        g = self.a0 + sum(c * float(changed[k]) for k, c in self.a.items())
        return g, {k: float(self.a.get(k, 0.0)) for k in changed}, True

    def __call__(self, params: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.values(params)


# --------------------------------------------------------------------------- FORM
@dataclass(frozen=True)
class FormResult(Result):
    """The FORM answer: design point, reliability index, probability.

    Attributes
    ----------
    beta : float
        Reliability index [-] (negative if the median gear already fails).
    probability : float
        ``Phi(-beta)``.
    converged : bool
        The iteration met both tolerances.
    iterations : int
    evaluations : int
        Limit-state evaluations (each a critical speed), gradients included.
    design_point_z : dict of str -> float
        Standard normal coordinates of the design point, per variable.
    design_point : dict of str -> float
        Variable values there (SI units).
    design_parameters : dict of str -> float
        Parameter values there (scenarios applied; SI units).
    alpha2 : dict of str -> float
        Squared direction cosines (importance of each variable; sum 1).
    gradient_check : float
        Largest difference between the exact gradient at the design point and
        a central difference of g in z, relative to the gradient's norm.
    g_median : float
        The limit state at the median point ``z = 0`` [m/s].
    note : str
        Why the iteration stopped, if not converged.
    """

    beta: float
    probability: float
    converged: bool
    iterations: int
    evaluations: int
    design_point_z: dict[str, float]
    design_point: dict[str, float]
    design_parameters: dict[str, float]
    alpha2: dict[str, float]
    gradient_check: float
    g_median: float
    note: str = ""


class _Space:
    """The limit state as a function of the standard normal coordinates z."""

    def __init__(self, limit: Any, spec: UncertaintySpec, scenarios: Sequence[str],
                 base: Mapping[str, float] | None):
        self.limit, self.spec, self.scenarios, self.base = limit, spec, tuple(scenarios), base
        self.L = spec.cholesky
        self.evaluations = 0

    def params(self, x: np.ndarray) -> dict[str, np.ndarray]:
        return self.spec.parameters(x, self.scenarios, self.base)

    def g(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(z)
        self.evaluations += z.shape[0]
        return self.limit.values(self.params(self.spec.from_normal(z)))

    def g_grad(self, z: np.ndarray) -> tuple[float, np.ndarray, bool]:
        d = self.spec.dimension
        x = self.spec.from_normal(z[None])[0]
        p = {k: float(v[0]) for k, v in self.params(x[None]).items()}
        self.evaluations += 1
        g, dg_dp, ok = self.limit.gradient(p)
        if not ok:
            return g, np.full(d, np.nan), False
        names = list(p)
        # dP/dx: each parameter is affine in each variable (values, factors, offsets)
        h = 1e-6 * np.maximum(np.abs(x), 1e-6)
        xs = np.vstack([x + np.diag(h), x - np.diag(h)])
        pp = self.params(xs)
        jac = np.array([[(pp[k][j] - pp[k][d + j]) / (2 * h[j]) for j in range(d)]
                        for k in names])  # (P, d)
        dg_dx = jac.T @ np.array([dg_dp[k] for k in names])
        w = self.L @ z
        dx_dw = np.array([v.distribution.dx_dw(w[j], x[j])
                          for j, v in enumerate(self.spec.variables)])
        return g, self.L.T @ (dx_dw * dg_dx), True


def form(limit: Any, spec: UncertaintySpec, *, scenarios: Sequence[str] = (),
         base: Mapping[str, float] | None = None, tol: float = 1e-6,
         max_iterations: int = 60) -> FormResult:
    """First-order reliability: the design point of ``g < 0`` and the reliability index.

    Parameters
    ----------
    limit : CriticalSpeedLimit or LinearLimit
        The limit state (``values`` of a batch, ``gradient`` at a point).
    spec : UncertaintySpec
        The uncertain variables.
    scenarios : sequence of str
        Scenarios applied (their random changes are variables too).
    base : mapping, optional
        The gear's values (for scenarios changing parameters without a tolerance).
    tol : float
        Tolerance on ``|g|/|g(0)|`` and on the relative change of ``|z|`` (beta)
        between iterations.
    max_iterations : int

    Returns
    -------
    FormResult

    Raises
    ------
    InputError
        The limit state has no gradient at the median point (the median gear
        has no crossing up to vmax: raise vmax).
    """
    space = _Space(limit, spec, scenarios, base)
    d = spec.dimension
    z = np.zeros(d)
    g, grad, ok = space.g_grad(z)
    if not ok:
        raise InputError("form: the median gear has no destabilizing crossing up to vmax (or "
                         "is unstable at vmin), so the critical speed has no gradient there; "
                         "raise vmax")
    g0 = g
    scale = max(abs(g0), 1e-12)
    z, g, grad, it, converged, note = _hlrf(space, z, g, grad, scale, tol, max_iterations)
    if not converged:  # a curved limit state: HL-RF creeps; SLSQP (exact gradients) finishes
        z, g, grad, extra, converged, note = _slsqp(space, z, g, grad, scale, tol,
                                                    max_iterations)
        it += extra
    beta = float(math.copysign(np.linalg.norm(z), g0))
    # the gradient at the design point against a central difference in z
    hz = 1e-4
    fd = np.array([(space.g(z + hz * e)[0] - space.g(z - hz * e)[0]) / (2 * hz)
                   for e in np.eye(d)])
    check = float(np.max(np.abs(fd - grad)) / max(np.linalg.norm(grad), 1e-300))
    unit = -grad / np.linalg.norm(grad)
    x = spec.from_normal(z[None])[0]
    p = {k: float(v[0]) for k, v in space.params(x[None]).items()}
    act = spec.active(scenarios)  # the variables in play (not other scenarios' changes)
    names = [spec.names[j] for j in act]
    return FormResult(beta=beta, probability=float(stats.norm.cdf(-beta)), converged=converged,
                      iterations=it, evaluations=space.evaluations,
                      design_point_z=dict(zip(names, map(float, z[act]), strict=True)),
                      design_point=dict(zip(names, map(float, x[act]), strict=True)),
                      design_parameters=p,
                      alpha2=dict(zip(names, map(float, unit[act] ** 2), strict=True)),
                      gradient_check=check, g_median=float(g0), note=note)


def _hlrf(space: _Space, z: np.ndarray, g: float, grad: np.ndarray, scale: float, tol: float,
          max_iterations: int):
    """Improved HL-RF (line search on the merit ``|z|^2/2 + c|g|``) from ``z``."""
    note, it = "", 0
    for it in range(1, max_iterations + 1):
        norm2 = float(grad @ grad)
        if not norm2 > 0:
            return z, g, grad, it, False, "the gradient vanished"
        direction = ((grad @ z - g) / norm2) * grad - z
        c = 2.0 * max(float(np.linalg.norm(z)) / math.sqrt(norm2), 1.0) + 1.0
        merit = 0.5 * float(z @ z) + c * abs(g)
        t, accepted = 1.0, False
        for _ in range(30):
            trial = z + t * direction
            g_t, grad_t, ok_t = space.g_grad(trial)
            if ok_t and (0.5 * float(trial @ trial) + c * abs(g_t)
                         <= merit - 1e-4 * t * float(direction @ direction) or t < 1e-6):
                accepted = True
                break
            t *= 0.5
        if not accepted:
            return z, g, grad, it, False, "the line search found no better point"
        change = abs(np.linalg.norm(trial) - np.linalg.norm(z))
        z, g, grad = trial, g_t, grad_t
        # on the surface, and beta (the distance) no longer changes: the design point may
        # still slide along a flat surface, which moves neither beta nor P
        if abs(g) <= tol * scale and change <= tol * max(float(np.linalg.norm(z)), 1.0):
            return z, g, grad, it, True, ""
        if it >= 12:  # linear convergence: hand over to SLSQP
            note = "HL-RF converges slowly"
            break
    return z, g, grad, it, False, note or f"no convergence in {max_iterations} iterations"


def _slsqp(space: _Space, z: np.ndarray, g: float, grad: np.ndarray, scale: float, tol: float,
           max_iterations: int):
    """min |z|^2/2 subject to g(z) = 0 by SLSQP, with the exact gradient of g."""
    from scipy.optimize import minimize

    cache: dict[bytes, tuple[float, np.ndarray, bool]] = {z.tobytes(): (g, grad, True)}

    def at(v: np.ndarray) -> tuple[float, np.ndarray, bool]:
        key = np.asarray(v, dtype=float).tobytes()
        if key not in cache:
            cache[key] = space.g_grad(np.asarray(v, dtype=float))
        return cache[key]

    def fun(v):
        return at(v)[0] / scale

    def jac(v):
        gg, dd, ok = at(v)
        return dd / scale if ok else np.zeros_like(v)

    res = minimize(lambda v: 0.5 * float(v @ v), z, jac=lambda v: v, method="SLSQP",
                   constraints=[{"type": "eq", "fun": fun, "jac": jac}],
                   options={"maxiter": max_iterations, "ftol": 1e-2 * tol})
    zf = np.asarray(res.x, dtype=float)
    gf, gradf, ok = at(zf)
    good = ok and abs(gf) <= 10 * tol * scale
    note = "" if good else f"SLSQP: {res.message}"
    return zf, gf, gradf, int(res.nit), bool(good), note


# --------------------------------------------------------------------------- importance sampling
@dataclass(frozen=True)
class ImportanceResult(Result):
    """Importance sampling around the design point.

    Attributes
    ----------
    probability : float
        The estimate of ``P(g < 0)``.
    cov : float
        Its coefficient of variation [-] (standard error / estimate).
    probability_low, probability_high : float
        Normal-approximation interval at :attr:`confidence`.
    confidence : float
    samples : int
    failures : int
        Samples that fail (each with its weight).
    censored : int
        Samples with no crossing up to vmax (counted as safe, exactly).
    """

    probability: float
    cov: float
    probability_low: float
    probability_high: float
    confidence: float
    samples: int
    failures: int
    censored: int


def importance_task(task: dict) -> dict[str, np.ndarray]:
    """One chunk of importance sampling (a dask task): weights and failures."""
    spec: UncertaintySpec = task["spec"]
    centre = np.asarray(task["centre"])
    u = sample_unit("random", spec.dimension, task["lo"], task["hi"], task["seed"])
    z = centre + stats.norm.ppf(np.clip(u, 2.0 ** -54, 1 - 2.0 ** -54))
    x = spec.from_normal(z)
    params = spec.parameters(x, task["scenarios"], task["base"])
    limit = task["limit"]
    if isinstance(limit, CriticalSpeedLimit):
        res = limit.response(params, first=task["lo"], what="importance sample")
        g = res["critical_speed"] - limit.required_speed
        censored = res["censored"]
    else:
        g = limit.values(params)
        censored = np.zeros(g.shape, bool)
    logw = -(z @ centre) + 0.5 * float(centre @ centre)
    return {"fail": g < 0, "logw": logw, "censored": censored}


def importance_sampling(limit: Any, spec: UncertaintySpec, centre: Mapping[str, float] | Any, *,
                        samples: int = 4096, scenarios: Sequence[str] = (),
                        base: Mapping[str, float] | None = None, seed: int = 0,
                        confidence: float = 0.95, chunk: int = 16384, out: str | None = None,
                        runner: Any = None, progress: Any = None) -> ImportanceResult:
    """``P(g < 0)`` by sampling ``z ~ N(centre, I)`` and weighting by ``phi(z)/phi(z - centre)``.

    Parameters
    ----------
    limit : CriticalSpeedLimit or LinearLimit
    spec : UncertaintySpec
    centre : mapping of variable -> z, or array
        The sampling centre in standard normal space (FORM's design point).
    samples : int
    scenarios, base
        As :func:`form`.
    seed : int
    confidence : float
    chunk : int
        Samples per task.
    out : str, optional
        Keep completed chunks in ``<out>.partial/`` (resume).
    runner : optional
        From :func:`shimmylab.studies.sweeps.executor`.
    progress : callable, optional
        ``progress(stage, done, total)`` in chunks (:data:`shimmylab._io.Progress`).

    Returns
    -------
    ImportanceResult
    """
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 2:
        raise InputError(f"samples: must be an integer >= 2 (got {samples!r})")
    c = np.array([centre.get(n, 0.0) for n in spec.names]) if isinstance(centre, Mapping) \
        else np.asarray(centre, dtype=float)
    tasks = _UnitTasks(samples, chunk, spec=spec, limit=limit, centre=c, seed=int(seed),
                       scenarios=tuple(scenarios), base=dict(base or {}))
    job = {"kind": "importance", "spec": repr(spec), "limit": repr(limit), "centre": c.tolist(),
           "samples": samples, "seed": int(seed), "scenarios": list(scenarios), "chunk": chunk}
    parts = run_chunks(importance_task, tasks, out=out, spec=job, runner=runner,
                       label="importance sampling", progress=progress)
    fail = np.concatenate([p["fail"] for p in parts])
    w = np.where(fail, np.exp(np.concatenate([p["logw"] for p in parts])), 0.0)
    n = w.size
    p_hat = float(w.mean())
    se = float(w.std(ddof=1) / math.sqrt(n))
    zq = float(stats.norm.ppf(0.5 + confidence / 2))
    return ImportanceResult(probability=p_hat, cov=se / p_hat if p_hat > 0 else math.inf,
                            probability_low=max(p_hat - zq * se, 0.0),
                            probability_high=p_hat + zq * se, confidence=confidence,
                            samples=n, failures=int(fail.sum()),
                            censored=int(np.concatenate([p["censored"] for p in parts]).sum()))


# --------------------------------------------------------------------------- subset simulation
@dataclass(frozen=True)
class SubsetResult(Result):
    """Subset simulation of ``P(g < 0)``: a product of conditional probabilities.

    Attributes
    ----------
    probability : float
        The estimate.
    cov : float
        Its coefficient of variation [-] (Au and Beck's estimate, with the
        correlation of the Markov chains; levels taken as independent).
    levels : int
        Intermediate levels (thresholds) passed.
    thresholds : list of float
        The intermediate thresholds of g (response units).
    samples_per_level : int
    evaluations : int
        Limit-state evaluations in all.
    reached : bool
        The thresholds reached g = 0; if not (``max_levels`` passed first), the
        probability is the product of the levels passed: an upper bound.
    """

    probability: float
    cov: float
    levels: int
    thresholds: list[float]
    samples_per_level: int
    evaluations: int
    reached: bool = True


def subset_simulation(limit: Any, spec: UncertaintySpec, *, samples: int = 2000,
                      p0: float = 0.1, scenarios: Sequence[str] = (),
                      base: Mapping[str, float] | None = None, seed: int = 0,
                      correlation: float = 0.8, max_levels: int = 30) -> SubsetResult:
    """``P(g < 0)`` by subset simulation, without a design point.

    Level by level, the ``p0`` fraction of samples with the lowest ``g`` seeds
    Markov chains (conditional sampling in standard normal space, ``z' = rho z
    + sqrt(1 - rho^2) n``, kept where ``g`` stays below the level's threshold),
    until the threshold reaches 0; ``P = p0^m P(g < 0 | last level)``. It needs
    no design point, so it checks FORM and importance sampling independently
    (several failure regions, a curved surface).

    Parameters
    ----------
    limit : CriticalSpeedLimit or LinearLimit
    spec : UncertaintySpec
    samples : int
        Samples per level.
    p0 : float
        Conditional probability of each level, in (0, 0.5].
    scenarios, base
        As :func:`form`.
    seed : int
    correlation : float
        ``rho`` of the conditional sampling, in (0, 1).
    max_levels : int
        Stop (with the estimate so far as an upper bound) after this many levels.

    Returns
    -------
    SubsetResult
    """
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 10:
        raise InputError(f"samples: must be an integer >= 10 (got {samples!r})")
    if not 0 < p0 <= 0.5 or not 0 < correlation < 1:
        raise InputError(f"p0, correlation: must lie in (0, 0.5] and (0, 1) (got {p0}, "
                         f"{correlation})")
    space = _Space(limit, spec, scenarios, base)
    rng = np.random.default_rng(np.random.SeedSequence(seed))
    d = spec.dimension
    n = int(samples)
    nc = max(int(round(p0 * n)), 1)
    steps = -(-n // nc)
    z = rng.standard_normal((n, d))
    g = space.g(z)
    prob, cov2, thresholds = 1.0, (1 - p0) / (p0 * n), []
    reached = False
    for _level in range(max_levels):
        order = np.argsort(g, kind="stable")
        threshold = float(g[order[nc - 1]])
        if threshold <= 0:
            reached = True
            break
        thresholds.append(threshold)
        prob *= p0
        cur_z, cur_g = z[order[:nc]], g[order[:nc]]
        zs, gs = [cur_z], [cur_g]
        for _ in range(steps - 1):
            cand = correlation * cur_z + math.sqrt(1 - correlation ** 2) * \
                rng.standard_normal(cur_z.shape)
            gc = space.g(cand)
            ok = gc <= threshold
            cur_z = np.where(ok[:, None], cand, cur_z)
            cur_g = np.where(ok, gc, cur_g)
            zs.append(cur_z)
            gs.append(cur_g)
        chains = np.stack(gs)  # (steps, chains)
        z = np.concatenate(zs)[:n]
        g = np.concatenate(gs)[:n]
        # the next level's conditional probability and the chains' correlation (Au & Beck)
        nxt = float(np.sort(g)[nc - 1])
        b = max(nxt, 0.0)
        ind = (chains <= b).astype(float)
        p_i = float(ind.mean())
        r0 = p_i * (1 - p_i)
        gamma = 0.0
        if r0 > 0:
            for k in range(1, steps):
                rk = float(np.mean(ind[:-k] * ind[k:])) - p_i ** 2
                gamma += 2 * (1 - k / steps) * rk / r0
        p_next = p0 if nxt > 0 else max(float(np.mean(g <= 0)), 1.0 / n)
        cov2 += (1 - p_next) / (p_next * n) * (1 + max(gamma, 0.0))
    if not reached and float(np.sort(g)[nc - 1]) <= 0:
        reached = True
    pf = prob * float(np.mean(g <= 0)) if reached else prob
    return SubsetResult(probability=pf, cov=math.sqrt(cov2) if reached and pf > 0 else math.inf,
                        levels=len(thresholds), thresholds=thresholds,
                        samples_per_level=n, evaluations=space.evaluations, reached=reached)


# --------------------------------------------------------------------------- side by side
@dataclass(frozen=True)
class ReliabilityResult(Result):
    """``P(Vcr < V_required)`` by FORM, importance sampling and (if affordable) Monte Carlo.

    Attributes
    ----------
    required_speed_m_s : float
    case : str
        The scenarios applied (``"tolerances"`` if none).
    form : FormResult
    importance : ImportanceResult
    monte_carlo : CaseSummary or None
        Plain Monte Carlo of the same case (None if not asked for).
    subset : SubsetResult or None
        Subset simulation of the same case (None if not asked for).
    """

    required_speed_m_s: float
    case: str
    form: FormResult
    importance: ImportanceResult
    monte_carlo: Any = None
    subset: SubsetResult | None = None

    def rows(self) -> list[dict[str, Any]]:
        """The estimates side by side: method, P, interval, beta, evaluations."""
        f, i = self.form, self.importance
        out = [{"method": "FORM", "probability": f.probability, "low": math.nan,
                "high": math.nan, "beta": f.beta, "cov": math.nan,
                "evaluations": f.evaluations},
               {"method": "importance sampling", "probability": i.probability,
                "low": i.probability_low, "high": i.probability_high,
                "beta": _beta(i.probability), "cov": i.cov, "evaluations": i.samples}]
        if self.subset is not None:
            u = self.subset
            zq = 1.959963984540054
            label = "subset simulation" if u.reached else \
                f"subset simulation (upper bound: {u.levels} levels did not reach g = 0)"
            out.append({"method": label, "probability": u.probability,
                        "low": max(u.probability * (1 - zq * u.cov), 0.0),
                        "high": u.probability * (1 + zq * u.cov), "beta": _beta(u.probability),
                        "cov": u.cov, "evaluations": u.evaluations})
        if self.monte_carlo is not None:
            m = self.monte_carlo
            cov = math.sqrt((1 - m.probability) / (m.probability * m.samples)) \
                if m.probability > 0 else math.inf
            out.append({"method": "Monte Carlo", "probability": m.probability,
                        "low": m.probability_low, "high": m.probability_high,
                        "beta": _beta(m.probability), "cov": cov, "evaluations": m.samples})
        return out

    def to_markdown(self) -> str:
        """The side-by-side table and the design point."""
        def f(x: float, spec: str = ".3g") -> str:
            return "-" if not math.isfinite(x) else format(x, spec)

        lines = [f"| method | P(Vcr < {self.required_speed_m_s:g} m/s) | interval | beta | "
                 "CoV | evaluations |", "|---|---|---|---|---|---|"]
        for r in self.rows():
            interval = "-" if not math.isfinite(r["low"]) else f"{f(r['low'])} to {f(r['high'])}"
            lines.append(f"| {r['method']} | {f(r['probability'])} | {interval} | "
                         f"{f(r['beta'], '.3f')} | {f(r['cov'], '.2f')} | {r['evaluations']} |")
        fr = self.form
        lines += ["", f"FORM {'converged' if fr.converged else 'did not converge'} in "
                      f"{fr.iterations} iterations"
                      + (f" ({fr.note})" if fr.note else "")
                      + f"; exact gradient against central differences at the design point: "
                        f"{fr.gradient_check:.1e} (relative).", "",
                  "| variable | design point | z | alpha^2 |", "|---|---|---|---|"]
        for name in sorted(fr.alpha2, key=lambda k: -fr.alpha2[k]):
            lines.append(f"| {name} | {fr.design_point[name]:.6g} | "
                         f"{fr.design_point_z[name]:+.3f} | {fr.alpha2[name]:.3f} |")
        return "\n".join(lines) + "\n"


def _beta(p: float) -> float:
    return float(-stats.norm.ppf(p)) if 0 < p < 1 else math.nan


def reliability(gear: Gear, spec: UncertaintySpec, *, required_speed: float | None = None,
                scenarios: Sequence[str] = (), samples: int = 4096,
                mc_samples: int | None = None, subset_samples: int | None = None,
                sampler: str = "random", seed: int = 0,
                vmin: float | None = None, vmax: float | None = None,
                confidence: float = 0.95, chunk: int = 16384, out: str | None = None,
                runner: Any = None, progress: Any = None) -> ReliabilityResult:
    """``P(Vcr < V_required)`` by FORM and importance sampling, and by Monte Carlo if asked.

    Parameters
    ----------
    gear : Gear
    spec : UncertaintySpec
    required_speed : float, optional
        ``V_required`` [m/s] (default: the spec's).
    scenarios : sequence of str
        Scenarios applied together (default: the tolerances alone).
    samples : int
        Importance samples.
    mc_samples : int, optional
        Also plain Monte Carlo with this many samples (``sampler``).
    subset_samples : int, optional
        Also subset simulation with this many samples per level.
    sampler : {"random", "sobol"}
        Sampler of the Monte Carlo.
    seed : int
    vmin, vmax : float, optional
        Speed range [m/s].
    confidence : float
    chunk : int
    out : str, optional
        Prefix of the chunk stores (resume).
    runner : optional
    progress : callable, optional
        ``progress(stage, done, total)`` in chunks (:data:`shimmylab._io.Progress`).

    Returns
    -------
    ReliabilityResult
    """
    response = gear_response(gear, vmin=vmin, vmax=vmax)
    req = spec.required_speed if required_speed is None else check_number("required_speed",
                                                                         required_speed)
    if not math.isfinite(req):
        raise InputError("required_speed: give the required speed [m/s] (or required_speed "
                         "in the spec)")
    if not response.vmin < req <= response.vmax:
        raise InputError(f"required_speed: {req:g} m/s must lie in (vmin, vmax] = "
                         f"({response.vmin:g}, {response.vmax:g}] m/s")
    case = spec.check_scenarios(scenarios)
    limit = CriticalSpeedLimit(response, req)
    base = gear.values()
    fr = form(limit, spec, scenarios=case, base=base)
    imp = importance_sampling(limit, spec, fr.design_point_z, samples=samples, scenarios=case,
                              base=base, seed=seed, confidence=confidence, chunk=chunk,
                              out=None if out is None else f"{out}-importance", runner=runner,
                              progress=progress)
    sub = None
    if subset_samples:
        sub = subset_simulation(limit, spec, samples=subset_samples, scenarios=case, base=base,
                                seed=seed)
    mc = None
    if mc_samples:
        res: MonteCarloResult = monte_carlo(
            gear, spec, samples=mc_samples, required_speed=req, scenarios=["+".join(case)]
            if case else [], sampler=sampler, seed=seed, vmin=vmin, vmax=vmax,
            confidence=confidence, chunk=chunk, runner=runner,
            out=None if out is None else f"{out}-montecarlo", progress=progress)
        mc = res.case("+".join(case) or "tolerances")
    return ReliabilityResult(required_speed_m_s=req, case="+".join(case) or "tolerances",
                             form=fr, importance=imp, monte_carlo=mc, subset=sub)

