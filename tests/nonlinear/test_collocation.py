"""Limit cycles by orthogonal collocation, each number checked by an independent route.

* The condensed linear algebra against one sparse LU of the whole bordered
  Jacobian.
* The thota-5dof branch against AUTO-07p's (tests/data/auto, computed from
  equations written independently in Fortran): amplitude 1e-6, period 1e-8,
  nontrivial multipliers 1e-7 at AUTO's labelled speeds.
* Against shimmylab's single shooting (variational equations integrated by
  DOP853) at the same speeds: amplitude, period, multipliers.
* Against the Hopf normal form near the Hopf point.
* Convergence under mesh refinement.
* Bifurcations of cycles: none on thota-5dof although its leading multiplier
  switches between a real one and a complex pair (the trap of AUTO's ISP = 2/4);
  on the seed model with a Coulomb damper, two torus points, confirmed by
  shooting (the pair outside the unit circle between them); the detector on
  constructed multiplier sequences for every kind.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from shimmylab import critical_speeds, load_source
from shimmylab.cli import run
from shimmylab.errors import InputError
from shimmylab.linear.hopf import lyapunov_coefficient
from shimmylab.models.field import GearField
from shimmylab.nonlinear import collocation as C
from shimmylab.nonlinear.collocation import (
    continue_collocation,
    detect_bifurcations,
    orbit_at,
)
from shimmylab.nonlinear.orbits import (
    BRANCH_ENDS,
    _arclength_newton,
    bifurcation,
    continue_orbits,
    hopf_points_in_parameter,
)

DATA = Path(__file__).resolve().parents[1] / "data" / "auto"
HOPF = 9.708345009          # thota-5dof, m/s (AUTO: 9.708345009)


# ------------------------------------------------------------------ helpers
def auto_rows(labelled: bool = True) -> list[dict]:
    lines = (DATA / "cycles_thota-5dof.csv").read_text().splitlines()
    rows = list(csv.DictReader(ln for ln in lines if not ln.startswith("#")))
    out = []
    for r in rows:
        d = {}
        for k, v in r.items():
            try:
                d[k] = float(v)
            except ValueError:
                d[k] = v
        out.append(d)
    return [r for r in out if r["type"] == "UZ"] if labelled else out


def auto_multipliers(row: dict) -> np.ndarray:
    mu = np.array([complex(row[f"mu{i}_re"], row[f"mu{i}_im"]) for i in range(1, 6)])
    return np.delete(mu, np.argmin(np.abs(mu - 1.0)))


def match_error(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance from a multiplier of ``a`` to the nearest one of ``b``."""
    return float(max(np.min(np.abs(b - z)) for z in a))


def shooting_orbit(gear, orbit, s: float):
    """shimmylab's single shooting at the speed s, started from the collocation orbit's peak."""
    t = np.linspace(0.0, orbit.period, 4001)
    x = orbit(t)
    k, eq = orbit.state, orbit.equilibrium
    x0 = x[np.argmax(np.abs(x[:, k] - eq[k]))]
    field_ = GearField(gear)
    n = field_.n
    tangent = np.zeros(n + 2)
    tangent[-1] = 1.0
    res = _arclength_newton(field_, np.concatenate([x0, [orbit.period, s]]), tangent,
                            np.ones(n + 2), k)
    assert res is not None, f"shooting did not converge at s = {s}"
    z, mult, sol = res
    # the phase condition x0_k' = 0 puts an extremum of x_k at t = 0; the model is odd
    # in the shimmy state, so |x_k - eq_k| peaks there (and at T/2)
    return {"amplitude": float(np.max(np.abs(sol.y[k] - eq[k]))), "period": float(z[n]),
            "s": float(z[n + 1]), "multipliers": np.asarray(mult)}


@pytest.fixture(scope="module")
def gear5():
    return load_source("thota-5dof")


@pytest.fixture(scope="module")
def branch5(gear5):
    return continue_collocation(gear5, HOPF, s_range=(0.5, 100.0), steps=400)


