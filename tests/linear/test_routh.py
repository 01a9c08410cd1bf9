"""The characteristic-polynomial (Routh) route, checked by independent routes.

Routes: polynomial roots (numpy) for the Routh counts, the Hurwitz determinant by LU
(numpy), the bialternate route on the same batches, exact rationals (SymPy), and
hand-built systems whose crossings are known in closed form (their characteristic
polynomial computed here with SymPy, independently of the models' code).
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp
from gearsets import random_values

from shimmylab import critical_speeds, load_source
from shimmylab.linear import routh
from shimmylab.linear.analytic import exact_crossings
from shimmylab.linear.batch import critical_speeds_table
from shimmylab.linear.routh import (
    ROUNDING,
    clear_count,
    routh_column,
    routh_crossings,
    unstable_count,
)
from shimmylab.linear.stability import (
    PANEL_RATIO,
    UnresolvedError,
    _hurwitz_matrix,
    critical_speeds_batch,
)
from shimmylab.models import PolyMatrix, Xiao2025


def charpoly_of(poly: PolyMatrix) -> np.ndarray:
    """``det(lambda I - A(V))`` of every system, exactly (SymPy), as (B, n + 1, D + 1)."""
    lam, v = sp.symbols("lambda V")
    degree = max(poly.coefficients)
    out = np.zeros((poly.batch, poly.n + 1, degree * poly.n + 1))
    for b in range(poly.batch):
        a = sum((sp.Matrix(poly.coefficients[k][b].tolist()).applyfunc(sp.nsimplify) * v ** k
                 for k in poly.coefficients), sp.zeros(poly.n, poly.n))
        p = sp.Poly(sp.expand((lam * sp.eye(poly.n) - a).det()), lam, v)
        for (i, j), c in p.terms():
            out[b, poly.n - i, j] = float(c)
    return out


def rotation(alpha: dict[int, float], omega: float, third: float = -3.0) -> PolyMatrix:
    """A(V) = [[alpha(V), -omega], [omega, alpha(V)]] and a damped third state."""
    coeffs = {k: np.array([[[c, 0.0, 0.0], [0.0, c, 0.0], [0.0, 0.0, 0.0]]])
              for k, c in alpha.items()}
    coeffs.setdefault(0, np.zeros((1, 3, 3)))
    coeffs[0] = coeffs[0] + np.array([[[0.0, -omega, 0.0], [omega, 0.0, 0.0],
                                       [0.0, 0.0, third]]])
    return PolyMatrix(coeffs)


def same_answer(a, b, rtol=1e-9) -> None:
    """Two batch results agree: crossings, kinds, directions, counts, speeds, frequencies."""
    assert np.array_equal(a.resolved, b.resolved)
    assert np.array_equal(a.stable_at_vmin[a.resolved], b.stable_at_vmin[b.resolved])
    width = max(a.speed.shape[1], b.speed.shape[1])

    def pad(x, fill):
        return np.pad(x, ((0, 0), (0, width - x.shape[1])), constant_values=fill)[a.resolved]

    sa, sb = pad(a.speed, np.nan), pad(b.speed, np.nan)
    found = np.isfinite(sa)
    assert np.array_equal(found, np.isfinite(sb))
    assert sa[found] == pytest.approx(sb[found], rel=rtol)
    assert pad(a.frequency, np.nan)[found] == pytest.approx(pad(b.frequency, np.nan)[found],
                                                            rel=1e-7, abs=1e-9)
    assert np.array_equal(pad(a.slope, np.nan)[found] > 0, pad(b.slope, np.nan)[found] > 0)
    assert np.array_equal(pad(a.hopf, False)[found], pad(b.hopf, False)[found])
    assert np.array_equal(pad(a.unstable_after, 0)[found], pad(b.unstable_after, 0)[found])


def test_routh_count_is_the_number_of_roots_in_the_right_half_plane(rng):
    for n in range(2, 9):
        for _ in range(40):
            re = rng.uniform(-3, 3, n)
            re[np.abs(re) < 0.05] = 0.3  # clear of the axis: every sign decided
            roots = re.astype(complex)
            for i in range(0, n - 1, 2):  # complex pairs
                roots[i] += 1j * abs(rng.normal(0, 4)) + 0.1j
                roots[i + 1] = np.conj(roots[i])
            a = np.real(np.poly(roots)) * rng.uniform(0.1, 10)
            count, decided = unstable_count(a)
            assert decided
            assert count == np.sum(roots.real > 0)


def test_routh_count_is_not_decided_with_roots_on_the_axis():
    a = np.real(np.poly([1j * 2.0, -1j * 2.0, -1.0, -2.0]))  # +-2i: H_3 = 0
    _, decided = unstable_count(a)
    assert not decided
    count, decided = unstable_count(np.real(np.poly([0.0, -1.0, -2.0])))  # a_n = 0
    assert not decided


def _exact_column(a):
    """Routh's first column in 60-digit arithmetic (mpmath), of the doubles ``a``."""
    import mpmath

    with mpmath.workdps(60):
        a = [mpmath.mpf(float(x)) for x in a]
        n = len(a) - 1
        top, mid = a[0::2], a[1::2]
        col = [top[0], mid[0]]
        for _ in range(n - 1):
            ratio = top[0] / mid[0]
            new = [top[j + 1] - ratio * mid[j + 1] if j + 1 < len(mid) else top[j + 1]
                   for j in range(len(top) - 1)]
            top, mid = mid, new
            col.append(new[0])
        return [float(x) for x in col]


