"""Crossings from the characteristic polynomial alone, elementwise over a batch.

The fast route of :func:`shimmylab.linear.stability.critical_speeds_batch`
(``method="routh"``). With ``p(lambda, V) = sum_k a_k(V) lambda**(n-k)`` and
``a_k`` polynomial in V, an eigenvalue crosses the imaginary axis only at a
real root of ``a_n(V)`` (through zero) or of the Hurwitz determinant
``H_{n-1}(V)`` (a pair summing to zero). Both are polynomials in V of known
degree, so every step is arithmetic on arrays of the whole batch, with no
per-configuration linear algebra:

* ``H_{n-1}`` is evaluated as the product of the pivots of Gaussian
  elimination of the Hurwitz matrix without row exchanges: the pivots are
  the first column of the Routh array, ``H_k / H_{k-1}``;
* its values at Chebyshev nodes give its Bernstein coefficients on
  ``[vmin, vmax]``; Descartes' rule of signs in the Bernstein basis
  (subdividing by de Casteljau's algorithm) isolates every root in an interval
  that holds exactly one, which the Illinois method refines on ``H(V)`` itself;
* at a root, ``omega**2 = a_n / r_{n-2}`` (Routh's auxiliary row) says whether
  it is a Hopf crossing (``omega**2 > 0``) or a real pair ``+-mu``;
  ``d lambda/dV = -p_V / p_lambda`` at ``lambda = i omega`` gives its direction;
* the number of roots with positive real part at any speed is the number of
  sign changes of the Routh column ``(a_0, r_1, ..., r_{n-1}, a_n)``.

Every step that could decide a sign from rounding marks its configuration
*uncertain* instead (a Bernstein coefficient or a pivot within the rounding
floor, a root at the range's ends, a crossing with no slope, a subdivision
that never separates the roots): the caller solves those by another route.
Nothing here sees the matrices; the caller checks the answer against them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np

__all__ = ["RouthCrossings", "routh_crossings", "routh_column", "unstable_count", "clear_count",
           "charpoly_at", "trim_degree"]

#: Size, relative to the magnitudes it was computed from, below which an entry of the
#: Routh column is treated as of unknown sign (far above its rounding, ``ROUNDING``).
SIGN_RTOL = 1e-9
#: Subdivision depth of the root isolation: intervals down to 2**-DEPTH of the range.
DEPTH = 40
#: Highest degree in V of a crossing polynomial the route interpolates (the
#: interpolation's conditioning grows with it: with a fit inverted in doubles the
#: coefficient error reached 2.3 times its floor at degree 32); above it a
#: configuration is not decided here
MAX_DEGREE = 24
#: Rounding of an evaluated quantity per unit of the magnitudes it was computed from
#: (a running error bound: the magnitudes carry every earlier error to first order, and
#: each of the at most 3 (n + D) operations behind an entry adds one unit roundoff of
#: them); checked against 60-digit arithmetic on near-cancelling Routh arrays
ROUNDING = 32 * np.finfo(float).eps
#: Relative width at which a root's bracket counts as converged (rounding of H
#: near a root leaves its sign random within a band about this wide).
XTOL = 64 * np.finfo(float).eps
#: Illinois iterations at most (each keeps a bracket; convergence is superlinear).
ITERATIONS = 100


@dataclass(frozen=True)
class RouthCrossings:
    """Crossings of a batch found from the characteristic polynomial.

    Attributes
    ----------
    speed : ndarray (B, K)
        Crossing speeds [m/s], ascending, NaN-padded.
    frequency : ndarray (B, K)
        ``omega / 2 pi`` [Hz] (0 for a real eigenvalue through zero).
    slope : ndarray (B, K)
        ``d Re(lambda) / dV`` at the crossing [1/s per m/s].
    hopf : ndarray of bool (B, K)
        True for a complex pair, False for a real eigenvalue through zero.
    certain : ndarray of bool (B,)
        False where a sign could not be decided (the rest of the row is then
        meaningless).
    """

    speed: np.ndarray
    frequency: np.ndarray
    slope: np.ndarray
    hopf: np.ndarray
    certain: np.ndarray


def _horner(c: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``sum_j c[j] v**j`` (ascending coefficients along the first axis)."""
    out = c[-1]
    for j in range(c.shape[0] - 2, -1, -1):
        out = out * v + c[j]
    return out


