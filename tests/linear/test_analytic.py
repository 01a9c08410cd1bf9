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


def _mpmath_hopf_speed(gear, guess: float, frequency_hz: float, dps: int = 50) -> tuple:
    """A Hopf crossing from the linearised matrix alone, in ``dps``-digit mpmath.

    Independent of both the Routh-Hurwitz route and the engine: the model's symbolic
    E and J(V) at the gear's quantities, the equilibrium solved again in mpmath from the
    nonlinear F, the eigenvalues of E^-1 J(V) by mpmath.eig, and the speed where the real
    part of the pair nearest ``frequency_hz`` vanishes by mpmath.findroot. Returns
    (speed [m/s], frequency [Hz]) as mpf.
    """
    import mpmath

    system = gear.model.system(gear.options)
    q = gear.model.quantities(gear.values())
    with mpmath.workdps(dps + 10):
        subs = {s: sp.Float(float(q[s.name]), dps + 10) for s in system.quantities}
        eq = {}
        if system.equilibrium:
            states = {s.name: s for s in system.states}
            unknown = [states[name] for name in system.equilibrium]
            rest = {s: sp.Integer(0) for s in system.states if s not in unknown}
            force = [sp.sympify(f).xreplace(subs).xreplace(rest).xreplace(
                {system.speed: sp.Integer(1)}) for f in system.autonomous]
            force = [f for f in force if f.free_symbols]
            f = sp.lambdify(unknown, force, "mpmath")
            x = gear.model.equilibrium(gear.values(), gear.options)[0]
            start = [mpmath.mpf(float(x[gear.model.state_names.index(n)]))
                     for n in system.equilibrium]
            if len(start) == 1:
                roots = [mpmath.findroot(lambda u: f(u)[0], start[0])]
            else:
                roots = list(mpmath.findroot(lambda *u: f(*u), start))
            eq = {s: sp.Float(r, dps + 10) for s, r in zip(system.equilibrium_symbols, roots,
                                                           strict=True)}
        jac = sp.lambdify([system.speed], system.jacobian.xreplace(subs).xreplace(eq), "mpmath")
        mass_inv = mpmath.inverse(mpmath.matrix(system.mass.xreplace(subs).tolist()))
        target = 2 * mpmath.pi * frequency_hz

        def pair(v):
            eigs = mpmath.eig(mass_inv * mpmath.matrix(jac(v)), left=False, right=False)
            return min(eigs, key=lambda z: abs(abs(z.imag) - target))

        speed = mpmath.findroot(lambda v: pair(v).real, mpmath.mpf(guess),
                                tol=mpmath.mpf(10) ** (-dps))
        return speed, abs(pair(speed).imag) / (2 * mpmath.pi)


@pytest.mark.parametrize("vmin, vmax", [(0.0, 1.0), (1e-4, 1e-3), (0.0, 1e-3), (1e-6, 1e-2)])
def test_thota7_crossing_at_6e_4_m_s_agrees_with_50_digit_eigenvalues(vmin, vmax):
    """thota-7dof's lateral-bending crossing at 6.17e-4 m/s, below every default range.

    On (0, 1] m/s the engine once reported 6.16532e-4 m/s, 1.4e-4 low: a root of the
    bialternate determinant at 1.2e-9 m/s (no eigenvalue on the axis) took one Newton step
    to within _ACCEPT_TOL of the axis (slope 1.35 1/m at 74 rad/s), and the deduplication
    kept it instead of the converged one. Both the exact route and the engine must give the
    50-digit mpmath eigenvalue crossing.
    """
    gear = load_source("thota-7dof")
    exact = exact_crossings(gear, vmin=vmin, vmax=vmax)
    assert [c.kind for c in exact] == ["hopf"]
    speed, freq = _mpmath_hopf_speed(gear, exact[0].speed_m_s, exact[0].frequency_hz)
    assert exact[0].speed_m_s == pytest.approx(float(speed), rel=1e-14)
    assert exact[0].frequency_hz == pytest.approx(float(freq), rel=1e-14)
    for method, rtol in (("bialternate", 1e-9), ("hurwitz", 1e-9),
                         # the general route: Brent's xtol of 1e-10 m/s, 1.6e-7 of this speed
                         ("general", 1e-10 / float(speed))):
        result = critical_speeds(gear, vmin=vmin, vmax=vmax, method=method)
        low = [c for c in result.crossings if c.speed_m_s < 2e-3]
        assert len(low) == 1, method
        assert low[0].speed_m_s == pytest.approx(float(speed), rel=rtol), method
        assert low[0].frequency_hz == pytest.approx(float(freq), rel=1e-9), method
    # the numbers docs/stability.md states
    from pathlib import Path

    doc = " ".join((Path(__file__).resolve().parents[2] / "docs" / "stability.md")
                   .read_text().split())
    assert (f"crossing at {float(speed):.12e} m/s ({float(freq):.10f} Hz)".replace("e-04", "e-4")
            in doc)


