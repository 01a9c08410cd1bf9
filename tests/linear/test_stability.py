"""The stability engine, checked by independent routes.

Routes: the bialternate pencil (production), the Hurwitz-determinant
polynomial (model charpoly), exact rational arithmetic (SymPy), a fine grid
with bisection, and systems with closed-form crossings.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from gearsets import random_values
from scipy.optimize import brentq

from shimmylab import critical_speeds, eigenvalues, load_source
from shimmylab.errors import InputError
from shimmylab.linear.analytic import exact_crossings
from shimmylab.linear.stability import bialternate, critical_speeds_batch
from shimmylab.models import PolyMatrix, Xiao2025, validate_parameters


def test_bialternate_eigenvalues_are_pair_sums(rng):
    for n in (2, 3, 5, 7):
        a = rng.normal(size=(4, n, n))
        b = bialternate(a)
        for k in range(4):
            lam = np.linalg.eigvals(a[k])
            sums = np.array([lam[i] + lam[j] for i in range(n) for j in range(i + 1, n)])
            got = np.linalg.eigvals(b[k])
            # every pair sum appears among the bialternate eigenvalues
            dist = np.abs(sums[:, None] - got[None, :]).min(axis=1)
            assert dist.max() < 1e-9 * (1 + np.abs(sums).max())


def _rotation(alpha: dict[int, float], omega: float) -> PolyMatrix:
    """A(V) = [[alpha(V), -omega], [omega, alpha(V)]]: eigenvalues alpha(V) +- i omega."""
    coeffs = {}
    for k, c in alpha.items():
        coeffs[k] = np.array([[[c, 0.0], [0.0, c]]])
    coeffs.setdefault(0, np.zeros((1, 2, 2)))
    coeffs[0] = coeffs[0] + np.array([[[0.0, -omega], [omega, 0.0]]])
    return PolyMatrix(coeffs)


def test_pair_that_crosses_and_returns_between_grid_points():
    # alpha(V) = -(V - a)(V - b) = -V^2 + (a+b)V - ab: unstable only on (a, b),
    # a window of 0.05 m/s that a 0.1 m/s grid scan misses
    a, b, omega = 100.02, 100.07, 2 * np.pi * 7.5
    poly = _rotation({0: -a * b, 1: a + b, 2: -1.0}, omega)
    grid = np.arange(0, 200.0001, 0.1)
    assert np.all(np.linalg.eigvals(poly(grid[None, :]))[0].real < 0)  # the grid sees nothing
    out = critical_speeds_batch(poly, vmin=0, vmax=200)
    assert out.stable_at_vmin[0]
    assert out.speed[0] == pytest.approx([a, b], rel=1e-12)
    assert out.frequency[0] == pytest.approx([7.5, 7.5], rel=1e-12)
    assert list(out.slope[0] > 0) == [True, False]
    assert out.critical_speed[0] == pytest.approx(a, rel=1e-12)


def test_unstable_at_vmin_then_restabilises():
    # alpha(V) = 3 - 0.1 V: unstable below 30 m/s
    poly = _rotation({0: 3.0, 1: -0.1}, 5.0)
    out = critical_speeds_batch(poly, vmin=0, vmax=100)
    assert not out.stable_at_vmin[0]
    assert out.speed[0] == pytest.approx([30.0], rel=1e-12)
    assert out.slope[0, 0] < 0
    assert np.isnan(out.critical_speed[0])
    assert out.unstable_after[0, 0] == 0


def test_inverse_speed_terms_are_exact():
    # alpha(V) = -1 + 20/V - ... : a 1/V term (yaw damping kappa/V style)
    # alpha = 0.5 - 12.5/V  -> crossing at V = 25, destabilizing
    poly = _rotation({0: 0.5, -1: -12.5}, 3.0)
    out = critical_speeds_batch(poly, vmin=1, vmax=100)
    assert out.speed[0] == pytest.approx([25.0], rel=1e-12)
    assert out.slope[0, 0] > 0


def test_divergence_crossing():
    # real eigenvalues: diag(0.2 V - 8, -1) -> one crosses zero at 40 m/s
    poly = PolyMatrix({0: np.array([[[-8.0, 0.0], [0.0, -1.0]]]),
                       1: np.array([[[0.2, 0.0], [0.0, 0.0]]])})
    out = critical_speeds_batch(poly, vmin=0, vmax=100)
    assert out.speed[0] == pytest.approx([40.0], rel=1e-12)
    assert not out.hopf[0, 0] and out.frequency[0, 0] == 0.0
    assert out.slope[0, 0] == pytest.approx(0.2)


def test_neutral_saddle_is_not_a_crossing():
    # eigenvalues -5 and 0.1 V - 5 ... pair sums zero at V = 100 (lambda = -5, +5)
    # but no eigenvalue is on the imaginary axis there except through divergence at 50
    poly = PolyMatrix({0: np.array([[[-5.0, 0.0], [0.0, -5.0]]]),
                       1: np.array([[[0.0, 0.0], [0.0, 0.1]]])})
    out = critical_speeds_batch(poly, vmin=0, vmax=120)
    assert out.speed[0] == pytest.approx([50.0])
    assert not out.hopf[0].any()


def test_table1_against_exact_rational_route(table1):
    result = critical_speeds(table1, vmin=0, vmax=200)
    exact = exact_crossings(table1, vmin=0, vmax=200)
    assert [c.speed_m_s for c in result.crossings] == pytest.approx(
        [c.speed_m_s for c in exact], rel=1e-10)
    assert [c.frequency_hz for c in result.crossings] == pytest.approx(
        [c.frequency_hz for c in exact], rel=1e-10)


def test_table1_against_grid_bisection(table1):
    """Naive route: max real part on a grid, bisection at each sign change."""
    poly = table1.model.linear_coefficients(table1.values(), table1.options)

    def growth(v: float) -> float:
        return np.linalg.eigvals(poly(np.array([v]))[0]).real.max()

    grid = np.linspace(0.5, 200, 400)
    g = np.array([growth(v) for v in grid])
    roots = [brentq(growth, grid[i], grid[i + 1], xtol=1e-12)
             for i in np.nonzero(np.diff(np.sign(g)))[0]]
    result = critical_speeds(table1, vmin=0, vmax=200)
    assert result.critical_speed_m_s == pytest.approx(roots[0], rel=1e-9)


@pytest.mark.parametrize("tire", ["point", "stretched-string"])
def test_bialternate_and_hurwitz_routes_agree_on_random_sets(table1, rng, tire):
    model = Xiao2025()
    values = random_values(rng, table1.values(), 200)
    opts = {"tire": tire}
    poly = model.linear_coefficients(values, opts)
    charpoly = model.charpoly_speed_coefficients(values, opts)
    vmax = 600.0 if tire == "point" else 3000.0
    a = critical_speeds_batch(poly, vmin=0, vmax=vmax, refine=False)
    b = critical_speeds_batch(poly, vmin=0, vmax=vmax, method="hurwitz", charpoly=charpoly,
                              refine=False)
    assert a.speed.shape == b.speed.shape
    assert np.isfinite(a.speed).sum() > (100 if tire == "point" else 40)  # many crossings
    assert np.array_equal(np.isfinite(a.speed), np.isfinite(b.speed))
    mask = np.isfinite(a.speed)
    assert np.allclose(a.speed[mask], b.speed[mask], rtol=1e-7)
    assert np.allclose(a.frequency[mask], b.frequency[mask], rtol=1e-6)
    assert np.array_equal(a.slope[mask] > 0, b.slope[mask] > 0)
    assert np.array_equal(a.stable_at_vmin, b.stable_at_vmin)


def test_random_sets_against_exact_rationals(table1, rng):
    model = Xiao2025()
    values = random_values(rng, table1.values(), 12)
    poly = model.linear_coefficients(values, table1.options)
    out = critical_speeds_batch(poly, vmin=0, vmax=400)
    for i in range(12):
        one = {k: float(v[i]) for k, v in values.items()}
        gear = table1.with_values(**one)
        exact = exact_crossings(gear, vmin=0, vmax=400)
        got = out.speed[i][np.isfinite(out.speed[i])]
        assert got == pytest.approx([c.speed_m_s for c in exact], rel=1e-9)


def test_directions_and_counts_against_eigenvalues(table1, rng):
    model = Xiao2025()
    values = random_values(rng, table1.values(), 60)
    poly = model.linear_coefficients(values, table1.options)
    out = critical_speeds_batch(poly, vmin=0, vmax=300)
    for i in range(60):
        speeds = out.speed[i][np.isfinite(out.speed[i])]
        edges = np.concatenate([[0.0], speeds, [300.0]])
        mids = 0.5 * (edges[:-1] + edges[1:])
        sub = poly.take(np.array([i]))
        counts = [(np.linalg.eigvals(sub(np.array([v]))[0]).real > 0).sum() for v in mids]
        assert (counts[0] == 0) == out.stable_at_vmin[i]
        assert list(counts[1:]) == list(out.unstable_after[i][:len(speeds)])
        for k, v in enumerate(speeds):
            h = 1e-5 * max(v, 1)
            before = np.linalg.eigvals(sub(np.array([v - h]))[0]).real
            after = np.linalg.eigvals(sub(np.array([v + h]))[0]).real
            moved = (after > 0).sum() - (before > 0).sum()
            assert np.sign(moved) == np.sign(out.slope[i, k])


def test_eigenvalues_modes(table1):
    result = eigenvalues(table1, 60.0)
    assert len(result.eigenvalues) == 3  # two pairs and one real eigenvalue
    full = np.linalg.eigvals(table1.model.linear_coefficients(
        table1.values(), table1.options)(np.array([60.0]))[0])
    for ev in result.eigenvalues:
        assert np.abs(full - ev).min() < 1e-9
    assert result.damping_ratio == pytest.approx(-result.eigenvalues.real /
                                                 np.abs(result.eigenvalues))
    assert result.stable


def test_critical_result_json(table1):
    result = critical_speeds(table1, vmin=0, vmax=200)
    d = result.to_dict()
    assert d["speed_range_m_s"] == [0.0, 200.0]
    assert d["critical_speed_m_s"] == d["crossings"][0]["speed_m_s"]
    assert d["crossings"][0]["direction"] == "destabilizing"


def test_validate_parameters_used_by_batches(table1):
    # a direct check that random sets stay physical
    values = random_values(np.random.default_rng(1), table1.values(), 5)
    batch = table1.model.Parameters.validate_batch(values, where="random")  # the batch route
    for i in range(5):
        row = {k: float(v[i]) for k, v in values.items()}
        p = validate_parameters(table1.model.Parameters, row, where="random")
        assert p.values() == row
        assert p.I > p.m * p.Lcg ** 2  # the cross-field rule both routes check
        assert {k: float(v[i]) for k, v in batch.items()} == row


# ----------------------------------------------------------------- never a silent wrong answer
def _scan_bisect(poly, vmin: float, vmax: float, points: int = 4000) -> list[float]:
    """Independent route: unstable count on a geometric grid, bisection at each change."""

    def count(v: float) -> int:
        return int((np.linalg.eigvals(poly(np.array([v]))[0]).real > 0).sum())

    grid = np.geomspace(max(vmin, 1e-3), vmax, points)
    c = [count(v) for v in grid]
    roots = []
    for i in np.nonzero(np.diff(c))[0]:
        a, b = grid[i], grid[i + 1]
        while b - a > 1e-12 * b:
            mid = 0.5 * (a + b)
            a, b = (mid, b) if count(mid) == c[i] else (a, mid)
        roots.append(0.5 * (a + b))
    return roots


@pytest.mark.parametrize(("method", "vmax"), [
    *((m, v) for m in ("bialternate", "hurwitz", "routh") for v in (1e4, 1e10, 1e12, 1e15)),
    ("general", 1e4), ("general", 1e10), ("general", 1e12)])
def test_wide_speed_ranges_keep_the_answer(table1, method, vmax):
    # class: tolerances and panels relative to vmax; the answer must not depend on it
    # (the general route may instead refuse a range it cannot follow, naming the range)
    try:
        r = critical_speeds(table1, vmax=vmax, method=method, nonlinear=False)
    except InputError as exc:
        assert method == "general" and vmax > 1e10
        assert str(exc).startswith("vmin/vmax (0 to 1e+12 m/s)")
        return
    assert r.stable_at_vmin
    assert r.critical_speed_m_s == pytest.approx(151.60718961, rel=1e-8)
    assert [c.speed_m_s for c in r.crossings][:2] == pytest.approx(
        [151.60718961, 172.02832534], rel=1e-8)
    # the count after the last crossing equals the count computed directly at vmax
    poly = table1.model.linear_coefficients(table1.values(), table1.options)
    direct = (np.linalg.eigvals(poly(np.array([min(vmax, 1e6)]))[0]).real > 0).sum()
    assert r.crossings[-1].unstable_after == direct


def test_wide_range_crossings_against_scan(table1):
    poly = table1.model.linear_coefficients(table1.values(), table1.options)
    roots = _scan_bisect(poly, 0.0, 1e6)
    out = critical_speeds_batch(poly, vmin=0, vmax=1e6)
    assert out.speed[0] == pytest.approx(roots, rel=1e-9)


def test_counts_stay_possible_on_every_route(table1, rng):
    # class: impossible unstable-mode counts (the general route once reported
    # "unstable after 6" for a 5-state model at vmax = 10000)
    model = Xiao2025()
    values = random_values(rng, table1.values(), 8)
    poly = model.linear_coefficients(values, table1.options)
    for method in ("bialternate", "general"):
        out = critical_speeds_batch(poly, vmin=0, vmax=1e4, method=method)
        found = np.isfinite(out.speed)
        assert np.all((out.unstable_after[found] >= 0) & (out.unstable_after[found] <= 5))
        for i in range(8):
            n = found[i].sum()
            last = out.unstable_after[i, n - 1] if n else (0 if out.stable_at_vmin[i] else -1)
            direct = (np.linalg.eigvals(poly.take(np.array([i]))(np.array([1e4]))[0]).real
                      > 0).sum()
            if n or out.stable_at_vmin[i]:
                assert last == direct


def test_general_route_matches_bialternate_at_10000(table1):
    a = critical_speeds(table1, vmax=10000, method="general", nonlinear=False)
    b = critical_speeds(table1, vmax=10000, nonlinear=False)
    assert [c.speed_m_s for c in a.crossings] == pytest.approx(
        [c.speed_m_s for c in b.crossings], rel=1e-8)
    assert [c.unstable_after for c in a.crossings] == [c.unstable_after for c in b.crossings]


def test_post_check_refuses_a_wrong_crossing_list():
    # class: the invariants themselves, fed a crossing list that is wrong
    from shimmylab.linear.stability import _counts, _verify

    poly = _rotation({0: 3.0, 1: -0.1}, 5.0)  # one stabilizing crossing at 30 m/s
    speed = np.array([[30.0, 60.0]])  # a spurious second crossing at 60
    slope = np.array([[-0.1, 0.1]])
    hopf = np.array([[True, True]])
    u0, after = _counts(poly, speed, slope, hopf, 0.0, 100.0)
    problem, near = _verify(poly, speed, slope, hopf, u0, after, 0.0, 100.0)
    assert "computed directly" in problem[0] and 60.0 < near[0] <= 100.0
    # missing crossing: none reported, but unstable at vmin and stable at vmax
    empty = np.zeros((1, 0))
    u0, after = _counts(poly, empty, empty, empty.astype(bool), 0.0, 100.0)
    problem, _ = _verify(poly, empty, empty, empty.astype(bool), u0, after, 0.0, 100.0)
    assert "computed directly" in problem[0]
    # a correct list passes
    speed, slope = np.array([[30.0]]), np.array([[-0.1]])
    u0, after = _counts(poly, speed, slope, hopf[:, :1], 0.0, 100.0)
    problem, _ = _verify(poly, speed, slope, hopf[:, :1], u0, after, 0.0, 100.0)
    assert problem[0] == ""


def test_stiff_brace_converges_to_the_rigid_limit(table1):
    # class: badly scaled problems; resolvable ones converge, the rest are refused
    speeds = [critical_speeds(table1.with_values(K1=k), nonlinear=False).critical_speed_m_s
              for k in (1e12, 1e14, 1e16, 1e18, 1e20)]
    assert speeds == pytest.approx([85.0769] * 5, abs=1e-4)


@pytest.mark.parametrize(("name", "value"), [("K1", 1e50), ("K1", 1e300), ("R", 1e300),
                                             ("m", 1e-300), ("Csh", 1e100), ("Ks", 1e300)])
def test_extreme_parameters_are_refused_naming_them(table1, name, value):
    gear = table1.with_values(**{name: value})
    with pytest.raises(InputError, match=re.escape(f"{name} = {value:g}: ") + ".*conditioning"):
        critical_speeds(gear)


def test_balance_keeps_eigenvalues_and_is_exact(table1, rng):
    from shimmylab.linear.stability import balance

    values = random_values(rng, table1.values(), 20)
    values["K1"] = values["K1"] * 1e8
    poly = Xiao2025().linear_coefficients(values, table1.options)
    bal = balance(poly, 100.0)
    for v in (1.0, 80.0, 300.0):
        a = np.sort_complex(np.linalg.eigvals(poly(np.full(20, v))))
        b = np.sort_complex(np.linalg.eigvals(bal(np.full(20, v))))
        assert np.allclose(a, b, rtol=1e-9, atol=1e-9 * np.abs(a).max())
    # powers of two: scaling back reproduces the coefficients bit for bit
    a0, b0 = poly.coefficients[0], bal.coefficients[0]
    nz = a0 != 0
    assert np.all(np.log2(np.abs(b0[nz] / a0[nz])) % 1 == 0)
    assert np.linalg.norm(bal(np.full(20, 100.0)), axis=(1, 2)).max() < \
        np.linalg.norm(poly(np.full(20, 100.0)), axis=(1, 2)).max()


def test_unresolved_rows_are_flagged_or_raised(table1):
    model = Xiao2025()
    values = {**table1.values(), "K1": np.array([99000.0, 1e50])}
    poly = model.linear_coefficients(values, table1.options)
    with pytest.raises(InputError, match="conditioning"):
        critical_speeds_batch(poly)
    out = critical_speeds_batch(poly, on_unresolved="flag")
    assert list(out.resolved) == [True, False]
    assert out.critical_speed[0] == pytest.approx(151.60718961, rel=1e-9)
    assert np.isnan(out.critical_speed[1]) and "conditioning" in out.problem[1]


def test_speed_zero_on_inverse_speed_models():
    from shimmylab import load_source

    for source in ("thota-5dof", "thota-7dof"):
        with pytest.raises(InputError, match="1/V terms and is not defined at V = 0"):
            eigenvalues(load_source(source), 0.0)


def test_docs_quote_the_refusal(capsys):
    from pathlib import Path

    from shimmylab.cli import run

    text = (Path(__file__).resolve().parents[2] / "docs" / "stability.md").read_text()
    block = re.search(r"\$ shimmylab (critical --set K1=1e50)\n((?:    .*\n)+)", text)
    assert block is not None
    quoted = " ".join(line.strip() for line in block.group(2).splitlines())
    assert run(block.group(1).split()) == 2
    assert capsys.readouterr().err.strip() == quoted


def test_a_route_that_fails_its_checks_is_replaced_and_says_so(table1, monkeypatch):
    # class: routes that disagree with direct eigenvalues; the general route answers
    from shimmylab.linear import stability

    real = stability._route

    def wrong(poly, vmin, vmax, method, charpoly, refine, **kw):
        speed, freq, slope, hopf, over = real(poly, vmin, vmax, method, charpoly, refine, **kw)
        if method != "general":  # drop the second crossing: the counts no longer add up
            speed, freq, slope, hopf = (x[:, :1] for x in (speed, freq, slope, hopf))
        return speed, freq, slope, hopf, over

    monkeypatch.setattr(stability, "_route", wrong)
    r = critical_speeds(table1, nonlinear=False)
    assert "general route" in r.note
    assert [c.speed_m_s for c in r.crossings] == pytest.approx([151.60718961, 172.02832534],
                                                               rel=1e-8)


def test_an_undamped_mode_is_refused_by_name_not_with_a_traceback():
    """thota-7dof with cbeta = 0: its longitudinal mode sits on the imaginary axis at every
    speed, so the Hopf pencil is exactly singular at every shift (LinAlgError, once a
    traceback). The batch flags that configuration alone; the single gear names the mode."""
    gear = load_source("thota-7dof")
    base = gear.values()
    cbeta = np.array([0.0, base["cbeta"], 2 * base["cbeta"]])
    values = {k: np.full(3, v) for k, v in base.items()} | {"cbeta": cbeta}
    poly = gear.model.linear_coefficients(values, gear.options)
    batch = critical_speeds_batch(poly, vmin=2.0, vmax=40.0, on_unresolved="flag")
    assert batch.resolved.tolist() == [False, True, True]
    assert "cannot be resolved" in batch.problem[0]
    for i in (1, 2):  # the other rows as the single-gear route gives them
        one = critical_speeds(gear.with_values(cbeta=float(cbeta[i])), vmin=2.0, vmax=40.0)
        assert batch.speed[i][np.isfinite(batch.speed[i])].tolist() == pytest.approx(
            [c.speed_m_s for c in one.crossings], rel=1e-12)
    # the eigenvalue on the axis, directly: Re = 0 at three speeds, the same 15.5 Hz
    eig = [eigenvalues(gear.with_values(cbeta=0.0), v) for v in (5.0, 20.0, 35.0)]
    on_axis = [e.frequency_hz[np.abs(e.eigenvalues.real) <= e.axis_tol_1_s] for e in eig]
    assert all(f.size == 1 and f[0] == pytest.approx(on_axis[0][0], rel=1e-9) for f in on_axis)
    with pytest.raises(InputError, match=r"a mode stays on the imaginary axis at every speed "
                       rf"\({on_axis[0][0]:.4g} Hz"):
        critical_speeds(gear.with_values(cbeta=0.0), vmin=2.0, vmax=40.0)


@pytest.mark.parametrize("source", ["xiao2025-table1", "xiao2025-table2"])
def test_the_zero_eigenvalue_at_rest_is_marginal_not_a_sign(source):
    """At V = 0 the point-contact tire's invariant gives a zero eigenvalue (conventions.md);
    rounding made it +7.5e-16 (table 1: "UNSTABLE") or -1.9e-12 1/s (table 2: "stable")."""
    gear = load_source(source)
    rest = eigenvalues(gear, 0.0)
    near_zero = np.abs(rest.eigenvalues.real) <= rest.axis_tol_1_s
    assert near_zero.sum() == 1 and np.abs(rest.eigenvalues[near_zero]).max() < 1e-8
    # the invariant of conventions.md: Delta - y - Leff*theta is conserved, so A(0) is
    # singular: its determinant is zero to rounding
    a = gear.model.linear_coefficients(gear.values(), gear.options)(np.array([0.0]))[0]
    lam = np.abs(np.linalg.eigvals(a))
    assert abs(np.linalg.det(a)) <= 1e-9 * np.prod(np.sort(lam)[1:])
    assert rest.verdict == "marginal" and not rest.stable
    assert rest.to_dict()["verdict"] == "marginal"
    rolling = eigenvalues(gear, 60.0)
    assert rolling.verdict == "stable" and rolling.stable
    assert eigenvalues(load_source("xiao2025-table1"), 160.0).verdict == "unstable"


def test_an_unknown_route_is_an_input_error_naming_method():
    gear = load_source("xiao2025-table1")
    with pytest.raises(InputError, match=r"^method: 'x' is not a route"):
        critical_speeds(gear, method="x")
    with pytest.raises(InputError, match=r"^method: 'x' is not a route"):
        critical_speeds_batch(gear.model.linear_coefficients(gear.values(), gear.options),
                              method="x")


# ------------------------------------------------------------------ the batch API's input
def test_batch_of_mismatched_arrays_names_the_parameters_and_shapes():
    import shimmylab as sl

    gear = sl.load()
    with pytest.raises(InputError) as exc:
        gear.critical(Csh=np.array([1.0, 2.0]), Lg=np.array([0.5, 0.6, 0.7]))
    assert str(exc.value) == ("values: Csh has shape (2,), Lg has shape (3,): the arrays must "
                              "have one shape (or be scalars)")
    for bad, shown in (([[1.0, 2.0], [3.0]], "[[1.0, 2.0], [3.0]]"), (np.array(["a", "b"]),
                                                                       "array(['a', 'b']")):
        with pytest.raises(InputError, match=re.escape(f"values: Csh must be a number or an "
                                                       f"array of numbers of one shape (got "
                                                       f"{shown}")):
            gear.critical(Csh=bad)
    # the validator every batch route shares names them too (not numpy's argument numbers)
    values = {**gear.values(), "Csh": np.ones(2), "Ks": np.ones(3) * 1e5}
    with pytest.raises(InputError) as exc:
        Xiao2025.Parameters.validate_batch(values, where="design point")
    assert str(exc.value) == ("design point: Ks has shape (3,), Csh has shape (2,): the arrays "
                              "must have one shape (or be scalars)")
    assert "arg " not in str(exc.value)



@pytest.mark.parametrize("changed, message", [
    ({"Csh": np.array([60.0, 90.0]), "Lg": np.array([0.5, 0.6, 0.7])},
     "values: Csh has shape (2,), Lg has shape (3,): the arrays must have one shape (or be "
     "scalars)"),
    # numpy would broadcast these to (2, 3); a batch is elementwise, never an outer product
    ({"Csh": np.array([[60.0], [90.0]]), "Lg": np.array([[0.5, 0.6, 0.7]])},
     "values: Csh has shape (2, 1), Lg has shape (1, 3): the arrays must have one shape (or be "
     "scalars)"),
    ({"Csh": [[60.0, 90.0], [70.0]]}, "values: Csh must be a number or an array of numbers of "
     "one shape (got [[60.0, 90.0], [70.0]])"),
    ({"Csh": "abc"}, "values: Csh must be a number or an array of numbers of one shape (got "
     "'abc')"),
    ({"Csh": "80"}, "values: Csh must be a number or an array of numbers of one shape (got "
     "'80')"),
])
def test_the_table_and_the_validator_refuse_a_batch_alike(changed, message):
    """critical_speeds_table (linear.batch), gear.critical and ParameterSet.validate_batch
    (the route of sweeps and studies) apply one rule with one message."""
    import shimmylab as sl
    from shimmylab.linear.batch import critical_speeds_table

    gear = sl.load()
    full = {**changed, **{k: v for k, v in gear.values().items() if k not in changed}}
    routes = (lambda: critical_speeds_table(gear, changed), lambda: gear.critical(**changed),
              lambda: Xiao2025.Parameters.validate_batch(full, where="values"))
    for route in routes:
        with pytest.raises(InputError) as exc:
            route()
        assert str(exc.value) == message


def test_the_table_and_the_validator_accept_a_batch_alike():
    """Arrays of one shape with scalars broadcast: both routes give the same values, and the
    table's rows are the elements (checked against single-gear critical speeds)."""
    import shimmylab as sl
    from shimmylab.linear.batch import critical_speeds_table

    gear = sl.load()
    changed = {"Csh": np.array([[60.0], [90.0]]), "Lg": 0.55}
    full = {**changed, **{k: v for k, v in gear.values().items() if k not in changed}}
    checked = Xiao2025.Parameters.validate_batch(full, where="values")
    table = critical_speeds_table(gear, changed)
    assert table.shape == (2, 1) and checked["Lg"].shape == (2, 1)
    assert np.array_equal(table.dataset["Csh"].values, checked["Csh"].ravel())
    assert np.array_equal(table.dataset["Lg"].values, checked["Lg"].ravel())
    single = [critical_speeds(gear.replace(Csh=c, Lg=0.55)).critical_speed_m_s
              for c in (60.0, 90.0)]
    assert np.allclose(table.critical_speed_m_s.ravel(), single, rtol=1e-9, equal_nan=True)