@pytest.mark.parametrize("n", [6, 8])
def test_routh_rounding_bound_holds_after_a_cancelled_pivot(rng, n):
    # r_2 cancels to 1e-8.5 .. 1e-3 of its size (and, for n = 8, r_4 too): every later
    # entry inherits the doubt of the ratio by it; each entry must lie within its
    # bound (ROUNDING times its size) of the exact value (60 digits), and a decided one
    # have the exact sign
    trials = 300
    a = 10 ** rng.uniform(-1, 1, size=(n + 1, trials))
    c = 10 ** rng.uniform(-8.5, -3, trials) * rng.choice([-1, 1], trials)
    a[3] = a[1] * a[2] / a[0] * (1 + c)
    if n == 8:
        first, _ = routh._routh(a, None, bounds=False)
        a[5] = a[5] + first[4] * (first[3] / first[4]) * 10 ** rng.uniform(-8, -3, trials)
    column, size = routh._routh(a, None)
    _, decided = routh_column(a)
    checked = 0
    worst = 0.0
    for t in range(trials):
        exact = _exact_column(a[:, t])
        for k in range(n + 1):
            worst = max(worst, abs(column[k, t] - exact[k]) / (ROUNDING * size[k, t]))
            if decided[k, t]:
                assert np.sign(column[k, t]) == np.sign(exact[k])
                checked += 1
    assert worst <= 1.0
    assert checked > trials * n // 2


def test_count_clear_of_a_band_about_the_axis(rng):
    for _ in range(300):
        n = int(rng.integers(2, 8))
        roots = rng.normal(0, 2, n) + 0j
        for i in range(0, n - 1, 2):
            roots[i] += 1j * rng.uniform(0.1, 5)
            roots[i + 1] = np.conj(roots[i])
        a = np.real(np.poly(roots))[:, None]
        band = 10 ** rng.uniform(-3, 0)
        count, decided = clear_count(a, np.abs(a), np.array([band]))
        inside = np.abs(roots.real) <= band * 1.001
        outside = np.abs(roots.real) > band * 1.01
        if inside.any():
            assert not decided[0]
        elif outside.all() and decided[0]:
            assert count[0] == np.sum(roots.real > 0)


def test_isolation_separates_close_roots_and_hands_on_a_double_one():
    # (t - 0.3)(t - 0.3 - w)(t + 1) on [0, 1], in Bernstein form: two roots w apart
    def bern(roots):
        t, fit = routh._bernstein_fit(3)
        vals = np.prod([t - r for r in roots], axis=0)
        return fit @ vals[:, None], np.array([1e-15])

    for w in (1e-2, 1e-5):   # between them |p| reaches 1.3 (w/2)**2, above the floor
        b, floor = bern([0.3, 0.3 + w, -1.0])
        rows, lo, hi, _local, certain = routh._isolate(b, floor)
        assert certain[0]
        assert rows.size == 2
        assert lo[0] <= 0.3 <= hi[0] and lo[1] <= 0.3 + w <= hi[1] and hi[0] <= lo[1]
    # 1e-9 apart (|p| below 1e-18 between them, under the floor) and a double root:
    # never certain
    for roots in ([0.3, 0.3 + 1e-9, -1.0], [0.3, 0.3, -1.0]):
        assert not routh._isolate(*bern(roots))[4][0]


