"""Benchmark: exact critical-speed engine against a naive grid-and-bisection baseline.

Run:  python benchmarks/critical_speed.py [--batch 10000] [--baseline 20]

Measured in the same run:
* baseline: eigenvalues on a 0.1 m/s grid from 0 to 200 m/s (one
  ``numpy.linalg.eigvals`` call per grid speed, as a hand-written script does),
  then bisection (``scipy.optimize.brentq``, xtol 1e-10) at each sign change of
  the largest real part; also a stronger baseline that evaluates the whole
  grid in one batched eigvals call;
* the exact engine (bialternate pencil), one configuration at a time;
* the exact engine on a batch of configurations at once, by the bialternate
  route (``critical_speeds_batch``'s default) and by the Routh route
  (``model_crossings``, the engine of tables, sweeps, maps and uncertainty:
  the characteristic polynomial elementwise over the batch, checked against
  eigenvalues of A(V); building the linearisations and polynomials is timed
  with it).
Accuracy: every batch result is compared with the roots of the Hurwitz
determinant polynomial H_4(V) (the "hurwitz" route), the two batch routes with
each other and, for a sample, with exact rational arithmetic (SymPy).

Times are wall clock and CPU (``time.process_time``; the machine may be shared,
so CPU is the steadier figure), the best of ``--repeat`` runs of each;
run with one BLAS thread (``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1``) for
figures comparable with the single-threaded loop. The batch is also timed
without its post-checks (``check=False``) and split by stage (the best of ``--repeat``),
with every LAPACK call it makes (eigenvalues, solves, SVDs) counted by matrix size.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from shimmylab import load_source
from shimmylab.linear.analytic import exact_crossings
from shimmylab.linear.stability import critical_speeds_batch, model_crossings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from gearsets import random_values  # noqa: E402

VMAX = 200.0


def baseline_loop(poly) -> float:
    grid = np.arange(0.0, VMAX + 1e-9, 0.1)

    def growth(v: float) -> float:
        return np.linalg.eigvals(poly(np.array([v]))[0]).real.max()

    g = np.array([growth(v) for v in grid[1:]])  # V = 0 is marginal (zero eigenvalue)
    for i in np.nonzero((g[:-1] < 0) & (g[1:] > 0))[0]:
        return brentq(growth, grid[i + 1], grid[i + 2], xtol=1e-10)
    return np.nan


def baseline_grid(poly) -> float:
    grid = np.arange(0.1, VMAX + 1e-9, 0.1)
    g = np.linalg.eigvals(poly(grid[None, :]))[0].real.max(axis=1)

    def growth(v: float) -> float:
        return np.linalg.eigvals(poly(np.array([v]))[0]).real.max()

    for i in np.nonzero((g[:-1] < 0) & (g[1:] > 0))[0]:
        return brentq(growth, grid[i], grid[i + 1], xtol=1e-10)
    return np.nan


class Clock:
    """Wall and CPU seconds of a block."""

    def __enter__(self) -> Clock:
        self.t, self.c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc) -> None:
        self.wall, self.cpu = time.perf_counter() - self.t, time.process_time() - self.c


STAGES = ("balance", "_pencil_roots", "_classify", "_counts", "_verify")


def stages(poly) -> tuple[dict[str, float], dict[str, list[float]]]:
    """CPU seconds of the engine's stages on ``poly`` (the batch), and its eigen-solves.

    Stages: balancing, the pencils (companions and their eigenvalues), the candidates
    (checks at the pencil roots, Newton refinement), the unstable count just above vmin,
    the post-check; "other" is the rest (the bialternate product, sorting and
    de-duplicating the crossings, the finiteness checks). Eigen-solves: matrix size ->
    [matrices, CPU seconds] of every LAPACK call the batch makes (``eigvals``, ``solve``,
    ``svd``, ``cond``: an inverse), labelled by kind.
    """
    from shimmylab.linear import stability as st

    spent: dict[str, float] = {}
    solves: dict[str, list[float]] = {}
    originals = {name: getattr(st, name) for name in STAGES}
    lapack = {name: getattr(np.linalg, name) for name in ("eigvals", "solve", "svd", "cond")}

    active: list[str] = []  # a stage called inside another (balancing in the post-check)
    #                         counts as part of the outer one

    def timed(name):
        def run(*a, **k):
            if active:
                return originals[name](*a, **k)
            active.append(name)
            c = time.process_time()
            try:
                return originals[name](*a, **k)
            finally:
                spent[name] = spent.get(name, 0.0) + time.process_time() - c
                active.pop()
        return run

    def counted(name):
        def run(a, *rest, **k):
            c = time.process_time()
            try:
                return lapack[name](a, *rest, **k)
            finally:
                m = a.shape[-1]
                key = f"{name} {m}x{m}" + (f" ({rest[0].shape[-1]} rhs)"
                                           if name == "solve" else "")
                entry = solves.setdefault(key, [0, 0.0])
                entry[0] += int(np.prod(a.shape[:-2]))
                entry[1] += time.process_time() - c
        return run

    try:
        for name in originals:
            setattr(st, name, timed(name))
        for name in lapack:
            setattr(np.linalg, name, counted(name))
        c = time.process_time()
        critical_speeds_batch(poly, vmin=0, vmax=VMAX)
        spent["total"] = time.process_time() - c
    finally:
        for name, f in originals.items():
            setattr(st, name, f)
        for name, f in lapack.items():
            setattr(np.linalg, name, f)
    return spent, solves


def _same_crossings(a, b) -> tuple[bool, float, float]:
    """Whether two batch results have the same crossings (kind, direction, count after),
    and the largest relative differences of their speeds and frequencies."""
    w = max(a.speed.shape[1], b.speed.shape[1])

    def pad(x, fill):
        return np.pad(x, ((0, 0), (0, w - x.shape[1])), constant_values=fill)

    sa, sb = pad(a.speed, np.nan), pad(b.speed, np.nan)
    found = np.isfinite(sa)
    same = (np.array_equal(found, np.isfinite(sb))
            and np.array_equal(a.stable_at_vmin, b.stable_at_vmin)
            and np.array_equal(pad(a.hopf, False)[found], pad(b.hopf, False)[found])
            and np.array_equal(pad(a.unstable_after, 0)[found], pad(b.unstable_after, 0)[found]))
    if not found.any():
        return same, 0.0, 0.0
    fa, fb = pad(a.frequency, np.nan)[found], pad(b.frequency, np.nan)[found]
    return (same, float(np.max(np.abs(sa[found] - sb[found]) / sb[found])),
            float(np.max(np.abs(fa - fb) / np.maximum(fb, 1e-300))))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=10000)
    ap.add_argument("--baseline", type=int, default=20, help="configurations for the baselines")
    ap.add_argument("--exact", type=int, default=20, help="configurations checked with SymPy")
    ap.add_argument("--repeat", type=int, default=3, help="batch runs (the best is kept)")
    args = ap.parse_args()

    gear = load_source("xiao2025-table1")
    model, opts = gear.model, gear.options
    rng = np.random.default_rng(7)
    values = random_values(rng, gear.values(), args.batch, spread=2.0)
    model.linear_coefficients(gear.values(), opts)  # compile (SymPy -> numpy) once
    model.charpoly_speed_coefficients(gear.values(), opts)

    def sub(i: int) -> dict:
        return {k: v[i] for k, v in values.items()}

    nb = min(args.baseline, args.batch)
    polys = [model.linear_coefficients(sub(i), opts) for i in range(nb)]
    loops, grids, singles = [], [], []
    for _ in range(args.repeat):  # the best of --repeat, as for the batch
        with Clock() as k:
            base = [baseline_loop(p) for p in polys]
        loops.append(k)
        with Clock() as k:
            base_grid = [baseline_grid(p) for p in polys]
        grids.append(k)
        with Clock() as k:
            single = [critical_speeds_batch(model.linear_coefficients(sub(i), opts), vmin=0,
                                            vmax=VMAX).critical_speed[0] for i in range(nb)]
        singles.append(k)
    k_loop, k_grid, k_single = (min(ks, key=lambda k: k.cpu) for ks in (loops, grids, singles))
    runs, bare, fast = [], [], []
    for _ in range(args.repeat):
        with Clock() as k:
            poly = model.linear_coefficients(values, opts)
            batch = critical_speeds_batch(poly, vmin=0, vmax=VMAX)
        runs.append(k)
        with Clock() as k:
            critical_speeds_batch(model.linear_coefficients(values, opts), vmin=0, vmax=VMAX,
                                  check=False)
        bare.append(k)
        with Clock() as k:  # the studies' engine: linearisations, polynomials, crossings
            routh = model_crossings(model, values, opts, vmin=0, vmax=VMAX)
        fast.append(k)
    crit = batch.critical_speed
    split, solves = min((stages(poly) for _ in range(args.repeat)), key=lambda x: x[0]["total"])
    # per configuration [s]: wall and CPU
    t_loop, c_loop = k_loop.wall / nb, k_loop.cpu / nb
    t_grid, c_grid = k_grid.wall / nb, k_grid.cpu / nb
    t_single, c_single = k_single.wall / nb, k_single.cpu / nb
    t_batch = min(k.wall for k in runs) / args.batch
    c_batch = min(k.cpu for k in runs) / args.batch
    t_bare = min(k.wall for k in bare) / args.batch
    c_bare = min(k.cpu for k in bare) / args.batch
    t_fast = min(k.wall for k in fast) / args.batch
    c_fast = min(k.cpu for k in fast) / args.batch

    charpoly = model.charpoly_speed_coefficients(values, opts)
    ref = critical_speeds_batch(poly, vmin=0, vmax=VMAX, method="hurwitz", charpoly=charpoly,
                                refine=False)
    both = np.isfinite(crit) & np.isfinite(ref.critical_speed)
    same_set = np.array_equal(np.isfinite(crit), np.isfinite(ref.critical_speed))
    rel = np.abs(crit[both] - ref.critical_speed[both]) / ref.critical_speed[both]
    routes = _same_crossings(batch, routh)

    exact_err = []
    for i in range(min(args.exact, args.batch)):
        ex = [c.speed_m_s for c in exact_crossings(gear.with_values(
            **{k: float(v) for k, v in sub(i).items()}), vmin=0, vmax=VMAX)]
        for result in (batch, routh):
            got = result.speed[i][np.isfinite(result.speed[i])]
            if len(ex) != len(got):
                exact_err.append(np.inf)
            elif ex:
                exact_err.append(float(np.max(np.abs(np.array(ex) - got) / np.array(ex))))

    agree = [abs(a - b) / b for a, b in zip(single + base_grid, base + base, strict=True)
             if np.isfinite(b) and np.isfinite(a)]
    print(f"configurations: batch {args.batch}, baselines {nb}")
    print("per configuration [ms]                       wall         CPU")
    for label, w, c in (("baseline, grid loop + bisection", t_loop, c_loop),
                        ("baseline, batched grid + bisect", t_grid, c_grid),
                        ("exact engine, one at a time", t_single, c_single),
                        ("exact engine, batch", t_batch, c_batch),
                        ("exact engine, batch, no post-checks", t_bare, c_bare),
                        ("exact engine, batch, Routh route", t_fast, c_fast)):
        print(f"  {label:40} {w * 1e3:10.4f}  {c * 1e3:10.4f}")
    print(f'speed-up of routh batch over loop   : {t_loop / t_fast:8.0f} x wall, '
          f"{c_loop / c_fast:.0f} x CPU (target >= 2000)")
    print(f"  answered by the Routh route       : {int(routh.by_routh.sum())} of {args.batch} "
          f"(the rest by the bialternate route)")
    print(f"speed-up of batch over grid loop    : {t_loop / t_batch:8.0f} x wall, "
          f"{c_loop / c_batch:.0f} x CPU")
    print(f"  without the post-checks           : {t_loop / t_bare:8.0f} x wall, "
          f"{c_loop / c_bare:.0f} x CPU")
    print(f"speed-up of batch over batched grid : {t_grid / t_batch:8.0f} x wall, "
          f"{c_grid / c_batch:.0f} x CPU")
    print(f"speed-up of single over grid loop   : {t_loop / t_single:8.0f} x wall, "
          f"{c_loop / c_single:.0f} x CPU")
    total = split.pop("total")
    names = {"balance": "balancing", "_pencil_roots": "pencils", "_classify": "candidates + Newton",
             "_counts": "count above vmin", "_verify": "post-checks"}
    print("batch CPU by stage [ms per configuration]: "
          + ", ".join(f"{names[k]} {v / args.batch * 1e3:.4f}" for k, v in split.items())
          + f", other {(total - sum(split.values())) / args.batch * 1e3:.4f}"
          + f" (total {total / args.batch * 1e3:.4f})")
    print("batch LAPACK calls per configuration: matrices, CPU [ms]")
    for key, (count, cpu) in sorted(solves.items(), key=lambda kv: -kv[1][1]):
        if count:
            print(f"  {key:28} {count / args.batch:6.3f}  {cpu / args.batch * 1e3:.4f}"
                  f"  ({cpu / count * 1e6:.2f} us each)")
    lapack = sum(cpu for _, cpu in solves.values())
    print(f"  all LAPACK calls: {lapack / args.batch * 1e3:.4f} ms, "
          f"{lapack / total:.0%} of the batch")
    print(f"configurations with a critical speed: {int(np.isfinite(crit).sum())} of {args.batch}")
    print(f"batch vs Hurwitz polynomial roots: same configurations {same_set}, "
          f"max relative difference {rel.max():.2e} (target <= 1e-9)")
    print(f"routh batch vs bialternate batch: same crossings {routes[0]}, "
          f"max relative difference {routes[1]:.2e} (speed), {routes[2]:.2e} (frequency)")
    print(f"both batches vs exact rationals ({len(exact_err) // 2} configurations): "
          f"max relative difference {max(exact_err, default=0):.2e}")
    print(f"baselines vs exact engine: max relative difference {max(agree, default=0):.2e}")


if __name__ == "__main__":
    main()
