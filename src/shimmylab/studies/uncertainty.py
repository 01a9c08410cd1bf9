"""Uncertain gears: the uncertainty specification, sampling, and Monte Carlo.

A real gear is not its nominal table: tire pressure and wear, damper leakage
and temperature, freeplay, manufacturing tolerances. This module answers *what
is the probability that the critical speed falls below the highest ground
speed?* The specification is a TOML file (:func:`load_spec`)::

    title = "Table 1 gear: tolerances and a leaking damper"
    required_speed = 120.0           # [m/s] optional: V_required of P(Vcr < V_required)

    [parameters]                     # one uncertain parameter per key (SI units)
    Ks = { distribution = "uniform", tolerance = "10%" }          # nominal x (1 -+ 0.1)
    KDelta = { distribution = "normal", tolerance = "10%" }       # mean nominal, 3 std = 10 %
    sigma = { distribution = "truncnormal", mean = 0.22, std = 0.01, low = 0.2, high = 0.24 }
    Csh = { distribution = "lognormal", mean = 100.0, std = 10.0 }
    Cphi = { distribution = "triangular", low = 0.8, mode = 0.9, high = 1.0 }

    [correlation]                    # optional
    method = "rank"                  # "rank" (Spearman) or "gaussian" (copula correlation)
    pairs = [["Ks", "Ktheta", 0.5]]

    [scenarios.leaky-damper]         # named degradation scenarios, applied on request
    description = "the damper loses up to 60 % of its damping"
    Csh = { factor = { distribution = "uniform", low = 0.4, high = 1.0 } }

    [scenarios.worn-tire]
    KDelta = { factor = 0.8 }
    sigma = { factor = 0.9 }

Distributions (``distribution = ...``) and how each may be given:

========== ============================================ ==============================
name       by values                                    by ``tolerance = "P%"``
========== ============================================ ==============================
normal     ``mean`` (default: the gear's value), ``std``  mean = nominal, std = P% / sigmas
lognormal  ``mean`` (default nominal), ``std`` (of the    as normal
           variable itself, not of its logarithm)
uniform    ``low``, ``high``                            nominal x (1 -+ P%)
triangular ``low``, ``mode`` (default nominal), ``high``  nominal x (1 -+ P%), mode nominal
truncnormal ``mean``, ``std``, ``low``, ``high``          std = P% / sigmas, cut at -+ P%
========== ============================================ ==============================

``sigmas`` (default 3) is how many standard deviations the tolerance band is.
A scenario changes parameters by a ``factor`` (multiplies), an ``offset``
(adds; the parameter's unit) or a ``value`` (replaces); a factor or offset is
a number or a distribution (then it is one more uncertain variable, named
``scenario:parameter``). Scenarios apply after the tolerances, in the order
asked for.

Correlations are a Gaussian copula: the normal scores of the variables are
correlated. ``method = "gaussian"`` gives their correlation directly;
``method = "rank"`` gives Spearman rank correlations, converted exactly
(``r = 2 sin(pi rho / 6)``).

A spec that cannot be used is refused with one line naming the file, the line
and the parameter (``spec.toml:7: parameters.Csh: ...``). A distribution that
puts samples where the model refuses the parameter (a normal damper rate that
can be negative) is refused up front: use ``truncnormal`` or ``lognormal``;
a sample the model still refuses (a cross-field rule) stops the run with its
index and values. No sample is ever dropped.

Monte Carlo (:func:`monte_carlo`) evaluates the first critical speed of every
sample with the batch engine, in chunks (in-process or on dask, resumable as
sweeps). A sample with no destabilizing crossing up to ``vmax`` is *censored*
at ``vmax``: it counts, and ``P(Vcr < V)`` stays exact for ``V <= vmax``. A
sample already unstable at ``vmin`` has ``Vcr = vmin``. Sampling is plain
pseudo-random or scrambled Sobol' (``scipy.stats.qmc``).
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from scipy import stats

from shimmylab._io import base_attrs
from shimmylab.errors import InputError, check_number, suggest
from shimmylab.linear.stability import UnresolvedError, model_crossings, speed_range
from shimmylab.models import Gear
from shimmylab.models.registry import model_ref, resolve_model
from shimmylab.results import DatasetResult, Result
from shimmylab.studies.sweeps import check_size, run_chunks

__all__ = [
    "DISTRIBUTIONS", "Distribution", "Variable", "Change", "Scenario", "UncertaintySpec",
    "load_spec", "parse_spec", "GearResponse", "FunctionResponse", "gear_response",
    "evaluate_unit", "sample_unit", "check_run", "proportion_interval", "MonteCarloResult",
    "CaseSummary", "ROUGH_FAILURES",
    "monte_carlo", "SAMPLERS", "BLOCK",
]

#: the distributions a spec may name
DISTRIBUTIONS = ("normal", "lognormal", "uniform", "triangular", "truncnormal")
#: the samplers of :func:`monte_carlo`
SAMPLERS = ("sobol", "random")
#: pseudo-random samples are drawn in blocks of this many, each from its own stream
#: (``SeedSequence(seed, spawn_key=(block,))``), so the samples do not depend on the chunking
BLOCK = 4096
#: uniforms are kept this far from 0 and 1 (the inverse CDF of an unbounded law stays finite)
_U_EPS = 2.0 ** -54
_SPEC_KEYS = {"title", "description", "required_speed", "parameters", "correlation",
              "scenarios"}


# --------------------------------------------------------------------------- distributions
@dataclass(frozen=True)
class Distribution:
    """One marginal law, SI units of the quantity it describes.

    Attributes
    ----------
    kind : str
        One of :data:`DISTRIBUTIONS`.
    mean, std : float
        Mean and standard deviation (normal, lognormal: of the variable itself;
        truncnormal: of the normal before truncation). NaN where unused.
    low, high : float
        Bounds (uniform, triangular, truncnormal). NaN where unused.
    mode : float
        Mode of the triangular law (NaN otherwise).
    """

    kind: str
    mean: float = math.nan
    std: float = math.nan
    low: float = math.nan
    high: float = math.nan
    mode: float = math.nan

    def frozen(self) -> Any:
        """The law as a frozen :mod:`scipy.stats` distribution."""
        if self.kind == "normal":
            return stats.norm(loc=self.mean, scale=self.std)
        if self.kind == "lognormal":
            s2 = math.log1p((self.std / self.mean) ** 2)
            return stats.lognorm(s=math.sqrt(s2), scale=self.mean * math.exp(-s2 / 2))
        if self.kind == "uniform":
            return stats.uniform(loc=self.low, scale=self.high - self.low)
        if self.kind == "triangular":
            width = self.high - self.low
            return stats.triang(c=(self.mode - self.low) / width, loc=self.low, scale=width)
        if self.kind == "truncnormal":
            return stats.truncnorm((self.low - self.mean) / self.std,
                                   (self.high - self.mean) / self.std,
                                   loc=self.mean, scale=self.std)
        raise ValueError(self.kind)  # pragma: no cover - checked on construction

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF of probabilities ``u`` in (0, 1).

        Parameters
        ----------
        u : ndarray
        """
        return self.frozen().ppf(u)

    def from_normal(self, w: np.ndarray) -> np.ndarray:
        """The value at normal score ``w``: ``ppf(Phi(w))``, accurate in both tails.

        Parameters
        ----------
        w : ndarray
            Standard normal scores.
        """
        w = np.asarray(w, dtype=float)
        rv = self.frozen()
        with np.errstate(all="ignore"):
            lo = rv.ppf(stats.norm.cdf(w))
            hi = rv.isf(stats.norm.sf(w))
        return np.where(w > 0, hi, lo)

    def dx_dw(self, w: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Derivative of :meth:`from_normal` at ``w``: ``phi(w)/f(x)``.

        Parameters
        ----------
        w : ndarray
            Standard normal scores.
        x : ndarray
            The values there (:meth:`from_normal`).
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            return stats.norm.pdf(w) / self.frozen().pdf(x)

    def support(self) -> tuple[float, float]:
        """Smallest and largest value the law can give."""
        lo, hi = self.frozen().support()
        return float(lo), float(hi)

    def describe(self, unit: str = "") -> str:
        """One line, e.g. ``uniform(90000, 110000) [low, high] N/m``.

        Parameters
        ----------
        unit : str
            Appended (SI unit of the quantity).
        """
        def f(x: float) -> str:
            return format(x, ".6g")
        args = {"normal": (self.mean, self.std), "lognormal": (self.mean, self.std),
                "uniform": (self.low, self.high),
                "triangular": (self.low, self.mode, self.high),
                "truncnormal": (self.mean, self.std, self.low, self.high)}[self.kind]
        names = {"normal": "mean, std", "lognormal": "mean, std", "uniform": "low, high",
                 "triangular": "low, mode, high", "truncnormal": "mean, std, low, high"}
        text = f"{self.kind}({', '.join(f(a) for a in args)})"
        return f"{text} [{names[self.kind]}]" + (f" {unit}" if unit and unit != "-" else "")


def make_distribution(kind: str, *, mean: float | None = None, std: float | None = None,
                      low: float | None = None, high: float | None = None,
                      mode: float | None = None,
                      where: str | Callable[..., str] = "distribution") -> Distribution:
    """A checked :class:`Distribution`; bad values raise :class:`InputError` naming ``where``.

    Parameters
    ----------
    kind : str
        One of :data:`DISTRIBUTIONS`.
    mean, std, low, high, mode : float, optional
        As the law needs (see :class:`Distribution`).
    where : str or callable
        Named at the start of error messages (a callable: ``where(key)`` names
        the entry of a key, ``where()`` the law's table).
    """
    def at(key: str | None = None) -> str:
        if callable(where):
            return where(key) if key else where()
        return where

    if kind not in DISTRIBUTIONS:
        raise InputError(f"{at()}: unknown distribution {kind!r}"
                         f"{suggest(str(kind), DISTRIBUTIONS)} (one of {', '.join(DISTRIBUTIONS)})")
    need = {"normal": ("mean", "std"), "lognormal": ("mean", "std"), "uniform": ("low", "high"),
            "triangular": ("low", "mode", "high"),
            "truncnormal": ("mean", "std", "low", "high")}[kind]
    given = {"mean": mean, "std": std, "low": low, "high": high, "mode": mode}
    for name in need:
        if given[name] is None:
            raise InputError(f"{at()}: {kind} needs {', '.join(need)} (missing {name})")
    for name, value in given.items():
        if value is not None and name not in need:
            raise InputError(f"{at(name)}: {kind} takes {', '.join(need)}, not {name}")
        if value is not None and not math.isfinite(value):
            raise InputError(f"{at(name)}: {name} must be a finite number (got {value})")
    g = {k: float(v) for k, v in given.items() if v is not None}
    if "std" in g and not g["std"] > 0:
        raise InputError(f"{at('std')}: std must be positive (got {g['std']:g})")
    if kind == "lognormal" and not g["mean"] > 0:
        raise InputError(f"{at('mean')}: a lognormal needs a positive mean (got {g['mean']:g})")
    if "low" in g and not g["low"] < g["high"]:
        raise InputError(f"{at('low')}: low must be less than high (got {g['low']:g}, "
                         f"{g['high']:g})")
    if kind == "triangular" and not g["low"] <= g["mode"] <= g["high"]:
        raise InputError(f"{at('mode')}: the mode must lie in [low, high] (got {g['mode']:g})")
    if kind == "truncnormal":
        a, b = (g["low"] - g["mean"]) / g["std"], (g["high"] - g["mean"]) / g["std"]
        if stats.norm.cdf(b) - stats.norm.cdf(a) < 1e-12:
            raise InputError(f"{at()}: [low, high] holds almost none of the normal's mass "
                             f"(mean {g['mean']:g}, std {g['std']:g})")
    return Distribution(kind, **g)


# --------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class Variable:
    """One uncertain input of a spec.

    Attributes
    ----------
    name : str
        The parameter name, or ``scenario:parameter`` for a random scenario change.
    parameter : str
        The parameter it acts on.
    role : {"value", "factor", "offset"}
        The parameter's value itself, a factor on it, or an offset added to it.
    distribution : Distribution
    unit : str
        SI unit of the variable (``"-"`` for a factor).
    nominal : float
        The gear's value (``"value"``), 1 (``"factor"``) or 0 (``"offset"``).
    scenario : str
        The scenario it belongs to ("" for a tolerance).
    line : int
        Line of the spec file that defines it (0 if not from a file).
    """

    name: str
    parameter: str
    role: str
    distribution: Distribution
    unit: str = "-"
    nominal: float = math.nan
    scenario: str = ""
    line: int = 0

    @property
    def label(self) -> str:
        """Words for tables and figures."""
        if self.role == "value":
            return self.parameter
        return f"{self.parameter} {self.role} ({self.scenario})"


@dataclass(frozen=True)
class Change:
    """One change a scenario makes: ``factor``, ``offset`` or ``value`` of a parameter.

    Attributes
    ----------
    parameter : str
        The parameter changed.
    kind : {"factor", "offset", "value"}
    amount : float
        The number, or NaN when ``variable`` gives it.
    variable : str
        The name of the random :class:`Variable` that gives the amount ("" if fixed).
    """

    parameter: str
    kind: str
    amount: float = math.nan
    variable: str = ""


@dataclass(frozen=True)
class Scenario:
    """A named degradation scenario: changes applied after the tolerances.

    Attributes
    ----------
    name, description : str
    changes : tuple of Change
    """

    name: str
    description: str
    changes: tuple[Change, ...]


@dataclass(frozen=True)
class UncertaintySpec:
    """An uncertainty specification bound to a parameter space.

    Attributes
    ----------
    variables : tuple of Variable
        Every uncertain input: the tolerances first, then the random scenario
        changes (in file order). Column ``j`` of every sample matrix is
        ``variables[j]``.
    correlation : ndarray, shape (d, d)
        Correlation of the normal scores (Gaussian copula); identity if none.
    scenarios : dict of str -> Scenario
    title : str
    required_speed : float
        ``V_required`` [m/s] from the file (NaN if not given).
    source : str
        The file it was read from ("" if built in code).
    correlation_method : str
        ``"rank"``, ``"gaussian"`` or ``""`` (none).
    """

    variables: tuple[Variable, ...]
    correlation: np.ndarray
    scenarios: dict[str, Scenario] = field(default_factory=dict)
    title: str = ""
    required_speed: float = math.nan
    source: str = ""
    correlation_method: str = ""

    @property
    def names(self) -> list[str]:
        """Variable names, in column order."""
        return [v.name for v in self.variables]

    @property
    def dimension(self) -> int:
        """Number of uncertain variables."""
        return len(self.variables)

    @property
    def correlated(self) -> bool:
        """Whether the spec correlates any two variables."""
        return bool(np.any(self.correlation != np.eye(self.dimension)))

    @property
    def cholesky(self) -> np.ndarray:
        """Lower Cholesky factor ``L`` of :attr:`correlation` (``w = L z``)."""
        return np.linalg.cholesky(self.correlation)

    def check_scenarios(self, scenarios: Sequence[str]) -> tuple[str, ...]:
        """The scenario names, checked against the spec (``InputError`` naming ``scenarios``).

        Parameters
        ----------
        scenarios : sequence of str
        """
        out = []
        for name in scenarios:
            if name not in self.scenarios:
                known = ", ".join(self.scenarios) or "none"
                raise InputError(f"scenarios: unknown scenario '{name}'"
                                 f"{suggest(name, self.scenarios)} (the spec has: {known})")
            out.append(name)
        return tuple(out)

    def active(self, scenarios: Sequence[str] = ()) -> list[int]:
        """Columns of the variables in use with these scenarios (tolerances always).

        Parameters
        ----------
        scenarios : sequence of str
        """
        return [j for j, v in enumerate(self.variables)
                if not v.scenario or v.scenario in scenarios]

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Variable values of independent uniforms ``u`` (N, d), through the copula.

        Parameters
        ----------
        u : ndarray, shape (N, d)
        """
        u = np.clip(np.asarray(u, dtype=float), _U_EPS, 1 - _U_EPS)
        if not self.correlated:
            return np.column_stack([v.distribution.ppf(u[:, j])
                                    for j, v in enumerate(self.variables)]) \
                if self.dimension else np.zeros((u.shape[0], 0))
        return self.from_normal(stats.norm.ppf(u))

    def from_normal(self, z: np.ndarray) -> np.ndarray:
        """Variable values of independent standard normal ``z`` (N, d): ``x = F^-1(Phi(L z))``.

        Parameters
        ----------
        z : ndarray, shape (N, d)
        """
        w = np.atleast_2d(z) @ self.cholesky.T
        return np.column_stack([v.distribution.from_normal(w[:, j])
                                for j, v in enumerate(self.variables)])

    def parameters(self, x: np.ndarray, scenarios: Sequence[str] = (),
                   base: Mapping[str, float] | None = None) -> dict[str, np.ndarray]:
        """Parameter values of variable values ``x`` (N, d), the scenarios applied in order.

        Only the parameters that the tolerances or the scenarios touch are
        returned; ``base`` (the gear's values) gives those a scenario changes
        without a tolerance.

        Parameters
        ----------
        x : ndarray, shape (N, d)
            Variable values.
        scenarios : sequence of str
            Scenarios applied, in order.
        base : mapping, optional
            The gear's values.
        """
        x = np.atleast_2d(x)
        col = {v.name: j for j, v in enumerate(self.variables)}
        out: dict[str, np.ndarray] = {}
        for j, v in enumerate(self.variables):
            if v.role == "value":
                out[v.parameter] = x[:, j].copy()
        for name in scenarios:
            for ch in self.scenarios[name].changes:
                if ch.parameter not in out:
                    nominal = (base or {}).get(ch.parameter)
                    if nominal is None:
                        raise InputError(f"scenario {name}: parameter '{ch.parameter}' has no "
                                         "value to change")
                    out[ch.parameter] = np.full(x.shape[0], float(nominal))
                amount = x[:, col[ch.variable]] if ch.variable else ch.amount
                if ch.kind == "factor":
                    out[ch.parameter] = out[ch.parameter] * amount
                elif ch.kind == "offset":
                    out[ch.parameter] = out[ch.parameter] + amount
                else:
                    out[ch.parameter] = np.broadcast_to(amount, (x.shape[0],)).astype(float)
        return out

    def describe(self) -> list[str]:
        """One line per variable and per scenario."""
        lines = [f"{v.label}: {v.distribution.describe(v.unit)}" for v in self.variables
                 if not v.scenario]
        for s in self.scenarios.values():
            parts = []
            for ch in s.changes:
                amount = (next(v.distribution.describe(v.unit) for v in self.variables
                               if v.name == ch.variable) if ch.variable else f"{ch.amount:g}")
                parts.append(f"{ch.parameter} {ch.kind} {amount}")
            lines.append(f"scenario {s.name}: " + "; ".join(parts)
                         + (f" ({s.description})" if s.description else ""))
        return lines


class _Lines:
    """Where each key of a TOML text is defined: dotted path -> line number (1-based)."""

    _HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_\-.\s\"']+?)\s*\]\]?\s*(#.*)?$")
    _KEY = re.compile(r"^\s*((?:[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*')"
                      r"(?:\s*\.\s*(?:[A-Za-z0-9_-]+|\"[^\"]*\"|'[^']*'))*)\s*=")

    def __init__(self, text: str):
        self.lines: dict[tuple[str, ...], int] = {}
        table: tuple[str, ...] = ()
        depth = 0  # open brackets of a value that spans lines (a multi-line array)
        for i, raw in enumerate(text.splitlines(), start=1):
            bare = re.sub(r"\"(?:[^\"\\]|\\.)*\"|'[^']*'|#.*$", "", raw)
            if depth > 0:
                depth = max(depth + bare.count("[") - bare.count("]"), 0)
                continue
            m = self._HEADER.match(raw)
            if m:
                table = self._split(m.group(1))
                self.lines.setdefault(table, i)
                continue
            k = self._KEY.match(raw)
            if k:
                value = bare[bare.index("=") + 1:] if "=" in bare else ""
                depth = max(value.count("[") - value.count("]"), 0)
                path = table + self._split(k.group(1))
                self.lines.setdefault(path, i)
                # keys of an inline table on the same line
                rest = raw[k.end():]
                for sub in re.finditer(r"([A-Za-z0-9_-]+)\s*=", rest):
                    self.lines.setdefault(path + (sub.group(1),), i)

    @staticmethod
    def _split(text: str) -> tuple[str, ...]:
        parts = re.findall(r"\"([^\"]*)\"|'([^']*)'|([^.\s]+)", text)
        return tuple(next(p for p in part if p) if any(part) else "" for part in parts)

    def line(self, *path: str) -> int:
        """Line of the nearest defined ancestor of ``path`` (0 if none)."""
        p = tuple(path)
        while p:
            if p in self.lines:
                return self.lines[p]
            p = p[:-1]
        return 0


class _Where:
    """Error locations of one spec file: ``file:line: dotted.path``."""

    def __init__(self, label: str, text: str):
        self.label, self.lines = label, _Lines(text)

    def __call__(self, *path: str) -> str:
        line = self.lines.line(*path)
        loc = f"{self.label}:{line}" if line else self.label
        return f"{loc}: {'.'.join(path)}" if path else loc


def _number(value: Any, where: str, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where}: {name} must be a number (got {value!r})")
    if not math.isfinite(value):
        raise InputError(f"{where}: {name} must be a finite number (got {value})")
    return float(value)


def _percent(value: Any, where: str) -> float:
    text = str(value).strip() if isinstance(value, str) else ""
    if not text.endswith("%"):
        raise InputError(f"{where}: tolerance must be a percent as text, e.g. tolerance = "
                         f"\"10%\" (got {value!r})")
    try:
        p = float(text[:-1])
    except ValueError:
        raise InputError(f"{where}: tolerance {value!r} is not a percent") from None
    if not (math.isfinite(p) and 0 < p < 100):
        raise InputError(f"{where}: tolerance must be between 0 and 100 % (got {value!r})")
    return p / 100.0


_LAW_KEYS = {"distribution", "mean", "std", "low", "high", "mode", "tolerance", "sigmas"}


def _law(entry: Any, where: Callable[..., str], path: tuple[str, ...],
         nominal: float | None) -> Distribution:
    """A distribution from one table of the spec (``nominal``: for tolerances and defaults)."""
    here = where(*path)
    if not isinstance(entry, dict):
        raise InputError(f"{here}: expected a table such as {{ distribution = \"uniform\", "
                         f"tolerance = \"10%\" }} (got {entry!r})")
    for key in entry:
        if key not in _LAW_KEYS:
            raise InputError(f"{where(*path, key)}: unknown key '{key}'"
                             f"{suggest(key, _LAW_KEYS)}")
    if "distribution" not in entry:
        raise InputError(f"{here}: missing distribution (one of {', '.join(DISTRIBUTIONS)})")
    kind = entry["distribution"]
    if not isinstance(kind, str) or kind not in DISTRIBUTIONS:
        raise InputError(f"{where(*path, 'distribution')}: unknown distribution {kind!r}"
                         f"{suggest(str(kind), DISTRIBUTIONS)} (one of {', '.join(DISTRIBUTIONS)})")
    vals = {k: _number(entry[k], where(*path, k), k)
            for k in ("mean", "std", "low", "high", "mode", "sigmas") if k in entry}
    if "sigmas" in vals and "tolerance" not in entry:
        raise InputError(f"{where(*path, 'sigmas')}: sigmas goes with a tolerance")
    if "tolerance" in entry:
        tol = _percent(entry["tolerance"], where(*path, "tolerance"))
        if nominal is None or not math.isfinite(nominal):
            raise InputError(f"{here}: a tolerance needs the gear's value, and it has none")
        if nominal == 0:
            raise InputError(f"{here}: a percent tolerance of a zero value is zero; give "
                             "low and high (or mean and std) instead")
        sigmas = vals.pop("sigmas", 3.0)
        if not sigmas > 0:
            raise InputError(f"{where(*path, 'sigmas')}: must be positive (got {sigmas:g})")
        for k in vals:
            if k not in ("mean", "mode") or kind in ("uniform",):
                raise InputError(f"{where(*path, k)}: give either tolerance or {k}, not both")
        band = tol * abs(nominal)
        if kind in ("normal", "lognormal"):
            vals.setdefault("mean", nominal)
            vals["std"] = band / sigmas
        elif kind in ("uniform", "triangular"):
            vals.update(low=nominal - band, high=nominal + band)
            if kind == "triangular":
                vals.setdefault("mode", nominal)
        else:
            vals.setdefault("mean", nominal)
            vals.update(std=band / sigmas, low=nominal - band, high=nominal + band)
    elif kind in ("normal", "lognormal", "truncnormal") and "mean" not in vals \
            and nominal is not None:
        vals["mean"] = nominal
    elif kind == "triangular" and "mode" not in vals and nominal is not None:
        vals["mode"] = nominal
    def loc(key: str | None = None) -> str:
        return where(*path, key) if key and key in entry else here

    return make_distribution(kind, where=loc, **vals)


def _bounds(gear: Gear, name: str) -> tuple[float, float, bool, bool]:
    """(lower, upper, lower open, upper open) of a parameter's declared bounds."""
    lo, hi, lo_open, hi_open = -math.inf, math.inf, False, False
    for meta in gear.model.Parameters.model_fields[name].metadata:
        for attr in ("gt", "ge"):
            b = getattr(meta, attr, None)
            if b is not None:
                lo, lo_open = float(b), attr == "gt"
        for attr in ("lt", "le"):
            b = getattr(meta, attr, None)
            if b is not None:
                hi, hi_open = float(b), attr == "lt"
    return lo, hi, lo_open, hi_open


#: a law that puts more than this probability where the model refuses the parameter is refused
OUTSIDE_TOLERANCE = 1e-9


def _check_support(gear: Gear, var: Variable, where: str) -> None:
    """Refuse a law that puts samples where the model refuses the parameter."""
    lo, hi, _lo_open, _hi_open = _bounds(gear, var.parameter)
    rv = var.distribution.frozen()
    unit = var.unit if var.unit not in ("", "-") else ""
    if var.role == "value":
        below = float(rv.cdf(lo)) if math.isfinite(lo) else 0.0
        above = float(rv.sf(hi)) if math.isfinite(hi) else 0.0
        fix = ("use truncnormal with low >= {b:g}, or lognormal" if var.distribution.kind in
               ("normal",) else "narrow it")
        for p, side, bound in ((below, "below", lo), (above, "above", hi)):
            if p > OUTSIDE_TOLERANCE:
                raise InputError(
                    f"{where}: {var.distribution.describe(unit)} puts {100 * p:.3g} % of its "
                    f"samples {side} {bound:g}, where the model refuses {var.parameter}; "
                    + fix.format(b=bound))
    elif var.role == "factor" and lo >= 0:
        below = float(rv.cdf(0.0))
        if below > OUTSIDE_TOLERANCE:
            raise InputError(f"{where}: the factor {var.distribution.describe()} is negative "
                             f"in {100 * below:.3g} % of its samples, where the model refuses "
                             f"{var.parameter}; use truncnormal with low >= 0, or uniform")


def parse_spec(text: str, gear: Gear, *, label: str = "spec") -> UncertaintySpec:
    """Parse the TOML text of an uncertainty specification against a gear.

    Parameters
    ----------
    text : str
        The TOML text (layout in the module docstring).
    gear : Gear
        The gear whose parameters the spec names (nominal values, units, bounds).
    label : str
        Named in error messages (the file name).

    Returns
    -------
    UncertaintySpec

    Raises
    ------
    InputError
        Malformed TOML, an unknown key, parameter or distribution, a bad value,
        a law the model refuses, a correlation matrix that is not positive
        definite: one line naming the file, the line and the entry.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{label}: malformed TOML ({exc})") from None
    except RecursionError:
        raise InputError(f"{label}: malformed TOML (nested too deeply)") from None
    where = _Where(label, text)
    for key in data:
        if key not in _SPEC_KEYS:
            raise InputError(f"{where(key)}: unknown key '{key}'{suggest(key, _SPEC_KEYS)}")
    names = gear.model.Parameters.names()
    values = gear.values()
    unit = gear.model.Parameters.unit
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise InputError(f"{where('parameters')}: must be a table of parameters")
    variables: list[Variable] = []
    for name, entry in params.items():
        if name not in names:
            raise InputError(f"{where('parameters', name)}: unknown parameter '{name}'"
                             f"{suggest(name, names)} (model {gear.model.name})")
        nominal = values.get(name)
        dist = _law(entry, where, ("parameters", name), nominal)
        var = Variable(name=name, parameter=name, role="value", distribution=dist,
                       unit=unit(name), nominal=math.nan if nominal is None else nominal,
                       line=where.lines.line("parameters", name))
        _check_support(gear, var, where("parameters", name))
        variables.append(var)
    scenarios: dict[str, Scenario] = {}
    raw_scen = data.get("scenarios", {})
    if not isinstance(raw_scen, dict):
        raise InputError(f"{where('scenarios')}: must be a table of named scenarios")
    for sname, body in raw_scen.items():
        if not isinstance(body, dict):
            raise InputError(f"{where('scenarios', sname)}: must be a table")
        if ":" in sname or "+" in sname or "," in sname:
            raise InputError(f"{where('scenarios', sname)}: a scenario name may not contain "
                             "':', '+' or ','")
        desc = body.get("description", "")
        if not isinstance(desc, str):
            raise InputError(f"{where('scenarios', sname, 'description')}: must be text")
        changes = []
        for pname, ch in body.items():
            if pname == "description":
                continue
            here = where("scenarios", sname, pname)
            if pname not in names:
                raise InputError(f"{here}: unknown parameter '{pname}'{suggest(pname, names)}")
            if not isinstance(ch, dict) or len(ch) != 1 or \
                    next(iter(ch)) not in ("factor", "offset", "value"):
                raise InputError(f"{here}: give one of factor, offset or value, e.g. "
                                 f"{pname} = {{ factor = 0.8 }}")
            kind, amount = next(iter(ch.items()))
            if values.get(pname) is None and kind != "value" and pname not in params:
                raise InputError(f"{here}: the gear gives no {pname} to change; use value")
            if isinstance(amount, dict):
                if kind == "value":
                    raise InputError(f"{where('scenarios', sname, pname, kind)}: a value is a "
                                     "number; for a random value give a tolerance in "
                                     "[parameters]")
                nominal = 1.0 if kind == "factor" else 0.0
                dist = _law(amount, where, ("scenarios", sname, pname, kind), nominal)
                var = Variable(name=f"{sname}:{pname}", parameter=pname, role=kind,
                               distribution=dist, unit="-" if kind == "factor" else unit(pname),
                               nominal=nominal, scenario=sname,
                               line=where.lines.line("scenarios", sname, pname))
                _check_support(gear, var, where("scenarios", sname, pname, kind))
                variables.append(var)
                changes.append(Change(pname, kind, variable=var.name))
            else:
                num = _number(amount, where("scenarios", sname, pname, kind), kind)
                if kind == "factor" and num < 0 and _bounds(gear, pname)[0] >= 0:
                    raise InputError(f"{here}: a negative factor makes {pname} negative")
                changes.append(Change(pname, kind, amount=num))
        if not changes:
            raise InputError(f"{where('scenarios', sname)}: changes no parameter")
        scenarios[sname] = Scenario(sname, desc, tuple(changes))
    if not variables:
        raise InputError(f"{where('parameters')}: no uncertain parameter (give at least one in "
                         "[parameters] or a random scenario change)")
    corr, method = _correlation(data.get("correlation"), variables, where)
    req = data.get("required_speed")
    required = math.nan if req is None else _number(req, where("required_speed"),
                                                     "required_speed")
    if req is not None and not required > 0:
        raise InputError(f"{where('required_speed')}: must be positive (got {required:g})")
    title = data.get("title", "")
    return UncertaintySpec(variables=tuple(variables), correlation=corr, scenarios=scenarios,
                           title=str(title), required_speed=required, source=label,
                           correlation_method=method)


def _correlation(raw: Any, variables: Sequence[Variable],
                 where: Callable[..., str]) -> tuple[np.ndarray, str]:
    d = len(variables)
    corr = np.eye(d)
    if raw is None:
        return corr, ""
    if not isinstance(raw, dict):
        raise InputError(f"{where('correlation')}: must be a table with method and pairs")
    for key in raw:
        if key not in ("method", "pairs"):
            raise InputError(f"{where('correlation', key)}: unknown key '{key}' "
                             "(method, pairs)")
    method = raw.get("method", "gaussian")
    if method not in ("rank", "gaussian"):
        raise InputError(f"{where('correlation', 'method')}: must be 'rank' or 'gaussian' "
                         f"(got {method!r})")
    pairs = raw.get("pairs", [])
    if not isinstance(pairs, list):
        raise InputError(f"{where('correlation', 'pairs')}: must be a list of [A, B, r]")
    index = {v.name: j for j, v in enumerate(variables)}
    here = where("correlation", "pairs")
    for item in pairs:
        if not (isinstance(item, list) and len(item) == 3 and isinstance(item[0], str)
                and isinstance(item[1], str)):
            raise InputError(f"{here}: each pair is [\"A\", \"B\", r] (got {item!r})")
        a, b, r = item
        for n in (a, b):
            if n not in index:
                raise InputError(f"{here}: '{n}' is not an uncertain variable of the spec"
                                 f"{suggest(n, index)}")
        if a == b:
            raise InputError(f"{here}: [{a}, {b}]: a variable is not correlated with itself")
        r = _number(r, here, f"the correlation of {a} and {b}")
        if not -1 < r < 1:
            raise InputError(f"{here}: the correlation of {a} and {b} must lie in (-1, 1) "
                             f"(got {r:g})")
        i, j = index[a], index[b]
        if corr[i, j] != 0:
            raise InputError(f"{here}: the pair {a}, {b} is given twice")
        rho = 2 * math.sin(math.pi * r / 6) if method == "rank" else r
        corr[i, j] = corr[j, i] = rho
    try:
        np.linalg.cholesky(corr)
    except np.linalg.LinAlgError:
        raise InputError(f"{where('correlation')}: the correlations are not consistent (the "
                         "matrix is not positive definite); weaken some pairs") from None
    return corr, method


def load_spec(path: str | Path, gear: Gear) -> UncertaintySpec:
    """Read an uncertainty specification file (TOML) for a gear.

    Parameters
    ----------
    path : str or path-like
        The spec file.
    gear : Gear
        The gear it describes.

    Returns
    -------
    UncertaintySpec

    Raises
    ------
    InputError
        Missing or unreadable file, or a bad spec (see :func:`parse_spec`).
    """
    p = Path(path)
    try:
        text = p.read_text("utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such spec file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a spec file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: cannot read the spec file ({exc.__class__.__name__})") \
            from None
    return parse_spec(text, gear, label=str(path))


# --------------------------------------------------------------------------- responses
@dataclass(frozen=True)
class GearResponse:
    """The first critical speed of a gear as a function of its parameters (picklable).

    Called with parameter arrays (those that change), it applies the model's
    rules (the seed model's strut rule), validates every row, and returns
    ``critical_speed`` [m/s] (censored at ``vmax``; ``vmin`` where the gear is
    unstable at ``vmin`` already), ``critical_frequency`` [Hz] (NaN when
    censored), ``censored`` and ``unstable_at_vmin``.

    Attributes
    ----------
    model : ModelRef
        How a worker finds the model.
    options : dict
        Model options.
    base : dict
        The gear's parameter values (SI).
    vmin, vmax : float
        Speed range [m/s].
    output : str
        Name of the response (``"critical_speed"``).
    unit : str
        Its unit.
    """

    model: Any
    options: dict[str, str]
    base: dict[str, float]
    vmin: float
    vmax: float
    output: str = "critical_speed"
    unit: str = "m/s"

    def full(self, changed: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Every parameter after the change, the model's rules applied (not validated).

        Parameters
        ----------
        changed : mapping of str -> ndarray
        """
        model = resolve_model(self.model)
        return model.dependent_values(self.base, changed, self.options)

    def __call__(self, changed: Mapping[str, np.ndarray], *, first: int = 0,
                 what: str = "sample") -> dict[str, np.ndarray]:
        model = resolve_model(self.model)
        size = len(next(iter(changed.values()))) if changed else 1
        try:
            params = model.Parameters.validate_batch(self.full(changed), where=what)
        except InputError as exc:
            raise InputError(_global_index(str(exc), first, what, changed)) from None
        flat = {k: np.broadcast_to(v, (size,)) if v.ndim else np.full(size, float(v))
                for k, v in params.items()}
        try:
            batch = model_crossings(model, flat, self.options, vmin=self.vmin, vmax=self.vmax)
        except UnresolvedError as exc:
            row = int(exc.rows[0])
            raise InputError(f"{what} {first + row} ({_values(changed, row)}): "
                             f"{exc.problems[0]}") from None
        crit = batch.critical_speed
        unstable = ~batch.stable_at_vmin
        censored = ~np.isfinite(crit) & ~unstable
        speed = np.where(unstable, self.vmin, np.where(censored, self.vmax, crit))
        freq = np.where(unstable | censored, np.nan, batch.critical_frequency)
        return {"critical_speed": speed, "critical_frequency": freq, "censored": censored,
                "unstable_at_vmin": unstable}


def _values(changed: Mapping[str, np.ndarray], row: int) -> str:
    return ", ".join(f"{k} = {float(np.asarray(v)[row]):.6g}" for k, v in changed.items())


def _global_index(message: str, first: int, what: str,
                  changed: Mapping[str, np.ndarray]) -> str:
    """``what: ... at index i: ...`` of a chunk -> the global sample index and its values."""
    m = re.search(r" at index (\d+)", message)
    if not m:
        return message
    row = int(m.group(1))
    text = message.replace(m.group(0), "")
    if text.startswith(what + ": "):
        text = text[len(what) + 2:]
    return (f"{what} {first + row} ({_values(changed, row)}) is refused by the model: {text}; "
            "the spec must keep its samples inside the parameter's bounds (truncate it)")


def gear_response(gear: Gear, *, vmin: float | None = None,
                  vmax: float | None = None) -> GearResponse:
    """The critical-speed response of ``gear`` over the speed range (checked).

    Parameters
    ----------
    gear : Gear
    vmin, vmax : float, optional
        Speed range [m/s] (default: the model's).

    Returns
    -------
    GearResponse
    """
    vmin, vmax = speed_range(gear, vmin, vmax)
    return GearResponse(model=model_ref(gear.model), options=dict(gear.options),
                        base=gear.values(), vmin=vmin, vmax=vmax)


@dataclass(frozen=True)
class FunctionResponse:
    """Any vectorised function of the parameters as a response (picklable if ``func`` is).

    ``func(params)`` takes a mapping of name -> array and returns an array; it
    goes through exactly the route a gear's critical speed does (the same
    samples, chunks, estimators), which is how the routes are checked on
    functions whose answers are known (Ishigami, a linear limit state).

    Attributes
    ----------
    func : callable
        ``func(params) -> ndarray``.
    output, unit : str
        Name and unit of the response.
    vmin, vmax : float
        Range of the response (infinite: no censoring).
    """

    func: Callable[[Mapping[str, np.ndarray]], np.ndarray]
    output: str = "response"
    unit: str = "1"
    vmin: float = -math.inf
    vmax: float = math.inf

    def __call__(self, changed: Mapping[str, np.ndarray], *, first: int = 0,
                 what: str = "sample") -> dict[str, np.ndarray]:
        y = np.asarray(self.func(changed), dtype=float)
        n = y.shape[0]
        return {self.output: y, "censored": np.zeros(n, bool),
                "unstable_at_vmin": np.zeros(n, bool)}


# --------------------------------------------------------------------------- sampling
def sample_unit(sampler: str, dimension: int, lo: int, hi: int, seed: int) -> np.ndarray:
    """Independent uniforms of samples ``lo .. hi-1`` (rows) of a stream, shape (hi-lo, d).

    ``"random"``: blocks of :data:`BLOCK` samples, block ``b`` from
    ``numpy.random.default_rng(SeedSequence(seed, spawn_key=(b,)))``;
    ``"sobol"``: the scrambled Sobol' sequence of :class:`scipy.stats.qmc.Sobol`
    (seeded) from point ``lo`` on. Either way a sample depends only on its
    index and the seed, never on how the run is cut into chunks.

    Parameters
    ----------
    sampler : {"sobol", "random"}
    dimension : int
        Columns.
    lo, hi : int
        The sample range.
    seed : int

    Returns
    -------
    ndarray, shape (hi - lo, dimension)
    """
    n = hi - lo
    if dimension == 0 or n <= 0:
        return np.zeros((max(n, 0), dimension))
    if sampler == "sobol":
        import warnings

        from scipy.stats import qmc

        eng = qmc.Sobol(dimension, scramble=True, seed=np.random.default_rng(seed))
        if lo:
            eng.fast_forward(lo)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # balance: the caller asks 2^k
            return eng.random(n)
    first, last = lo // BLOCK, (hi - 1) // BLOCK
    parts = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(b,))).random(
        (BLOCK, dimension)) for b in range(first, last + 1)]
    return np.concatenate(parts)[lo - first * BLOCK:hi - first * BLOCK]