def test_batch_keeps_the_input_shape():
    import shimmylab as sl

    gear = sl.load()
    csh = np.array([[40.0, 80.0, 120.0], [60.0, 100.0, 140.0]])
    lg = np.array([[0.5, 0.6, 0.7], [0.45, 0.55, 0.65]])
    table = gear.critical(Csh=csh, Lg=lg, H1=0.2)
    assert table.shape == (2, 3)
    assert table.critical_speed_m_s.shape == (2, 3) == table.critical_frequency_hz.shape
    assert table.dataset.sizes["config"] == 6  # the dataset stays the flat table
    assert table.dataset.attrs["input_shape"] == [2, 3]
    # element (i, j) is the gear with those values, by the single-gear route
    for i in range(2):
        for j in range(3):
            one = gear.critical(Csh=float(csh[i, j]), Lg=float(lg[i, j]), H1=0.2,
                                nonlinear=False)
            want = one.critical_speed_m_s
            got = table.critical_speed_m_s[i, j]
            assert (np.isnan(got) if want is None else got == pytest.approx(want, rel=1e-9))
    # the flat table is the C-order of the same
    np.testing.assert_array_equal(table.dataset.critical_speed.values,
                                  table.critical_speed_m_s.ravel())
    np.testing.assert_array_equal(table.dataset.Csh.values, csh.ravel())
    # a 1-D table keeps its length
    assert gear.critical(Csh=np.array([50.0, 100.0])).critical_speed_m_s.shape == (2,)