def test_formula_report_is_what_the_cli_prints(capsys):
    """One route: ``shimmylab formula`` prints formula_report's rendering, which holds the
    library's equilibrium values, polynomials and crossings."""
    from shimmylab.cli import run
    from shimmylab.linear.analytic import equilibrium_values, formula_report

    gear = load_source("thota-7dof")
    report = formula_report(gear, vmin=1e-4, vmax=1e-3)
    assert run(["formula", "thota-7dof", "--vmin", "1e-4", "--vmax", "1e-3"]) == 0
    out = capsys.readouterr().out
    assert out == report.render()
    assert report.crossings == exact_crossings(gear, vmin=1e-4, vmax=1e-3)
    assert report.polynomials == hurwitz_speed_polynomial(gear)
    x = gear.model.equilibrium(gear.values(), gear.options)[0]
    beta = x[gear.model.state_names.index("beta")]
    assert report.equilibrium == equilibrium_values(gear) == {"beta_eq": beta}
    assert f"beta_eq = {beta:.17g} (equilibrium)" in out
    assert report.speed_range_m_s == (1e-4, 1e-3) and report.not_evaluated == ""
    assert report.to_dict()["crossings"][0]["kind"] == "hopf"
    # LaTeX: the conditions only, the range still checked (named as the library's argument)
    latex = formula_report(gear, latex=True)
    assert latex.render() == formula_text(gear.model, gear.options, latex=True)
    assert latex.polynomials is None and latex.crossings == [] and latex.equilibrium == {}
    from shimmylab.errors import InputError

    with pytest.raises(InputError, match=r"^vmin/vmax: "):
        formula_report(gear, vmin=5.0, vmax=1.0, latex=True)
    assert equilibrium_values(load_source("somieski1997")) == {}


@pytest.mark.parametrize("values", [
    # two random gears around Table 1 (benchmarks/critical_speed.py's set, rng 7, numbers 0
    # and 10) whose H_(n-1) roots sympy returns as a multiple of a CRootOf (a Mul)
    dict(m=17.84046766221368, R=0.10356268740360525, H1=0.33954778058398166,
         Lg=0.7853467733321391, L=0.038200147267913445, Lcg=0.029178009572930687,
         I=0.846842847919612, Ks=235910.65957395724, Cs=0.008899102359585513,
         Ktheta=3157.726522905939, Ctheta=0.016340458134157836, K1=129633.7821157346,
         C1=0.009113797024905812, KDelta=134112.56814635306, CDelta=300.07964131094155,
         Kphi=0.5307898248373626, Cphi=1.135402203874124, sigma=0.19497600439511711,
         Csh=105.81804585356527),
    dict(m=11.415763518911378, R=0.15799549466815116, H1=0.2903818143209969,
         Lg=0.6455229006986669, L=0.06681057998981732, Lcg=0.004730441221030497,
         I=1.2652816540342844, Ks=100261.59681785727, Cs=0.012228348544807309,
         Ktheta=2990.327772564126, Ctheta=0.037292990802069347, K1=109365.33861373304,
         C1=0.005263158253481962, KDelta=150750.74061329142, CDelta=156.79141085179867,
         Kphi=1.8173003839302788, Cphi=0.45614835357220784, sigma=0.3770565286349113,
         Csh=70.89672153760725),
])
def test_exact_crossings_of_roots_sympy_writes_as_a_product(values):
    """exact_crossings refused these as 'omega^2 is 0/0 (a degenerate crossing)': the root
    was a Mul, not a CRootOf, and omega^2 was evaluated at it symbolically."""
    gear = load_source("xiao2025-table1").with_values(**values)
    exact = exact_crossings(gear, vmin=0, vmax=200)
    engine = critical_speeds(gear, vmin=0, vmax=200).crossings
    assert len(exact) == len(engine) >= 1
    for e, c in zip(exact, engine, strict=True):
        assert e.speed_m_s == pytest.approx(c.speed_m_s, rel=1e-9)
        assert e.frequency_hz == pytest.approx(c.frequency_hz, rel=1e-9)