@pytest.fixture(scope="module")
def coulomb():
    gear = load_source(sets=["Tc=1"], options={"damper": "coulomb"})
    vh = critical_speeds(gear, vmax=160).crossings[0].speed_m_s
    return gear, continue_collocation(gear, vh, amplitude_max=0.3, steps=20, s_range=(60, 160))


# ------------------------------------------------------------------ linear algebra
def test_condensed_solve_equals_one_sparse_lu(gear5):
    """Condensation of parameters + reduced splu against splu of the whole bordered matrix."""
    from scipy.sparse.linalg import splu

    solver, q, period, _nf = C._setup(gear5, HOPF, "V", None, 4)
    rng = np.random.default_rng(1)
    ms = C._Mesh(np.sort(np.r_[0.0, rng.random(29), 1.0]), solver.basis, solver.n)
    tau = ms.times(solver.basis)
    phi = np.real(q[None, :] * np.exp(2j * np.pi * tau)[:, None])
    z = np.concatenate([(0.05 * phi).ravel(), [period, 12.0]])
    row = rng.random(ms.nu + 2)
    res, jac = solver.system(ms, z, solver.phase_row(ms, phi), row, 0.3)
    whole = jac.sparse()
    direct = splu(whole.tocsc()).solve(res)
    for rhs, expect in ((res, direct), (np.r_[np.zeros(ms.nu), 0.0, 1.0], None)):
        x = jac.factor(rhs).solve(rhs)
        assert np.abs(whole @ x - rhs).max() < 1e-12 * max(1.0, np.abs(x).max())
        if expect is not None:
            assert x == pytest.approx(expect, rel=1e-9, abs=1e-12)
    # the residual's derivative: the Jacobian against central differences in three directions
    for _ in range(3):
        d = rng.standard_normal(ms.nu + 2) * np.r_[np.full(ms.nu, 1e-6), 1e-8, 1e-6]
        plus, _ = solver.system(ms, z + d, solver.phase_row(ms, phi), row, 0.3, False)
        minus, _ = solver.system(ms, z - d, solver.phase_row(ms, phi), row, 0.3, False)
        assert (plus - minus) / 2 == pytest.approx(whole @ d, rel=1e-6, abs=1e-14)


def test_monodromy_is_the_product_of_interval_transfers(branch5, gear5):
    """The monodromy of the collocation Jacobian against shooting's variational equations."""
    from shimmylab.nonlinear.orbits import _flow

    o = orbit_at(gear5, branch5, 20.0)
    x0 = o.points[0]
    _xt, mono, _sv, _sol = _flow(GearField(gear5), x0, o.period, 20.0)
    solver, *_ = C._setup(gear5, HOPF, "V", None, 4)
    ms = C._Mesh(o.mesh, solver.basis, solver.n)
    z = np.concatenate([o.points[:-1].ravel(), [o.period, o.s]])
    assert solver.monodromy(ms, z) == pytest.approx(mono, abs=1e-7 * np.abs(mono).max())


# ------------------------------------------------------------------ thota-5dof branch
def test_branch_runs_hopf_to_hopf_stable_and_without_bifurcations(branch5, gear5):
    b = branch5
    hopf = [c.speed_m_s for c in critical_speeds(gear5, vmin=0.5, vmax=100).crossings]
    assert b.s[0] == pytest.approx(HOPF, abs=1e-6)
    assert b.end == "reached the equilibrium" and C.ENDS == BRANCH_ENDS
    assert b.s[-1] == pytest.approx(hopf[-1], abs=0.05) and b.s[-1] < hopf[-1]
    assert np.all(np.diff(b.s) > 0)
    assert all(o.stable for o in b.orbits)
    assert 0.1169 < b.amplitude.max() < 0.1172
    # the trap: the leading nontrivial multiplier is real, then a complex pair, then real
    # again (near 11.5 and 41.5 m/s) - no multiplier crosses the unit circle, no bifurcation
    lead = [o.multipliers[1] for o in b.orbits[1:]]
    kinds = ["c" if abs(m.imag) > 1e-6 else "r" for m in lead]
    switches = [i for i in range(1, len(kinds)) if kinds[i] != kinds[i - 1]]
    assert len(switches) == 2
    assert 10.5 < b.s[1 + switches[0]] < 13.0 and 40.0 < b.s[1 + switches[1]] < 44.0
    assert b.bifurcations == []
    # every orbit: the trivial multiplier is 1
    assert all(abs(o.multipliers[0] - 1) < 1e-6 for o in b.orbits)