def test_illinois_finds_roots_and_refuses_a_nan_end():
    f = np.vectorize(lambda x: np.nan if x < 0.2 else np.cos(x))
    root, good = routh._illinois(lambda rows, x: f(x), np.arange(2), np.array([1.0, 0.1]),
                                 np.array([2.0, 2.0]))
    assert good[0] and root[0] == pytest.approx(np.pi / 2, rel=1e-14)
    assert not good[1]   # f(0.1) is NaN: no bracket


def test_a_polynomial_of_too_high_a_degree_is_handed_on(rng):
    # n = 9 states, quartic in V: H_8 of degree 32 > MAX_DEGREE is not interpolated
    c = rng.uniform(0.5, 2.0, size=(3, 10, 5))
    c[:, 0, 1:] = 0.0
    assert (9 - 1) * 4 > routh.MAX_DEGREE
    assert not routh_crossings(c, 0.0, 200.0).certain.any()


@pytest.mark.parametrize(("vmin", "vmax"), [(0.0, 200.0), (0.5, 100.0), (30.0, 31.0)])
def test_octaves_cover_the_range(vmin, vmax):
    panels = routh._octaves(vmin, vmax)
    assert panels[0][0] == vmin and panels[-1][1] == vmax
    assert all(a < b for a, b in panels)
    assert all(b1 == a2 for (_, b1), (a2, _) in zip(panels, panels[1:], strict=False))
    assert all(b / a <= 2.0 * (1 + 1e-12) for a, b in panels[1:] if a > 0)


def test_routh_column_product_is_the_hurwitz_determinant(rng):
    for n in range(2, 9):
        a = rng.uniform(0.5, 2.0, size=(n + 1, 50))
        column, decided = routh_column(a)
        h = np.linalg.det(_hurwitz_matrix(a.T))
        assert np.allclose(np.prod(column[1:n], axis=0), h, rtol=1e-9)
        assert np.array_equal(column[0], a[0]) and np.allclose(column[n], a[n], rtol=1e-12)


@pytest.mark.parametrize(("name", "options"), [
    ("xiao2025-table1", {}), ("xiao2025-table1", {"tire": "stretched-string"}),
    ("xiao2025-table2", {}), ("xiao2025-table2", {"tire": "stretched-string"})])
def test_model_charpoly_is_the_exact_one(name, options):
    # the route trusts Model.charpoly_speed_coefficients; here against SymPy's det of A(V)
    gear = load_source(name, options=options) if options else load_source(name)
    poly = gear.model.linear_coefficients(gear.values(), gear.options)
    mine = gear.model.charpoly_speed_coefficients(gear.values(), gear.options)
    exact = charpoly_of(poly)[:, :, :mine.shape[2]]
    assert np.allclose(mine / mine[:, :1, :1], exact, rtol=1e-9, atol=0)


@pytest.mark.parametrize("tire", ["point", "stretched-string"])
def test_routh_and_bialternate_routes_agree_on_random_sets(table1, rng, tire):
    model = Xiao2025()
    values = random_values(rng, table1.values(), 400, spread=3.0)
    opts = {"tire": tire}
    poly = model.linear_coefficients(values, opts)
    vmax = 600.0 if tire == "point" else 3000.0
    ref = critical_speeds_batch(poly, vmin=0, vmax=vmax, on_unresolved="flag")
    got = critical_speeds_batch(poly, vmin=0, vmax=vmax, method="routh", on_unresolved="flag",
                                charpoly=model.charpoly_speed_coefficients(values, opts))
    assert np.isfinite(ref.speed).sum() > 150
    assert got.by_routh.mean() > 0.95  # the fast route answers nearly all
    same_answer(got, ref)
    # the Routh route's own crossings (before its check) on the rows it answered are the
    # bialternate route's
    rc = routh_crossings(model.charpoly_speed_coefficients(values, opts), 0.0, vmax)
    mine = got.by_routh
    width = max(rc.speed.shape[1], ref.speed.shape[1])
    sa = np.pad(rc.speed, ((0, 0), (0, width - rc.speed.shape[1])), constant_values=np.nan)
    sb = np.pad(ref.speed, ((0, 0), (0, width - ref.speed.shape[1])), constant_values=np.nan)
    assert np.array_equal(np.isfinite(sa[mine]), np.isfinite(sb[mine]))
    assert sa[mine][np.isfinite(sa[mine])] == pytest.approx(sb[mine][np.isfinite(sb[mine])],
                                                            rel=1e-9)


