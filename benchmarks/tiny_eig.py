"""Benchmark: what one unstable-eigenvalue count of a 5 x 5 matrix costs, three ways.

Run:  python benchmarks/tiny_eig.py [--batch 10000]

The batch engine (``critical_speeds_batch``) spends most of its time in LAPACK
calls on tiny matrices (``benchmarks/critical_speed.py`` counts them); this
measures the floor of one such call and the one alternative that avoids the
call for the post-check's unstable counts, on the very matrices the post-check
looks at (the seed gear's 10,000 random configurations of that benchmark):

* ``numpy.linalg.eigvals`` on the stack (one batched ``dgeev`` per matrix);
* ``scipy.linalg.lapack.dgeev`` called once per matrix from Python (the LAPACK
  routine plus the wrapper's overhead);
* the count from the characteristic polynomial (Faddeev-LeVerrier on the stack,
  with coefficient bounds from the same recursion on ``|A|``) and the Routh
  array's first column, taken as *sure* only where no coefficient or Routh entry
  has lost its digits to cancellation and the Routh counts of ``p(s)``,
  ``p(s + delta)`` and ``p(s - delta)`` agree (no root within ``delta = 1e-6
  ||A||`` of the axis). Where it is sure it equals the eigenvalue count (checked
  here); the engine would still need eigenvalues everywhere else.

Printed: microseconds per matrix (CPU, the best of ``--repeat``), the share of
check points where the polynomial count is sure, and the cost per configuration
of counting the post-check's points either way.

Where numba is installed (it is not a project dependency), also: the LAPACK
routines ``dgeev`` runs for eigenvalues only (``dgebal``, ``dgehd2``,
``dlahqr``), called from a compiled loop through ``scipy.linalg.cython_lapack``
with no Python or numpy overhead, stage by stage, and whether their eigenvalues
equal numpy's bit for bit: what the routine itself costs, not its wrapper.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.linalg.lapack import dgeev

from shimmylab import load_source
from shimmylab.linear.stability import _LOW_PROBES, balance, critical_speeds_batch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from gearsets import random_values  # noqa: E402

RELATIVE_FLOOR, STRIP = 1e-8, 1e-6


def charpoly(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """det(sI - A) coefficients (highest power first) and bounds of their terms."""
    m, n, _ = a.shape
    eye, mag = np.eye(n), np.abs(a)
    c, b = np.ones((m, n + 1)), np.ones((m, n + 1))
    mk = mabs = None
    for k in range(1, n + 1):
        am, aabs = (a, mag) if mk is None else (a @ mk, mag @ mabs)
        c[:, k] = -np.einsum("kii->k", am) / k
        b[:, k] = np.einsum("kii->k", aabs) / k
        mk, mabs = am + c[:, k, None, None] * eye, aabs + b[:, k, None, None] * eye
    return c, b


def routh(c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sign changes of the Routh first column, and where no entry is cancellation noise."""
    m, width = c.shape[0], c.shape[1] // 2 + 1
    prev, cur = np.zeros((m, width)), np.zeros((m, width))
    prev[:, :c[:, 0::2].shape[1]], cur[:, :c[:, 1::2].shape[1]] = c[:, 0::2], c[:, 1::2]
    first, sure = [prev[:, 0], cur[:, 0]], np.ones(m, bool)
    with np.errstate(all="ignore"):
        for _ in range(c.shape[1] - 2):
            ratio = prev[:, 0] / cur[:, 0]
            nxt = np.zeros((m, width))
            nxt[:, :-1] = prev[:, 1:] - ratio[:, None] * cur[:, 1:]
            sure &= np.abs(nxt[:, 0]) > RELATIVE_FLOOR * (np.abs(prev[:, 1])
                                                          + np.abs(ratio * cur[:, 1]))
            first.append(nxt[:, 0])
            prev, cur = cur, nxt
        col = np.stack(first, axis=1)
    sure &= np.isfinite(col).all(axis=1) & (col != 0).all(axis=1)
    return np.sum(np.signbit(col[:, 1:]) != np.signbit(col[:, :-1]), axis=1), sure


