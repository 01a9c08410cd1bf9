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
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from shimmylab.errors import InputError
from shimmylab.models import cache as disk_cache
from shimmylab.models.parameters import ParameterSet

if TYPE_CHECKING:
    import sympy as sp
else:  # imported on first symbolic step: a warm start (disk cache) needs no SymPy
    sp = disk_cache.lazy_module("sympy")

__all__ = ["Model", "SymbolicSystem", "SystemInfo", "PolyMatrix", "Derivatives"]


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
    equilibrium : tuple of str
        States whose equilibrium value may be nonzero (found by Newton's method
        on ``F = 0``); every other state is zero at the equilibrium.
    ground : sympy.Symbol, optional
        Lateral velocity of the runway under the tire [m/s], a time input for
        simulations (runway unevenness); zero in every stability analysis.
    """

    states: tuple[sp.Symbol, ...]
    speed: sp.Symbol
    quantities: tuple[sp.Symbol, ...]
    mass: sp.Matrix
    force: sp.Matrix
    equilibrium: tuple[str, ...] = ()
    ground: sp.Symbol | None = None

    @cached_property
    def autonomous(self) -> sp.Matrix:
        """F with the runway input set to zero (the system stability is about)."""
        return self.force if self.ground is None else self.force.subs(self.ground, 0)

    @cached_property
    def equilibrium_symbols(self) -> tuple[sp.Symbol, ...]:
        """Symbols ``<state>_eq`` standing for the nonzero equilibrium values."""
        return tuple(sp.Symbol(f"{name}_eq", real=True) for name in self.equilibrium)

    @cached_property
    def jacobian_full(self) -> sp.Matrix:
        """dF/dx as a function of the states."""
        return self.autonomous.jacobian(self.states)

    @cached_property
    def jacobian(self) -> sp.Matrix:
        """dF/dx at the equilibrium (zero, or ``<state>_eq`` for listed states)."""
        eq = dict(zip(self.equilibrium, self.equilibrium_symbols, strict=True))
        at = {s: eq.get(s.name, 0) for s in self.states}
        return self.jacobian_full.subs(at)

    def speed_powers(self, expr: sp.Matrix) -> dict[int, sp.Matrix]:
        """Split a matrix into ``sum_k V**k M_k`` (k may be negative).

        Parameters
        ----------
        expr : sympy.Matrix
            A matrix of expressions in the speed V.
        """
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


@dataclass(frozen=True)
class Derivatives:
    """A model's compiled functions for nonlinear analysis (one set of options).

    Every function takes ``(*x, V, *q)``: the states, the speed [m/s] and the
    quantity values in the order of ``SymbolicSystem.quantities``.

    Attributes
    ----------
    n : int
        Number of states.
    pairs, triples : tuple of tuple of int
        Index sets ``j <= k`` and ``j <= k <= m`` of the second and third derivatives.
    d2, d3 : callable
        Batched evaluators ``(values, shape) -> array``: the entries
        ``d2F_i/dx_j dx_k`` over ``pairs`` and ``d3F_i/dx_j dx_k dx_m`` over ``triples``.
    linear : bool
        True if every second and third derivative is identically zero.
    force, jac, dv : callable
        Scalar functions: F (n,), dF/dx (n*n, row-major), dF/dV (n,).
    mass : callable
        Batched evaluator of the mass matrix E from the quantities.
    """

    n: int
    pairs: tuple[tuple[int, int], ...]
    triples: tuple[tuple[int, int, int], ...]
    d2: Any
    d3: Any
    linear: bool
    force: Any
    jac: Any
    dv: Any
    mass: Any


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
        out: Any = 0.0  # an array once the first power is added
        for k, a in self.coefficients.items():
            out = out + (v ** k)[..., None, None] * a[(slice(None), *extra)]
        return out

    def derivative(self, speed: np.ndarray | float) -> np.ndarray:
        """dA/dV at ``speed``, same shapes as :meth:`__call__`.

        Parameters
        ----------
        speed : float or ndarray
            Speed [m/s]: shape (B,) or (B, K), as for :meth:`__call__`.
        """
        v = np.asarray(speed, dtype=float)
        v = np.broadcast_to(v, (self.batch,)) if v.ndim == 0 else v
        extra = (None,) * (v.ndim - 1)
        out = np.zeros((*v.shape, self.n, self.n))
        for k, a in self.coefficients.items():
            if k:
                out = out + (k * v ** (k - 1))[..., None, None] * a[(slice(None), *extra)]
        return out

    def take(self, index: np.ndarray) -> PolyMatrix:
        """The sub-batch ``index`` (an integer or boolean index array).

        Parameters
        ----------
        index : ndarray
            Integer or boolean index array into the batch.
        """
        return PolyMatrix({k: a[index] for k, a in self.coefficients.items()})


@dataclass(frozen=True)
class SystemInfo:
    """The names in a model's equations: what numeric code needs, without SymPy.

    Attributes
    ----------
    states : tuple of str
        State names, in order.
    speed : str
        Name of the speed symbol.
    quantities : tuple of str
        Quantity names, in the order of ``SymbolicSystem.quantities``.
    equilibrium : tuple of str
        States whose equilibrium value may be nonzero.
    ground : bool
        Whether the equations have a runway input.
    """

    states: tuple[str, ...]
    speed: str
    quantities: tuple[str, ...]
    equilibrium: tuple[str, ...]
    ground: bool


class _Entries:
    """Batched evaluator of a list of expressions: ``(values, shape) -> (*shape, m)``."""

    def __init__(self, func: Callable):
        self.func = func

    def __call__(self, values: list[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
        return np.stack([np.broadcast_to(np.asarray(e, dtype=float), shape)
                         for e in self.func(*values)], axis=-1)


def _differs(a: Any, b: Any) -> bool:
    """Whether two values (floats or arrays, broadcast) differ anywhere; NaN equals NaN."""
    x, y = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return not np.array_equal(x, y, equal_nan=True)


def _lambdify(symbols: list[sp.Symbol], exprs: Any, cse: bool = True) -> Callable:
    """The function ``sympy.lambdify`` generates (numpy), before :mod:`.cache` keeps it."""
    return sp.lambdify(symbols, exprs, modules="numpy", cse=cse)


def _lambdify_entries(symbols: list[sp.Symbol], exprs: list[sp.Expr]) -> _Entries:
    """A batched evaluator of ``exprs`` (see :class:`_Entries`), compiled in memory."""
    return _Entries(_lambdify(symbols, exprs))


@dataclass(frozen=True)
class AxisSpec:
    """A study axis a model proposes: one quantity varied over a range.

    Attributes
    ----------
    name : str
        A parameter name, or a quantity of the model's own (the seed model's
        ``"slenderness"``) that :meth:`Model.axis_values` turns into parameters.
    label : str
        For figures and tables.
    unit : str
        SI unit of the axis values.
    nominal : float
        Value at the given gear, in ``unit``.
    start, stop : float
        The range studied, in ``unit``.
    log : bool
        Log-spaced values (both ends positive).
    note : str
        How the other parameters follow this axis (empty: nothing else moves).
    """

    name: str
    label: str
    unit: str
    nominal: float
    start: float
    stop: float
    log: bool = False
    note: str = ""


class Model(ABC):
    """Base class of every shimmy model.

    Subclasses set the class attributes and implement :meth:`quantities` and
    :meth:`equations`; everything else is provided here.

    The model contract (checked by :func:`shimmylab.models.contract.check_model`
    when a model is registered or loaded from outside shimmylab; each violation
    is one :class:`~shimmylab.errors.InputError` line naming the model and the
    symbol; ``docs/extending.md`` has a worked example):

    * ``name`` (no spaces, no ``:``), ``title`` and ``Parameters`` (a
      :class:`ParameterSet` subclass, SI units) are set.
    * Every state has a name and an SI unit (``state_names``, ``state_units``);
      names are unique among the states, the quantities, the speed and the
      ground input.
    * ``shimmy_state`` (and ``measured_state``, if set) names a state; left
      None, the first state in ``rad`` is the shimmy coordinate.
    * ``options`` maps each option to its allowed values (the first is the
      default); ``needs[(option, value)]`` lists the optional parameters the
      equations use under that option.
    * ``rule_writes`` (optional) maps rule names (those :meth:`rules` gives)
      to tuples of declared parameters.
    * ``equations(options)``, for every combination of options, returns a
      :class:`SymbolicSystem` with the states of ``state_names`` in order, a
      square n x n mass matrix that depends on quantities only and is regular,
      an n x 1 force, and no free symbol other than a state, the speed, a
      declared quantity or the ground input (the same SymPy symbols, with the
      same assumptions) and no undefined function; ``A(V)`` is a polynomial in
      V (1/V terms allowed).
    * ``quantities(p)`` returns, elementwise on floats or arrays, a value for
      every quantity symbol the equations use.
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
    #: default speed range [m/s] for commands not given --vmin/--vmax
    speed_range: ClassVar[tuple[float, float]] = (0.0, 200.0)
    #: the primary shimmy coordinate (a state name); None: the first angle (unit rad)
    shimmy_state: ClassVar[str | None] = None
    #: the state a vibrometer on the test rig measures (a state name); None: none
    measured_state: ClassVar[str | None] = None
    #: study axes whose (V, axis) stability maps the study draws; (): the two axes of
    #: largest elasticity
    map_axes: ClassVar[tuple[str, ...]] = ()
    #: displacement states -> the name of a mode dominated by it ("torsion", "tire", ...);
    #: the displacement states are the keys (default: every state not named ``*_dot``,
    #: labelled by its name)
    dof_labels: ClassVar[dict[str, str]] = {}
    #: the parameters that are viscous damping coefficients [N s/m or N m s/rad], which a
    #: damper-sizing study (``design damper``) may scan; the first is its default; ():
    #: none (the study refuses the model)
    damping_parameters: ClassVar[tuple[str, ...]] = ()
    #: each rule of :meth:`rules` (by its name) -> the parameters that rule may write in
    #: :meth:`dependent_values`: which rule moved a value (:meth:`Gear.moved_by_rules
    #: <shimmylab.models.sources.Gear.moved_by_rules>`); a rule not declared here may
    #: have written any parameter
    rule_writes: ClassVar[dict[str, tuple[str, ...]]] = {}

    @abstractmethod
    def quantities(self, p: Mapping[str, Any]) -> dict[str, Any]:
        """Model quantities used by the equations, from parameter values.

        Works elementwise on floats or numpy arrays (batches), so derived
        values are computed once for a whole sweep.

        Parameters
        ----------
        p : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        """

    @abstractmethod
    def equations(self, options: Mapping[str, str]) -> SymbolicSystem:
        """The symbolic equations for the given options.

        Parameters
        ----------
        options : mapping of str to str
            Option name -> value.
        """

    def derived(self, p: Mapping[str, Any]) -> dict[str, tuple[Any, str, str]]:
        """Derived quantities to report: name -> (value, unit, how it is obtained).

        Parameters
        ----------
        p : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        """
        return {}

    def dependent_values(self, base: Mapping[str, Any], changed: Mapping[str, Any],
                         options: Mapping[str, str]) -> dict[str, Any]:
        """Every parameter value after changing some, with the model's rules applied.

        The one place where a model says which parameters follow others (the
        seed model: strut stiffness and damping following strut height and
        diameter). Every route that changes parameters (``--set``, sweeps,
        maps, studies, design charts) goes through it.

        Parameters
        ----------
        base : mapping of str -> float
            The gear's parameter values (SI).
        changed : mapping of str -> float or ndarray
            The parameters changed; arrays of one shape give a batch. Values
            given here are kept as given, also for parameters a rule would move.
        options : mapping
            Model options (a rule may be chosen by an option).

        Returns
        -------
        dict
            ``base`` updated by ``changed`` and by what follows from it. Default:
            just the update.
        """
        return {**base, **changed}

    def rules(self, p: Mapping[str, Any], options: Mapping[str, str]) -> dict[str, str]:
        """The rules of :meth:`dependent_values` in force: name -> one line (default none).

        A model declares its rules in three parts: :meth:`dependent_values`
        applies them (all at once), this method names those in force and says
        each in one line, starting with its setting (``"strut = geometry: Ks,
        Cs, Ktheta, Ctheta follow Lg and d ..."``), and :attr:`rule_writes`
        gives, by the same names, the parameters each rule may write, so that
        a moved value is put down to the rule that moved it.

        Parameters
        ----------
        p : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        options : mapping of str to str
            Option name -> value.
        """
        return {}

    def study_axes(self, p: Mapping[str, Any], options: Mapping[str, str]) -> list[AxisSpec]:
        """The axes of the model's parameter study.

        Default: every parameter with a positive value, from half to twice its
        value, log-spaced.

        Parameters
        ----------
        p : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        options : mapping of str to str
            Option name -> value.
        """
        return [AxisSpec(n, self.Parameters.description(n), self.Parameters.unit(n), v, v / 2,
                         2 * v, log=True)
                for n, v in p.items() if v is not None and v > 0]

    def axis_values(self, name: str, values: np.ndarray,
                    p: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Parameters a study axis sets directly (before :meth:`dependent_values`).

        Default: the axis is the parameter ``name``.

        Parameters
        ----------
        name : str
            The axis.
        values : ndarray
            Axis values.
        p : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        """
        return {name: values}

    #: (option, value) -> parameters that option needs
    needs: ClassVar[dict[tuple[str, str], tuple[str, ...]]] = {}

    def check(self, p: Mapping[str, Any], options: Mapping[str, str]) -> None:
        """Raise ValueError if an option needs a parameter that is not given.

        Parameters
        ----------
        p : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        options : mapping of str to str
            Option name -> value.
        """
        for (name, value), required in self.needs.items():
            if options.get(name) == value:
                for r in required:
                    if p.get(r) is None:
                        raise ValueError(f"option {name} = {value} needs parameter '{r}' "
                                         f"[{self.Parameters.unit(r)}]: "
                                         f"{self.Parameters.description(r)}")

    def displacement_states(self) -> tuple[str, ...]:
        """The states that are displacements (mode shapes are given in these)."""
        if self.dof_labels:
            return tuple(n for n in self.state_names if n in self.dof_labels)
        return tuple(n for n in self.state_names if not n.endswith("_dot"))

    def mode_scales(self, p: Mapping[str, Any]) -> dict[str, tuple[float, float]]:
        """Inertia and stiffness of each displacement state, to weigh mode shapes.

        Mode shapes mix units (m, rad). A coordinate's share of a mode is its
        share of the mode's energy, ``(m_i |lambda|^2 + k_i) |x_i|^2``
        (kinetic plus strain; ``m_i`` [kg or kg m^2], ``k_i`` [N/m or N m/rad];
        ``m_i = 0`` for a massless coordinate such as a tire deflection), which
        does not depend on the choice of units. Default: ``(0, 1)`` for every
        state (then the shares compare the raw coordinates).

        Parameters
        ----------
        p : mapping
            Parameter values (SI).
        """
        return {}

    def consistency(self, p: Mapping[str, Any]) -> list[tuple[str, float, float, str]]:
        """Given values against the source's own formulas: (name, given, formula, how).

        Parameters
        ----------
        p : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        """
        return []

    # -- generic machinery, cached per options ---------------------------------
    # Every numeric function is compiled once per model and options: in memory
    # (``_compiled``), and on disk (:mod:`shimmylab.models.cache`) so that a later
    # process compiles the stored source instead of running SymPy.
    def _cache(self) -> dict[tuple, Any]:
        if not hasattr(self, "_compiled"):
            self._compiled: dict[tuple, Any] = {}
        return self._compiled

    def _compiled_entry(self, kind: str, options: Mapping[str, str],
                        build: Callable[[SymbolicSystem],
                                        tuple[dict[str, Any], dict[str, Callable]]]
                        ) -> tuple[dict[str, Any], dict[str, Callable]]:
        """(meta, functions) of one kind: from memory, the disk cache, or SymPy.

        ``build(system)`` returns JSON-ready metadata and the functions
        ``sympy.lambdify`` made. Their source is kept (:func:`cache.code_of`) and
        compiled by the same loader as a disk hit, so a hit and a miss run the
        same code; a function whose source cannot be kept is used as SymPy made it
        and nothing is stored.
        """
        key = ("compiled", kind, tuple(sorted(options.items())))
        cache = self._cache()
        if key not in cache:
            hit = disk_cache.load(self, options, kind)
            if hit is not None:
                funcs = {name: c.function() for name, c in hit["code"].items()}
                cache[key] = (hit["meta"], funcs)
            else:
                meta, made = build(self.system(options))
                code = {name: disk_cache.code_of(f) for name, f in made.items()}
                if all(c is not None for c in code.values()):
                    kept = {name: c for name, c in code.items() if c is not None}
                    disk_cache.store(self, options, kind, meta, kept)
                    made = {name: c.function() for name, c in kept.items()}
                cache[key] = (meta, made)
        return cache[key]

    def system(self, options: Mapping[str, str]) -> SymbolicSystem:
        """The symbolic equations for ``options``, built once and cached.

        Parameters
        ----------
        options : mapping of str to str
            Option name -> value.
        """
        key = ("system", tuple(sorted(options.items())))
        cache = self._cache()
        if key not in cache:
            cache[key] = self.equations(options)
        return cache[key]

    def system_info(self, options: Mapping[str, str]) -> SystemInfo:
        """The names in the equations for ``options`` (cached on disk; no SymPy on a hit).

        Parameters
        ----------
        options : mapping of str to str
            Option name -> value.
        """
        def build(system: SymbolicSystem) -> tuple[dict[str, Any], dict[str, Callable]]:
            info = SystemInfo(states=tuple(s.name for s in system.states),
                              speed=system.speed.name,
                              quantities=tuple(s.name for s in system.quantities),
                              equilibrium=tuple(system.equilibrium),
                              ground=system.ground is not None)
            return asdict(info), {}

        meta, _ = self._compiled_entry("info", options, build)
        return SystemInfo(states=tuple(meta["states"]), speed=str(meta["speed"]),
                          quantities=tuple(meta["quantities"]),
                          equilibrium=tuple(meta["equilibrium"]), ground=bool(meta["ground"]))

    def used_quantities(self, options: Mapping[str, str]) -> frozenset[str]:
        """The quantities the equations for ``options`` contain (free symbols of E and F).

        A declared quantity may drop out under some options (the seed model's
        ``Csh`` under ``damper = quadratic``). Cached on disk like the compiled
        functions: no SymPy on a warm start.

        Parameters
        ----------
        options : mapping of str to str
            Option name -> value.
        """
        def build(system: SymbolicSystem) -> tuple[dict[str, Any], dict[str, Callable]]:
            present = {s.name for s in system.mass.free_symbols | system.force.free_symbols}
            return {"quantities": [q.name for q in system.quantities if q.name in present]}, {}

        meta, _ = self._compiled_entry("used", options, build)
        return frozenset(meta["quantities"])

    def used_parameters(self, p: Mapping[str, Any], options: Mapping[str, str]
                        ) -> frozenset[str]:
        """The parameters of ``p`` that the equations for ``options`` use, at these values.

        Computed, not declared: a parameter is used if changing it (to NaN, and
        to another number) changes a quantity the equations contain
        (:meth:`used_quantities`), directly or through the model's rules
        (:meth:`dependent_values`: a strut diameter that moves the strut
        stiffness is used). A parameter declared ``used=False`` (:func:`param`)
        is never used. When the answer cannot be told (the model's functions
        raise), the parameter counts as used.

        Parameters
        ----------
        p : mapping of str to float
            Parameter name -> value (SI units), one parameter set.
        options : mapping of str to str
            Option name -> value.

        Returns
        -------
        frozenset of str
            Names of ``p`` (those with a value) that the equations use.
        """
        wanted = self.used_quantities(options)
        values = {k: v for k, v in p.items() if v is not None}
        used = set()
        with np.errstate(all="ignore"):
            base = self.quantities(values)
            for name, value in values.items():
                if not self.Parameters.used(name):
                    continue
                v = float(value)
                trial = np.array([np.nan, v + 0.5 * abs(v) + 0.5])
                try:
                    moved = self.dependent_values(values, {name: trial}, options)
                except (InputError, ValueError, ArithmeticError):
                    # a rule that refuses the change (a coefficient E and G replace): the
                    # equations' own dependence is the question
                    moved = {**values, name: trial}
                try:
                    q = self.quantities(moved)
                    if any(_differs(q[k], base[k]) for k in wanted):
                        used.add(name)
                except Exception:  # noqa: BLE001 - cannot tell: say used, never hide one
                    used.add(name)
        return frozenset(used)

    def quantity_values(self, params: Mapping[str, Any],
                        options: Mapping[str, str]) -> tuple[list[np.ndarray], int]:
        """Values of the equations' quantities, flattened to one batch axis.

        Parameters
        ----------
        params : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        options : mapping of str to str
            Option name -> value.

        Returns
        -------
        values : list of ndarray, each shape (B,)
            In the order of ``system(options).quantities``.
        batch : int
            B, the number of parameter sets (1 for scalar parameters).
        """
        return self._quantity_values(params, self.system_info(options))

    def _quantity_values(self, params: Mapping[str, Any], info: SystemInfo):
        q = self.quantities(params)
        values = [np.asarray(q[name], dtype=float) for name in info.quantities]
        # the batch is that of the parameters too (a batch over a parameter the
        # equations do not use, such as d under strut = given, keeps its size)
        shape = np.broadcast_shapes(*(v.shape for v in values),
                                    *(np.shape(v) for v in params.values())) or (1,)
        return [np.broadcast_to(v, shape).reshape(-1) for v in values], int(np.prod(shape))

    def _compiled_equilibrium(self, options: Mapping[str, str]):
        def build(system: SymbolicSystem) -> tuple[dict[str, Any], dict[str, Callable]]:
            args = [*system.states, system.speed, *system.quantities]
            return {}, {"force": _lambdify(args, list(system.autonomous)),
                        "jac": _lambdify(args, list(system.jacobian_full))}

        _meta, funcs = self._compiled_entry("equilibrium", options, build)
        return _Entries(funcs["force"]), _Entries(funcs["jac"])

    def equilibrium(self, params: Mapping[str, Any], options: Mapping[str, str], *,
                    speed: float = 1.0) -> np.ndarray:
        """The equilibrium state of each parameter set, shape (B, n).

        Zero except for the states listed in ``SymbolicSystem.equilibrium``,
        which Newton's method finds from ``F(x) = 0`` (vectorised over the
        batch). The reference models' equilibria do not depend on the speed;
        ``speed`` is only where F is evaluated (V = 0 may be singular).

        Parameters
        ----------
        params : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        options : mapping of str to str
            Option name -> value.
        speed : float
            Speed [m/s] at which F is evaluated.

        Raises
        ------
        InputError
            If Newton's method does not converge for some parameter set.
        """
        info = self.system_info(options)
        values, batch = self._quantity_values(params, info)
        n = len(info.states)
        x = np.zeros((batch, n))
        if not info.equilibrium:
            return x
        force, jac = self._compiled_equilibrium(options)
        v = np.full(batch, float(speed))
        for _ in range(50):
            args = [*x.T, v, *values]
            f = force(args, (batch,))
            step = np.linalg.solve(jac(args, (batch,)).reshape(batch, n, n), f[..., None])[..., 0]
            x = x - step
            if np.all(np.abs(step) <= 1e-14 * (1 + np.abs(x))):
                break
        residual = np.abs(force([*x.T, v, *values], (batch,))).max(axis=1)
        scale = 1 + np.abs(jac([*x.T, v, *values], (batch,))).max(axis=1) * (1 + np.abs(x).max(1))
        if not np.all(np.isfinite(x)) or np.any(residual > 1e-9 * scale):
            raise InputError(f"model {self.name}: no equilibrium found (Newton's method did"
                             " not converge); check the parameters")
        return x

    def _compiled_linear(self, options: Mapping[str, str]):
        def build(system: SymbolicSystem) -> tuple[dict[str, Any], dict[str, Callable]]:
            parts = system.speed_powers(system.jacobian)
            syms = [*system.quantities, *system.equilibrium_symbols]
            funcs = {"mass": _lambdify(list(system.quantities), list(system.mass))}
            funcs.update({f"A{k}": _lambdify(syms, list(m)) for k, m in parts.items()})
            return {"n": len(system.states), "powers": list(parts)}, funcs

        meta, funcs = self._compiled_entry("linear", options, build)
        return (int(meta["n"]), _Entries(funcs["mass"]),
                {int(k): _Entries(funcs[f"A{k}"]) for k in meta["powers"]})

    def _equilibrium_values(self, params, options, info: SystemInfo) -> list[np.ndarray]:
        if not info.equilibrium:
            return []
        x = self.equilibrium(params, options)
        return [x[:, info.states.index(name)] for name in info.equilibrium]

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
        info = self.system_info(options)
        values, batch = self._quantity_values(params, info)
        args = values + self._equilibrium_values(params, options, info)
        e = mass(values, (batch,)).reshape(batch, n, n)
        coeffs = {k: np.linalg.solve(e, f(args, (batch,)).reshape(batch, n, n))
                  for k, f in funcs.items()}
        return PolyMatrix(coeffs)

    def _compiled_field(self, options: Mapping[str, str]):
        def build(system: SymbolicSystem) -> tuple[dict[str, Any], dict[str, Callable]]:
            g = [system.ground] if system.ground is not None else [sp.Dummy("g")]
            args = [*system.states, system.speed, *system.quantities, *g]
            return {}, {"force": _lambdify(args, list(system.force)),
                        "mass": _lambdify(list(system.quantities), system.mass, cse=False)}

        _meta, funcs = self._compiled_entry("field", options, build)
        return funcs["force"], funcs["mass"]

    def field_function(self, params: Mapping[str, Any], options: Mapping[str, str]):
        """A fast ``f(x, speed, ground) -> x_dot`` for one parameter set.

        The quantities and the inverse mass matrix are computed once; ``x`` may be
        (n,) or (n, M) with ``speed`` and ``ground`` scalars or (M,) arrays.

        Parameters
        ----------
        params : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        options : mapping of str to str
            Option name -> value.
        """
        force, mass = self._compiled_field(options)
        values, batch = self._quantity_values(params, self.system_info(options))
        if batch != 1:
            raise ValueError("field_function takes one parameter set")
        values = [float(v[0]) for v in values]
        inv = np.linalg.inv(np.asarray(mass(*values), dtype=float))

        def f(x: np.ndarray, speed: Any, ground: Any = 0.0) -> np.ndarray:
            x = np.asarray(x, dtype=float)
            rows = force(*x, speed, *values, ground)
            if x.ndim == 1 and np.ndim(speed) == 0 and np.ndim(ground) == 0:
                # one state (an integrator's call): the same floats, without broadcast_to
                return inv @ np.array([float(r) for r in rows])
            return inv @ np.array([np.broadcast_to(np.asarray(r, dtype=float), x.shape[1:])
                                   for r in rows])

        return f

    def vector_field(self, x: np.ndarray, speed: Any, params: Mapping[str, Any],
                     options: Mapping[str, str], ground: Any = 0.0) -> np.ndarray:
        """The model's vector field ``x_dot = E^-1 F(x; p, V)``.

        Parameters
        ----------
        x : ndarray, shape (n,) or (n, M)
            State(s), in the order of :attr:`state_names`, SI units.
        speed : float or ndarray (M,)
            Forward speed V [m/s].
        params : mapping
            Parameter values (SI), one set.
        options : mapping
            Model options.
        ground : float or ndarray (M,)
            Lateral velocity of the runway under the tire [m/s] (models with a
            ``ground`` input; ignored otherwise).
        """
        return self.field_function(params, options)(x, speed, ground)

    def charpoly_coefficients(self, options: Mapping[str, str]):
        """Characteristic polynomial ``det(lambda E - J(V))`` in symbolic form.

        Parameters
        ----------
        options : mapping of str to str
            Option name -> value.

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
            system = self.system(options)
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

        Parameters
        ----------
        params : mapping of str to float or ndarray
            Parameter name -> value (SI units; arrays for a batch).
        options : mapping of str to str
            Option name -> value.

        Returns
        -------
        ndarray, shape (B, n + 1, D + 1)
            ``c[b, k, j]`` is the coefficient of ``lambda**(n-k) * V**j``.
        """
        def build(system: SymbolicSystem) -> tuple[dict[str, Any], dict[str, Callable]]:
            _lam, coeffs = self.charpoly_coefficients(options)
            polys = [sp.Poly(c, system.speed) for c in coeffs]
            degree = max(p.degree() for p in polys)
            exprs = [p.coeff_monomial(system.speed ** j) for p in polys
                     for j in range(degree + 1)]
            syms = [*system.quantities, *system.equilibrium_symbols]
            return {"rows": len(coeffs), "degree": degree}, {"coeffs": _lambdify(syms, exprs)}

        meta, funcs = self._compiled_entry("charpoly", options, build)
        rows, degree, func = int(meta["rows"]), int(meta["degree"]), _Entries(funcs["coeffs"])
        info = self.system_info(options)
        values, batch = self._quantity_values(params, info)
        args = values + self._equilibrium_values(params, options, info)
        return func(args, (batch,)).reshape(batch, rows, degree + 1)

    def derivatives(self, options: Mapping[str, str]) -> Derivatives:
        """Compiled vector field, Jacobian, speed derivative and 2nd/3rd derivatives.

        Built once per model and options (symbolic differentiation, then
        lambdified; kept on disk like every compiled function, so a warm start
        does no symbolic work); used by the Hopf normal form and the
        periodic-orbit solvers.

        Parameters
        ----------
        options : mapping of str to str
            Option name -> value.
        """
        key = ("derivs", tuple(sorted(options.items())))
        cache = self._cache()
        if key not in cache:
            def build(system: SymbolicSystem) -> tuple[dict[str, Any], dict[str, Callable]]:
                x, f = system.states, system.autonomous
                n = len(x)
                args = [*x, system.speed, *system.quantities]
                pairs = [(j, k) for j in range(n) for k in range(j, n)]
                triples = [(j, k, m) for j in range(n) for k in range(j, n)
                           for m in range(k, n)]
                jac = system.jacobian_full
                d2 = [[sp.diff(jac[i, j], x[k]) for (j, k) in pairs] for i in range(n)]
                d3 = [[sp.diff(d2[i][pairs.index((j, k))], x[m]) for (j, k, m) in triples]
                      for i in range(n)]
                flat2 = [e for row in d2 for e in row]
                flat3 = [e for row in d3 for e in row]
                meta = {"n": n, "pairs": pairs, "triples": triples,
                        "linear": bool(all(e == 0 for e in flat2)
                                       and all(e == 0 for e in flat3))}
                return meta, {
                    "d2": _lambdify(args, flat2), "d3": _lambdify(args, flat3),
                    "force": _lambdify(args, list(f)), "jac": _lambdify(args, list(jac)),
                    "dv": _lambdify(args, list(sp.diff(f, system.speed))),
                    "mass": _lambdify(list(system.quantities), list(system.mass))}

            meta, funcs = self._compiled_entry("derivatives", options, build)
            cache[key] = Derivatives(
                n=int(meta["n"]), pairs=tuple(tuple(p) for p in meta["pairs"]),
                triples=tuple(tuple(t) for t in meta["triples"]),
                d2=_Entries(funcs["d2"]), d3=_Entries(funcs["d3"]), linear=bool(meta["linear"]),
                force=funcs["force"], jac=funcs["jac"], dv=funcs["dv"],
                mass=_Entries(funcs["mass"]))
        return cache[key]