def _coefficients(ct: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a_k(V)`` (n + 1, M) from ``ct`` (n + 1, D + 1, M) at speeds ``v`` (M,)."""
    return _horner(np.moveaxis(ct, 1, 0), v)


def _magnitudes(ct: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``sum_j |c_kj| |V|**j``: the magnitudes :func:`_coefficients` sums (its rounding)."""
    return _coefficients(np.abs(ct), np.abs(v))


def trim_degree(charpoly: np.ndarray) -> np.ndarray:
    """The coefficients without the powers of V no configuration has.

    They would cost work and digits (a higher interpolation degree).

    Parameters
    ----------
    charpoly : ndarray (B, n + 1, D + 1)
        As :func:`routh_crossings` takes it.

    Returns
    -------
    ndarray (B, n + 1, D' + 1)
        The same, ``D'`` the highest power of V with a nonzero coefficient.
    """
    c = np.asarray(charpoly, float)
    used = np.nonzero((c != 0).any(axis=(0, 1)))[0]
    return c[:, :, :max(int(used.max(initial=0)) + 1, 1)]


def charpoly_at(charpoly: np.ndarray, speed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The coefficients ``a_k(V)`` of each row's polynomial at its speed, and their magnitudes.

    Parameters
    ----------
    charpoly : ndarray (M, n + 1, D + 1)
        As :func:`routh_crossings` takes it (one row per speed).
    speed : ndarray (M,)
        Speeds [m/s].

    Returns
    -------
    a, size : ndarray (n + 1, M)
        Coefficients, highest power of lambda first, batch innermost (as
        :func:`routh_column` takes them), and ``sum_j |c_kj| |V|**j``.
    """
    ct = np.moveaxis(np.asarray(charpoly, float), 0, -1)
    return _coefficients(ct, speed), _magnitudes(ct, speed)


def routh_column(a: np.ndarray, size: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """The first column of Routh's array, and whether each sign in it is decided.

    Parameters
    ----------
    a : ndarray (n + 1, ...)
        Coefficients of ``a_0 lambda**n + ... + a_n`` along the first axis,
        highest power first (as :func:`numpy.polyval`), ``n >= 2``.
    size : ndarray (n + 1, ...), optional
        Magnitudes that bound the coefficients' rounding (default ``|a|``; the sum
        of the magnitudes of the terms each was computed from).

    Returns
    -------
    column : ndarray (n + 1, ...)
        ``(a_0, r_1, ..., r_{n-1}, a_n)`` with ``r_k = H_k / H_{k-1}`` (Hurwitz
        determinants, ``H_0 = 1``), so ``prod r_k = H_{n-1}``.
    decided : ndarray of bool (n + 1, ...)
        The entry is finite and further than :data:`SIGN_RTOL` from zero relative
        to the sum of the magnitudes it was computed from (its rounding error is a
        few ``eps`` of that sum).

    Notes
    -----
    Each row of the array is ``row_{i+2}[j] = row_i[j+1] - (row_i[0] / row_{i+1}[0])
    row_{i+1}[j+1]``, the elimination of the Hurwitz matrix without row
    exchanges. The batch runs along the trailing axes, so every step is one
    arithmetic operation on whole arrays.
    """
    column, sizes = _routh(np.asarray(a, float), size)
    assert sizes is not None  # with bounds
    return column, _decided(column, sizes)


def _routh(a: np.ndarray, size: np.ndarray | None, bounds: bool = True
           ) -> tuple[np.ndarray, np.ndarray | None]:
    """Routh's first column and, per entry, the magnitude sum bounding its rounding.

    Each entry ``t - (t0 / m0) m`` of a new row carries the sizes of ``t`` and of
    ``(t0 / m0) m``, and the ratio's error (relative: the sum of ``t0``'s and ``m0``'s)
    times ``|m|``: a running error bound in units of the unit roundoff. Without
    ``bounds`` (the refinement's hot path) the sizes are not computed (None).
    """
    n = a.shape[0] - 1
    top, mid = [a[k] for k in range(0, n + 1, 2)], [a[k] for k in range(1, n + 1, 2)]
    column = [top[0], mid[0]]
    if bounds:
        size = np.abs(a) if size is None else size
        top_size, mid_size = [size[k] for k in range(0, n + 1, 2)], \
            [size[k] for k in range(1, n + 1, 2)]
        sizes = [top_size[0], mid_size[0]]
    with np.errstate(all="ignore"):
        for _ in range(n - 1):
            ratio = top[0] / mid[0]
            # past the end of the row below there is nothing to eliminate
            inner = range(len(top) - 1)
            new = [top[j + 1] - ratio * mid[j + 1] if j + 1 < len(mid) else top[j + 1]
                   for j in inner]
            if bounds:
                scale = np.abs(ratio)
                # the ratio's own error: relative, the sum of its two entries' (after a
                # pivot that cancelled, every later entry inherits its doubt); capped
                # below inf so that an exactly zero entry it multiplies adds nothing
                doubt = np.minimum(scale * (top_size[0] / np.abs(top[0])
                                            + mid_size[0] / np.abs(mid[0])), 1e300)
                new_size = [top_size[j + 1] + scale * mid_size[j + 1]
                            + doubt * np.abs(mid[j + 1]) if j + 1 < len(mid)
                            else top_size[j + 1] for j in inner]
                top_size, mid_size = mid_size, new_size
                sizes.append(new_size[0])
            top, mid = mid, new
            column.append(new[0])
    return np.stack(column), (np.stack(sizes) if bounds else None)


def _decided(column: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Entries finite and further than :data:`SIGN_RTOL` of their sizes from zero."""
    with np.errstate(all="ignore"):
        return np.isfinite(column) & (np.abs(column) > SIGN_RTOL * sizes)


def unstable_count(a: np.ndarray, size: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Roots with positive real part (Routh's theorem) and whether the count is decided.

    Parameters
    ----------
    a : ndarray (n + 1, ...)
        Polynomial coefficients along the first axis, highest power first.
    size : ndarray (n + 1, ...), optional
        Their rounding magnitudes (as :func:`routh_column`).

    Returns
    -------
    count : ndarray of int (...)
        Sign changes along Routh's first column.
    decided : ndarray of bool (...)
        Every sign of that column is decided (the count holds).
    """
    column, decided = routh_column(a, size)
    changes = np.sum(np.signbit(column[1:]) != np.signbit(column[:-1]), axis=0)
    return np.asarray(changes), np.asarray(decided.all(axis=0))


def clear_count(a: np.ndarray, size: np.ndarray, shift: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
    """Roots with positive real part, decided only if none has ``|Re| <= shift``.

    The Routh counts of ``p(lambda + shift)`` (roots with ``Re > shift``) and of
    ``p(lambda - shift)`` (``Re > -shift``) must both be decided and equal: no root
    lies in the band, so the count does not hang on a real part below ``shift``
    (as the engine's sign floor ``_SIGN_GUARD eps ||A||`` for eigenvalues of A).

    Parameters
    ----------
    a, size : ndarray (n + 1, M)
        Coefficients (highest power first) and their rounding magnitudes.
    shift : ndarray (M,)
        Half-width of the band about the imaginary axis [1/s].

    Returns
    -------
    count : ndarray of int (M,)
        Roots with positive real part.
    decided : ndarray of bool (M,)
        Both shifted counts are decided and equal (no root within the band).
    """
    counts, decided = [], np.ones(a.shape[1:], bool)
    for s in (shift, -shift):
        shifted, shifted_size = _taylor_shift(a, size, s)
        c, d = unstable_count(shifted, shifted_size)
        counts.append(c)
        decided &= d
    return counts[1], decided & (counts[0] == counts[1])


def _taylor_shift(a: np.ndarray, size: np.ndarray, s: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients of ``p(lambda + s)`` (highest power first) and their magnitudes
    (repeated synthetic division by ``lambda - s``)."""
    out, mag = [x.copy() for x in a], [x.copy() for x in size]
    n = len(out) - 1
    for i in range(n):
        for j in range(1, n + 1 - i):
            out[j] = out[j] + s * out[j - 1]
            mag[j] = mag[j] + np.abs(s) * mag[j - 1]
    return np.stack(out), np.stack(mag)


def _hurwitz_det(a: np.ndarray, size: np.ndarray | None = None, error: bool = False
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``H_{n-1}`` of coefficients (n + 1, M), whether it is well evaluated, and a bound
    on its rounding.

    With ``error``, well evaluated means the entries it is the product of, before
    the last, are decided (no division by a rounding residue), and the bound is
    ``ROUNDING`` times ``sum_k size(r_k) prod_{j != k} |r_j|``, each factor's rounding
    carried through the product: what the root isolation decides signs with. Without
    (the refinement, inside a bracket already isolated; the crossing it finds is
    checked against A), only finite and nonzero, and the bound is None.
    """
    n = a.shape[0] - 1
    if not error:
        column, _ = _routh(a, None, bounds=False)
        with np.errstate(all="ignore"):
            lead = column[:n - 1]
            return (np.prod(column[1:n], axis=0),
                    (np.isfinite(lead) & (lead != 0)).all(axis=0), None)
    column, sizes = _routh(a, size)
    assert sizes is not None  # with bounds
    r, z = column[1:n], sizes[1:n]
    decided = np.asarray(_decided(column[:n - 1], sizes[:n - 1]).all(axis=0))
    with np.errstate(all="ignore"):
        err = np.zeros(a.shape[1:])
        for k in range(n - 1):
            others = np.prod(np.abs(np.delete(r, k, axis=0)), axis=0)
            err = err + z[k] * others
    return np.prod(r, axis=0), decided, ROUNDING * err


@cache
def _bernstein_fit(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """Nodes on [0, 1] and the matrix taking values there to Bernstein coefficients.

    The nodes are the doubles nearest Chebyshev's; the matrix is the inverse of the
    Bernstein basis at those very doubles, computed in 60-digit arithmetic (mpmath)
    and rounded once, so the floor of :func:`_roots` bounds its error too.
    """
    import mpmath

    d = degree
    t = (1 - np.cos(np.pi * (np.arange(d + 1) + 0.5) / (d + 1))) / 2
    with mpmath.workdps(60):
        basis = mpmath.matrix([[mpmath.binomial(d, j) * mpmath.mpf(float(x)) ** j
                                * (1 - mpmath.mpf(float(x))) ** (d - j) for j in range(d + 1)]
                               for x in t])
        inverse = basis ** -1
        fit = np.array([[float(inverse[i, j]) for j in range(d + 1)] for i in range(d + 1)])
    return t, fit  # values (d + 1,) -> coefficients (d + 1,)


def _split(b: np.ndarray, tau: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bernstein coefficients (d + 1, M) on both sides of ``tau`` (de Casteljau)."""
    left, right = [b[0]], [b[-1]]
    tmp = list(b)
    while len(tmp) > 1:
        tmp = [x + tau * (y - x) for x, y in zip(tmp[:-1], tmp[1:], strict=True)]
        left.append(tmp[0])
        right.append(tmp[-1])
    return np.stack(left), np.stack(right[::-1])


def _bernstein_value(b: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Bernstein polynomials ``b`` (d + 1, M) at ``u`` (M,) in [0, 1] (de Casteljau)."""
    tmp = list(b)
    while len(tmp) > 1:
        tmp = [x + u * (y - x) for x, y in zip(tmp[:-1], tmp[1:], strict=True)]
    return tmp[0]


#: Split points tried in turn: the first whose value has a decided sign is used, so
#: that no interval ends at a root (its end coefficient would have no sign).
_TAUS = (0.5, 0.4375, 0.5625, 0.3125, 0.6875, 0.1875, 0.8125)


def _variations(b: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Sign changes of ``b`` (d + 1, M) along the first axis among the ``known`` entries."""
    var = np.zeros(b.shape[1], int)
    last = np.signbit(b[0])
    seen = known[0].copy()
    for j in range(1, b.shape[0]):
        k, sign = known[j], np.signbit(b[j])
        var += k & seen & (sign != last)
        last = np.where(k, sign, last)
        seen |= k
    return var


def _isolate(b: np.ndarray, floor: np.ndarray):
    """Intervals of [0, 1] holding exactly one root of each Bernstein polynomial.

    Descartes' rule in the Bernstein basis: no sign change, no root; one, exactly
    one root; more, split the interval and look again. A coefficient within
    ``floor`` of zero has no sign: at an end of the range it leaves the row
    uncertain (a root at the end), inside it forces a split; an interval with no
    decided coefficient inside (a double root within rounding) or splitting past
    :data:`DEPTH` leaves it uncertain.

    Parameters
    ----------
    b : ndarray (d + 1, B)
        Bernstein coefficients on [0, 1].
    floor : ndarray (B,)
        Sign floor of each row.

    Returns
    -------
    rows, lo, hi : ndarray
        One entry per isolated root (row of the batch, interval in [0, 1]).
    coefficients : ndarray (d + 1, roots)
        The Bernstein coefficients on each isolated interval.
    certain : ndarray of bool (B,)
    """
    unknown = np.abs(b) <= floor
    certain = ~unknown[0] & ~unknown[-1]
    rows = np.nonzero(certain)[0]
    b = b[:, rows]
    lo, width = np.zeros(rows.size), np.ones(rows.size)
    out: list[tuple[np.ndarray, ...]] = []
    for depth in range(DEPTH + 1):
        if not rows.size:
            break
        unknown = np.abs(b) <= floor[rows]
        var = _variations(b, ~unknown)
        doubtful = unknown[1:-1].any(axis=0)
        one = (var == 1) & ~doubtful
        out.append((rows[one], lo[one], lo[one] + width[one], b[:, one]))
        more = ((var > 1) | doubtful) & ~one
        lost = more & (unknown[1:-1].all(axis=0) if b.shape[0] > 2 else False)
        if depth == DEPTH:
            lost = more
        certain[rows[lost]] = False
        more &= ~lost & certain[rows]
        rows, lo, width, b = rows[more], lo[more], width[more], b[:, more]
        tau = np.full(rows.size, _TAUS[0])
        left, right = _split(b, tau)
        for alt in _TAUS[1:]:
            again = np.abs(left[-1]) <= floor[rows]
            if not again.any():
                break
            tau[again] = alt
            left[:, again], right[:, again] = _split(b[:, again], tau[again])
        certain[rows[np.abs(left[-1]) <= floor[rows]]] = False
        rows = np.concatenate([rows, rows])
        lo = np.concatenate([lo, lo + tau * width])
        width = np.concatenate([tau * width, (1 - tau) * width])
        b = np.concatenate([left, right], axis=1)
    if not out:
        return np.zeros(0, int), np.zeros(0), np.zeros(0), np.zeros((b.shape[0], 0)), certain
    r = np.concatenate([o[0] for o in out])
    keep = certain[r]
    lo_all, hi_all = (np.concatenate([o[i] for o in out])[keep] for i in (1, 2))
    return r[keep], lo_all, hi_all, np.concatenate([o[3] for o in out], axis=1)[:, keep], \
        certain


def _illinois(f, rows: np.ndarray, a: np.ndarray, b: np.ndarray, scale: float = 0.0):
    """Roots of ``f(rows, v)`` in brackets [a, b] (one sign change each), to rounding.

    Converged when the bracket or the step is below ``XTOL * max(|v|, scale)``.
    Returns the roots and whether each bracket had a sign change of ``f`` and
    converged.
    """
    fa, fb = f(rows, a), f(rows, b)
    good = (np.signbit(fa) != np.signbit(fb)) & (fa != 0) & (fb != 0) & np.isfinite(fa) & \
        np.isfinite(fb)
    act = np.nonzero(good)[0]
    x = 0.5 * (a + b)
    for _ in range(ITERATIONS):
        if not act.size:
            break
        aa, bb, ya, yb = a[act], b[act], fa[act], fb[act]
        with np.errstate(all="ignore"):
            xs = bb - yb * (bb - aa) / (yb - ya)
        # a secant step outside the bracket is a bisection; one that lands within
        # rounding of b (or on it) has converged
        settled = np.abs(xs - bb) <= XTOL * np.maximum(np.abs(bb), scale)
        bad = ~settled & ~((xs > np.minimum(aa, bb)) & (xs < np.maximum(aa, bb)))
        xs = np.where(bad, 0.5 * (aa + bb), np.where(settled, bb, xs))
        x[act] = xs
        act, xs, aa, bb, ya, yb = (q[~settled] for q in (act, xs, aa, bb, ya, yb))
        if not act.size:
            break
        fx = f(rows[act], xs)
        # the new point replaces b; a is the old b where the sign flipped, else it is
        # kept and its value halved (the Illinois step: no end is kept for long)
        flip = np.signbit(fx) != np.signbit(yb)
        a[act] = np.where(flip, bb, aa)
        fa[act] = np.where(flip, yb, ya / 2)
        b[act], fb[act] = xs, fx
        good[act[~np.isfinite(fx)]] = False
        done = (fx == 0) | ~np.isfinite(fx) | \
            (np.abs(xs - a[act]) <= XTOL * np.maximum(np.abs(xs), scale))
        act = act[~done]
    else:
        good[act] = False  # not converged in ITERATIONS
    return x, good


def _refine(f, rows: np.ndarray, va: np.ndarray, vb: np.ndarray, local: np.ndarray):
    """The root of ``f(rows, v)`` in each isolated bracket [va, vb].

    The root of the interpolant (the Bernstein coefficients ``local`` on the
    bracket, cheap to evaluate) comes first; the root of ``f`` itself is then
    bracketed within 1e-9 of the bracket around it and refined there, and in the
    whole bracket only where that fails. Returns the roots and whether each was found.
    """
    u, ok = _illinois(lambda i, x: _bernstein_value(local[:, i], x), np.arange(rows.size),
                      np.zeros(rows.size), np.ones(rows.size), scale=1.0)
    guess = va + np.where(ok, u, 0.5) * (vb - va)
    half = 1e-9 * (vb - va)
    root, good = _illinois(f, rows, np.maximum(guess - half, va), np.minimum(guess + half, vb))
    if not good.all():
        miss = np.nonzero(~good)[0]
        root[miss], good[miss] = _illinois(f, rows[miss], va[miss], vb[miss])
    return root, good


def routh_crossings(charpoly: np.ndarray, vmin: float, vmax: float) -> RouthCrossings:
    """Every crossing in (vmin, vmax] of a batch, from its characteristic polynomial.

    Parameters
    ----------
    charpoly : ndarray (B, n + 1, D + 1)
        ``charpoly[b, k, j]`` is the coefficient of ``lambda**(n-k) V**j``
        (:meth:`shimmylab.models.Model.charpoly_speed_coefficients`).
    vmin, vmax : float
        Speed range [m/s], ``0 <= vmin < vmax``.

    Returns
    -------
    RouthCrossings
        Rows with ``certain`` False must be solved by another route.
    """
    c = trim_degree(charpoly)
    batch, rows_n, width = c.shape
    n = rows_n - 1
    ct = np.ascontiguousarray(np.moveaxis(c, 0, -1))  # (n + 1, D + 1, B): batch innermost
    with np.errstate(all="ignore"):
        certain = np.isfinite(c).all(axis=(1, 2)) & (n >= 2)
    # a0 must not vanish for V > 0 (no eigenvalue through infinity): coefficients of one
    # sign, not all zero (a model written with 1/V terms has its polynomial times V**m)
    certain &= (ct[0] != 0).any(axis=0) & ((ct[0] >= 0).all(axis=0) | (ct[0] <= 0).all(axis=0))
    span = vmax - vmin
    real = ct[n]
    if vmin == 0:
        # an exact zero of a_n at V = 0 (a marginal eigenvalue at standstill, as a
        # tyre force proportional to V gives) lies outside (vmin, vmax]: divide it out
        nonzero = real != 0
        order = np.where(nonzero.any(axis=0), np.argmax(nonzero, axis=0), 0)
        shift = np.arange(width)[:, None] + order[None, :]
        real = np.where(shift < width, np.take_along_axis(real, np.minimum(shift, width - 1),
                                                          axis=0), 0.0)

    def hopf_value(rows: np.ndarray, v: np.ndarray, error: bool = False):
        # the rounding bound where it decides signs (the interpolation); the refinement
        # only needs the value, in a bracket already certified
        sub = ct[:, :, rows]
        a = _coefficients(sub, v)
        h, ok, err = _hurwitz_det(a, _magnitudes(sub, v) if error else None, error)
        h = np.where(ok, h, np.nan)
        return (h, err) if error else h

    def real_value(rows: np.ndarray, v: np.ndarray, error: bool = False):
        sub = real[:, rows]
        h = _horner(sub, v)
        return (h, ROUNDING * _horner(np.abs(sub), np.abs(v))) if error else h

    found = []
    every = np.arange(batch)
    for hopf, degree, value in ((True, (n - 1) * (width - 1), hopf_value),
                                (False, width - 1, real_value)):
        if degree < 1:
            continue
        if degree > MAX_DEGREE:
            certain[:] = False
            continue
        if hopf and vmin == 0:
            with np.errstate(all="ignore"):
                certain &= hopf_value(every, np.zeros(batch)) != 0
        r, root, ok = _roots(value, every, vmin, vmax, degree)
        # where one interpolant over the range cannot decide (values spanning many
        # decades, as H_{n-1} ~ V**8 over 0.5-100 m/s), panels of ratio 2 in V can
        retry = np.nonzero(~ok & certain)[0]
        if retry.size:
            keep = ok[r]
            parts = [(r[keep], root[keep])]
            ok_retry = np.ones(retry.size, bool)
            for a, b in _octaves(vmin, vmax):
                pr, proot, pok = _roots(value, retry, a, b, degree)
                parts.append((pr, proot))
                ok_retry &= pok
            ok[retry] = ok_retry
            r = np.concatenate([q[0] for q in parts])
            root = np.concatenate([q[1] for q in parts])
        certain &= ok
        # a root at an end of the range is left to the caller: one at vmin is outside
        # the range, one at vmax inside, and rounding decides which
        inside = (root > vmin + 1e-9 * span) & (root < vmax - 1e-9 * span)
        certain[r[~inside]] = False
        found.append((r[inside], root[inside], hopf))
    return _crossing_table(ct, found, certain)


#: panels of the speed range for the second attempt: edges a factor of this apart
#: (from vmax / 2**_PANELS up, or from vmin when that is higher)
_PANEL_RATIO = 2.0
_PANELS = 12


def _octaves(vmin: float, vmax: float) -> list[tuple[float, float]]:
    """Consecutive sub-ranges of [vmin, vmax], their ends a factor of 2 apart.

    The inner edges are ``vmax 2**-(k + 1/pi)``: an irrational fraction, so that no
    round speed (where hand-made or rounded gears put their crossings) is an edge.
    """
    lo = max(vmin, vmax / _PANEL_RATIO ** _PANELS)
    edges = [vmax]
    while edges[-1] / _PANEL_RATIO ** (1 / math.pi if len(edges) == 1 else 1) > lo * 1.5:
        edges.append(edges[-1] / _PANEL_RATIO ** (1 / math.pi if len(edges) == 1 else 1))
    edges.append(lo)
    if vmin < lo:
        edges.append(vmin)
    edges = edges[::-1]
    return list(zip(edges[:-1], edges[1:], strict=True))


def _roots(value, rows: np.ndarray, a: float, b: float, degree: int):
    """Roots in [a, b] of ``value(rows, V)``, a polynomial of ``degree`` in V, per row.

    Returns the rows and roots found (one entry per root) and, per entry of
    ``rows``, whether every root there was isolated and refined.
    """
    t, fit = _bernstein_fit(degree)
    m = rows.size
    vals, err = value(np.tile(rows, t.size), np.repeat(a + t * (b - a), m), error=True)
    vals, err = vals.reshape(t.size, m), err.reshape(t.size, m)
    with np.errstate(all="ignore"):
        ok = np.isfinite(vals).all(axis=0) & np.isfinite(err).all(axis=0)
        bern = fit @ np.where(np.isfinite(vals), vals, 0.0)
        # the coefficients' rounding: the values' carried through the fit, and the
        # product's own; a coefficient within it of zero has no sign (the largest over
        # the interval, as the halves of an interval mix its coefficients)
        mag = np.abs(fit) @ np.where(ok, np.abs(vals), 0.0)
        floor = (np.abs(fit) @ np.where(ok, err, 0.0) + ROUNDING * mag).max(axis=0)
    idx, lo, hi, local, isolated = _isolate(bern, floor)
    ok &= isolated
    keep = ok[idx]
    idx, lo, hi, local = idx[keep], lo[keep], hi[keep], local[:, keep]
    root, good = _refine(value, rows[idx], a + lo * (b - a), a + hi * (b - a), local)
    ok[idx[~good]] = False
    keep = ok[idx]
    return rows[idx[keep]], root[keep], ok


def _crossing_table(ct: np.ndarray, found, certain: np.ndarray) -> RouthCrossings:
    """Frequencies and directions of the roots found, laid out one row per system."""
    n, batch = ct.shape[0] - 1, ct.shape[2]
    r = np.concatenate([f[0] for f in found] or [np.zeros(0, int)])
    v = np.concatenate([f[1] for f in found] or [np.zeros(0)])
    hopf = np.concatenate([np.full(f[0].size, f[2]) for f in found] or [np.zeros(0, bool)])
    cr = ct[:, :, r]
    a = _coefficients(cr, v)
    column, decided = routh_column(a, _magnitudes(cr, v))
    with np.errstate(all="ignore"):
        # Routh's auxiliary polynomial r_{n-2} lambda**2 + a_n (r_0 = a_0)
        omega2 = np.where(hopf, a[n] / column[n - 2], 0.0)
    undecided = hopf & (~decided[n - 2] | ~decided[n] | ~np.isfinite(omega2))
    certain[r[undecided]] = False
    keep = ~undecided & ~(hopf & (omega2 < 0))  # omega**2 < 0: a real pair +-mu, no crossing
    r, v, hopf, a, cr = r[keep], v[keep], hopf[keep], a[:, keep], cr[:, :, keep]
    lam = 1j * np.sqrt(np.maximum(omega2[keep], 0.0))
    with np.errstate(all="ignore"):
        # d lambda / dV = -p_V / p_lambda at lambda = i omega (implicit differentiation)
        dp_dlam = sum((n - k) * a[k] * lam ** (n - k - 1) for k in range(n))
        da = (_coefficients(cr[:, 1:] * np.arange(1, cr.shape[1])[None, :, None], v)
              if cr.shape[1] > 1 else np.zeros_like(a))
        dlam = -sum(da[k] * lam ** (n - k) for k in range(n + 1)) / dp_dlam
    slope = dlam.real
    # a crossing with no direction (a tangency, or a double eigenvalue) is not decided
    flat = ~np.isfinite(slope) | ~(np.abs(slope) > SIGN_RTOL * np.abs(dlam))
    certain[r[flat]] = False
    order = np.lexsort((v, r))
    r, v, hopf, lam, slope = r[order], v[order], hopf[order], lam[order], slope[order]
    counts = np.bincount(r, minlength=batch)
    col = np.arange(r.size) - np.repeat(np.cumsum(counts) - counts, counts)
    shape = (batch, int(counts.max(initial=0)))
    speed, freq, slp = (np.full(shape, np.nan) for _ in range(3))
    hop = np.zeros(shape, bool)
    for arr, val in ((speed, v), (freq, lam.imag / (2 * np.pi)), (slp, slope), (hop, hopf)):
        arr[r, col] = val
    return RouthCrossings(speed=speed, frequency=freq, slope=slp, hopf=hop, certain=certain)