def test_orbits_at_auto_speeds(branch5, gear5):
    """AUTO-07p's labelled orbits: amplitude 1e-6, period 1e-8, multipliers 1e-7."""
    rows = auto_rows()
    assert len(rows) == 14
    for ref in rows:
        o = orbit_at(gear5, branch5, ref["speed_m_s"])
        assert o.s == pytest.approx(ref["speed_m_s"], rel=1e-12)
        assert o.amplitude == pytest.approx(ref["amplitude_rad"], rel=1e-6)
        assert o.period == pytest.approx(ref["period_s"], rel=1e-8)
        assert match_error(auto_multipliers(ref), o.multipliers[1:]) < 1e-7


def test_branch_orbits_against_auto_interpolated(branch5):
    """The continuation's own orbits on AUTO's branch (cubic spline of amplitude^2, period)."""
    from scipy.interpolate import CubicSpline

    ref = auto_rows(labelled=False)
    v = np.array([r["speed_m_s"] for r in ref])
    amp2 = CubicSpline(v, np.array([r["amplitude_rad"] for r in ref]) ** 2)
    per = CubicSpline(v, np.array([r["period_s"] for r in ref]))
    s, a = branch5.s, branch5.amplitude
    inside = (s > v[0]) & (s < v[-1]) & (a > 1e-3)
    assert inside.sum() >= 20
    assert a[inside] == pytest.approx(np.sqrt(amp2(s[inside])), rel=1e-5)
    assert branch5.period[inside] == pytest.approx(per(s[inside]), rel=1e-6)


@pytest.mark.parametrize("speed", [10.0, 20.0, 40.0, 55.0])
def test_against_shooting(branch5, gear5, speed):
    o = orbit_at(gear5, branch5, speed)
    sh = shooting_orbit(gear5, o, speed)
    assert sh["s"] == pytest.approx(speed, rel=1e-12)
    assert o.amplitude == pytest.approx(sh["amplitude"], rel=1e-6)
    assert o.period == pytest.approx(sh["period"], rel=1e-8)
    nontrivial = np.delete(sh["multipliers"], np.argmin(np.abs(sh["multipliers"] - 1)))
    assert match_error(nontrivial, o.multipliers[1:]) < 1e-6
    assert match_error(o.multipliers[1:], nontrivial) < 1e-6


def test_normal_form_near_the_hopf_point(branch5, gear5):
    """amplitude = 2 |q_k| sqrt(-slope (V - V_H) / (omega l1)), exact as V -> V_H."""
    nf = lyapunov_coefficient(gear5, HOPF)
    near = [o for o in branch5.orbits if o.amplitude < 0.01 and o.s < 10.0]
    assert len(near) >= 4
    err = [abs(nf.amplitude(o.s, o.state) / o.amplitude - 1) for o in near]
    assert max(err) < 0.02
    assert err[0] < 1e-3                                  # the first orbit, 3e-5 rad
    # the error of the normal form is O(amplitude^2): err / a^2 stays bounded
    ratio = [e / o.amplitude ** 2 for e, o in zip(err, near, strict=True) if o.amplitude > 1e-3]
    assert max(ratio) < 3 * min(ratio)