@pytest.mark.parametrize(("name", "vmin", "vmax", "size"), [
    ("xiao2025-table2", 0.0, 200.0, 200), ("somieski1997", 0.5, 80.0, 200),
    ("thota-5dof", 0.5, 100.0, 60)])
def test_routh_route_on_other_models(name, vmin, vmax, size, rng):
    gear = load_source(name)
    values = {k: float(v) * (np.exp(rng.uniform(-0.4, 0.4, size)) if v > 0 else np.ones(size))
              for k, v in gear.values().items()}
    poly = gear.model.linear_coefficients(values, gear.options)
    cp = gear.model.charpoly_speed_coefficients(values, gear.options)
    ref = critical_speeds_batch(poly, vmin=vmin, vmax=vmax, on_unresolved="flag")
    got = critical_speeds_batch(poly, vmin=vmin, vmax=vmax, method="routh", charpoly=cp,
                                on_unresolved="flag")
    assert got.by_routh.mean() > 0.9
    same_answer(got, ref)


def test_routh_route_against_exact_rationals(table1, rng):
    values = random_values(rng, table1.values(), 10)
    poly = table1.model.linear_coefficients(values, table1.options)
    got = critical_speeds_batch(poly, vmin=0, vmax=400, method="routh",
                                charpoly=table1.model.charpoly_speed_coefficients(
                                    values, table1.options))
    assert got.by_routh.all()
    checked = 0
    for i in range(10):
        exact = [c.speed_m_s for c in exact_crossings(table1.with_values(
            **{k: float(v[i]) for k, v in values.items()}), vmin=0, vmax=400)]
        mine = got.speed[i][np.isfinite(got.speed[i])]
        assert mine == pytest.approx(exact, rel=1e-9)
        checked += len(exact)
    assert checked >= 5


@pytest.mark.parametrize(("a", "b", "by_routh"), [(100.02, 100.07, False), (97.3, 104.1, True)])
def test_window_between_grid_points_is_found(a, b, by_routh):
    # alpha(V) = -(V - a)(V - b): unstable only on (a, b). The 0.05 m/s window's
    # Hurwitz determinant (|H| < 3) is within the rounding bound of its interpolant
    # (the polynomial's coefficients cancel to 1e-6 there): the Routh route hands it on
    omega = 2 * np.pi * 7.5
    poly = rotation({0: -a * b, 1: a + b, 2: -1.0}, omega)
    out = critical_speeds_batch(poly, vmin=0, vmax=200, method="routh",
                                charpoly=charpoly_of(poly))
    assert out.by_routh[0] == by_routh
    assert out.stable_at_vmin[0]
    assert out.speed[0] == pytest.approx([a, b], rel=1e-12)
    assert out.frequency[0] == pytest.approx([7.5, 7.5], rel=1e-12)
    assert list(out.slope[0] > 0) == [True, False]
    assert list(out.unstable_after[0]) == [2, 0]


@pytest.mark.parametrize(("alpha", "third", "vmin", "vmax"), [
    ({0: -1e4, 1: 200.0, 2: -1.0}, -3.0, 0.0, 200.0),   # -(V - 100)**2: touches the axis
    ({0: -100.0, 1: 1.0}, -3.0, 0.0, 100.0),            # crosses exactly at vmax
    ({0: -30.0, 1: 1.0}, -3.0, 30.0, 100.0),            # crosses exactly at vmin
    # 1e-7 m/s above vmin: within the bialternate route's end tolerance (it drops it)
    ({0: -(150 + 1e-7), 1: 1.0}, -3.0, 150.0, 152.0),
    # Re = -4e-7 1/s at vmax, within 1e3 eps ||A|| (6.7e-7): the bialternate route refuses
    ({0: -104e-7, 1: 1e-7}, -3e6, 0.5, 100.0),
])
def test_undecidable_cases_go_to_the_bialternate_route(alpha, third, vmin, vmax):
    poly = rotation(alpha, 2 * np.pi * 5.0, third)
    cp = charpoly_of(poly)
    got = critical_speeds_batch(poly, vmin=vmin, vmax=vmax, method="routh", charpoly=cp,
                                on_unresolved="flag")
    ref = critical_speeds_batch(poly, vmin=vmin, vmax=vmax, on_unresolved="flag")
    assert not got.by_routh[0]
    same_answer(got, ref)