# -- result conversions: the same numbers as to_dict -----------------------------------------
_CROSSING_COLUMNS = ["speed_m_s", "frequency_hz", "direction", "kind", "slope_1_m",
                     "unstable_after", "criticality", "lyapunov_coefficient", "mode"]


def _missing(x) -> bool:
    return x is None or (isinstance(x, float) and np.isnan(x))


@pytest.mark.parametrize("nonlinear", [True, False])
def test_critical_result_frame_and_dataset_hold_the_numbers_of_to_dict(table1, nonlinear):
    import json

    result = critical_speeds(table1, vmin=0, vmax=200, nonlinear=nonlinear)
    d = result.to_dict()
    frame = result.to_pandas()
    assert list(frame.columns) == _CROSSING_COLUMNS
    assert list(frame.index) == [1, 2] and frame.index.name == "crossing"
    assert len(frame) == len(d["crossings"]) == 2
    for (_, row), want in zip(frame.iterrows(), d["crossings"], strict=True):
        for col in _CROSSING_COLUMNS:
            if _missing(want[col]):
                assert _missing(row[col]), col
            else:
                assert row[col] == want[col], col
    assert frame["speed_m_s"].min() == d["critical_speed_m_s"]
    assert frame["lyapunov_coefficient"].isna().all() is not nonlinear
    units = frame.attrs.pop("units")  # column -> unit (docs/conventions.md); the rest to_dict
    assert units["speed_m_s"] == "m/s" and units["crossing"] == "1"
    assert frame.attrs == {k: v for k, v in d.items() if k != "crossings"}
    ds = result.to_xarray()
    assert ds.to_dataframe().equals(frame)
    assert {n: ds[n].attrs.get("units") for n in ("speed_m_s", "frequency_hz", "slope_1_m")} \
        == {"speed_m_s": "m/s", "frequency_hz": "Hz", "slope_1_m": "1/m"}
    assert ds.attrs["speed_range_m_s"] == d["speed_range_m_s"]  # the name of to_dict
    assert ds.attrs["critical_speed_m_s"] == d["critical_speed_m_s"]
    assert json.loads(result.to_json()) == d


