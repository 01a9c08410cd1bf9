"""Limit cycles by orthogonal collocation, continued from a Hopf point.

The periodic orbit ``x(t)`` of period ``T`` is written on the unit interval,
``x'(tau) = T f(x(tau), s)``, and approximated, as in AUTO-07p, by a
continuous piecewise polynomial of degree ``ncol`` on a mesh of ``ntst``
intervals of [0, 1]; in each interval the polynomial is held by its values at
``ncol + 1`` equally spaced points and satisfies the differential equation at
the ``ncol`` Gauss-Legendre points of the interval (orthogonal collocation,
order ``2 ncol`` at the mesh points). Unknowns ``(x, T, s)``, ``s`` the speed
or a parameter at a fixed speed; equations: collocation, periodicity (the last
point is the first), the integral phase condition ``int <x, x_ref'> = 0``
against the previous orbit, and the pseudo-arclength condition. Newton's
method on the sparse bordered system (``scipy.sparse``, factorised by
``scipy.sparse.linalg.splu``); f and its Jacobian are evaluated at all
collocation points at once (the model's compiled functions on arrays).

* The mesh is adapted every few steps (AUTO's ``IAD``) to equidistribute
  ``|x^(ncol+1)|^(1/(ncol+1))``, estimated from the jumps of the ``ncol``-th
  derivative between intervals, as AUTO does.
* Floquet multipliers: the collocation Jacobian in the states is the
  collocation discretisation of the variational equation ``Phi' = T f_x
  Phi``; condensing each interval's interior points (a batched dense solve per
  interval, AUTO's condensation of parameters) gives the interval's transfer
  matrix, and their product is the monodromy matrix of the discretised
  variational equation. The trivial multiplier is the one whose eigenvector is
  ``f(x(0))``.
* Bifurcations of cycles (:func:`detect_bifurcations`): folds where the
  tangent's s-component changes sign, period doubling where a real multiplier
  crosses -1, a torus (Neimark-Sacker) where a complex pair crosses the unit
  circle, a branch point where a real multiplier crosses +1 without a fold.
  Multipliers are tracked from orbit to orbit by continuity (an assignment
  of least total distance), never by their order in magnitude, so a real
  multiplier and a complex pair that pass each other in magnitude (thota-5dof
  near 11.7 and 41.1 m/s) are no bifurcation; a torus needs ``|mu|`` of the
  tracked pair to cross 1. Each one found is located by a secant iteration
  along the branch.

The amplitude is shimmylab's: the largest ``|x_k - x_eq_k|`` of the shimmy
state over the orbit, the exact maximum of the piecewise polynomial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps
from numpy.polynomial import polynomial as P
from scipy.sparse.linalg import splu

from shimmylab.errors import InputError
from shimmylab.linear.hopf import lyapunov_coefficient
from shimmylab.models.field import PARAMETER_STEP, GearField
from shimmylab.models.sources import Gear
from shimmylab.nonlinear.simulation import primary_state
from shimmylab.results import Result

__all__ = ["CollocationOrbit", "CollocationBranch", "CycleBifurcation", "BIFURCATION_KINDS",
           "continue_collocation", "detect_bifurcations", "orbit_at", "check_amplitudes",
           "NTST", "NCOL", "AMPLITUDE_SCALE", "AMPLITUDE_MIN", "AMPLITUDE_OVERSHOOT"]

#: default number of mesh intervals and of collocation points per interval (AUTO's defaults)
NTST, NCOL = 50, 4
#: largest turn of the branch tangent between two orbits before the step is shortened [rad]
TURN = 0.15
#: kinds of bifurcations of cycles (CycleBifurcation.kind)
BIFURCATION_KINDS = ("fold", "period doubling", "torus", "branch point")
#: why a collocation branch ends (the same words as orbits.BRANCH_ENDS)
ENDS = ("amplitude cap", "range end", "reached the equilibrium", "step limit",
        "step size underflow", "no orbit found near the Hopf point")
#: the step control's scale of the shimmy amplitude (unit of the shimmy state, rad for every
#: built-in model): the state part of the arclength norm (a unit step), the states' scales of
#: Newton's convergence test and of the mesh adaptation. Fixed: the amplitude limit
#: (``amplitude_max``) is a stopping rule only and changes no step
AMPLITUDE_SCALE = 0.3
#: default amplitude of the first orbit of a branch (unit of the shimmy state): small, so that
#: the Hopf eigenvector is a good first guess even for smoothed friction laws
AMPLITUDE_MIN = 1e-4 * AMPLITUDE_SCALE
#: an amplitude limit may exceed the first orbit's amplitude by at least this factor
_FIRST_ORBITS = 2.0
#: a continuation step (collocation and shooting) is cut only where its predicted amplitude
#: would pass the amplitude limit ``amplitude_max`` by more than this factor: the last orbit
#: of a branch stopped by the limit lies at most about 10 % above it
AMPLITUDE_OVERSHOOT = 1.1


def check_amplitudes(gear: Gear, amplitude_max: float,
                     amplitude_min: float | None = None) -> float:
    """Check the amplitude limit (and the first orbit's amplitude); return the latter.

    Parameters
    ----------
    gear : Gear
        The gear (its shimmy state's unit decides the upper bound).
    amplitude_max : float
        The amplitude at which a branch stops, in the unit of the shimmy state;
        at most pi where that is an angle (rad): beyond half a turn an
        amplitude means nothing for a torsion angle.
    amplitude_min : float, optional
        Amplitude of a branch's first orbit (default :data:`AMPLITUDE_MIN`).

    Returns
    -------
    float
        The first orbit's amplitude.

    Raises
    ------
    InputError
        Naming ``amplitude_max`` (or ``amplitude_min``).
    """
    k = primary_state(gear)
    state, unit = gear.model.state_names[k], gear.model.state_units[k]
    if not (math.isfinite(amplitude_max) and amplitude_max > 0):
        raise InputError(f"amplitude_max: must be a positive amplitude of {state} [{unit}] "
                         f"(got {amplitude_max})")
    if unit == "rad" and amplitude_max > math.pi:
        raise InputError(f"amplitude_max: {amplitude_max:g} rad is more than pi, half a turn "
                         f"of the angle {state} (the shimmy amplitude); give at most pi")
    if amplitude_min is None:
        amplitude_min = AMPLITUDE_MIN
    elif not (math.isfinite(amplitude_min) and 0 < amplitude_min):
        raise InputError(f"amplitude_min: must be a positive amplitude of {state} [{unit}] "
                         f"(got {amplitude_min})")
    if amplitude_max < _FIRST_ORBITS * amplitude_min:
        raise InputError(f"amplitude_max: {amplitude_max:g} {unit} is below {_FIRST_ORBITS:g} "
                         f"times the first orbit's amplitude ({amplitude_min:g} {unit})")
    return float(amplitude_min)


# ------------------------------------------------------------------ the discretisation
class _Basis:
    """Lagrange basis on ncol + 1 equally spaced points of [0, 1], Gauss points, weights."""

    def __init__(self, ncol: int):
        m = ncol
        self.m = m
        self.z = np.linspace(0.0, 1.0, m + 1)
        g, w = np.polynomial.legendre.leggauss(m)
        self.c, self.w = (g + 1) / 2, w / 2
        # monomial coefficients of the Lagrange polynomials: coef[p, i] of z^p in l_i
        self.coef = np.linalg.inv(np.vander(self.z, m + 1, increasing=True))
        powers = np.arange(m + 1)
        vc = self.c[:, None] ** powers                       # (m, m+1)
        dvc = np.zeros_like(vc)
        dvc[:, 1:] = powers[1:] * self.c[:, None] ** (powers[1:] - 1)
        self.L = vc @ self.coef                               # l_i(c_r), (m, m+1)
        self.D = dvc @ self.coef                              # l_i'(c_r)

    def values(self, z: np.ndarray) -> np.ndarray:
        """l_i(z) for local times z, shape (len(z), m + 1)."""
        return (np.asarray(z)[:, None] ** np.arange(self.m + 1)) @ self.coef


class _Field:
    """f, f_x and f_s of one gear at many states at once (the compiled functions on arrays)."""

    def __init__(self, gear: Gear, param: str, speed: float | None):
        self.gf = GearField(gear, param=param, speed=speed)
        self.gear, self.n, self.param, self.speed = gear, self.gf.n, param, speed
        self.d = self.gf.d
        self._cache: dict[float, list] = {}

    @staticmethod
    def _stack(rows, m: int) -> np.ndarray:
        out = np.empty((len(rows), m))
        for i, r in enumerate(rows):
            out[i] = r
        return out

    def _at(self, s: float):
        """(speed, [(quantity values, E^-1) at s, s + h, s - h]) for the continuation value s.

        The quantities of a parameter continuation are computed for the three
        values at once (the central difference of f_s) and kept for the last few s.
        """
        if self.param == "V":
            return s, [(self.gf.values, self.gf.inv)]
        hit = self._cache.get(s)
        if hit is None:
            h = PARAMETER_STEP * max(abs(s), 1.0)
            model, gear = self.gear.model, self.gear
            three = np.array([s, s + h, s - h])
            values, _ = model.quantity_values({**gear.values(), self.param: three}, gear.options)
            mass = self.d.mass([np.asarray(v, float) for v in values], (3,))
            inv = np.linalg.inv(mass.reshape(3, self.n, self.n))
            hit = [([float(v[k]) for v in values], inv[k]) for k in range(3)]
            if len(self._cache) > 8:
                self._cache.clear()
            self._cache[s] = hit
        assert self.speed is not None
        return self.speed, hit

    def evaluate(self, x: np.ndarray, s: float, jac: bool = True):
        """f (M, n), f_x (M, n, n) and f_s (M, n) at the states ``x`` (M, n)."""
        m, n, d = len(x), self.n, self.d
        v, sets = self._at(s)
        values, inv = sets[0]
        f = (inv @ self._stack(d.force(*x.T, v, *values), m)).T
        if not jac:
            return f
        j = self._stack(d.jac(*x.T, v, *values), m).T.reshape(m, n, n)
        j = np.einsum("ab,mbc->mac", inv, j)
        if self.param == "V":
            fs = (inv @ self._stack(d.dv(*x.T, v, *values), m)).T
        else:
            h = PARAMETER_STEP * max(abs(s), 1.0)
            fp, fm = ((w @ self._stack(d.force(*x.T, v, *q), m)) for q, w in sets[1:])
            fs = ((fp - fm) / (2 * h)).T
        return f, j, fs


class _Mesh:
    """Index arrays and the sparsity pattern of the bordered collocation system on one mesh."""

    def __init__(self, mesh: np.ndarray, basis: _Basis, n: int):
        self.mesh = np.asarray(mesh, float)
        self.h = np.diff(self.mesh)
        self.N, self.m, self.n = len(self.h), basis.m, n
        N, m = self.N, self.m
        self.npts = N * m                                  # distinct points (the last is the first)
        self.nu = self.npts * n
        self.idx = (np.arange(N)[:, None] * m + np.arange(m + 1)) % self.npts   # (N, m+1)
        # pattern: collocation blocks, the T and s columns, the phase and arclength rows
        a = np.arange(n)
        rows = ((np.arange(N)[:, None, None, None, None] * m
                 + np.arange(m)[None, :, None, None, None]) * n
                + a[None, None, :, None, None])
        cols = self.idx[:, None, None, :, None] * n + a[None, None, None, None, :]
        rows, cols = np.broadcast_arrays(rows, cols)
        crow = np.arange(self.nu)
        r_all = np.concatenate([rows.ravel(), crow, crow, np.full(self.nu, self.nu),
                                np.full(self.nu + 2, self.nu + 1)])
        c_all = np.concatenate([cols.ravel(), np.full(self.nu, self.nu),
                                np.full(self.nu, self.nu + 1), np.arange(self.nu),
                                np.arange(self.nu + 2)])
        size = self.nu + 2
        order = sps.coo_matrix((np.arange(len(r_all), dtype=float) + 1, (r_all, c_all)),
                               shape=(size, size)).tocsc()
        self.csc = order
        self.perm = order.data.astype(np.int64) - 1
        # the constant parts of the collocation blocks
        self.dblock = basis.D[None, :, None, :, None] * np.eye(n)[None, None, :, None, :]
        self.lblock = basis.L[None, :, None, :, None]
        # the reduced (condensed) system: mesh points, T, s
        nr = N * n
        j, a_, b_ = np.meshgrid(np.arange(N), a, a, indexing="ij")
        r_red = np.concatenate([np.arange(nr), (j * n + a_).ravel(),
                                np.repeat(np.arange(nr), 2),
                                np.repeat([nr, nr + 1], nr + 2)])
        c_red = np.concatenate([((np.arange(N)[:, None] + 1) % N * n + a).ravel(),
                                (j * n + b_).ravel(), np.tile([nr, nr + 1], nr),
                                np.tile(np.arange(nr + 2), 2)])
        red = sps.coo_matrix((np.arange(len(r_red), dtype=float) + 1, (r_red, c_red)),
                             shape=(nr + 2, nr + 2)).tocsc()
        self.rcsc, self.rperm = red, red.data.astype(np.int64) - 1

    def gather(self, u: np.ndarray) -> np.ndarray:
        """Point values per interval, (N, m+1, n), from the distinct points (npts, n)."""
        return u[self.idx]

    def scatter(self, per_interval: np.ndarray) -> np.ndarray:
        """Sum (N, m+1, n) contributions onto the distinct points, (npts, n)."""
        out = np.zeros((self.npts, self.n))
        np.add.at(out, self.idx.ravel(), per_interval.reshape(-1, self.n))
        return out

    def times(self, basis: _Basis) -> np.ndarray:
        """Normalised times of the distinct points, (npts,)."""
        return (self.mesh[:-1, None] + basis.z[None, :-1] * self.h[:, None]).ravel()


class _Jacobian:
    """The bordered collocation Jacobian in blocks.

    ``blk[j]`` (m n x (m+1) n): the collocation equations of interval j in its
    m + 1 points; ``ct[j]``, ``cs[j]``: their derivatives in T and s; ``border``
    (2, nu + 2): the phase and arclength rows.
    """

    def __init__(self, ms: _Mesh, blk, ct, cs, border):
        self.ms, self.blk, self.ct, self.cs, self.border = ms, blk, ct, cs, border

    def sparse(self) -> sps.csc_matrix:
        """The whole matrix, (nu + 2) x (nu + 2), sparse."""
        ms = self.ms
        data = np.concatenate([self.blk.ravel(), self.ct.ravel(), self.cs.ravel(),
                               self.border[0, :ms.nu], self.border[1]])
        out = ms.csc.copy()
        out.data = data[ms.perm]
        return out

    def transfer(self) -> np.ndarray:
        """Each interval's transfer matrix x(end) = G_j x(start) at fixed T, s, (N, n, n)."""
        n = self.ms.n
        return -np.linalg.solve(self.blk[:, :, n:], self.blk[:, :, :n])[:, -n:, :]

    def factor(self, rhs: np.ndarray | None = None) -> _Factor:
        """Factorised, ready for solves (``rhs``: the right-hand side to prepare, if known)."""
        return _Factor(self, rhs)


class _Factor:
    """The Jacobian factorised: condensation of parameters, then the reduced system by splu.

    In each interval the interior and end points are eliminated (a batched
    dense solve with the m n x m n block of those points), leaving per interval
    ``x_{j+1} = -W_j x_j - w_T dT - w_s ds + v_j``; with the two border rows,
    condensed too, that is the sparse reduced system of N n + 2 unknowns (the
    mesh points, T, s), factorised by ``scipy.sparse.linalg.splu``.
    """

    def __init__(self, jac: _Jacobian, rhs: np.ndarray | None = None):
        ms = jac.ms
        n, m, N = ms.n, ms.m, ms.N
        self.ms, self.blocks = ms, jac.blk[:, :, n:]                     # (N, mn, mn)
        cols = [jac.blk[:, :, :n], jac.ct[..., None], jac.cs[..., None]]
        self.rhs = None if rhs is None else rhs[:ms.nu].reshape(N, m * n)
        if self.rhs is not None:
            cols.append(self.rhs[..., None])
        w = np.linalg.solve(self.blocks, np.concatenate(cols, axis=2))   # (N, mn, n + 2 [+ 1])
        self.v = w[:, :, n + 2] if self.rhs is not None else None
        self.w_int, w_end = w[:, :(m - 1) * n, :n + 2], w[:, (m - 1) * n:, :n + 2]
        self.w_end = w_end
        rho = jac.border[:, :ms.nu].reshape(2, N, m, n)
        self.rho_int = rho[:, :, 1:].reshape(2, N, (m - 1) * n)
        cond = np.einsum("kjp,jpq->kjq", self.rho_int, self.w_int)       # (2, N, n + 2)
        b_pts = rho[:, :, 0] - cond[:, :, :n]
        b_ts = jac.border[:, ms.nu:] - cond[:, :, n:].sum(axis=1)
        data = np.concatenate([np.ones(N * n), w_end[:, :, :n].ravel(),
                               w_end[:, :, n:].ravel(),
                               np.concatenate([b_pts.reshape(2, -1), b_ts], axis=1).ravel()])
        red = ms.rcsc.copy()
        red.data = data[ms.rperm]
        # threshold pivoting and a fill-reducing order: the border rows are dense
        self.lu = splu(red, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """The solution of J dz = rhs."""
        ms = self.ms
        n, m, N = ms.n, ms.m, ms.N
        colloc = rhs[:ms.nu].reshape(N, m * n)
        if self.v is not None and self.rhs is not None and np.array_equal(colloc, self.rhs):
            v = self.v
        elif not np.any(colloc):
            v = np.zeros((N, m * n))
        else:
            v = np.linalg.solve(self.blocks, colloc[..., None])[..., 0]
        v_int, v_end = v[:, :(m - 1) * n], v[:, (m - 1) * n:]
        rb = rhs[ms.nu:] - np.einsum("kjp,jp->k", self.rho_int, v_int)
        y = self.lu.solve(np.concatenate([v_end.ravel(), rb]))
        pts = y[:N * n].reshape(N, n)
        wvec = np.concatenate([pts, np.broadcast_to(y[N * n:], (N, 2))], axis=1)
        inner = v_int - np.einsum("jpq,jq->jp", self.w_int, wvec)
        u = np.concatenate([pts[:, None, :], inner.reshape(N, m - 1, n)], axis=1)
        return np.concatenate([u.ravel(), y[N * n:]])

    def transfer(self) -> np.ndarray:
        """Each interval's transfer matrix x(end) = G_j x(start) at fixed T, s, (N, n, n)."""
        return -self.w_end[:, :, :self.ms.n]



@dataclass
class _Orbit:
    """One converged orbit and what the continuation keeps of it."""

    u: np.ndarray          # (npts, n)
    period: float
    s: float
    tangent: np.ndarray    # (nu + 2,) in the weighted norm, unit length
    mesh: _Mesh
    multipliers: np.ndarray
    amplitude: float
    newton: int = 0
    rate: float = float("nan")   # d amplitude / d arclength


# ------------------------------------------------------------------ results
@dataclass(frozen=True)
class CycleBifurcation(Result):
    """A bifurcation of limit cycles on a branch.

    Attributes
    ----------
    kind : str
        One of :data:`BIFURCATION_KINDS`: ``"fold"`` (a turning point in s, a
        real multiplier through +1), ``"period doubling"`` (a real multiplier
        through -1), ``"torus"`` (Neimark-Sacker: a complex pair through
        ``|mu| = 1``), ``"branch point"`` (a real multiplier through +1 without
        a fold).
    s : float
        Where: the continuation variable (speed [m/s] or the parameter, SI).
    amplitude : float
        Shimmy amplitude there [rad] (max |x_k - x_eq_k| over the orbit).
    period : float
        [s].
    multipliers : ndarray (complex)
        Floquet multipliers there (the trivial one first).
    located : bool
        True if refined by the secant iteration (collocation); False if
        interpolated between the two orbits around it.
    """

    kind: str
    s: float
    amplitude: float
    period: float
    multipliers: np.ndarray
    located: bool = False


@dataclass(frozen=True)
class CollocationOrbit(Result):
    """A periodic orbit as a piecewise polynomial.

    Attributes
    ----------
    mesh : ndarray (ntst + 1,)
        Mesh on the normalised time [0, 1].
    points : ndarray (ntst * ncol + 1, n)
        States (SI) at the ncol + 1 equally spaced points of each interval;
        the last row is the first (periodicity).
    ncol : int
    period : float
        [s].
    s : float
        The continuation variable (speed [m/s] or a parameter, SI).
    multipliers : ndarray (complex)
        Floquet multipliers, the trivial one (near 1) first, then by decreasing modulus.
    amplitude : float
        max |x_k - x_eq_k| of the shimmy state over the orbit [rad].
    state : int
        Index k of the shimmy state.
    equilibrium : ndarray (n,)
    """

    mesh: np.ndarray
    points: np.ndarray
    ncol: int
    period: float
    s: float
    multipliers: np.ndarray
    amplitude: float
    state: int
    equilibrium: np.ndarray

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        """The states at times ``t`` [s] (periodic), shape (n,) or (len(t), n)."""
        tau = np.mod(np.asarray(t, float) / self.period, 1.0)
        return _evaluate(self.mesh, self.points, _Basis(self.ncol), tau)

    @property
    def stable(self) -> bool:
        """Every nontrivial multiplier inside the unit circle."""
        return bool(np.all(np.abs(self.multipliers[1:]) < 1.0))


@dataclass
class CollocationBranch(Result):
    """A branch of limit cycles computed by collocation.

    Attributes
    ----------
    orbits : list of CollocationOrbit
        In order along the branch.
    bifurcations : list of CycleBifurcation
    end : str
        Why the branch ended (the words of ``orbits.BRANCH_ENDS``).
    hopf : float
        The Hopf point the branch starts from (s).
    ntst, ncol : int
        Mesh intervals at the end of the branch (the mesh is refined where the
        trivial multiplier says so) and collocation points per interval.
    newton_iterations : int
        Total Newton iterations (one sparse LU each).
    trivial_error : float
        Largest ``|mu_trivial - 1|`` over the orbits: the trivial multiplier is
        exactly 1 for the exact orbit, so this is the discretisation's own
        error indicator (thota-5dof at NTST = 50: about 1e-9).
    """

    orbits: list
    bifurcations: list = field(default_factory=list)
    end: str = ""
    hopf: float = float("nan")
    ntst: int = NTST
    ncol: int = NCOL
    newton_iterations: int = 0
    trivial_error: float = float("nan")

    @property
    def s(self) -> np.ndarray:
        """The continuation variable of each orbit."""
        return np.array([o.s for o in self.orbits])

    @property
    def amplitude(self) -> np.ndarray:
        """[rad]."""
        return np.array([o.amplitude for o in self.orbits])

    @property
    def period(self) -> np.ndarray:
        """[s]."""
        return np.array([o.period for o in self.orbits])


# ------------------------------------------------------------------ polynomial helpers
def _evaluate(mesh: np.ndarray, points: np.ndarray, basis: _Basis, tau: np.ndarray):
    """The piecewise polynomial at normalised times tau (in [0, 1])."""
    tau = np.asarray(tau, float)
    scalar = tau.ndim == 0
    tau = np.atleast_1d(tau)
    m, n_int = basis.m, len(mesh) - 1
    j = np.clip(np.searchsorted(mesh, tau, side="right") - 1, 0, n_int - 1)
    z = (tau - mesh[j]) / (mesh[j + 1] - mesh[j])
    idx = j[:, None] * m + np.arange(m + 1)
    out = np.einsum("ti,tin->tn", basis.values(z), points[idx])
    return out[0] if scalar else out


def _closed(u: np.ndarray) -> np.ndarray:
    return np.vstack([u, u[:1]])


def _peak(ms: _Mesh, basis: _Basis, u: np.ndarray, k: int, offset: float) -> float:
    """The exact max |x_k - offset| of the piecewise polynomial."""
    uk = ms.gather(u)[:, :, k] - offset                      # (N, m+1)
    coef = uk @ basis.coef.T                                  # monomial coefficients (N, m+1)
    zz = np.linspace(0.0, 1.0, 2 * basis.m + 1)
    dense = np.abs(coef @ (zz[:, None] ** np.arange(basis.m + 1)).T)   # (N, len(zz))
    top = int(np.argmax(dense.max(axis=1)))
    best = float(dense.max())
    for j in ((top - 1) % ms.N, top, (top + 1) % ms.N):
        c = coef[j]
        roots = np.atleast_1d(P.polyroots(P.polyder(c))) if np.any(c[1:]) else np.array([])
        for r in roots:
            if abs(r.imag) < 1e-9 and 0.0 <= r.real <= 1.0:
                best = max(best, abs(float(P.polyval(r.real, c))))
    return best


def _adapt(ms: _Mesh, basis: _Basis, u: np.ndarray, scale: np.ndarray,
           intervals: int | None = None) -> np.ndarray:
    """A new mesh (ntst, or ``intervals``) equidistributing |x^(m+1)|^(1/(m+1)) (AUTO's ADAPT)."""
    m, h = basis.m, ms.h
    lead = np.einsum("i,jin->jn", basis.coef[-1], ms.gather(u)) / scale    # z^m coefficient
    dm = math.factorial(m) * lead / h[:, None] ** m                        # d^m x / dtau^m
    jump = 2 * (dm - np.roll(dm, 1, axis=0)) / (h + np.roll(h, 1))[:, None]
    e = np.max(np.abs(jump), axis=1) ** (1.0 / (m + 1))                    # at left mesh ends
    dens = 0.5 * (e + np.roll(e, -1))
    dens = dens + 1e-3 * max(float(dens.mean()), 1e-300)
    cum = np.concatenate([[0.0], np.cumsum(dens * h)])
    new = np.interp(np.linspace(0.0, cum[-1], (intervals or ms.N) + 1), cum, ms.mesh)
    new[0], new[-1] = 0.0, 1.0
    return new


# ------------------------------------------------------------------ the solver
class _Solver:
    """The collocation equations of one gear, their Newton solver and the monodromy matrix."""

    def __init__(self, gear: Gear, param: str, speed: float | None, ncol: int,
                 scale: np.ndarray, theta: tuple[float, float, float], k: int, eq: np.ndarray):
        self.field = _Field(gear, param, speed)
        self.n = self.field.n
        self.basis = _Basis(ncol)
        self.scale, self.k, self.eq = scale, k, eq
        self.theta_x, self.theta_t, self.theta_s = theta
        self.iterations = 0

    # -- inner products -----------------------------------------------------------
    def gram(self, ms: _Mesh, u: np.ndarray) -> np.ndarray:
        """Coefficients c (npts, n) with c . v = int <v, u>_scale dtau (Gauss quadrature)."""
        b = self.basis
        uc = np.einsum("ri,jin->jrn", b.L, ms.gather(u))
        per = np.einsum("j,r,ri,jrn->jin", ms.h, b.w, b.L, uc) / self.scale ** 2
        return ms.scatter(per)

    def weighted(self, ms: _Mesh, vec: np.ndarray) -> np.ndarray:
        """The row w with w . z = <z, vec> (weighted: x, T, s)."""
        u = vec[:ms.nu].reshape(ms.npts, self.n)
        return np.concatenate([self.theta_x * self.gram(ms, u).ravel(),
                               [self.theta_t * vec[ms.nu], self.theta_s * vec[ms.nu + 1]]])

    def norm(self, ms: _Mesh, vec: np.ndarray) -> float:
        return float(np.sqrt(max(self.weighted(ms, vec) @ vec, 0.0)))

    def phase_row(self, ms: _Mesh, u_ref: np.ndarray) -> np.ndarray:
        """P with P . u = int <x, x_ref'> dtau (exact for the piecewise polynomials)."""
        b = self.basis
        dref = np.einsum("ri,jin->jrn", b.D, ms.gather(u_ref))             # h * x_ref'
        per = np.einsum("r,ri,jrn->jin", b.w, b.L, dref)
        return ms.scatter(per).ravel()

    # -- the system ---------------------------------------------------------------
    def system(self, ms: _Mesh, z: np.ndarray, phase: np.ndarray, row: np.ndarray,
               target: float, jacobian: bool = True):
        """Residual of [collocation, phase, row . z - target] and its Jacobian (or None)."""
        b, n = self.basis, self.n
        u = z[:ms.nu].reshape(ms.npts, n)
        period, s = z[ms.nu], z[ms.nu + 1]
        uj = ms.gather(u)
        x = np.einsum("ri,jin->jrn", b.L, uj).reshape(-1, n)
        if jacobian:
            f, fx, fs = self.field.evaluate(x, s)
        else:
            f = self.field.evaluate(x, s, jac=False)
        f = f.reshape(ms.N, b.m, n)
        h = ms.h[:, None, None]
        res = np.concatenate([(np.einsum("ri,jin->jrn", b.D, uj) - h * period * f).ravel(),
                              [phase @ z[:ms.nu], row @ z - target]])
        if not jacobian:
            return res, None
        hp = (ms.h * period)[:, None, None, None, None]
        blk = ms.dblock - hp * fx.reshape(ms.N, b.m, n, 1, n) * ms.lblock
        return res, _Jacobian(ms, blk.reshape(ms.N, b.m * n, (b.m + 1) * n),
                              (-h * f).reshape(ms.N, -1),
                              (-h * period * fs.reshape(ms.N, b.m, n)).reshape(ms.N, -1),
                              np.stack([np.concatenate([phase, [0.0, 0.0]]), row]))

    def newton(self, ms: _Mesh, z: np.ndarray, phase: np.ndarray, row: np.ndarray,
               target: float, *, tol: float = 1e-7, iters: int = 10):
        """Newton's method; (z, factorised Jacobian of the last step, iterations) or None.

        Converged when the last step is below ``tol`` in every unknown (states
        relative to their scale, T relative, s relative to 1 + |s|): with the
        exact Jacobian the error left is of the order of its square.
        """
        z = z.copy()
        wscale = np.concatenate([np.tile(self.scale, ms.npts),
                                 [max(abs(z[ms.nu]), 1e-300), 1.0 + abs(z[ms.nu + 1])]])
        last = np.inf
        for it in range(1, iters + 1):
            res, jac = self.system(ms, z, phase, row, target)
            try:
                lu = jac.factor(-res)
                dz = lu.solve(-res)
            except (RuntimeError, np.linalg.LinAlgError):
                return None
            self.iterations += 1
            if not np.all(np.isfinite(dz)):
                return None
            z += dz
            size = float(np.max(np.abs(dz) / wscale))
            if z[ms.nu] <= 0 or (it > 2 and size > 0.5 * last):
                return None
            if size < tol:
                return z, lu, it
            last = size
        return None

    def tangent(self, ms: _Mesh, lu: _Factor, sign_row: np.ndarray | None = None) -> np.ndarray:
        """The unit tangent from the bordered Jacobian (its last row: the previous tangent)."""
        rhs = np.zeros(ms.nu + 2)
        rhs[-1] = 1.0
        t = lu.solve(rhs)
        t /= self.norm(ms, t)
        if sign_row is not None and sign_row @ t < 0:
            t = -t
        return t

    # -- Floquet multipliers -----------------------------------------------------------
    def monodromy(self, ms: _Mesh, z: np.ndarray) -> np.ndarray:
        """Monodromy matrix of the collocation-discretised variational equation at z."""
        zeros = np.zeros(ms.nu + 2)
        _res, jac = self.system(ms, z, zeros[:ms.nu], zeros, 0.0)
        mono = np.eye(self.n)
        for g in jac.transfer():
            mono = g @ mono
        return mono

    def multipliers(self, ms: _Mesh, z: np.ndarray, lu: _Factor | None = None) -> np.ndarray:
        """Floquet multipliers: the trivial one first, then by decreasing modulus.

        From the Jacobian at z, or from that of the last Newton step ``lu`` if
        given (it differs by that step).
        """
        if lu is None:
            mono = self.monodromy(ms, z)
        else:
            mono = np.eye(self.n)
            for g in lu.transfer():
                mono = g @ mono
        mu, vec = np.linalg.eig(mono)
        u0 = z[:self.n][None, :]
        f0 = self.field.evaluate(u0, z[ms.nu + 1], jac=False)[0]
        align = np.abs(vec.conj().T @ f0) / (np.linalg.norm(vec, axis=0) *
                                             max(np.linalg.norm(f0), 1e-300))
        i = int(np.argmax(align))
        rest = np.delete(mu, i)
        rest = rest[np.lexsort((-rest.imag, -np.abs(rest)))]
        return np.concatenate([[mu[i]], rest])

    def amplitude(self, ms: _Mesh, u: np.ndarray) -> float:
        return _peak(ms, self.basis, u, self.k, float(self.eq[self.k]))

    # -- one orbit from a predictor ------------------------------------------------------
    def orbit(self, ms: _Mesh, z_pred: np.ndarray, u_ref: np.ndarray, tangent: np.ndarray,
              row: np.ndarray | None = None, target: float | None = None) -> _Orbit | None:
        """Solve from ``z_pred`` with the arclength condition along ``tangent`` (or ``row``)."""
        trow = self.weighted(ms, tangent)
        if row is None or target is None:
            row, target = trow, float(trow @ z_pred)
        sol = self.newton(ms, z_pred, self.phase_row(ms, u_ref), row, target)
        if sol is None:
            return None
        z, lu, it = sol
        mult = self.multipliers(ms, z)
        if row is not trow:   # the tangent needs the arclength row in the Jacobian
            _res, jac = self.system(ms, z, self.phase_row(ms, u_ref), trow, 0.0)
            lu = jac.factor()
        t = self.tangent(ms, lu, trow)
        u = z[:ms.nu].reshape(ms.npts, self.n)
        return _Orbit(u=u, period=float(z[ms.nu]), s=float(z[ms.nu + 1]), tangent=t, mesh=ms,
                      multipliers=mult, amplitude=self.amplitude(ms, u), newton=it)

    def remesh(self, orbit: _Orbit) -> _Orbit:
        """The orbit and its tangent on an adapted mesh."""
        ms, b = orbit.mesh, self.basis
        new = _Mesh(_adapt(ms, b, orbit.u, self.scale), b, self.n)
        tau = new.times(b)
        u = _evaluate(ms.mesh, _closed(orbit.u), b, tau)
        tu = _evaluate(ms.mesh, _closed(orbit.tangent[:ms.nu].reshape(ms.npts, self.n)), b, tau)
        t = np.concatenate([tu.ravel(), orbit.tangent[ms.nu:]])
        t /= self.norm(new, t)
        return _Orbit(u=u, period=orbit.period, s=orbit.s, tangent=t, mesh=new,
                      multipliers=orbit.multipliers, amplitude=orbit.amplitude,
                      rate=orbit.rate)

    def refine(self, orbit: _Orbit, intervals: int) -> _Orbit | None:
        """The same orbit (same arclength position) on an adapted mesh of ``intervals``."""
        ms, b = orbit.mesh, self.basis
        new = _Mesh(_adapt(ms, b, orbit.u, self.scale, intervals), b, self.n)
        tau = new.times(b)
        u = _evaluate(ms.mesh, _closed(orbit.u), b, tau)
        tu = _evaluate(ms.mesh, _closed(orbit.tangent[:ms.nu].reshape(ms.npts, self.n)), b, tau)
        t = np.concatenate([tu.ravel(), orbit.tangent[ms.nu:]])
        t /= self.norm(new, t)
        z = np.concatenate([u.ravel(), [orbit.period, orbit.s]])
        out = self.orbit(new, z, u, t)
        if out is not None:
            out.rate = orbit.rate
        return out

    def vector(self, orbit: _Orbit) -> np.ndarray:
        return np.concatenate([orbit.u.ravel(), [orbit.period, orbit.s]])

    def public(self, orbit: _Orbit) -> CollocationOrbit:
        return CollocationOrbit(mesh=orbit.mesh.mesh.copy(), points=_closed(orbit.u),
                                ncol=self.basis.m, period=orbit.period, s=orbit.s,
                                multipliers=orbit.multipliers, amplitude=orbit.amplitude,
                                state=self.k, equilibrium=self.eq)


# ------------------------------------------------------------------ bifurcations
def _nontrivial(mult: np.ndarray) -> np.ndarray:
    mult = np.asarray(mult)
    return np.delete(mult, int(np.argmin(np.abs(mult - 1.0))))


def _track(prev: np.ndarray, new: np.ndarray) -> np.ndarray:
    """``new`` reordered to follow ``prev`` by continuity (least total distance)."""
    from scipy.optimize import linear_sum_assignment  # (all of scipy.optimize: 80 ms)

    cost = np.abs(prev[:, None] - new[None, :])
    _r, c = linear_sum_assignment(cost)
    return new[c]


def _crossings(prev: np.ndarray, new: np.ndarray, imag_tol: float = 1e-6):
    """(kind, fraction, tracked index) of each multiplier crossing |mu| = 1 between two orbits.

    A complex pair is reported once (its member with Im > 0).
    """
    out = []
    tracked = _track(prev, new)
    for i, (a, b) in enumerate(zip(prev, tracked, strict=True)):
        ga, gb = abs(a) - 1.0, abs(b) - 1.0
        if ga * gb >= 0 or ga == gb:
            continue
        w = ga / (ga - gb)
        a_complex = abs(a.imag) > imag_tol * max(1.0, abs(a))
        b_complex = abs(b.imag) > imag_tol * max(1.0, abs(b))
        if a_complex and b_complex:
            # a complex pair through the unit circle: once, by its member with Im > 0
            if a.imag < 0:
                continue
            kind = "torus"
        else:
            # real at one end at least (a pair may become two real multipliers on the way,
            # as near a fold): the real one decides between +1 and -1
            real = b if not b_complex else a
            kind = "branch point" if real.real > 0 else "period doubling"
        out.append((kind, w, i))
    return out


def detect_bifurcations(s: np.ndarray, amplitude: np.ndarray, period: np.ndarray,
                        multipliers: list, ds: np.ndarray | None = None
                        ) -> list[tuple[CycleBifurcation, int]]:
    """Bifurcations between consecutive orbits of a branch, located by interpolation.

    Parameters
    ----------
    s, amplitude, period : ndarray
        The continuation variable, amplitude [rad] and period [s] of each orbit.
    multipliers : list of ndarray
        Floquet multipliers of each orbit (the trivial one, nearest 1, is left out).
    ds : ndarray, optional
        The s-component of the branch tangent at each orbit (sign changes are
        folds); default: from the differences of ``s``.

    Returns
    -------
    list of (CycleBifurcation, i)
        Each bifurcation (``located=False``) and the index of the orbit before it.
    """
    s, amplitude, period = (np.asarray(a, float) for a in (s, amplitude, period))
    out: list[tuple[CycleBifurcation, int]] = []
    if len(s) < 2:
        return out
    mult = [np.asarray(m) for m in multipliers]
    tracked = [_nontrivial(mult[0])]
    for i in range(1, len(mult)):
        tracked.append(_track(tracked[-1], _nontrivial(mult[i])))

    def record(kind, i, w, located=False):
        mu = (1 - w) * mult[i] + w * _track(mult[i], mult[i + 1])
        return CycleBifurcation(kind=kind, s=float((1 - w) * s[i] + w * s[i + 1]),
                                amplitude=float((1 - w) * amplitude[i] + w * amplitude[i + 1]),
                                period=float((1 - w) * period[i] + w * period[i + 1]),
                                multipliers=mu, located=located)

    if ds is None:
        # turning points in s: the vertex of the parabola s(index) through three orbits
        d = np.diff(s)
        for i in range(1, len(d)):
            if d[i - 1] * d[i] < 0:
                v0, v1, v2 = s[i - 1:i + 2]
                den = v0 - 2 * v1 + v2
                off = 0.5 * (v0 - v2) / den if den else 0.0
                j, w = (i - 1, 1.0 + off) if off < 0 else (i, off)
                fold = record("fold", j, float(np.clip(w, 0.0, 1.0)))
                out.append((CycleBifurcation(kind="fold", s=float(v1 - 0.25 * (v0 - v2) * off),
                                             amplitude=fold.amplitude, period=fold.period,
                                             multipliers=fold.multipliers), j))
    else:
        ds = np.asarray(ds, float)
        for i in range(len(ds) - 1):
            if ds[i] * ds[i + 1] < 0:
                out.append((record("fold", i, ds[i] / (ds[i] - ds[i + 1])), i))
    folds = {i for b, i in out}
    for i in range(len(mult) - 1):
        for kind, w, _j in _crossings(tracked[i], tracked[i + 1]):
            if kind == "branch point" and (i in folds or i - 1 in folds or i + 1 in folds):
                continue   # the multiplier through +1 at a fold
            out.append((record(kind, i, w), i))
    out.sort(key=lambda bi: (bi[1], bi[0].s))
    return out


# ------------------------------------------------------------------ continuation
def _state_scale(q: np.ndarray, k: int) -> np.ndarray:
    """Scale of each state: its size on the Hopf eigenvector, the shimmy state AMPLITUDE_SCALE."""
    rel = np.abs(q) / abs(q[k])
    return AMPLITUDE_SCALE * np.maximum(rel, 1e-2)


def _setup(gear: Gear, hopf: float, param: str, speed: float | None, ncol: int,
           s_scale: float | None = None):
    if param != "V":
        if speed is None:
            raise ValueError("a parameter continuation needs the fixed speed")
        hopf_gear, v_hopf = gear.with_values(**{param: hopf}), speed
    else:
        hopf_gear, v_hopf = gear, hopf
    k = primary_state(gear)
    eq = gear.model.equilibrium(hopf_gear.values(), gear.options, speed=v_hopf)[0]
    nf = lyapunov_coefficient(hopf_gear, v_hopf)
    q = nf.q * (abs(nf.q[k]) / nf.q[k])          # shimmy component real and positive
    scale = _state_scale(q, k)
    period = 2 * np.pi / nf.omega
    s_scale = s_scale or max(1.0, 0.1 * abs(hopf))
    solver = _Solver(gear, param, speed, ncol, scale, (1.0, (1.0 / period) ** 2,
                                                       (1.0 / s_scale) ** 2), k, eq)
    return solver, q, period, nf


def continue_collocation(gear: Gear, hopf: float, *, param: str = "V",
                         speed: float | None = None, amplitude_max: float = 0.3,
                         amplitude_min: float | None = None, steps: int = 60,
                         s_range: tuple[float, float] | None = None, ntst: int = NTST,
                         ncol: int = NCOL, adapt: int = 3, h_max: float = 0.3,
                         locate: bool = True, trivial_tol: float = 1e-7,
                         ntst_max: int | None = None) -> CollocationBranch:
    """Continue the limit cycles born at a Hopf point by orthogonal collocation.

    Parameters
    ----------
    gear : Gear
        The gear.
    hopf : float
        The Hopf point: a speed [m/s] (``param="V"``) or the parameter's value.
    param : str
        ``"V"`` or a parameter name (then ``speed`` is the fixed speed [m/s]).
    speed : float, optional
        Fixed speed of a parameter continuation [m/s].
    amplitude_max : float
        Stop once the shimmy amplitude exceeds this [rad] (the step is cut so
        that the last orbit exceeds it by about a tenth at most); a stopping
        rule only: the step control's scale is :data:`AMPLITUDE_SCALE`. At
        most pi where the shimmy state is an angle.
    amplitude_min : float, optional
        Shimmy amplitude of the first orbit [rad] (default :data:`AMPLITUDE_MIN`,
        small so that the Hopf eigenvector is a good first guess even for smoothed
        friction laws).
    steps : int
        Largest number of orbits.
    s_range : (float, float), optional
        Stop at the first end of this range of s reached (the last orbit is
        solved exactly there).
    ntst, ncol : int
        Mesh intervals and collocation points per interval (AUTO: NTST, NCOL).
    adapt : int
        Adapt the mesh every ``adapt`` steps (AUTO's IAD); 0: never.
    h_max : float
        Largest arclength step (units: AMPLITUDE_SCALE of the shimmy state, the
        Hopf period, max(1, 0.1 |hopf|) of s).
    locate : bool
        Refine each bifurcation's location by a secant iteration.
    trivial_tol : float
        If an orbit's trivial multiplier is further than this from 1, the mesh
        is doubled (the orbit solved again there), up to ``ntst_max``
        intervals (default ``8 ntst``), and the branch goes on on that mesh.
    ntst_max : int, optional
        Largest number of mesh intervals of the doubling (default ``8 * ntst``).

    Returns
    -------
    CollocationBranch

    Raises
    ------
    InputError
        An amplitude limit that is not positive, above pi for an angle, or
        below twice the first orbit's amplitude (:func:`check_amplitudes`).
    """
    if not (isinstance(ntst, int) and ntst >= 2):
        raise ValueError("ntst must be an integer >= 2")
    if not (isinstance(ncol, int) and 1 <= ncol <= 7):
        raise ValueError("ncol must be an integer from 1 to 7")
    amplitude_min = check_amplitudes(gear, amplitude_max, amplitude_min)
    scale = AMPLITUDE_SCALE
    s_scale = max(1.0, 0.1 * abs(hopf), 0.1 * abs(s_range[1] - s_range[0]) if s_range else 0.0)
    solver, q, period, nf = _setup(gear, hopf, param, speed, ncol, s_scale)
    n, k, b = solver.n, solver.k, solver.basis
    ms = _Mesh(np.linspace(0.0, 1.0, ntst + 1), b, n)
    tau = ms.times(b)
    phi = np.real(q[None, :] * np.exp(2j * np.pi * tau)[:, None]) / abs(q[k])   # shimmy amp 1
    # the state part of the norm: unit step = AMPLITUDE_SCALE of the shimmy state
    t_phi = np.concatenate([phi.ravel(), [0.0, 0.0]])
    solver.theta_x = 1.0
    solver.theta_x = 1.0 / (solver.norm(ms, t_phi) * scale) ** 2
    tangent = t_phi / solver.norm(ms, t_phi)
    base = np.concatenate([np.tile(solver.eq, ms.npts), [period, float(hopf)]])
    pred = base + amplitude_min / scale * tangent
    if param == "V" and not nf.linear and nf.l1 and nf.slope:
        # the normal form's speed at this amplitude: |z| = a / (2 |q_k|), <q, q> = 1
        z2 = (amplitude_min / (2 * abs(nf.q[k]))) ** 2
        pred[-1] = float(hopf) - nf.omega * nf.l1 * z2 / nf.slope
    first = solver.orbit(ms, pred, phi, tangent)
    branch = CollocationBranch(orbits=[], hopf=float(hopf), ntst=ntst, ncol=ncol)
    if first is None or first.amplitude < 0.1 * amplitude_min:
        branch.end = "no orbit found near the Hopf point"
        branch.newton_iterations = solver.iterations
        return branch
    ntst_max = ntst_max or 8 * ntst

    def accurate(orbit: _Orbit) -> _Orbit:
        while abs(orbit.multipliers[0] - 1) > trivial_tol and orbit.mesh.N < ntst_max:
            finer = solver.refine(orbit, min(2 * orbit.mesh.N, ntst_max))
            if finer is None:
                break
            orbit = finer
        return orbit

    orbits = [accurate(first)]
    h = 2.0 * amplitude_min / scale
    h_min = 1e-6 * h
    end = "step limit"
    since_adapt = 0
    while len(orbits) < steps:
        cur = orbits[-1]
        if adapt and since_adapt >= adapt:
            cur = solver.remesh(cur)
            orbits[-1] = cur
            since_adapt = 0
        # do not let the amplitude more than halve in one step (the branch may end at a Hopf
        # point, where the equilibrium branch crosses it)
        if math.isnan(cur.rate):
            cur.rate = _amplitude_rate(solver, cur)
        da = cur.rate
        if da < 0:
            h = min(h, 0.5 * cur.amplitude / (-da))
        # nor pass the amplitude limit by more than AMPLITUDE_OVERSHOOT (a stopping rule: the
        # step is cut only where it would overshoot, never scaled by the limit)
        cap = AMPLITUDE_OVERSHOOT * amplitude_max
        if da > 0 and cur.amplitude + da * h > cap:
            h = max((cap - cur.amplitude) / da, h_min)
        # and s by at most a fifth of its value (a parameter may approach 0)
        if cur.s and abs(cur.tangent[-1]) * h > 0.2 * abs(cur.s):
            h = 0.2 * abs(cur.s) / abs(cur.tangent[-1])
        z_prev = solver.vector(cur)
        s_pred = cur.s + h * cur.tangent[-1]
        if s_range is not None and not s_range[0] <= s_pred <= s_range[1] and \
                abs(cur.tangent[-1]) * h > 0.5 * h_max * 1e-3:
            # the step would leave the range: the last orbit exactly at its end
            edge = s_range[0] if s_pred < s_range[0] else s_range[1]
            row = np.zeros(cur.mesh.nu + 2)
            row[-1] = 1.0
            w = (edge - cur.s) / (s_pred - cur.s)
            at = solver.orbit(cur.mesh, z_prev + w * h * cur.tangent, cur.u, cur.tangent,
                              row=row, target=edge)
            if at is not None:
                orbits.append(at)
                end = "range end"
                break
            h /= 2
            continue
        pred = z_prev + h * cur.tangent
        back = orbits[-2] if len(orbits) > 1 else None
        if back is not None and back.mesh is cur.mesh:
            # a second-order predictor: the tangent's change over the last step
            dz = z_prev - solver.vector(back)
            length = float(solver.weighted(cur.mesh, back.tangent) @ dz)
            if length > 0:
                pred = pred + 0.5 * h * h * (cur.tangent - back.tangent) / length
        new = solver.orbit(cur.mesh, pred, cur.u, cur.tangent)
        if new is None or new.amplitude > 3 * max(cur.amplitude, amplitude_min) + 0.5 * h * \
                scale:
            h /= 2
            if h < h_min:
                end = "step size underflow"
                break
            continue
        since_adapt += 1
        largest = max(o.amplitude for o in orbits)
        if new.amplitude < 0.5 * amplitude_min or (largest > 100 * amplitude_min and
                                                   new.amplitude < 1e-2 * largest):
            end = "reached the equilibrium"
            break
        if s_range is not None and not s_range[0] <= new.s <= s_range[1]:
            edge = s_range[0] if new.s < s_range[0] else s_range[1]
            row = np.zeros(cur.mesh.nu + 2)
            row[-1] = 1.0
            w = (edge - cur.s) / (new.s - cur.s)
            at = solver.orbit(cur.mesh, z_prev + w * (solver.vector(new) - z_prev), cur.u,
                              cur.tangent, row=row, target=edge)
            if at is not None:
                orbits.append(at)
            end = "range end"
            break
        new.rate = _amplitude_rate(solver, new)
        if cur.rate > 0 > new.rate:
            # the largest amplitude of the branch: an orbit exactly there
            peak = _secant(solver, cur, new, lambda o: _amplitude_rate(solver, o),
                           1e-4 * scale, iters=3)
            if peak is not None and cur.s != peak.s != new.s:
                peak.rate = 0.0
                orbits.append(peak)
        # the tangent's turn in one step (on the mesh of the step)
        turn = math.acos(min(1.0, max(-1.0, float(solver.weighted(cur.mesh, cur.tangent)
                                                  @ new.tangent))))
        if abs(new.multipliers[0] - 1) > trivial_tol and new.mesh.N < ntst_max:
            new = accurate(new)
            new.rate = _amplitude_rate(solver, new)
            since_adapt = 0
        orbits.append(new)
        if new.amplitude > amplitude_max:
            end = "amplitude cap"
            break
        grow = {1: 4.0, 2: 4.0, 3: 2.0, 4: 1.0}.get(new.newton, 0.5)
        # a turn of at most TURN per step, so that the branch's polygon follows the curve
        # (and the predictor stays good)
        if turn > TURN:
            grow = min(grow, max(0.5, TURN / turn))
        h = min(h * grow, h_max)
    branch.orbits = [solver.public(o) for o in orbits]
    branch.end = end
    branch.ntst = orbits[-1].mesh.N
    branch.trivial_error = float(max(abs(o.multipliers[0] - 1) for o in orbits))
    found = detect_bifurcations(branch.s, branch.amplitude, branch.period,
                                [o.multipliers for o in orbits],
                                ds=np.array([o.tangent[-1] for o in orbits]))
    branch.bifurcations = [(_locate(solver, orbits, bif, i) if locate else bif)
                           for bif, i in found]
    branch.newton_iterations = solver.iterations
    return branch


def _amplitude_rate(solver: _Solver, orbit: _Orbit) -> float:
    """d(amplitude)/d(arclength) along the tangent, by a small step of the polynomial values."""
    ms = orbit.mesh
    eps = 1e-6
    u2 = orbit.u + eps * orbit.tangent[:ms.nu].reshape(ms.npts, solver.n)
    return (solver.amplitude(ms, u2) - orbit.amplitude) / eps


def _test_value(kind: str, orbit: _Orbit, ref: complex) -> tuple[float, complex]:
    """The test function of a bifurcation at an orbit, and the multiplier it follows."""
    if kind == "fold":
        return float(orbit.tangent[-1]), ref
    mu = _nontrivial(orbit.multipliers)
    near = mu[int(np.argmin(np.abs(mu - ref)))]
    return abs(near) - 1.0, near


def _secant(solver: _Solver, a: _Orbit, b: _Orbit, test, tol: float,
            iters: int = 8) -> _Orbit | None:
    """The orbit between a and b where ``test(orbit)`` (of opposite signs at a and b) is 0.

    A secant (Illinois) iteration in the arclength from ``a`` along its tangent;
    None if an orbit fails to converge before any was found.
    """
    ms = a.mesh
    za = solver.vector(a)
    if b.mesh is not ms:
        tau = ms.times(solver.basis)
        ub = _evaluate(b.mesh.mesh, _closed(b.u), solver.basis, tau)
        zb = np.concatenate([ub.ravel(), [b.period, b.s]])
    else:
        zb = solver.vector(b)
    trow = solver.weighted(ms, a.tangent)
    length = float(trow @ (zb - za))
    lo, hi, glo, ghi = 0.0, length, test(a), test(b)
    best = None
    side = 0
    for _ in range(iters):
        if glo == ghi or not length:
            break
        x = lo - glo * (hi - lo) / (ghi - glo)
        orb = solver.orbit(ms, za + (x / length) * (zb - za), a.u, a.tangent, row=trow,
                           target=float(trow @ za) + x)
        if orb is None:
            break
        g = test(orb)
        best = orb
        if abs(g) < tol:
            break
        if g * glo > 0:
            lo, glo = x, g
            if side == -1:
                ghi /= 2
            side = -1
        else:
            hi, ghi = x, g
            if side == 1:
                glo /= 2
            side = 1
    return best


def _locate(solver: _Solver, orbits: list, bif: CycleBifurcation, i: int,
            tol: float = 1e-8) -> CycleBifurcation:
    """Refine a bifurcation between orbits i and i+1 (its test function by a secant iteration)."""
    if bif.kind == "fold":
        ref = [complex(1.0)]
    else:
        mu = _nontrivial(bif.multipliers)
        if bif.kind == "torus":
            mu = mu[mu.imag > 0]
        ref = [complex(mu[int(np.argmin(np.abs(np.abs(mu) - 1.0)))])]

    def test(orbit: _Orbit) -> float:
        g, ref[0] = _test_value(bif.kind, orbit, ref[0])
        return g

    test(orbits[i])
    best = _secant(solver, orbits[i], orbits[i + 1], test, tol)
    if best is None or abs(test(best)) > 1e-5:
        return bif    # not converged: the interpolated estimate (located=False)
    return CycleBifurcation(kind=bif.kind, s=best.s, amplitude=best.amplitude,
                            period=best.period, multipliers=best.multipliers, located=True)


def orbit_at(gear: Gear, branch: CollocationBranch, s: float, *, param: str = "V",
             speed: float | None = None, ntst: int | None = None, mesh: str = "adapted",
             amplitude: float | None = None) -> CollocationOrbit:
    """The orbit of a collocation branch at the value ``s`` of its continuation variable.

    Started from the branch's orbits on either side (interpolated), solved with
    s fixed; the mesh is that of the nearer orbit, or one of ``ntst``
    intervals (``mesh="adapted"``: equidistributing the error monitor of that
    orbit; ``"uniform"``).

    Parameters
    ----------
    gear : Gear
        The gear of the branch.
    branch : CollocationBranch
        From :func:`continue_collocation` (same ``param``, ``speed``).
    s : float
        Value of the continuation variable (speed [m/s] or the parameter, SI).
    param, speed
        As given to :func:`continue_collocation`.
    ntst : int, optional
        Mesh intervals (default: the branch's mesh there).
    mesh : {"adapted", "uniform"}
        With ``ntst``: how the new mesh is laid out.
    amplitude : float, optional
        Where the branch passes ``s`` more than once (between folds): the
        orbit of the passage whose interpolated amplitude is nearest this [rad]
        (default: the first passage).

    Raises
    ------
    ValueError
        If ``s`` is not between two orbits of the branch or Newton's method fails.
    """
    ss, aa = branch.s, branch.amplitude
    passes = [i for i in range(len(ss) - 1)
              if (ss[i] - s) * (ss[i + 1] - s) <= 0 and ss[i] != ss[i + 1]]
    if not passes:
        raise ValueError(f"s = {s} is not on the branch")
    i = passes[0]
    if amplitude is not None:
        def interp(j):
            w = (s - ss[j]) / (ss[j + 1] - ss[j])
            return (1 - w) * aa[j] + w * aa[j + 1]
        i = min(passes, key=lambda j: abs(interp(j) - amplitude))
    solver, _q, _period, _nf = _setup(gear, branch.hopf, param, speed, branch.ncol)
    a, c = branch.orbits[i], branch.orbits[i + 1]
    w = (s - ss[i]) / (ss[i + 1] - ss[i])
    base = a if w < 0.5 else c
    ms = _Mesh(base.mesh, solver.basis, solver.n)
    if ntst is not None:
        if mesh == "uniform":
            grid = np.linspace(0.0, 1.0, ntst + 1)
        else:
            grid = _adapt(ms, solver.basis, base.points[:-1], solver.scale, ntst)
        ms = _Mesh(grid, solver.basis, solver.n)
    tau = ms.times(solver.basis)
    ua = _evaluate(a.mesh, a.points, solver.basis, tau)
    uc = _evaluate(c.mesh, c.points, solver.basis, tau)
    u0 = (1 - w) * ua + w * uc
    z = np.concatenate([u0.ravel(), [(1 - w) * a.period + w * c.period, s]])
    row = np.zeros(ms.nu + 2)
    row[-1] = 1.0
    ref = _evaluate(base.mesh, base.points, solver.basis, tau)
    sol = solver.newton(ms, z, solver.phase_row(ms, ref), row, float(s))
    if sol is None:
        raise ValueError(f"no orbit found at s = {s}")
    z = sol[0]
    u = z[:ms.nu].reshape(ms.npts, solver.n)
    orb = _Orbit(u=u, period=float(z[ms.nu]), s=float(z[ms.nu + 1]), tangent=row, mesh=ms,
                 multipliers=solver.multipliers(ms, z),
                 amplitude=solver.amplitude(ms, u))
    return solver.public(orb)