def test_mesh_refinement_converges(branch5, gear5):
    """At 20 m/s, against 160 intervals: amplitude ~h^5 (between mesh points), period and
    multipliers ~h^8 (superconvergence at the mesh points); adapted and uniform meshes."""
    ref = orbit_at(gear5, branch5, 20.0, ntst=160)
    for mesh in ("adapted", "uniform"):
        orbs = {n: orbit_at(gear5, branch5, 20.0, ntst=n, mesh=mesh) for n in (10, 20, 40)}
        da = {n: abs(o.amplitude / ref.amplitude - 1) for n, o in orbs.items()}
        dt = {n: abs(o.period / ref.period - 1) for n, o in orbs.items()}
        dm = {n: np.abs(o.multipliers - ref.multipliers).max() for n, o in orbs.items()}
        assert da[10] > 8 * da[20] > 64 * da[40] and da[20] < 1e-7
        assert dt[10] > 50 * dt[20] and dt[20] < 1e-10
        assert dm[10] > 50 * dm[20] and dm[20] < 1e-8
    # NTST = 50 (the default) and NCOL = 4: below 1e-9 everywhere on the branch (AUTO: 1e-9)
    assert abs(orbit_at(gear5, branch5, 20.0).amplitude / ref.amplitude - 1) < 1e-9


def test_mesh_doubled_where_the_trivial_multiplier_is_off(gear5):
    """The trivial multiplier is exactly 1 for the exact orbit: its distance from 1 is the
    discretisation's error indicator, and the mesh is doubled where it exceeds trivial_tol."""
    kw = dict(s_range=(0.5, 100.0), steps=400, ntst=6)
    coarse = continue_collocation(gear5, HOPF, trivial_tol=1.0, **kw)       # never refined
    fine = continue_collocation(gear5, HOPF, **kw)                          # trivial_tol 1e-7
    assert coarse.ntst == 6 and coarse.trivial_error > 1e-6
    assert fine.ntst > 6 and fine.trivial_error <= 1e-7
    assert {len(o.mesh) - 1 for o in fine.orbits} <= {6, 12, 24, 48}

    def error(branch):
        return max(abs(orbit_at(gear5, branch, r["speed_m_s"]).amplitude / r["amplitude_rad"] - 1)
                   for r in auto_rows())

    assert error(fine) < 1e-6 < error(coarse)


@pytest.mark.slow
def test_freeplay_folds_on_refined_meshes():
    """The seed model with a freeplay damper (b = 5 mrad): a sharp law, NTST = 50 is far off
    (trivial multiplier 4e-3 from 1); the refined branch's two folds are those of a branch
    computed on 400 intervals from the start."""
    gear = load_source(sets=["b=0.005"], options={"damper": "freeplay"})
    (vh,) = [c.speed_m_s for c in critical_speeds(gear, vmin=160, vmax=170).crossings]
    auto = continue_collocation(gear, vh, steps=30, s_range=(100, 250))
    fixed = continue_collocation(gear, vh, steps=30, s_range=(100, 250), ntst=400)
    assert auto.ntst == 400 and auto.trivial_error < 1e-3
    folds = [[c.s for c in b.bifurcations if c.kind == "fold"] for b in (auto, fixed)]
    assert len(folds[0]) == 2 and folds[0] == pytest.approx(folds[1], rel=1e-6)