def evaluate_unit(task: dict) -> dict[str, np.ndarray]:
    """One chunk of a Monte Carlo run (a dask task): samples, then every case.

    Parameters
    ----------
    task : dict
        The spec, the response, the cases (tuples of scenario names), the
        sampler, the seed and the sample range ``lo``, ``hi``.

    Returns
    -------
    dict of str -> ndarray
    """
    spec: UncertaintySpec = task["spec"]
    response = task["response"]
    lo, hi = task["lo"], task["hi"]
    u = sample_unit(task["sampler"], spec.dimension, lo, hi, task["seed"])
    x = spec.from_unit(u)
    base = getattr(response, "base", None)
    out: dict[str, list[np.ndarray]] = {}
    for case in task["cases"]:
        params = spec.parameters(x, case, base)
        res = response(params, first=lo, what=f"sample ({'+'.join(case) or 'tolerances'})")
        for k, v in res.items():
            out.setdefault(k, []).append(v)
    return {"x": x, **{k: np.column_stack(v) for k, v in out.items()}}


class _UnitTasks(Sequence):
    """The chunks of a Monte Carlo run, each task built when asked for."""

    def __init__(self, n: int, size: int, **common: Any):
        self.n, self.size, self.common = int(n), int(size), common

    def __len__(self) -> int:
        return -(-self.n // self.size)

    def points_in(self, i: int) -> int:
        return min(self.size, self.n - i * self.size)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        return {**self.common, "lo": i * self.size, "hi": min((i + 1) * self.size, self.n)}


# --------------------------------------------------------------------------- statistics
def proportion_interval(k: np.ndarray | int, n: np.ndarray | int, *, confidence: float = 0.95,
                        method: str = "clopper-pearson") -> tuple[np.ndarray, np.ndarray]:
    """Confidence interval of a binomial proportion ``k/n``.

    Parameters
    ----------
    k, n : int or ndarray
        Successes and trials.
    confidence : float
        Two-sided level.
    method : {"clopper-pearson", "wilson"}
        Exact (beta quantiles) or Wilson score interval.

    Returns
    -------
    (low, high) : ndarrays
    """
    k = np.asarray(k, dtype=float)
    n = np.asarray(n, dtype=float)
    alpha = 1 - confidence
    if method == "clopper-pearson":
        with np.errstate(all="ignore"):
            lo = np.where(k > 0, stats.beta.ppf(alpha / 2, k, n - k + 1), 0.0)
            hi = np.where(k < n, stats.beta.ppf(1 - alpha / 2, k + 1, n - k), 1.0)
        return lo, hi
    if method == "wilson":
        z = stats.norm.ppf(1 - alpha / 2)
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        return np.maximum(centre - half, 0.0), np.minimum(centre + half, 1.0)
    raise InputError(f"interval: must be 'clopper-pearson' or 'wilson' (got {method!r})")


INTERVALS = ("clopper-pearson", "wilson")

#: fewer failures than this and a Monte Carlo ``P(Vcr < V_required)`` is a rough estimate:
#: its coefficient of variation, ``sqrt((1 - P) / (n P))``, about ``1/sqrt(failures)``,
#: exceeds ``1/sqrt(10) = 32 %`` (one failure: 100 %, and the estimate is whichever sample
#: happened to fall below); the summary says so and what to run for a better one
ROUGH_FAILURES = 10


@dataclass(frozen=True)
class CaseSummary(Result):
    """What one case (the tolerances plus some scenarios) of a Monte Carlo run says.

    Attributes
    ----------
    case : str
        ``"tolerances"`` or the scenarios applied, joined by ``+``.
    samples : int
        Samples evaluated (every one counts).
    censored : int
        Samples with no destabilizing crossing up to ``vmax`` (Vcr > vmax).
    unstable_at_vmin : int
        Samples unstable already at ``vmin`` (Vcr = vmin).
    required_speed_m_s : float
        ``V_required`` [m/s] (NaN: none asked).
    failures : int
        Samples with ``Vcr < V_required``.
    probability : float
        ``P(Vcr < V_required)`` estimated (``failures / samples``).
    probability_low, probability_high : float
        Its confidence interval (:attr:`interval`, :attr:`confidence`).
    quantiles : dict of str -> float
        Quantiles of the critical speed [m/s] (``"q05"`` ...), NaN where the
        quantile is censored (above ``vmax``) or not estimable (fewer than
        ``1/q`` samples, ``1/(1 - q)`` for an upper one): :attr:`quantile_status` says which.
    frequency_quantiles : dict of str -> float
        Quantiles of the critical frequency [Hz] over the samples with a crossing (order
        statistics: each is one sample's frequency).
    quantile_status : dict of str -> str
        Per quantile of :attr:`quantiles`: ``"estimated"``, ``"above vmax"``
        (censored: more than ``1 - q`` of the samples have no crossing up to
        ``vmax``) or ``"too few samples"`` (``samples * q < 1``).
    """

    case: str
    samples: int
    censored: int
    unstable_at_vmin: int
    required_speed_m_s: float
    failures: int
    probability: float
    probability_low: float
    probability_high: float
    quantiles: dict[str, float]
    frequency_quantiles: dict[str, float]
    quantile_status: dict[str, str] = field(default_factory=dict)

    def quantile_text(self, q: str) -> str:
        """Quantile ``q`` (``"q5"`` ...) as printed: its value [m/s] to 0.1, or why none.

        ``"> vmax"`` where censored, ``"n/a (too few samples)"`` where the run
        cannot estimate it (:attr:`quantile_status`).

        Parameters
        ----------
        q : str
            A key of :attr:`quantiles`.
        """
        v = self.quantiles[q]
        if math.isfinite(v):
            return format(v, ".1f")
        too_few = self.quantile_status.get(q) == "too few samples"
        return "n/a (too few samples)" if too_few else "> vmax"

    @property
    def rough(self) -> bool:
        """True if :attr:`probability` rests on fewer than :data:`ROUGH_FAILURES` failures
        (none included; False without a required speed)."""
        return math.isfinite(self.required_speed_m_s) and self.failures < ROUGH_FAILURES

    def failures_text(self) -> str:
        """What :attr:`probability` rests on: ``"1 failure in 4096 samples"``."""
        return f"{self.failures} failure{'' if self.failures == 1 else 's'} in " \
               f"{self.samples} samples"

    def probability_note(self) -> str:
        """Why :attr:`probability` is rough and what to run for a better one; ``""`` if it
        rests on at least :data:`ROUGH_FAILURES` failures (or no speed is required).

        A probability from ``k < ROUGH_FAILURES`` failures has a coefficient of
        variation of about ``1/sqrt(k)``; the better estimates are more samples
        (about ``ROUGH_FAILURES / P`` for that many failures, as a power of 2 for
        Sobol' points) or importance sampling about the design point
        (:func:`shimmylab.studies.reliability.reliability`, ``--form``).
        """
        if not self.rough:
            return ""
        req, n = self.required_speed_m_s, self.samples
        what = f"P(Vcr < {req:g} m/s)"
        if self.failures == 0:
            head = (f"{self.case}: no failure in {n} samples: {what} is below "
                    f"{self.probability_high:.3g} (the upper bound of its interval), and the "
                    "run says no more. For an estimate: ")
            more = "more samples"
        else:
            cov = math.sqrt((1 - self.probability) / (n * self.probability))
            head = (f"{self.case}: {what} = {self.probability:.3g} rests on "
                    f"{self.failures_text()}: a rough estimate (fewer than {ROUGH_FAILURES} "
                    f"failures; coefficient of variation about {100 * cov:.0f} %). For a "
                    "better one: ")
            need = max(2 * n, 1 << max(0, math.ceil(math.log2(ROUGH_FAILURES
                                                              / self.probability))))
            more = (f"more samples ({need} samples, samples={need} or --samples {need}, give "
                    f"about {ROUGH_FAILURES} failures if P is near this estimate)")
        return (f"{head}importance sampling about the design point (shimmylab uncertainty "
                f"--form; library: studies.reliability.reliability), or {more}.")


QUANTILES = (0.001, 0.01, 0.05, 0.5, 0.95)


@dataclass(frozen=True)
class MonteCarloResult(DatasetResult):
    """Monte Carlo of the first critical speed of an uncertain gear.

    Attributes
    ----------
    dataset : xarray.Dataset
        Dimensions ``sample`` and ``case``: every variable's value (its unit),
        ``critical_speed`` [m/s] (censored at vmax), ``critical_frequency``
        [Hz] (NaN when censored), ``censored``, ``unstable_at_vmin``.
    cdf : xarray.Dataset
        On ``speed`` [m/s] and ``case``: the empirical CDF of the critical
        speed, pointwise confidence bounds and the simultaneous
        Dvoretzky-Kiefer-Wolfowitz band.
    convergence : xarray.Dataset
        On ``n`` (samples used) and ``case``: ``P(Vcr < V_required)``, its
        interval and the ``failures`` it rests on as the run grows (empty without
        a required speed).
    cases : list of CaseSummary
    confidence : float
        Level of every interval.
    interval : str
        ``"clopper-pearson"`` or ``"wilson"``.
    sampler : str
        ``"sobol"`` or ``"random"``.
    """

    dataset: xr.Dataset
    cdf: xr.Dataset
    convergence: xr.Dataset
    cases: list[CaseSummary]
    confidence: float
    interval: str
    sampler: str
    _figure = "shimmylab.plots.uncertainty:cdf_figure"

    def _frame_keep(self) -> list[str]:
        # the sampled inputs (over ``sample`` only) are parameters: named as the model does
        ds = self.dataset
        return [*map(str, ds.coords), *(str(k) for k, v in ds.data_vars.items()
                                        if v.dims == ("sample",))]

    def case(self, name: str = "tolerances") -> CaseSummary:
        """The summary of one case.

        Parameters
        ----------
        name : str
            ``"tolerances"`` or the scenarios joined by ``+``.
        """
        for c in self.cases:
            if c.case == name:
                return c
        raise InputError(f"case: unknown case '{name}' ({', '.join(c.case for c in self.cases)})")

    def to_markdown(self, spec: UncertaintySpec | None = None) -> str:
        """The answer in words and tables: per case the probability and the quantiles.

        Parameters
        ----------
        spec : UncertaintySpec, optional
            Lists the inputs when given.
        """
        def f(x: float, fmt: str = ".4g") -> str:
            return "-" if not math.isfinite(x) else format(x, fmt)

        attrs = self.dataset.attrs
        lo, hi = attrs.get("speed_range_m_s", [math.nan, math.nan])
        n = self.dataset.sizes["sample"]
        lines = [f"# Uncertainty: {attrs.get('source', '')}", ""]
        if attrs.get("spec_title"):
            lines += [str(attrs["spec_title"]), ""]
        lines += [f"Spec `{attrs.get('spec', '')}`, {n} samples per case ({self.sampler}"
                  f" sampling, seed {attrs.get('seed', 0)}), first critical speed searched in "
                  f"{lo:g} to {hi:g} m/s; a sample with no crossing up to vmax is censored "
                  "at vmax (counted, never dropped).", ""]
        if spec is not None:
            lines += ["Uncertain inputs:", ""] + [f"* {t}" for t in spec.describe()]
            if spec.correlated:
                lines.append(f"* correlations ({spec.correlation_method}): a Gaussian copula")
            lines.append("")
        req = self.cases[0].required_speed_m_s if self.cases else math.nan
        head = "| case | censored | unstable at vmin |"
        rule = "|---|---|---|"
        if math.isfinite(req):
            head += (f" P(Vcr < {req:g} m/s) | {self.confidence:g} interval "
                     f"({self.interval}) | failures |")
            rule += "---|---|---|"
        qs = list(self.cases[0].quantiles) if self.cases else []
        head += "".join(f" Vcr {q.replace('q', '').replace('_', '.')} % [m/s] |" for q in qs)
        head += " f 50 % [Hz] |"
        rule += "---|" * (len(qs) + 1)
        lines += [head, rule]
        for c in self.cases:
            row = f"| {c.case} | {c.censored} | {c.unstable_at_vmin} |"
            if math.isfinite(req):
                row += f" {f(c.probability, '.3g')} | {f(c.probability_low, '.3g')} to " \
                       f"{f(c.probability_high, '.3g')} | {c.failures} of {c.samples} |"
            row += "".join(f" {c.quantile_text(q)} |" for q in qs)
            row += f" {f(c.frequency_quantiles.get('q50', math.nan), '.2f')} |"
            lines.append(row)
        if math.isfinite(req):
            lines += ["", f"P is the share of the samples that fail (Vcr < {req:g} m/s), "
                      f"rough when fewer than {ROUGH_FAILURES} do; a probability of 0 means "
                      "no failure among the samples: the upper bound of its interval is what "
                      "the run can say."]
            notes = [c.probability_note() for c in self.cases if c.rough]
            lines += ["", *(f"* {t}" for t in notes)] if notes else []
        return "\n".join(lines) + "\n"

    def to_dict(self) -> dict[str, Any]:
        """The case summaries and the settings, JSON-ready."""
        from shimmylab.results import jsonable

        return {"cases": [c.to_dict() for c in self.cases], "confidence": self.confidence,
                "interval": self.interval, "sampler": self.sampler,
                "speed_range_m_s": jsonable(self.dataset.attrs.get("speed_range_m_s")),
                "spec": self.dataset.attrs.get("spec", "")}


def _case_name(case: Sequence[str]) -> str:
    return "+".join(case) or "tolerances"


def parse_cases(spec: UncertaintySpec, scenarios: Sequence[str] | None) -> list[tuple[str, ...]]:
    """The cases of a run: the tolerances, then each scenario (or ``A+B`` combination) asked.

    ``scenarios=None``: the tolerances alone and every scenario of the spec on
    its own. An entry ``"A+B"`` applies A then B together.
    """
    if scenarios is None:
        return [(), *((s,) for s in spec.scenarios)]
    cases: list[tuple[str, ...]] = [()]
    for entry in scenarios:
        case = spec.check_scenarios([s.strip() for s in str(entry).split("+") if s.strip()])
        if case and case not in cases:
            cases.append(case)
    return cases


def check_run(samples: int, sampler: str = "sobol", confidence: float = 0.95,
              interval: str = "clopper-pearson", chunk: int = 16384) -> None:
    """Refuse, naming the argument, settings :func:`monte_carlo` cannot run with.

    Parameters
    ----------
    samples : int
        >= 2; a power of 2 for Sobol' sampling.
    sampler : {"sobol", "random"}
    confidence : float
        In (0, 1).
    interval : {"clopper-pearson", "wilson"}
    chunk : int
        >= 1.
    """
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 2:
        raise InputError(f"samples: must be an integer >= 2 (got {samples!r})")
    if sampler not in SAMPLERS:
        raise InputError(f"sampler: must be one of {', '.join(SAMPLERS)} (got {sampler!r})")
    if sampler == "sobol" and samples & (samples - 1):
        lower = 1 << (int(samples).bit_length() - 1)
        raise InputError(f"samples: Sobol' sampling needs a power of 2 (got {samples}; use "
                         f"{lower} or {lower * 2}), or use the random sampler")
    if not (isinstance(confidence, int | float) and 0 < confidence < 1):
        raise InputError(f"confidence: must lie in (0, 1) (got {confidence!r})")
    if interval not in INTERVALS:
        raise InputError(f"interval: must be one of {', '.join(INTERVALS)} (got {interval!r})")
    if isinstance(chunk, bool) or not isinstance(chunk, int | np.integer) or chunk < 1:
        raise InputError(f"chunk: must be an integer >= 1 (got {chunk!r})")


def monte_carlo(gear: Gear | None, spec: UncertaintySpec, *, samples: int = 4096,
                required_speed: float | None = None, scenarios: Sequence[str] | None = None,
                sampler: str = "sobol", seed: int = 0, vmin: float | None = None,
                vmax: float | None = None, confidence: float = 0.95,
                interval: str = "clopper-pearson", chunk: int = 16384, out: str | None = None,
                runner: Any = None, response: Any = None,
                cdf_points: int = 401, progress: Any = None,
                allow_large: bool = False) -> MonteCarloResult:
    """Distribution of the first critical speed of an uncertain gear, by Monte Carlo.

    Parameters
    ----------
    gear : Gear
        The nominal gear (None with an explicit ``response``).
    spec : UncertaintySpec
        The uncertain parameters and scenarios (:func:`load_spec`).
    samples : int
        Samples per case (a power of 2 for Sobol' sampling).
    required_speed : float, optional
        ``V_required`` [m/s] of ``P(Vcr < V_required)`` (default: the spec's);
        at most ``vmax``, where the estimate is exact despite censoring.
    scenarios : sequence of str, optional
        Cases besides the tolerances: scenario names, or ``"A+B"`` to apply
        several together; default every scenario of the spec on its own.
    sampler : {"sobol", "random"}
        Scrambled Sobol' points or pseudo-random numbers.
    seed : int
        Seed of the sampler; the same seed gives the same samples in every case
        (common random numbers) and however the run is chunked.
    vmin, vmax : float, optional
        Speed range [m/s] searched for the crossing (default: the model's).
    confidence : float
        Level of the intervals.
    interval : {"clopper-pearson", "wilson"}
        Interval of the probability.
    chunk : int
        Samples per task (the unit of resume and of distribution).
    out : str, optional
        A path; completed chunks are kept in ``<out>.partial/`` so that a killed
        run resumes (remove it with :func:`shimmylab.studies.sweeps.finish_chunks`).
    runner : optional
        From :func:`shimmylab.studies.sweeps.executor` (in-process or dask).
    response : optional
        Replaces the gear's critical speed (:class:`FunctionResponse`: checks
        of the route on known functions).
    cdf_points : int
        Speeds at which the CDF is tabulated.
    allow_large : bool
        Run more than :data:`shimmylab.studies.sweeps.MAX_POINTS` samples (times
        cases); the results must still fit in memory.
    progress : callable, optional
        ``progress(stage, done, total)`` in chunks (:data:`shimmylab._io.Progress`).

    Returns
    -------
    MonteCarloResult

    Raises
    ------
    InputError
        Bad arguments, a required speed above ``vmax``, or a sample the model refuses.
    """
    check_run(samples, sampler, confidence, interval, chunk)
    if response is None:
        if gear is None:
            raise InputError("gear: give a gear or a response")
        response = gear_response(gear, vmin=vmin, vmax=vmax)
    lo_v, hi_v = float(response.vmin), float(response.vmax)
    req = spec.required_speed if required_speed is None else check_number("required_speed",
                                                                         required_speed)
    if math.isfinite(req) and math.isfinite(hi_v) and req > hi_v:
        raise InputError(f"required_speed: {req:g} m/s is above vmax = {hi_v:g} m/s, where "
                         "samples are censored; raise vmax")
    if math.isfinite(req) and math.isfinite(lo_v) and req <= lo_v:
        raise InputError(f"required_speed: {req:g} m/s must be above vmin = {lo_v:g} m/s")
    cases = parse_cases(spec, scenarios)
    check_size(samples * len(cases), what="samples", per_point=96 + 8 * spec.dimension,
               allow_large=allow_large)
    tasks = _UnitTasks(samples, chunk, spec=spec, response=response, cases=cases,
                       sampler=sampler, seed=int(seed))
    job = {"kind": "uncertainty", "spec": repr(spec), "response": repr(response),
           "cases": cases, "sampler": sampler, "seed": int(seed), "samples": samples,
           "chunk": chunk}
    parts = run_chunks(evaluate_unit, tasks, out=out, spec=job, runner=runner,
                       label="monte carlo", progress=progress)
    merged = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    names = [_case_name(c) for c in cases]
    ds = _samples_dataset(spec, response, merged, names, gear)
    ds.attrs.update(sampler=sampler, seed=int(seed), speed_range_m_s=[lo_v, hi_v],
                    required_speed=req if math.isfinite(req) else "none",
                    spec=spec.source or "in code", spec_title=spec.title)
    summaries = [_summary(ds, name, req, confidence, interval, response) for name in names]
    cdf = _cdf_dataset(ds, names, lo_v, hi_v, confidence, interval, cdf_points, response)
    conv = _convergence(ds, names, req, confidence, interval, response.output)
    return MonteCarloResult(dataset=ds, cdf=cdf, convergence=conv, cases=summaries,
                            confidence=confidence, interval=interval, sampler=sampler)


def _samples_dataset(spec: UncertaintySpec, response: Any, merged: Mapping[str, np.ndarray],
                     names: list[str], gear: Gear | None) -> xr.Dataset:
    out = response.output
    unit = response.unit
    data: dict[str, Any] = {}
    for j, v in enumerate(spec.variables):
        data[v.name] = ("sample", merged["x"][:, j],
                        {"units": v.unit, "long_name": f"{v.label}: {v.distribution.describe()}"})
    data[out] = (("sample", "case"), merged[out],
                 {"units": unit, "long_name": "first critical shimmy speed (censored at vmax)"
                  if out == "critical_speed" else out})
    if "critical_frequency" in merged:
        data["critical_frequency"] = (("sample", "case"), merged["critical_frequency"],
                                      {"units": "Hz", "long_name": "frequency at the critical "
                                       "speed (NaN: censored or unstable at vmin)"})
    data["censored"] = (("sample", "case"), merged["censored"].astype(bool),
                        {"units": "1", "long_name": "no destabilizing crossing up to vmax"})
    data["unstable_at_vmin"] = (("sample", "case"), merged["unstable_at_vmin"].astype(bool),
                                {"units": "1", "long_name": "unstable already at vmin"})
    n = merged[out].shape[0]
    coords = {"sample": ("sample", np.arange(n), {"units": "1", "long_name": "sample index"}),
              "case": ("case", np.array(names, dtype=object),
                       {"units": "1", "long_name": "tolerances and scenarios applied"})}
    attrs = base_attrs(gear) if gear is not None else {}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _summary(ds: xr.Dataset, name: str, req: float, confidence: float, interval: str,
             response: Any) -> CaseSummary:
    out = response.output
    y = ds[out].sel(case=name).values
    cens = ds["censored"].sel(case=name).values
    n = y.size
    if math.isfinite(req):
        k = int(np.sum(y < req))
        lo, hi = proportion_interval(k, n, confidence=confidence, method=interval)
        p, plo, phi = k / n, float(lo), float(hi)
    else:
        k, p, plo, phi = 0, math.nan, math.nan, math.nan
    srt = np.sort(np.where(cens, np.inf, y))
    quant, status = {}, {}
    for q in QUANTILES:
        # an order statistic, estimable where at least one sample lies beyond it on either
        # side (16 samples: neither the 5 % nor the 95 % quantile, which was the maximum)
        few = min(q, 1 - q) * n < 1
        v = math.nan if few else float(srt[min(int(math.ceil(q * n)) - 1, n - 1)])
        key = f"q{q * 100:g}".replace(".", "_")
        quant[key] = v if math.isfinite(v) else math.nan
        status[key] = ("too few samples" if few else
                       "estimated" if math.isfinite(v) else "above vmax")
    fq = {}
    if "critical_frequency" in ds:
        f = ds["critical_frequency"].sel(case=name).values
        f = f[np.isfinite(f)]
        for q in (0.05, 0.5, 0.95):
            # an order statistic as for the speed: a sample's frequency, never the mean of two
            # modes' (2 samples at 13.02 and 23.25 Hz had a median of 18.14 Hz, no mode's)
            fq[f"q{q * 100:g}"] = float(np.quantile(f, q, method="inverted_cdf")) \
                if f.size else math.nan
    return CaseSummary(case=name, samples=n, censored=int(cens.sum()),
                       unstable_at_vmin=int(ds["unstable_at_vmin"].sel(case=name).values.sum()),
                       required_speed_m_s=req, failures=k, probability=p, probability_low=plo,
                       probability_high=phi, quantiles=quant, frequency_quantiles=fq,
                       quantile_status=status)


def _cdf_dataset(ds: xr.Dataset, names: list[str], vmin: float, vmax: float, confidence: float,
                 interval: str, points: int, response: Any) -> xr.Dataset:
    out = response.output
    y_all = ds[out].values
    lo_v = vmin if math.isfinite(vmin) else float(np.min(y_all))
    hi_v = vmax if math.isfinite(vmax) else float(np.max(y_all))
    speeds = np.linspace(lo_v, hi_v, max(int(points), 2))
    n = y_all.shape[0]
    eps = math.sqrt(math.log(2 / (1 - confidence)) / (2 * n))  # DKW
    cdf, low, high = [], [], []
    for name in names:
        y = np.sort(ds[out].sel(case=name).values)
        k = np.searchsorted(y, speeds, side="left")  # P(Vcr < v): strictly below
        lo, hi = proportion_interval(k, n, confidence=confidence, method=interval)
        cdf.append(k / n)
        low.append(lo)
        high.append(hi)
    cdf_a = np.array(cdf).T
    unit = response.unit
    label = "critical speed" if out == "critical_speed" else out
    data = {
        "cdf": (("speed", "case"), cdf_a, {"units": "1", "long_name": f"P({label} < speed)"}),
        "cdf_low": (("speed", "case"), np.array(low).T,
                    {"units": "1", "long_name": f"pointwise lower {confidence:g} bound "
                     f"({interval})"}),
        "cdf_high": (("speed", "case"), np.array(high).T,
                     {"units": "1", "long_name": f"pointwise upper {confidence:g} bound "
                      f"({interval})"}),
        "band_low": (("speed", "case"), np.clip(cdf_a - eps, 0, 1),
                     {"units": "1", "long_name": f"simultaneous {confidence:g} band, lower "
                      "(Dvoretzky-Kiefer-Wolfowitz)"}),
        "band_high": (("speed", "case"), np.clip(cdf_a + eps, 0, 1),
                      {"units": "1", "long_name": f"simultaneous {confidence:g} band, upper "
                       "(Dvoretzky-Kiefer-Wolfowitz)"}),
    }
    coords = {"speed": ("speed", speeds, {"units": unit, "long_name": "speed"}),
              "case": ds["case"]}
    return xr.Dataset(data, coords=coords, attrs={"samples": n, "confidence": confidence,
                                                  "interval": interval})


def _convergence(ds: xr.Dataset, names: list[str], req: float, confidence: float,
                 interval: str, out: str) -> xr.Dataset:
    if not math.isfinite(req):
        return xr.Dataset()
    n = ds.sizes["sample"]
    counts = sorted({*(1 << k for k in range(4, int(n).bit_length()) if (1 << k) <= n), n})
    p, lo, hi, kk = [], [], [], []
    for name in names:
        fail = np.cumsum(ds[out].sel(case=name).values < req)
        k = fail[np.array(counts) - 1]
        a, b = proportion_interval(k, np.array(counts), confidence=confidence, method=interval)
        p.append(k / np.array(counts))
        lo.append(a)
        hi.append(b)
        kk.append(k)
    data = {
        "failures": (("n", "case"), np.array(kk, dtype=np.int64).T,
                     {"units": "1", "long_name": f"samples with Vcr < {req:g} m/s among the "
                      "first n"}),
        "probability": (("n", "case"), np.array(p).T,
                        {"units": "1", "long_name": f"P(Vcr < {req:g} m/s) from the first n "
                         "samples"}),
        "probability_low": (("n", "case"), np.array(lo).T,
                            {"units": "1", "long_name": f"lower {confidence:g} bound "
                             f"({interval})"}),
        "probability_high": (("n", "case"), np.array(hi).T,
                             {"units": "1", "long_name": f"upper {confidence:g} bound "
                              f"({interval})"}),
    }
    coords = {"n": ("n", np.array(counts), {"units": "1", "long_name": "samples used"}),
              "case": ds["case"]}
    return xr.Dataset(data, coords=coords, attrs={"required_speed_m_s": req})