def test_critical_result_without_crossings_is_an_empty_frame(table1):
    result = critical_speeds(table1, vmin=0, vmax=50)
    assert result.to_dict()["crossings"] == []
    frame = result.to_pandas()
    assert frame.empty and list(frame.columns) == _CROSSING_COLUMNS
    assert frame["speed_m_s"].dtype == float
    ds = result.to_xarray()
    assert ds.sizes["crossing"] == 0 and np.isnan(ds.attrs["critical_speed_m_s"])


def test_eigen_result_frame_dataset_and_json_hold_the_numbers_of_to_dict(table1):
    import json

    result = eigenvalues(table1, 60.0)
    d = result.to_dict()
    frame = result.to_pandas()
    assert list(frame.columns) == ["real_1_s", "imag_rad_s", "frequency_hz", "damping_ratio",
                                   "label", "dominant"]
    assert list(frame.index) == [1, 2, 3] and frame.index.name == "mode"
    for (_, row), want in zip(frame.iterrows(), d["modes"], strict=True):
        for col in frame.columns:
            assert row[col] == want[col], col
    # the frame's own columns agree with each other: f = Im / (2 pi), zeta = -Re / |lambda|
    assert frame["frequency_hz"].to_numpy() == pytest.approx(
        np.abs(frame["imag_rad_s"].to_numpy()) / (2 * np.pi), rel=1e-15)
    assert frame["damping_ratio"].to_numpy() == pytest.approx(
        -frame["real_1_s"] / np.hypot(frame["real_1_s"], frame["imag_rad_s"]), rel=1e-12)
    units = frame.attrs.pop("units")  # column -> unit (docs/conventions.md); the rest to_dict
    assert units["real_1_s"] == "1/s" and units["label"] == "1"
    assert frame.attrs == {k: v for k, v in d.items() if k != "modes"}
    ds = result.to_xarray()
    assert ds.to_dataframe().equals(frame)
    assert ds["real_1_s"].attrs["units"] == "1/s" and ds["imag_rad_s"].attrs["units"] == "rad/s"
    assert ds.attrs["speed_m_s"] == 60.0 and ds.attrs["verdict"] == d["verdict"]
    text = result.to_json()
    assert json.loads(text) == d and json.loads(result.to_json(indent=None)) == d
    assert "\n" not in result.to_json(indent=None)


@pytest.mark.parametrize(("name", "value"), [("Ks", 1e200), ("m", 1e-320)])
def test_check_precision_refuses_as_critical_does(table1, name, value):
    from shimmylab.linear.stability import check_precision

    gear = table1.with_values(**{name: value})
    with pytest.raises(InputError) as critical:
        critical_speeds(gear)
    with pytest.raises(InputError) as checked:
        check_precision(gear)
    assert str(checked.value) == str(critical.value)
    assert "double precision" in str(checked.value)
    assert f": {name} = {value:g}: " in str(checked.value)


def test_check_precision_passes_a_good_gear_and_returns_its_linearisation(table1):
    from shimmylab.linear.stability import check_precision, linearise

    poly = check_precision(table1)
    a = linearise(table1)
    assert poly.coefficients.keys() == a.coefficients.keys()
    assert all(np.array_equal(poly.coefficients[k], a.coefficients[k]) for k in a.coefficients)