def test_real_eigenvalue_through_zero_and_a_real_pair():
    # eigenvalues -3, 4 - V/25, -1: a pair summing to zero at V = 25 (H = 0 there, no
    # crossing: omega**2 < 0) and a real eigenvalue through zero at V = 100
    poly = PolyMatrix({0: np.diag([-3.0, 4.0, -1.0])[None], 1: np.diag([0.0, -0.04, 0.0])[None]})
    out = critical_speeds_batch(poly, vmin=0, vmax=200, method="routh", charpoly=charpoly_of(poly))
    assert out.by_routh[0]
    assert not out.stable_at_vmin[0]
    assert out.speed[0] == pytest.approx([100.0], rel=1e-12)
    assert not out.hopf[0, 0] and out.frequency[0, 0] == 0.0
    assert out.slope[0, 0] == pytest.approx(-0.04, rel=1e-12)
    assert list(out.unstable_after[0]) == [0]


@pytest.mark.parametrize("error", [1e-3, 1e-6, 1e-10])
def test_a_polynomial_that_is_not_the_matrix_one_is_not_trusted(table1, rng, error):
    values = random_values(rng, table1.values(), 50)
    poly = table1.model.linear_coefficients(values, table1.options)
    cp = table1.model.charpoly_speed_coefficients(values, table1.options)
    wrong = cp.copy()
    wrong[:, 3, 0] *= 1 + error
    got = critical_speeds_batch(poly, vmin=0, vmax=200, method="routh", charpoly=wrong,
                                on_unresolved="flag")
    # an error of 1e-6 or more is never trusted; 1e-10 (below the check's 1e-8) may be,
    # where the answer is still the bialternate route's to 1e-9
    assert not got.by_routh.any() or error < 1e-8
    same_answer(got, critical_speeds_batch(poly, vmin=0, vmax=200, on_unresolved="flag"))
    # rows of another configuration's polynomial: none trusted either
    got = critical_speeds_batch(poly, vmin=0, vmax=200, method="routh", charpoly=cp[::-1],
                                on_unresolved="flag")
    assert not got.by_routh[:20].any()


def test_wide_ranges_and_refusals_are_the_bialternate_routes(table1, rng):
    values = random_values(rng, table1.values(), 20)
    poly = table1.model.linear_coefficients(values, table1.options)
    cp = table1.model.charpoly_speed_coefficients(values, table1.options)
    wide = critical_speeds_batch(poly, vmin=0, vmax=10 * PANEL_RATIO, method="routh",
                                 charpoly=cp)
    assert not wide.by_routh.any()   # the panels of the bialternate route answer
    # a refusal names the configuration of the whole batch, not of the handed-on rows
    bad = {k: v.copy() for k, v in values.items()}
    bad["K1"][7] = 1e300
    poly = table1.model.linear_coefficients(bad, table1.options)
    cp = table1.model.charpoly_speed_coefficients(bad, table1.options)
    with np.errstate(all="ignore"), pytest.raises(UnresolvedError) as exc:
        critical_speeds_batch(poly, vmin=100, vmax=200, method="routh", charpoly=cp)
    assert exc.value.rows == [7]


def test_routh_route_refuses_a_missing_or_misshapen_polynomial(table1):
    poly = table1.model.linear_coefficients(table1.values(), table1.options)
    with pytest.raises(ValueError, match="needs the charpoly"):
        critical_speeds_batch(poly, method="routh")
    with pytest.raises(ValueError, match="charpoly has shape"):
        critical_speeds_batch(poly, method="routh", charpoly=np.zeros((1, 3, 2)))


def test_table_and_single_gear_by_the_routh_route(table1):
    csh = np.linspace(40.0, 400.0, 7)
    fast = critical_speeds_table(table1, {"Csh": csh}, method="routh")
    ref = critical_speeds_table(table1, {"Csh": csh})
    assert fast.critical_speed_m_s == pytest.approx(ref.critical_speed_m_s, rel=1e-9,
                                                    nan_ok=True)
    assert fast.batch.by_routh.all()
    exact = exact_crossings(table1, vmin=0, vmax=200)
    one = critical_speeds(table1, method="routh", nonlinear=False)
    assert [c.speed_m_s for c in one.crossings] == pytest.approx(
        [c.speed_m_s for c in exact], rel=1e-9)
    poly = table1.model.linear_coefficients(table1.values(), table1.options)
    single = critical_speeds_batch(poly, vmin=0, vmax=200, method="routh",
                                   charpoly=table1.model.charpoly_speed_coefficients(
                                       table1.values(), table1.options))
    assert single.by_routh[0]   # a batch of one is the Routh route's too