def test_adapted_mesh_equidistributes(branch5):
    """The mesh of an orbit far from the Hopf point is not uniform and ends at 0 and 1."""
    o = branch5.orbits[len(branch5.orbits) // 2]
    h = np.diff(o.mesh)
    assert o.mesh[0] == 0.0 and o.mesh[-1] == 1.0 and np.all(h > 0)
    assert h.max() / h.min() > 1.2
    assert len(o.mesh) == C.NTST + 1 and o.points.shape == (C.NTST * C.NCOL + 1, 5)
    assert o.points[0] == pytest.approx(o.points[-1])
    # the polynomial is the orbit: x' = f(x) T between the collocation points too
    f = GearField(load_source("thota-5dof"))
    t = np.linspace(0, o.period, 7)[1:-1]
    dt = 1e-6 * o.period
    for ti in t:
        deriv = (o(ti + dt) - o(ti - dt)) / (2 * dt)
        assert deriv == pytest.approx(f.f(o(ti), o.s), rel=1e-4, abs=1e-5)


# ------------------------------------------------------------------ bifurcations
def _seq(values):
    return [np.array(v, dtype=complex) for v in values]


def test_detector_on_constructed_multipliers():
    s = np.arange(6.0)
    amp = np.linspace(0.01, 0.06, 6)
    period = np.full(6, 0.1)
    # a real multiplier and a complex pair passing each other in modulus: nothing
    swap = _seq([[1, 0.98, 0.96 * np.exp(2j), 0.96 * np.exp(-2j)],
                 [1, 0.97, 0.965 * np.exp(2j), 0.965 * np.exp(-2j)],
                 [1, 0.96, 0.97 * np.exp(2j), 0.97 * np.exp(-2j)],
                 [1, 0.95, 0.97 * np.exp(2.05j), 0.97 * np.exp(-2.05j)],
                 [1, 0.96, 0.96 * np.exp(2.1j), 0.96 * np.exp(-2.1j)],
                 [1, 0.97, 0.95 * np.exp(2.1j), 0.95 * np.exp(-2.1j)]])
    assert detect_bifurcations(s, amp, period, swap) == []
    # a complex pair through |mu| = 1 between orbits 2 and 3 (at 2.25): one torus
    r = [0.97, 0.98, 0.99, 1.03, 1.05, 1.06]
    tor = _seq([[1, 0.5, ri * np.exp(1j), ri * np.exp(-1j)] for ri in r])
    (b, i), = detect_bifurcations(s, amp, period, tor)
    assert (b.kind, i) == ("torus", 2) and b.s == pytest.approx(2.25)
    assert not b.located and b.amplitude == pytest.approx(0.0325)
    # a pair that becomes two real multipliers on its way through +1 (as near a fold): no torus
    split = _seq([[1, 0.5, r * np.exp(1j * a), r * np.exp(-1j * a)]
                  for r, a in ((0.97, 0.2), (0.98, 0.1), (0.99, 0.05))]
                 + [[1, 0.5, hi, lo] for hi, lo in ((1.1, 0.93), (1.2, 0.9), (1.3, 0.88))])
    assert [(b.kind, i) for b, i in detect_bifurcations(s, amp, period, split)] == \
        [("branch point", 2)]
    # a real multiplier through -1 between orbits 3 and 4 (at 3.5)
    pd = _seq([[1, 0.5, m] for m in (-0.7, -0.8, -0.9, -0.95, -1.05, -1.2)])
    (b, i), = detect_bifurcations(s, amp, period, pd)
    assert (b.kind, i) == ("period doubling", 3) and b.s == pytest.approx(3.5)
    # a real multiplier through +1: a fold if the tangent's s-component turns, else a branch point
    bp = _seq([[1, 0.5, m] for m in (0.9, 0.95, 0.98, 1.01, 1.05, 1.1)])
    (b, i), = detect_bifurcations(s, amp, period, bp)
    assert (b.kind, i) == ("branch point", 2)
    ds = np.array([1.0, 0.6, 0.2, -0.2, -0.6, -1.0])
    (b, i), = detect_bifurcations(s, amp, period, bp, ds=ds)
    assert (b.kind, i) == ("fold", 2) and b.s == pytest.approx(2.5)
    # without tangents: the turning point of s along the branch (parabola vertex)
    sf = 3.0 - (np.arange(6.0) - 2.3) ** 2
    (b, _i), = [x for x in detect_bifurcations(sf, amp, period, bp) if x[0].kind == "fold"]
    assert b.s == pytest.approx(3.0)


def test_torus_points_on_the_coulomb_branch_confirmed_by_shooting(coulomb):
    """The seed model with a Coulomb damper (Tc = 1 N m): on its unstable subcritical branch
    of small (friction-smoothing) cycles a complex pair leaves the unit circle and comes back."""
    gear, b = coulomb
    kinds = [c.kind for c in b.bifurcations]
    assert kinds == ["torus", "torus"]
    for c in b.bifurcations:
        assert c.located
        pair = c.multipliers[np.abs(c.multipliers.imag) > 1e-6]
        assert len(pair) == 2 and np.abs(pair) == pytest.approx([1.0, 1.0], abs=1e-7)
    hi, lo = (c.s for c in b.bifurcations)
    assert 120 < hi < 128 and 93 < lo < 100
    # between them, shooting finds the same pair outside the unit circle
    for s, outside in ((110.0, True), (140.0, False)):
        o = orbit_at(gear, b, s)
        sh = shooting_orbit(gear, o, s)
        assert o.amplitude == pytest.approx(sh["amplitude"], rel=1e-6)
        assert match_error(sh["multipliers"], o.multipliers) < 1e-6
        pair = sh["multipliers"][np.abs(sh["multipliers"].imag) > 1e-6]
        assert bool(np.all(np.abs(pair) > 1)) == outside


@pytest.fixture(scope="module")
def kpsi_branch(gear5):
    """thota-5dof at 20 m/s against the torsional stiffness, from its Hopf point near 412 kN m."""
    (hopf,) = hopf_points_in_parameter(gear5, "kpsi", 3e5, 4.3e5, 20.0)
    return continue_collocation(gear5, hopf, param="kpsi", speed=20.0, steps=56,
                                s_range=(25000.0, 5e5))


def test_torus_and_fold_in_the_torsional_stiffness(gear5, kpsi_branch):
    """Softening the torsion spring at 20 m/s: a torus point, then a fold of cycles; each
    located by its own test function and checked by another route."""
    b = kpsi_branch
    assert [(c.kind, c.located) for c in b.bifurcations] == [("torus", True), ("fold", True)]
    torus, fold = b.bifurcations
    assert 25000 < fold.s < torus.s < 35000
    pair = torus.multipliers[np.abs(torus.multipliers.imag) > 1e-6]
    assert np.abs(pair) == pytest.approx([1.0, 1.0], abs=1e-7)
    # located by the tangent's s-component; independently, a real multiplier is 1 there
    real = fold.multipliers[1:][np.abs(fold.multipliers[1:].imag) < 1e-12].real
    assert np.min(np.abs(real - 1)) < 1e-5
    # the turning point: s is smallest there along the branch
    assert fold.s <= b.s.min() + 1e-6 * fold.s
    # down to the fold: stable above the torus point, unstable below it
    down = slice(0, int(np.argmin(b.s)))
    stable, s_down = np.array([o.stable for o in b.orbits])[down], b.s[down]
    assert stable[s_down > torus.s + 100].all() and not stable[s_down < torus.s - 100].any()
    # shooting (at 20 m/s on the gear with that stiffness): the pair outside the unit circle
    # between the torus point and the fold, inside above the torus point
    for kp, outside in ((31000.0, True), (34000.0, False)):
        o = orbit_at(gear5, b, kp, param="kpsi", speed=20.0)
        sh = shooting_orbit(gear5.with_values(kpsi=kp), o, 20.0)
        assert o.amplitude == pytest.approx(sh["amplitude"], rel=1e-6)
        assert match_error(sh["multipliers"], o.multipliers) < 1e-6
        mu = sh["multipliers"][np.abs(sh["multipliers"].imag) > 1e-6]
        assert bool(np.all(np.abs(mu) > 1)) == outside
    # past the fold the branch comes back: two orbits at one stiffness, both found by shooting
    kp = fold.s + 200.0
    lower = orbit_at(gear5, b, kp, param="kpsi", speed=20.0, amplitude=fold.amplitude - 0.01)
    upper = orbit_at(gear5, b, kp, param="kpsi", speed=20.0, amplitude=fold.amplitude + 0.01)
    assert lower.amplitude < fold.amplitude < upper.amplitude
    for o in (lower, upper):
        assert shooting_orbit(gear5.with_values(kpsi=kp), o, 20.0)["amplitude"] == \
            pytest.approx(o.amplitude, rel=1e-6)


# ------------------------------------------------------------------ the public routes
def test_continue_orbits_methods_agree(gear5):
    """continue_orbits(method=...): the shooting branch's orbits, at its own speeds, on the
    collocation branch."""
    col = continue_orbits(gear5, HOPF, amplitude_max=0.115, steps=40, method="collocation")
    assert col.method == "collocation" and col.bifurcations == [] and col.stable.all()
    assert col.end == "amplitude cap"
    sh = continue_orbits(gear5, HOPF, amplitude_max=0.115, steps=15, method="shooting")
    assert sh.method == "shooting" and sh.bifurcations == [] and sh.stable.all()
    branch = continue_collocation(gear5, HOPF, amplitude_max=0.115, steps=40)
    assert branch.amplitude == pytest.approx(col.amplitude, rel=1e-12)
    checked = 0
    for v, a, t, m in zip(sh.speed, sh.amplitude, sh.period, sh.multipliers, strict=True):
        if a < 1e-4:
            continue
        o = orbit_at(gear5, branch, v)
        # near the Hopf point a ~ sqrt(V - V_H): at a fixed speed the amplitude is
        # ill-conditioned, da/a = dV / (2 (V - V_H)); the two routes' Hopf points agree to
        # 1e-9 m/s (shooting integrates at rtol 1e-9)
        rel = abs(o.amplitude / a - 1)
        assert rel * 2 * (v - HOPF) < 2e-9
        if a > 5e-3:
            assert rel < 1e-6
            checked += 1
        assert o.period == pytest.approx(t, rel=1e-10)
        assert match_error(np.delete(m, np.argmin(np.abs(m - 1))), o.multipliers[1:]) < 1e-6
    assert checked >= 3


def test_bad_method_refused(gear5):
    with pytest.raises(InputError, match="^method: "):
        continue_orbits(gear5, HOPF, method="spectral")
    with pytest.raises(InputError, match="^method: "):
        bifurcation(gear5, start=9.0, stop=12.0, method="spectral")


def test_cli_method_option(capsys, tmp_path):
    out = tmp_path / "b.csv"
    code = run(["bifurcation", "thota-5dof", "--range", "9.71:56.19", "--out", str(out),
                "--method", "collocation"])
    text = capsys.readouterr().out
    assert code == 0
    rows = list(csv.DictReader(out.open()))

    def column(name):   # "speed_m_s" or "speed [m/s]"
        key = next(k for k in rows[0] if k.split(" [")[0] == name or k.startswith(name + "_"))
        return [r[key] for r in rows]

    v = np.array(column("speed"), float)
    assert v.min() == pytest.approx(9.71, abs=1e-9)          # solved exactly at the range end
    assert "ended: range end" in text and "torus" not in text
    assert all(x in ("true", "1", "True") for x in column("stable"))
    code = run(["bifurcation", "thota-5dof", "--range", "9:12", "--out", str(out),
                "--method", "spectral"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: --method: ")


def test_a_branch_by_collocation_imports_neither_xarray_nor_scipy_integrate():
    """A limit-cycle branch needs neither (0.5 s of imports: the process would be slower than
    AUTO-07p's whole run); datasets and the shooting route import them where used."""
    import json
    import subprocess
    import sys

    code = """
import json, sys
from shimmylab import load_source
from shimmylab.nonlinear.orbits import continue_orbits
b = continue_orbits(load_source("thota-5dof"), 9.70835, steps=4)
print(json.dumps({"orbits": len(b.speed),
                  "modules": [m for m in ("xarray", "pandas", "scipy.integrate")
                              if m in sys.modules]}))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["orbits"] >= 2 and out["modules"] == []