def shifted(c: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Coefficients of p(s + delta) (Taylor shift by repeated synthetic division)."""
    c = c.copy()
    n = c.shape[1] - 1
    for i in range(n):
        for j in range(1, n + 1 - i):
            c[:, j] += delta * c[:, j - 1]
    return c


def polynomial_count(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c, b = charpoly(a)
    delta = STRIP * np.abs(a).sum(axis=(-2, -1))
    count, sure = routh(c)
    sure &= np.all(np.abs(c) > RELATIVE_FLOOR * b, axis=1)
    for p in (shifted(c, delta), shifted(c, -delta)):
        k, ok = routh(p)
        sure &= ok & (k == count)
    return count, sure


def check_points(batch) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows, speeds and whether a low probe, of the post-check's points that are not already
    known eigenvalues: the two low probes, the points between crossings and vmax (as
    ``_verify`` places them)."""
    speed, vmin, vmax = batch.speed, batch.vmin, batch.vmax
    first = np.where(np.isfinite(speed[:, 0]), speed[:, 0], vmax)
    pts = [vmin + f * (first - vmin) for f in _LOW_PROBES]
    for k in range(speed.shape[1]):
        nxt = speed[:, k + 1] if k + 1 < speed.shape[1] else np.full(len(speed), np.nan)
        pts.append(np.where(np.isfinite(speed[:, k]),
                            np.where(np.isfinite(nxt), 0.5 * (speed[:, k] + nxt), vmax), np.nan))
    pts.append(np.where(np.isfinite(speed[:, 0]), np.nan, vmax))
    p = np.stack(pts, axis=1)
    rows, cols = np.nonzero(np.isfinite(p))
    return rows, p[rows, cols], cols < len(_LOW_PROBES)


def lapack_stages(a: np.ndarray, repeat: int) -> None:
    """Time dgebal, dgehd2 and dlahqr on the stack from a numba loop (cumulative stages)."""
    try:
        import ctypes

        import numba
        from numba.extending import get_cython_function_address
    except ImportError:
        print("numba not installed: the LAPACK stage split is skipped")
        return

    def routine(name: str, nargs: int):
        address = get_cython_function_address("scipy.linalg.cython_lapack", name)
        return ctypes.CFUNCTYPE(None, *([ctypes.c_void_p] * nargs))(address)

    dgebal, dgehd2, dlahqr = routine("dgebal", 8), routine("dgehd2", 8), routine("dlahqr", 14)

    @numba.njit
    def run(a, stages, out):  # stages: 0 copy only, 1 + dgebal, 2 + dgehd2, 3 + dlahqr
        m, n, _ = a.shape
        h = np.empty((n, n))
        scale, tau, work = np.empty(n), np.empty(n), np.empty(n)
        wr, wi, z = np.empty(n), np.empty(n), np.empty(1)
        ii = np.zeros(8, np.int32)  # n, ilo, ihi, info, ldh, wantt, wantz, 1
        job = np.array([ord("B")], np.uint8)
        for k in range(m):
            for i in range(n):
                for j in range(n):
                    h[j, i] = a[k, i, j]  # column-major for Fortran
            ii[0], ii[1], ii[2], ii[4], ii[5], ii[6], ii[7] = n, 1, n, n, 0, 0, 1
            if stages >= 1:
                dgebal(job.ctypes, ii[0:].ctypes, h.ctypes, ii[4:].ctypes, ii[1:].ctypes,
                       ii[2:].ctypes, scale.ctypes, ii[3:].ctypes)
            if stages >= 2:
                dgehd2(ii[0:].ctypes, ii[1:].ctypes, ii[2:].ctypes, h.ctypes, ii[4:].ctypes,
                       tau.ctypes, work.ctypes, ii[3:].ctypes)
            if stages >= 3:
                dlahqr(ii[5:].ctypes, ii[6:].ctypes, ii[0:].ctypes, ii[1:].ctypes, ii[2:].ctypes,
                       h.ctypes, ii[4:].ctypes, wr.ctypes, wi.ctypes, ii[7:].ctypes,
                       ii[7:].ctypes, z.ctypes, ii[7:].ctypes, ii[3:].ctypes)
                for i in range(n):
                    out[k, i] = complex(wr[i], wi[i]) if ii[3] == 0 else complex(np.nan, np.nan)

    out = np.empty(a.shape[:2], complex)
    names = ["copy into a Fortran array", "+ dgebal (balancing)",
             "+ dgehd2 (Hessenberg reduction)", "+ dlahqr (double-shift QR)"]
    print(f"LAPACK stages from a compiled loop (numba {numba.__version__}), cumulative:")
    for stages, name in enumerate(names):
        run(a[:2], stages, out[:2])  # compile
        t = best(lambda stages=stages: run(a, stages, out), repeat) / len(a)
        print(f"  {name:34s} {t * 1e6:6.2f} us per matrix")
    same = np.sort_complex(out) == np.sort_complex(np.linalg.eigvals(a))
    print(f"  eigenvalues equal to numpy's bit for bit at {same.all(axis=1).mean():.1%} "
          f"of the matrices")


def best(f, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        c = time.process_time()
        f()
        times.append(time.process_time() - c)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    gear = load_source("xiao2025-table1")
    values = random_values(np.random.default_rng(7), gear.values(), args.batch, spread=2.0)
    poly = gear.model.linear_coefficients(values, gear.options)
    result = critical_speeds_batch(poly, vmin=0, vmax=200)
    rows, speeds, low = check_points(result)
    a = np.ascontiguousarray(balance(poly, 100.0).take(rows)(speeds))
    m = len(a)
    t_numpy = best(lambda: np.linalg.eigvals(a), args.repeat) / m
    few = [np.asfortranarray(x) for x in a[:2000]]
    t_scipy = best(lambda: [dgeev(x, compute_vl=0, compute_vr=0) for x in few], args.repeat)
    t_scipy /= len(few)
    t_poly = best(lambda: polynomial_count(a), args.repeat) / m
    count, sure = polynomial_count(a)
    truth = np.sum(np.linalg.eigvals(a).real > 0, axis=1)
    per = m / args.batch
    print(f"check points: {m} ({per:.2f} per configuration), 5 x 5, balanced")
    print(f"  numpy.linalg.eigvals on the stack     {t_numpy * 1e6:6.2f} us per matrix")
    print(f"  scipy dgeev, one call per matrix      {t_scipy * 1e6:6.2f} us per matrix")
    print(f"  characteristic polynomial + Routh     {t_poly * 1e6:6.2f} us per matrix")
    print(f"polynomial count sure at {sure.mean():.1%} of the points, "
          f"{int((count[sure] != truth[sure]).sum())} of them differing from the eigenvalues")
    print(f"  sure at the low probes {sure[low].mean():.1%}, "
          f"elsewhere {sure[~low].mean():.1%}")
    print(f"post-check counts per configuration: eigenvalues {per * t_numpy * 1e3:.4f} ms; "
          f"polynomial, then eigenvalues where not sure "
          f"{per * (t_poly + (1 - sure.mean()) * t_numpy) * 1e3:.4f} ms")
    lapack_stages(a, args.repeat)


if __name__ == "__main__":
    main()
