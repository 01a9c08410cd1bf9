"""Analytical (Routh-Hurwitz) critical-speed expressions, in SymPy.

For a model whose characteristic polynomial is

    p(lambda) = a0 lambda^n + a1 lambda^(n-1) + ... + an,   a0 > 0,

with coefficients ``a_k(V)`` polynomial in the speed, the Routh-Hurwitz
criterion says: all roots lie in the left half plane if and only if every
leading principal minor ``H_1 .. H_n`` of the Hurwitz matrix is positive. On
the stability boundary either ``a_n(V) = 0`` (a real root at zero: static
divergence) or ``H_{n-1}(V) = 0`` (a pair ``+-i omega``: shimmy onset), and at
such a Hopf point ``omega^2`` is the common root of the even and odd parts of
``p(i omega)``, which the first subresultant gives in closed form (for n = 5,
``omega^2 = (a1 a4 - a0 a5) / (a1 a2 - a0 a3)``). So the critical shimmy speeds
are the real roots of one polynomial in V, ``H_{n-1}(V)``, at which
``omega^2 > 0``. A root with ``omega^2 < 0`` is a real pair ``+-mu`` (a neutral
saddle), not a crossing.

:func:`exact_crossings` evaluates all of this in rational arithmetic: an
independent check of the numerical engine in :mod:`shimmylab.stability`. The
parameter values (doubles) are taken as exact rationals; where a coefficient
holds a transcendental number of them (``cos(phi)``, ``tan(phi + beta_eq)`` of a
rake angle or of an equilibrium value) that number is rounded to a rational of
60 significant digits first, so that every speed polynomial has rational
coefficients and its real roots are isolated exactly (SymPy isolates no roots
over a field such as ``QQ[cos(phi)]``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cache, lru_cache

import numpy as np
import sympy as sp

from shimmylab.linear.stability import speed_range
from shimmylab.models import Gear, Model
from shimmylab.results import Result

__all__ = ["RouthHurwitz", "routh_hurwitz", "ExactCrossing", "exact_crossings",
           "HurwitzPolynomials", "hurwitz_speed_polynomial", "formula_text",
           "equilibrium_values", "FormulaReport", "formula_report"]


@cache
def _generic(n: int):
    """Generic Hurwitz determinant H_{n-1} and omega^2 in symbols a0..an."""
    a = sp.symbols(f"a0:{n + 1}")

    def coef(k: int):
        return a[k] if 0 <= k <= n else 0

    hmat = sp.Matrix(n - 1, n - 1, lambda i, j: coef(2 * (j + 1) - (i + 1)))
    hdet = sp.expand(hmat.det(method="berkowitz"))
    w = sp.Symbol("w")  # omega^2
    even = sum(coef(n - 2 * j) * (-1) ** j * w ** j for j in range(n // 2 + 1))
    odd = sum(coef(n - 2 * j - 1) * (-1) ** j * w ** j for j in range((n - 1) // 2 + 1))
    seq = sp.subresultants(sp.Poly(even, w), sp.Poly(odd, w))
    linear = next(p for p in seq if sp.Poly(p, w).degree() == 1)
    lin = sp.Poly(linear, w)
    omega2 = sp.factor(-lin.coeff_monomial(1) / lin.coeff_monomial(w))
    return a, hmat, hdet, omega2


@dataclass(frozen=True)
class RouthHurwitz:
    """Routh-Hurwitz conditions of a model in symbolic form.

    Attributes
    ----------
    model : str
    options : tuple
    speed : sympy.Symbol
        V [m/s].
    coefficients : list of sympy.Expr
        ``a_0 .. a_n`` as functions of V and the model quantities.
    a : tuple of sympy.Symbol
        Generic symbols ``a0 .. an`` used in the two expressions below.
    hurwitz_matrix : sympy.Matrix
        The (n-1) x (n-1) Hurwitz matrix in ``a0 .. an``.
    hurwitz_determinant : sympy.Expr
        ``H_{n-1}`` in ``a0 .. an``; zero at a Hopf (shimmy) crossing.
    omega_squared : sympy.Expr
        Squared crossing frequency [rad^2/s^2] at ``H_{n-1} = 0``, in ``a0 .. an``.
    """

    model: str
    options: tuple
    speed: sp.Symbol
    coefficients: list
    a: tuple
    hurwitz_matrix: sp.Matrix
    hurwitz_determinant: sp.Expr
    omega_squared: sp.Expr

    @property
    def order(self) -> int:
        """Degree n of the characteristic polynomial."""
        return len(self.coefficients) - 1


def routh_hurwitz(model: Model, options: dict[str, str]) -> RouthHurwitz:
    """Symbolic Routh-Hurwitz conditions for ``model`` with ``options``.

    Parameters
    ----------
    model : Model
        The gear model (its symbolic linearisation).
    options : dict of str to str
        The model's options (option name -> value).
    """
    cached = _routh_hurwitz(model, tuple(sorted(options.items())))
    # a copy of the mutable parts (the matrix, the list): a caller's edit must not reach the
    # cache (SymPy expressions themselves are immutable)
    return replace(cached, coefficients=list(cached.coefficients),
                   hurwitz_matrix=cached.hurwitz_matrix.copy())


@lru_cache(maxsize=32)
def _routh_hurwitz(model: Model, items: tuple[tuple[str, str], ...]) -> RouthHurwitz:
    options = dict(items)
    _lam, coeffs = model.charpoly_coefficients(options)
    n = len(coeffs) - 1
    a, hmat, hdet, omega2 = _generic(n)
    system = model.system(options)
    # collect each coefficient by powers of V for a readable affine/polynomial form
    collected = [sp.collect(c, system.speed) for c in coeffs]
    return RouthHurwitz(model=model.name, options=items,
                        speed=system.speed, coefficients=collected, a=a,
                        hurwitz_matrix=hmat, hurwitz_determinant=hdet, omega_squared=omega2)


#: significant digits to which a transcendental coefficient is rounded (to a rational)
_DIGITS = 60


def equilibrium_values(gear: Gear) -> dict[str, float]:
    """The equilibrium values the model's coefficients depend on, by symbol name.

    Parameters
    ----------
    gear : Gear
        The gear.

    Returns
    -------
    dict of str to float
        ``"<state>_eq"`` -> the equilibrium value of that state (in the state's
        unit: ``beta_eq`` [rad] of ``thota-7dof``), Newton's double
        (:meth:`Model.equilibrium`); empty for a model whose equilibrium is zero.

    Raises
    ------
    InputError
        If Newton's method finds no equilibrium.
    """
    system = gear.model.system(gear.options)
    if not system.equilibrium:
        return {}
    x = gear.model.equilibrium(gear.values(), gear.options)[0]
    names = [s.name for s in system.states]
    return {s.name: float(x[names.index(name)])
            for s, name in zip(system.equilibrium_symbols, system.equilibrium, strict=True)}


def _exact_values(gear: Gear) -> dict[sp.Symbol, sp.Rational]:
    """Quantities and equilibrium values of a gear as exact rationals of their doubles."""
    system = gear.model.system(gear.options)
    q = gear.model.quantities(gear.values())
    out = {s: sp.Rational(float(q[s.name])) for s in system.quantities}
    eq = equilibrium_values(gear)
    out.update({s: sp.Rational(eq[s.name]) for s in system.equilibrium_symbols})
    return out


def _rational(expr: sp.Expr, values: dict[sp.Symbol, sp.Rational]) -> sp.Rational:
    """A coefficient at ``values``: exact, or rounded to ``_DIGITS`` digits if transcendental."""
    number = sp.sympify(expr).xreplace(values)
    if number.is_Rational:
        return number
    if number.free_symbols:
        raise NotImplementedError(
            "a coefficient depends on " + ", ".join(sorted(map(str, number.free_symbols))) +
            ", which is neither a model quantity nor an equilibrium value")
    value = number.evalf(_DIGITS)
    if not (value.is_Float and value.is_finite):
        raise NotImplementedError(f"a coefficient is not a finite real number: {number}")
    return sp.Rational(value)


@dataclass(frozen=True)
class _Evaluated:
    rh: RouthHurwitz
    coefficients: tuple[sp.Poly, ...]  # a_0(V) .. a_n(V), rational
    determinant: sp.Poly  # H_{n-1}(V), rational


#: the last few evaluations, by (model, options, parameter values)
_EVALUATED: dict[tuple, _Evaluated] = {}


def _evaluate(gear: Gear) -> _Evaluated:
    """The speed polynomials of a gear in rational arithmetic (kept for the next call)."""
    key = (gear.model, tuple(sorted(gear.options.items())), tuple(sorted(gear.values().items())))
    if key not in _EVALUATED:
        if len(_EVALUATED) >= 8:
            _EVALUATED.pop(next(iter(_EVALUATED)))
        _EVALUATED[key] = _evaluate_now(gear)
    return _EVALUATED[key]


def _evaluate_now(gear: Gear) -> _Evaluated:
    rh = routh_hurwitz(gear.model, gear.options)
    values = _exact_values(gear)
    v = rh.speed
    coeffs = tuple(sp.Poly([_rational(c, values) for c in sp.Poly(a, v).all_coeffs()], v,
                           domain=sp.QQ) for a in rh.coefficients)
    sub = dict(zip(rh.a, [c.as_expr() for c in coeffs], strict=True))
    hpoly = sp.Poly(sp.expand(rh.hurwitz_determinant.xreplace(sub)), v, domain=sp.QQ)
    return _Evaluated(rh, coeffs, hpoly)


@dataclass(frozen=True)
class ExactCrossing(Result):
    """One crossing found in exact rational arithmetic.

    Attributes
    ----------
    speed_m_s : float
        Crossing speed [m/s] (an isolated real root, rounded to double at the end).
    frequency_hz : float
        Crossing frequency [Hz] (``sqrt(omega^2) / 2 pi``; 0 for divergence).
    kind : {"hopf", "divergence"}
        A root of ``H_{n-1}(V)`` with ``omega^2 > 0``, or of ``a_n(V)``.
    """

    speed_m_s: float
    frequency_hz: float
    kind: str


@dataclass(frozen=True)
class HurwitzPolynomials(Result):
    """The two speed polynomials whose real roots are the crossing candidates.

    Attributes
    ----------
    determinant : list of float
        Coefficients of ``H_{n-1}(V)``, ascending in V (V in m/s).
    constant_term : list of float
        Coefficients of ``a_n(V) = det(-A(V))`` (up to the leading
        coefficient), ascending in V.
    """

    determinant: list[float]
    constant_term: list[float]


def exact_crossings(gear: Gear, *, vmin: float = 0.0, vmax: float = 200.0,
                    digits: int = 30) -> list[ExactCrossing]:
    """Crossing speeds and frequencies in rational arithmetic (transcendental numbers rounded).

    The parameter values (after the model's derived quantities, in double
    precision) and the model's equilibrium values (Newton's method, double
    precision) are taken as exact rationals; a transcendental number of them
    in a coefficient (the cosine of a rake angle, say) is rounded to a rational
    of 60 significant digits. ``H_{n-1}(V)`` and ``a_n(V)`` are then rational
    polynomials whose real roots are isolated exactly.

    Parameters
    ----------
    gear : Gear
        The gear.
    vmin, vmax : float
        Speed range [m/s].
    digits : int
        Significant digits of the exact roots' decimal evaluation.

    Returns
    -------
    list of ExactCrossing
        Every crossing in ``(vmin, vmax]``, ordered by speed.
    """
    ev = _evaluate(gear)
    rh, coeffs, hpoly = ev.rh, ev.coefficients, ev.determinant
    out = []
    lo, hi = sp.Rational(vmin), sp.Rational(vmax)
    for root in hpoly.real_roots() if hpoly.degree() > 0 else []:
        if not (lo < root <= hi):
            continue
        # omega^2 at the root to ``digits`` digits: exact arithmetic at a rational within
        # 10**-(digits + 10) of it (omega^2 is a rational function of the coefficients).
        # real_roots gives a Rational, a CRootOf, or a multiple of a CRootOf of the rescaled
        # polynomial (a Mul: it was taken as it is, omega^2 was then no number and the
        # crossing was refused as 0/0 on ordinary gears)
        if root.is_Rational:
            near = root
        elif isinstance(root, sp.CRootOf):
            near = root.eval_rational(n=digits + 10)
        else:
            near = sp.Rational(sp.N(root, digits + 20))
        w = rh.omega_squared.xreplace({s: c.eval(near) for s, c in zip(rh.a, coeffs,
                                                                        strict=True)})
        if not w.is_Rational:
            raise NotImplementedError(f"omega^2 is 0/0 at the root V = {float(root):.10g} m/s "
                                      "of H_(n-1) (a degenerate crossing)")
        if w > 0:
            out.append(ExactCrossing(float(sp.N(root, digits)),
                                     float(sp.sqrt(sp.N(w, digits)) / (2 * sp.pi)), "hopf"))
    an = coeffs[-1]
    for root in an.real_roots() if an.degree() > 0 else []:
        if lo < root <= hi:
            out.append(ExactCrossing(float(sp.N(root, digits)), 0.0, "divergence"))
    return sorted(out, key=lambda c: c.speed_m_s)


def hurwitz_speed_polynomial(gear: Gear) -> HurwitzPolynomials:
    """Coefficients (ascending in V) of ``H_{n-1}(V)`` and ``a_n(V)`` for a gear.

    Computed in rational arithmetic as in :func:`exact_crossings`, then
    rounded to double (a coefficient beyond double precision is ``inf``).

    Parameters
    ----------
    gear : Gear
        The gear.

    Returns
    -------
    HurwitzPolynomials
    """
    ev = _evaluate(gear)
    return HurwitzPolynomials([float(c) for c in reversed(ev.determinant.all_coeffs())],
                              [float(c) for c in reversed(ev.coefficients[-1].all_coeffs())])


_LATEX_NAMES = {
    "Ks1": r"K_{s1}", "Cs1": r"C_{s1}", "Ktheta": r"K_{\theta}", "Ctheta": r"C_{\theta}",
    "Csh": r"C_{sh}", "Leff": r"L_{eff}", "KDelta": r"K_{\Delta}", "CDelta": r"C_{\Delta}",
    "Kphi": r"K_{\varphi}", "Cphi": r"C_{\varphi}", "Lcg": r"L_{cg}", "sigma": r"\sigma",
}


def formula_text(model: Model, options: dict[str, str], *, latex: bool = False) -> str:
    """The Routh-Hurwitz critical-speed conditions as plain text or LaTeX.

    Parameters
    ----------
    model : Model
        The gear model.
    options : dict of str to str
        The model's options.
    latex : bool
        LaTeX instead of plain text.
    """
    rh = routh_hurwitz(model, options)
    n = rh.order
    system = model.system(options)
    names = {s: _LATEX_NAMES.get(s.name, s.name) for s in system.quantities}

    def show(expr) -> str:
        return sp.latex(expr, symbol_names=names) if latex else sp.sstr(expr)

    opts = ", ".join(f"{k} = {v}" for k, v in rh.options) or "none"
    equilibrium = [f"{s} is the equilibrium value of state {name} (F(x) = 0)"
                   for s, name in zip(system.equilibrium_symbols, system.equilibrium,
                                      strict=True)]
    lines = []
    if latex:
        lines.append(f"% shimmylab formula: model {model.name} ({opts})")
        poly = " + ".join(f"a_{{{k}}}\\lambda^{{{n - k}}}" if n - k > 1 else
                          (f"a_{{{k}}}\\lambda" if n - k == 1 else f"a_{{{k}}}")
                          for k in range(n + 1))
        lines.append(f"p(\\lambda) = {poly}")
        for k, c in enumerate(rh.coefficients):
            lines.append(f"a_{{{k}}} = {show(c)}")
        lines.extend(f"% {e}" for e in equilibrium)
        lines.append(f"H_{{{n - 1}}} = \\det {show(rh.hurwitz_matrix)} = "
                     f"{show(rh.hurwitz_determinant)}")
        lines.append(f"V_{{cr}}:\\; H_{{{n - 1}}}(V) = 0,\\quad "
                     f"\\omega_{{cr}}^2 = {show(rh.omega_squared)} > 0")
        lines.append(f"V_{{div}}:\\; a_{{{n}}}(V) = 0")
        return "\n".join(lines) + "\n"
    lines.append(f"Model {model.name} ({opts}); states {', '.join(model.state_names)}")
    lines.append(f"Characteristic polynomial det(lambda*E - J(V)) = sum_k a_k lambda^({n}-k):")
    for k, c in enumerate(rh.coefficients):
        lines.append(f"  a{k} = {show(c)}")
    lines.extend(f"  where {e}" for e in equilibrium)
    lines.append("Routh-Hurwitz: stable iff a0 > 0, a" + str(n) +
                 " > 0 and the leading minors H_1 .. H_" + str(n - 1) +
                 " of the Hurwitz matrix are positive.")
    lines.append(f"Hurwitz matrix: {show(rh.hurwitz_matrix)}")
    lines.append(f"Critical shimmy speed (Hopf): real roots V of H_{n - 1}(V) = 0, with")
    lines.append(f"  H_{n - 1} = {show(rh.hurwitz_determinant)}")
    lines.append(f"  omega^2 = {show(rh.omega_squared)}  (must be > 0;"
                 " frequency f = omega/(2 pi) [Hz])")
    lines.append(f"Static divergence: real roots V of a{n}(V) = 0.")
    return "\n".join(lines) + "\n"


def _coef(c: float) -> str:
    """A coefficient in ``%.6e``, or a word where it overflows double precision."""
    return f"{c:.6e}" if np.isfinite(c) else "beyond double precision"


@dataclass(frozen=True)
class FormulaReport(Result):
    """The Routh-Hurwitz conditions of a gear's model and their evaluation for the gear.

    What ``shimmylab formula`` prints (:meth:`render`).

    Attributes
    ----------
    model : str
        Model name.
    source : str
        The gear's source (preset name or file).
    speed_range_m_s : tuple of float
        ``(vmin, vmax)`` [m/s] in which crossings were sought.
    text : str
        The symbolic conditions (:func:`formula_text`; LaTeX if ``latex``).
    latex : bool
        The conditions as LaTeX, without evaluation.
    order : int
        Degree n of the characteristic polynomial.
    equilibrium : dict of str to float
        :func:`equilibrium_values` (state units; empty with ``latex``).
    polynomials : HurwitzPolynomials or None
        :func:`hurwitz_speed_polynomial` (None if not evaluated).
    crossings : list of ExactCrossing
        :func:`exact_crossings` in ``speed_range_m_s``.
    not_evaluated : str
        Why the conditions could not be evaluated for the gear ("" if they were,
        or if ``latex``).
    """

    model: str
    source: str
    speed_range_m_s: tuple[float, float]
    text: str
    latex: bool
    order: int
    equilibrium: dict[str, float]
    polynomials: HurwitzPolynomials | None
    crossings: list[ExactCrossing]
    not_evaluated: str

    def render(self) -> str:
        """The report as ``shimmylab formula`` prints it (ends with a newline)."""
        if self.latex:
            return self.text
        if self.not_evaluated:
            return f"{self.text}\nnot evaluated for {self.source}: {self.not_evaluated}\n"
        assert self.polynomials is not None
        n = self.order
        vmin, vmax = self.speed_range_m_s
        hcoef, acoef = self.polynomials.determinant, self.polynomials.constant_term
        lines = [f"\nEvaluated for {self.source} (SI units, V in m/s):"]
        lines += [f"  {name} = {value:.17g} (equilibrium)"
                  for name, value in self.equilibrium.items()]
        lines.append(f"  H_{n - 1}(V) = " +
                     " + ".join(f"({_coef(c)})*V^{j}" for j, c in enumerate(hcoef)))
        lines.append(f"  a{n}(V) = " +
                     " + ".join(f"({_coef(c)})*V^{j}" for j, c in enumerate(acoef)))
        if not all(np.isfinite(c) for c in [*hcoef, *acoef]):
            lines.append("  (coefficients beyond double precision are printed as such; the "
                         "crossings below are rational arithmetic)")
        if not self.crossings:
            lines.append(f"  no crossing in ({vmin:g}, {vmax:g}] m/s")
        lines += [f"  {r.kind} crossing at V = {r.speed_m_s:.10g} m/s, "
                  f"f = {r.frequency_hz:.10g} Hz" for r in self.crossings]
        return self.text + "\n".join(lines) + "\n"


def formula_report(gear: Gear, *, vmin: float | None = None, vmax: float | None = None,
                   latex: bool = False) -> FormulaReport:
    """The symbolic Routh-Hurwitz conditions, then the gear's speed polynomials and crossings.

    Parameters
    ----------
    gear : Gear
        The gear.
    vmin, vmax : float, optional
        Speed range [m/s] (default: the model's range; checked as by
        :func:`~shimmylab.linear.stability.speed_range`, also with ``latex``).
    latex : bool
        Only the conditions, as LaTeX (no evaluation).

    Returns
    -------
    FormulaReport
        With ``not_evaluated`` set (and no polynomials or crossings) where a
        coefficient does not reduce to a finite real number for the gear.

    Raises
    ------
    InputError
        For a bad speed range (naming ``vmin``/``vmax``), or a gear without
        equilibrium.
    """
    lo, hi = speed_range(gear, vmin, vmax)
    text = formula_text(gear.model, gear.options, latex=latex)
    order = routh_hurwitz(gear.model, gear.options).order
    report = FormulaReport(model=gear.model.name, source=gear.source,
                           speed_range_m_s=(lo, hi), text=text, latex=latex, order=order,
                           equilibrium={}, polynomials=None, crossings=[], not_evaluated="")
    if latex:
        return report
    equilibrium = equilibrium_values(gear)
    try:
        polynomials = hurwitz_speed_polynomial(gear)
        crossings = exact_crossings(gear, vmin=lo, vmax=hi)
    except NotImplementedError as exc:
        # the symbolic conditions are right; only their evaluation is not possible
        return replace(report, equilibrium=equilibrium, not_evaluated=str(exc))
    return replace(report, equilibrium=equilibrium, polynomials=polynomials,
                   crossings=crossings)
