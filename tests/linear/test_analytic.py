"""The symbolic Routh-Hurwitz route."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from shimmylab import critical_speeds, load_source
from shimmylab.linear.analytic import (
    exact_crossings,
    formula_text,
    hurwitz_speed_polynomial,
    routh_hurwitz,
)
from shimmylab.models.sources import preset_names


@pytest.mark.parametrize("tire", ["point", "stretched-string"])
def test_symbolic_charpoly_matches_numeric_eigenvalues(table1, tire):
    gear = table1
    opts = {"tire": tire}
    rh = routh_hurwitz(gear.model, opts)
    q = gear.model.quantities(gear.values())
    system = gear.model.system(opts)
    subs = {s: q[s.name] for s in system.quantities}
    poly = gear.model.linear_coefficients(gear.values(), opts)
    for speed in (0.0, 55.5, 180.0):
        coeffs = [float(c.subs(subs).subs(rh.speed, speed)) for c in rh.coefficients]
        eig = np.linalg.eigvals(poly(np.array([speed]))[0])
        assert np.allclose(np.array(coeffs) / coeffs[0], np.real(np.poly(eig)), rtol=1e-9,
                           atol=1e-12 * np.abs(np.array(coeffs) / coeffs[0]).max())


def test_orlando_formula_hurwitz_is_product_of_pair_sums(rng):
    """H_{n-1} = (-1)^(n(n-1)/2) a0^(n-1) prod_{i<j} (lambda_i + lambda_j), n = 5."""
    from shimmylab.linear.analytic import _generic

    a, _hmat, hdet, _w = _generic(5)
    roots = rng.normal(size=5) + 1j * rng.normal(size=5)
    roots = np.concatenate([roots[:2], roots[:2].conj(), [roots[4].real]])
    coeffs = 2.5 * np.real(np.poly(roots))
    value = complex(hdet.subs(dict(zip(a, coeffs, strict=True))))
    pair = np.prod([roots[i] + roots[j] for i in range(5) for j in range(i + 1, 5)])
    assert value == pytest.approx((-1) ** 10 * 2.5 ** 4 * pair, rel=1e-9)


def test_omega_squared_formula_is_the_crossing_frequency(table1):
    rh = routh_hurwitz(table1.model, table1.options)
    assert sp.simplify(rh.omega_squared - (rh.a[0] * rh.a[5] - rh.a[1] * rh.a[4]) /
                       (rh.a[0] * rh.a[3] - rh.a[1] * rh.a[2])) == 0
    result = critical_speeds(table1, vmax=200)
    exact = exact_crossings(table1, vmax=200)
    assert [c.frequency_hz for c in exact] == pytest.approx(
        [c.frequency_hz for c in result.crossings], rel=1e-10)


def test_hurwitz_polynomial_roots_are_the_critical_speeds(table1):
    hp = hurwitz_speed_polynomial(table1)
    hcoef, acoef = hp.determinant, hp.constant_term
    roots = np.roots(hcoef[::-1])
    real = sorted(r.real for r in roots if abs(r.imag) < 1e-9 * abs(r) and 0 < r.real <= 200)
    result = critical_speeds(table1, vmax=200)
    hopf = [c.speed_m_s for c in result.crossings if c.kind == "hopf"]
    # every Hopf crossing is a root of H_{n-1}(V) (to 1e-9), and every other real root is
    # a spurious one (a real pair +-mu): no eigenvalue lies on the imaginary axis there
    assert hopf and all(min(abs(r - h) for r in real) <= 1e-9 * h for h in hopf)
    poly = table1.model.linear_coefficients(table1.values(), table1.options)
    for r in real:
        if min(abs(r - h) for h in hopf) > 1e-9 * r:
            eigs = np.linalg.eigvals(poly(np.array([r]))[0])
            osc = eigs[np.abs(eigs.imag) > 1e-9 * np.abs(eigs)]
            assert np.all(np.abs(osc.real) > 1e-6 * np.abs(osc))
    # a5(V) = Ks1 V (KDelta Leff sigma + Kphi): zero only at V = 0
    q = table1.model.quantities(table1.values())
    assert acoef[0] == 0
    assert acoef[1] == pytest.approx(q["Ks1"] * (q["KDelta"] * q["Leff"] * q["sigma"] + q["Kphi"]),
                                     rel=1e-12)


def test_formula_text_plain_and_latex(table1):
    text = formula_text(table1.model, table1.options)
    assert "H_4" in text and "omega^2" in text and "a5 = V*(" in text
    latex = formula_text(table1.model, table1.options, latex=True)
    assert r"K_{s1}" in latex and r"\omega_{cr}^2" in latex
    assert sum(line.startswith("a_{") for line in latex.splitlines()) == 6


def _printed_formula(out: str, names: dict[str, sp.Symbol]):
    """a_k, H_{n-1} and omega^2 as printed by ``shimmylab formula``, parsed back."""
    lines = out.splitlines()
    coeffs = {}
    for line in lines:
        head, _, rest = line.strip().partition(" = ")
        if head[:1] == "a" and head[1:].isdigit() and "V^" not in rest:
            coeffs[int(head[1:])] = sp.sympify(rest, locals=names)
    hline = next(line for line in lines if line.strip().startswith("H_") and "*V^" not in line)
    hdet = sp.sympify(hline.partition(" = ")[2], locals=names)
    wline = next(line for line in lines if line.strip().startswith("omega^2 = "))
    omega2 = sp.sympify(wline.partition(" = ")[2].partition("  (must")[0], locals=names)
    return [coeffs[k] for k in range(len(coeffs))], hdet, omega2


@pytest.mark.parametrize("preset", preset_names())
def test_formula_cli_on_every_preset_agrees_with_the_numerical_engine(capsys, preset):
    """The printed expressions, evaluated in 50-digit mpmath, give the engine's crossings.

    Independent of the rational route: H_{n-1}(a_0(V) .. a_n(V)) as printed is scanned for
    sign changes over the speed range and each root bisected in mpmath (trigonometric
    functions of the rake in mpmath too); a root counts where the printed omega^2 > 0.
    The printed crossing lines are checked as well, and the whole command must be fast.
    """
    import time

    import mpmath

    from shimmylab.cli import run
    from shimmylab.linear.stability import speed_range

    gear = load_source(preset)
    vmin, vmax = speed_range(gear)
    start = time.perf_counter()
    code = run(["formula", preset])
    elapsed = time.perf_counter() - start
    out, err = capsys.readouterr()
    assert code == 0 and err == "" and "Traceback" not in out
    assert "not evaluated" not in out
    assert elapsed < 30  # was: traceback after 9 s (thota-5dof), > 60 s (thota-7dof)
    system = gear.model.system(gear.options)
    names = {s.name: s for s in (*system.quantities, *system.equilibrium_symbols,
                                 system.speed)}
    names.update({f"a{k}": sp.Symbol(f"a{k}") for k in range(20)})
    coeffs, hdet, omega2 = _printed_formula(out, names)
    a = sp.symbols(f"a0:{len(coeffs)}")
    q = gear.model.quantities(gear.values())
    values = [float(q[s.name]) for s in system.quantities]
    eq = []
    for s, name in zip(system.equilibrium_symbols, system.equilibrium, strict=True):
        printed = float(next(line for line in out.splitlines()
                             if line.strip().startswith(f"{s} = ")).split()[2])
        x = gear.model.equilibrium(gear.values(), gear.options)[0]
        assert printed == pytest.approx(x[gear.model.state_names.index(name)], rel=1e-15)
        eq.append(printed)
    args = [*system.quantities, *system.equilibrium_symbols]
    # each printed a_k(V) as a polynomial in V whose coefficients are evaluated in mpmath
    powers = [sp.Poly(c, system.speed).all_coeffs() for c in coeffs]
    coef_f = sp.lambdify(args, powers, modules="mpmath")
    h_f = sp.lambdify(a, hdet, modules="mpmath")
    w_f = sp.lambdify(a, omega2, modules="mpmath")
    with mpmath.workdps(50):
        polys = coef_f(*[mpmath.mpf(v) for v in [*values, *eq]])

        def at(speed):
            c = [mpmath.polyval(p, mpmath.mpf(speed)) for p in polys]
            return h_f(*c), w_f(*c)

        grid = np.linspace(vmin, vmax, 4001)[1:]
        h = [at(v)[0] for v in grid]
        roots = []
        for lo, hi, hlo, hhi in zip(grid[:-1], grid[1:], h[:-1], h[1:], strict=True):
            if hlo == 0 or mpmath.sign(hlo) != mpmath.sign(hhi):
                left, right, hleft = mpmath.mpf(lo), mpmath.mpf(hi), hlo
                for _ in range(60):  # bisection: |H| is huge (1e80), so no residual test
                    mid = (left + right) / 2
                    hmid = at(mid)[0]
                    if mpmath.sign(hmid) == mpmath.sign(hleft):
                        left, hleft = mid, hmid
                    else:
                        right = mid
                root = (left + right) / 2
                if at(root)[1] > 0:
                    roots.append(float(root))
    result = critical_speeds(gear, vmin=vmin, vmax=vmax)
    hopf = [c.speed_m_s for c in result.crossings if c.kind == "hopf"]
    assert roots == pytest.approx(hopf, rel=1e-9)
    printed = [float(line.split("V = ")[1].split()[0]) for line in out.splitlines()
               if "crossing at V = " in line]
    assert printed == pytest.approx([c.speed_m_s for c in result.crossings], rel=1e-9)
    if not result.crossings:
        assert f"no crossing in ({vmin:g}, {vmax:g}] m/s" in out


def test_formula_cli_says_in_one_line_what_it_cannot_evaluate(capsys, monkeypatch):
    import shimmylab.linear.analytic as analytic
    from shimmylab.cli import run

    def fail(*_args, **_kwargs):
        raise NotImplementedError("a coefficient depends on x")

    monkeypatch.setattr(analytic, "exact_crossings", fail)
    code = run(["formula", "somieski1997"])
    out, err = capsys.readouterr()
    assert code == 0 and err == ""
    assert out.count("not evaluated") == 1 and out.rstrip().endswith(
        "not evaluated for somieski1997: a coefficient depends on x")
    assert "Evaluated for" not in out and "H_2 = " in out


def test_rational_coefficients_round_only_transcendental_numbers():
    from shimmylab.linear.analytic import _rational

    x, y = sp.symbols("x y")
    assert _rational(3 * x / 7, {x: sp.Rational(1, 3)}) == sp.Rational(1, 7)
    c = _rational(sp.cos(x), {x: sp.Rational(1, 4)})
    assert c.is_Rational and abs(c - sp.cos(sp.Rational(1, 4))).evalf(80) < sp.Float("1e-58")
    with pytest.raises(NotImplementedError, match="depends on y"):
        _rational(x + y, {x: sp.Integer(1)})
