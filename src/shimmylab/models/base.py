"""What a model is: parameters, states, a vector field, and its linearisation.

A model writes its equations once, symbolically (SymPy), in the form

    E(q) * x_dot = F(x; q, V)

where ``x`` are the states, ``q`` the model's *quantities* (parameters and the
derived values the equations use, see :meth:`Model.quantities`), ``V`` the
forward speed [m/s] and ``E`` a state-independent mass matrix. Everything else
is generic and shared by every model:

* the numeric vector field ``x_dot = f(x; p, V)`` (:meth:`Model.vector_field`);
* the exact linearisation at the equilibrium, as a matrix polynomial in V,
  ``A(V) = sum_k V**k A_k`` (:meth:`Model.linear_coefficients`), by symbolic
  differentiation - no finite differences;
* the characteristic polynomial ``det(lambda E - J(V))`` with coefficients
  that are polynomials in V (:meth:`Model.charpoly_coefficients`), used by the
  Routh-Hurwitz route and the ``formula`` command.

The stability engine, sweeps and plots only see ``A(V)``; they never know
which model they work on.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
import sympy as sp

from ..parameters import ParameterSet

__all__ = ["Model", "SymbolicSystem", "PolyMatrix"]


@dataclass(frozen=True)
class SymbolicSystem:
    """A model's equations ``mass * x_dot = force`` in SymPy form.

    Attributes
    ----------
    states : tuple of sympy.Symbol
        State variables, in order.
    speed : sympy.Symbol
        Forward speed V [m/s].
    quantities : tuple of sympy.Symbol
        Symbols of the model quantities the equations use; their names are the
        keys of :meth:`Model.quantities`.
    mass : sympy.Matrix
        Mass matrix E (n x n), independent of the states and of V.
    force : sympy.Matrix
        Right-hand side F (n x 1).
    """

    states: tuple[sp.Symbol, ...]
    speed: sp.Symbol
    quantities: tuple[sp.Symbol, ...]
    mass: sp.Matrix
    force: sp.Matrix

    @cached_property
    def jacobian(self) -> sp.Matrix:
        """dF/dx at the equilibrium x = 0."""
        at_zero = dict.fromkeys(self.states, 0)
        return self.force.jacobian(self.states).subs(at_zero)

    def speed_powers(self, expr: sp.Matrix) -> dict[int, sp.Matrix]:
        """Split a matrix into ``sum_k V**k M_k`` (k may be negative)."""
        parts: dict[int, sp.Matrix] = {}
        rows, cols = expr.shape
        for i in range(rows):
            for j in range(cols):
                for term in sp.Add.make_args(sp.expand(expr[i, j])):
                    coeff, power = term.as_coeff_exponent(self.speed)
                    if coeff.has(self.speed) or not power.is_integer:
                        raise NotImplementedError(
                            f"entry ({i},{j}) is not a Laurent polynomial in V: {term}")
                    power = int(power)
                    parts.setdefault(power, sp.zeros(rows, cols))
                    parts[power][i, j] += coeff
        return parts or {0: sp.zeros(rows, cols)}


class PolyMatrix:
    """A batch of matrix polynomials in the speed, ``A(V) = sum_k V**k A_k``.

    Parameters
    ----------
    coefficients : dict of int -> ndarray, shape (B, n, n)
        Coefficient matrices by power of V; powers may be negative (1/V terms).
    """

    def __init__(self, coefficients: Mapping[int, np.ndarray]):
        self.coefficients = {int(k): np.asarray(v, dtype=float) for k, v in coefficients.items()}
        first = next(iter(self.coefficients.values()))
        self.batch, self.n = first.shape[0], first.shape[-1]

    @property
    def powers(self) -> list[int]:
        """Powers of V present, ascending."""
        return sorted(self.coefficients)

    def __call__(self, speed: np.ndarray | float) -> np.ndarray:
        """Evaluate A at ``speed``, shape (B,) or (B, K) -> (B, [K,] n, n)."""
        v = np.asarray(speed, dtype=float)
        v = np.broadcast_to(v, (self.batch,)) if v.ndim == 0 else v
        extra = (None,) * (v.ndim - 1)
        out = 0.0
        for k, a in self.coefficients.items():
            out = out + (v ** k)[..., None, None] * a[(slice(None), *extra)]
        return out

    def derivative(self, speed: np.ndarray | float) -> np.ndarray:
        """dA/dV at ``speed``, same shapes as :meth:`__call__`."""
        v = np.asarray(speed, dtype=float)
        v = np.broadcast_to(v, (self.batch,)) if v.ndim == 0 else v
        extra = (None,) * (v.ndim - 1)
        out = np.zeros((*v.shape, self.n, self.n))
        for k, a in self.coefficients.items():
            if k:
                out = out + (k * v ** (k - 1))[..., None, None] * a[(slice(None), *extra)]
        return out

    def take(self, index: np.ndarray) -> PolyMatrix:
        """The sub-batch ``index`` (an integer or boolean index array)."""
        return PolyMatrix({k: a[index] for k, a in self.coefficients.items()})


def _lambdify_entries(symbols: list[sp.Symbol], exprs: list[sp.Expr]):
    func = sp.lambdify(symbols, exprs, modules="numpy", cse=True)

    def evaluate(values: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
        return np.stack([np.broadcast_to(np.asarray(e, dtype=float), shape)
                         for e in func(*values)], axis=-1)

    return evaluate


class Model(ABC):
    """Base class of every shimmy model.

    Subclasses set the class attributes and implement :meth:`quantities` and
    :meth:`equations`; everything else is provided here.
    """

    #: preset-file and command-line name of the model
    name: ClassVar[str]
    #: one-line description
    title: ClassVar[str]
    #: the validated parameter set
    Parameters: ClassVar[type[ParameterSet]]
    #: state names and SI units, in state-vector order
    state_names: ClassVar[tuple[str, ...]]
    state_units: ClassVar[tuple[str, ...]]
    #: options: name -> allowed values (the first is the default)
    options: ClassVar[dict[str, tuple[str, ...]]] = {}

    @abstractmethod
    def quantities(self, p: Mapping[str, Any]) -> dict[str, Any]:
        """Model quantities used by the equations, from parameter values.

        Works elementwise on floats or numpy arrays (batches), so derived
        values are computed once for a whole sweep.
        """

    @abstractmethod
    def equations(self, options: Mapping[str, str]) -> SymbolicSystem:
        """The symbolic equations for the given options."""

    def derived(self, p: Mapping[str, Any]) -> dict[str, tuple[Any, str, str]]:
        """Derived quantities to report: name -> (value, unit, how it is obtained)."""
        return {}

    # -- generic machinery, cached per options ---------------------------------
    def _cache(self) -> dict:
        if not hasattr(self, "_compiled"):
            self._compiled = {}
        return self._compiled

    def _system(self, options: Mapping[str, str]) -> SymbolicSystem:
        key = ("system", tuple(sorted(options.items())))
        cache = self._cache()
        if key not in cache:
            cache[key] = self.equations(options)
        return cache[key]

    def _quantity_values(self, params: Mapping[str, Any], system: SymbolicSystem):
        q = self.quantities(params)
        values = [np.asarray(q[s.name], dtype=float) for s in system.quantities]
        shape = np.broadcast_shapes(*(v.shape for v in values))
        return values, shape

    def _compiled_linear(self, options: Mapping[str, str]):
        key = ("linear", tuple(sorted(options.items())))
        cache = self._cache()
        if key not in cache:
            system = self._system(options)
            parts = system.speed_powers(system.jacobian)
            n = len(system.states)
            syms = list(system.quantities)
            mass = _lambdify_entries(syms, list(system.mass))
            funcs = {k: _lambdify_entries(syms, list(m)) for k, m in parts.items()}
            cache[key] = (n, mass, funcs)
        return cache[key]

    def linear_coefficients(self, params: Mapping[str, Any],
                            options: Mapping[str, str]) -> PolyMatrix:
        """Exact linearisation at the equilibrium: ``A(V) = sum_k V**k A_k``.

        Parameters
        ----------
        params : mapping of str -> float or ndarray
            Parameter values (SI); arrays of one shape (B,) give a batch.
        options : mapping
            Model options, for example ``{"tire": "point"}``.

        Returns
        -------
        PolyMatrix
            Batch of B matrix polynomials (B = 1 for scalar parameters).
        """
        n, mass, funcs = self._compiled_linear(options)
        values, shape = self._quantity_values(params, self._system(options))
        shape = shape or (1,)
        values = [np.broadcast_to(v, shape).reshape(-1) for v in values]
        flat = (int(np.prod(shape)),)
        e = mass(values, flat).reshape(*flat, n, n)
        coeffs = {k: np.linalg.solve(e, f(values, flat).reshape(*flat, n, n))
                  for k, f in funcs.items()}
        return PolyMatrix(coeffs)

    def vector_field(self, x: np.ndarray, speed: float, params: Mapping[str, Any],
                     options: Mapping[str, str]) -> np.ndarray:
        """The model's vector field ``x_dot = E^-1 F(x; p, V)``.

        Parameters
        ----------
        x : ndarray, shape (n,) or (n, M)
            State(s), in the order of :attr:`state_names`, SI units.
        speed : float
            Forward speed V [m/s].
        params : mapping
            Parameter values (SI).
        options : mapping
            Model options.
        """
        key = ("field", tuple(sorted(options.items())))
        cache = self._cache()
        system = self._system(options)
        if key not in cache:
            args = [*system.states, system.speed, *system.quantities]
            cache[key] = (sp.lambdify(args, list(system.force), modules="numpy", cse=True),
                          sp.lambdify(list(system.quantities), system.mass, modules="numpy"))
        force, mass = cache[key]
        values, _ = self._quantity_values(params, system)
        x = np.asarray(x, dtype=float)
        f = np.array([np.broadcast_to(np.asarray(c, dtype=float), x.shape[1:])
                      for c in force(*x, speed, *values)])
        return np.linalg.solve(np.asarray(mass(*values), dtype=float), f)

    def charpoly_coefficients(self, options: Mapping[str, str]):
        """Characteristic polynomial ``det(lambda E - J(V))`` in symbolic form.

        Returns
        -------
        lam : sympy.Symbol
        coeffs : list of sympy.Expr
            ``a_0 .. a_n``, coefficients of ``lambda**n .. lambda**0``; each is a
            polynomial in V (1/V terms are cleared by a positive power of V, which
            changes no root for V > 0).
        """
        key = ("charpoly", tuple(sorted(options.items())))
        cache = self._cache()
        if key not in cache:
            system = self._system(options)
            lam = sp.Symbol("lambda")
            det = (lam * system.mass - system.jacobian).det(method="berkowitz")
            num, _den = sp.fraction(sp.together(sp.expand(det)))
            lowest = min(0, *(system.speed_powers(sp.Matrix([[num]])).keys()))
            poly = sp.Poly(sp.expand(num * system.speed ** (-lowest)), lam)
            coeffs = [sp.expand(c) for c in poly.all_coeffs()]
            cache[key] = (lam, coeffs)
        return cache[key]

    def charpoly_speed_coefficients(self, params: Mapping[str, Any],
                                    options: Mapping[str, str]) -> np.ndarray:
        """Numeric characteristic-polynomial coefficients as polynomials in V.

        Returns
        -------
        ndarray, shape (B, n + 1, D + 1)
            ``c[b, k, j]`` is the coefficient of ``lambda**(n-k) * V**j``.
        """
        key = ("charpoly-num", tuple(sorted(options.items())))
        cache = self._cache()
        system = self._system(options)
        if key not in cache:
            _lam, coeffs = self.charpoly_coefficients(options)
            polys = [sp.Poly(c, system.speed) for c in coeffs]
            degree = max(p.degree() for p in polys)
            exprs = [p.coeff_monomial(system.speed ** j) for p in polys
                     for j in range(degree + 1)]
            cache[key] = (len(coeffs), degree,
                          _lambdify_entries(list(system.quantities), exprs))
        rows, degree, func = cache[key]
        values, shape = self._quantity_values(params, system)
        flat = (int(np.prod(shape or (1,))),)
        values = [np.broadcast_to(v, shape).reshape(-1) for v in values]
        return func(values, flat).reshape(*flat, rows, degree + 1)
