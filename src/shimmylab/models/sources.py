"""Gears: a model, its validated parameters and options; presets and TOML files.

A *source* is what every command takes: a preset name (``xiao2025-table1``)
or the path of a TOML file laid out as::

    model = "xiao2025"          # the model: a name (built-in, registered, entry point)
                                # or an import path "package.module:Class"
    title = "My gear"           # optional
    reference = "where the values come from"   # optional

    [options]                   # optional, model options (e.g. the tire law)
    tire = "point"

    [parameters]                # SI units, names exactly as the model lists them
    m = 15.0
    ...

    [assumed]                   # optional: values not taken from the reference,
    L = "why this value"        # each with the reason; shown as *assumed*

All values are SI (kg, m, s, N, rad). ``--set NAME=VALUE`` overrides one
parameter after the file is read.
"""

from __future__ import annotations

import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from shimmylab.errors import InputError, suggest
from shimmylab.models.base import Model
from shimmylab.models.contract import check_quantities
from shimmylab.models.parameters import (
    ParameterSet,
    number_values,
    parse_assignment,
    parse_number,
    validate_parameters,
)
from shimmylab.models.registry import MODELS, get_model

__all__ = ["Gear", "load_source", "preset_names", "DEFAULT_SOURCE"]

DEFAULT_SOURCE = "xiao2025-table1"
_TOP_LEVEL_KEYS = {"model", "title", "reference", "options", "parameters", "assumed"}


@dataclass(frozen=True)
class Gear:
    """A loaded source: a model, its validated parameters and options.

    Attributes
    ----------
    model : Model
        The model the parameters belong to.
    parameters : ParameterSet
        Validated parameter values, SI units.
    options : dict
        Model options (for example ``{"tire": "point"}``), defaults filled in.
    source : str
        The preset name or file path the gear was read from.
    title, reference : str
        Free text from the file.
    assumed : dict
        Parameter name -> reason, for values the reference does not give.
    overrides : dict
        Values set on the command line with ``--set``.
    """

    model: Model
    parameters: ParameterSet
    options: dict[str, str]
    source: str
    title: str = ""
    reference: str = ""
    assumed: dict[str, str] = field(default_factory=dict)
    overrides: dict[str, float] = field(default_factory=dict)

    def values(self) -> dict[str, float]:
        """Parameter values as a plain dict, SI units."""
        return self.parameters.values()

    def dependent(self, changed: Mapping[str, Any]) -> dict[str, Any]:
        """Every parameter value after changing some, the model's rules applied.

        Parameters
        ----------
        changed : mapping of str -> float or ndarray
            New values (SI); arrays of one shape give a batch.

        Returns
        -------
        dict
            The gear's values updated by ``changed`` and by whatever follows
            from it by :meth:`Model.dependent_values` (for the seed model, the
            strut coefficients following ``Lg`` and ``d`` under its ``strut``
            option). Not validated.
        """
        return self.model.dependent_values(self.values(), changed, self.options)

    def moved(self, changed: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """The parameters a change moves, as float arrays of one shape.

        Those in ``changed`` and those that follow by the model's rules
        (:meth:`dependent`); the rest keep the gear's values. This is how
        sweeps, maps and studies turn grid values into parameter values.

        Parameters
        ----------
        changed : mapping of str to array_like
            Parameter name -> new values (arrays broadcast to one shape).
        """
        base, full = self.values(), self.dependent(changed)
        out = {k: v for k, v in full.items()
               if k in changed or np.ndim(v) > 0 or base.get(k) is None or v != base[k]}
        shape = np.broadcast_shapes(*(np.shape(v) for v in out.values()))
        return {k: np.broadcast_to(np.asarray(v, dtype=float), shape).copy()
                for k, v in out.items()}

    def check_scan(self, param: str, lo: float, hi: float, *, name: str = "range_",
                   default: bool = False) -> None:
        """Refuse a scan of ``param`` from ``lo`` to ``hi`` whose ends this gear does not accept.

        Parameters
        ----------
        param : str
            The parameter scanned.
        lo, hi : float
            The ends of the scan (SI units); finite, ``lo < hi``.
        name : str
            The argument the range came from, named at the start of the message.
        default : bool
            True when the caller chose the range itself: the message then asks
            for a range instead of blaming the user's.

        Raises
        ------
        InputError
            An end out of the parameter's range, or refused by the model's rules.
        """
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InputError(f"{name}: must be finite with start < stop (got {lo:g}, {hi:g})")
        for end in (lo, hi):
            try:
                self.with_values(**{param: end})
            except InputError as exc:
                reason = str(exc).rsplit(": ", 1)[-1]
                if default:
                    raise InputError(f"{name}: the default scan of {param} ({lo:g} to {hi:g}) "
                                     f"is not valid for this gear ({param} = {end:g}: "
                                     f"{reason}); give the range to scan") from None
                raise InputError(f"{name}: {param} = {end:g}: {reason}") from None

    def rules(self) -> dict[str, str]:
        """The model's rules in force for this gear: name -> one line (may be empty)."""
        return self.model.rules(self.values(), self.options)

    def moved_by_rules(self) -> dict[str, dict[str, Any]]:
        """The values the model's rules moved because :attr:`overrides` changed others.

        The seed model's strut coefficients follow ``Lg`` and ``d``: ``--set
        Lg=1.0`` moves ``Ks``, ``Cs``, ``Ktheta`` and ``Ctheta`` from the
        source's values. Found by reading the source again with the gear's
        options (a gear whose source cannot be read again, one built from text,
        reports none).

        Which rule moved a value: the rule in force (:meth:`rules`) whose
        declared parameters (:attr:`Model.rule_writes
        <shimmylab.models.base.Model.rule_writes>`) include it. Where no rule in
        force declares it (a model without ``rule_writes``), the rules in force
        that declare nothing are the candidates: the note says "rule ..." for
        one, "the rules in force (...)" for several, not picking one; where
        every rule declares and none names it, every rule in force.

        Returns
        -------
        dict
            name -> ``{"source_value": float, "rule": [rule names], "from": [names],
            "note": str}``: the source's own value, the rule that moved it (see
            above: one name, or the candidates where the model does not say),
            the overridden parameters whose change alone moves it, and that in
            words (``moved by rule strut = geometry from Lg; xiao2025-table1 gives
            130600``; candidates: ``moved by the rules in force (strut =
            geometry, tire = linear) from Lg; ...``).
        """
        if not self.overrides:
            return {}
        try:
            base = load_source(self.source, options=self.options).values()
        except (InputError, OSError):
            return {}
        values = self.values()
        moved = [k for k, v in values.items() if k not in self.overrides and base.get(k) != v]
        triggers: dict[str, list[str]] = {k: [] for k in moved}
        for name, value in self.overrides.items():
            try:
                alone = self.model.dependent_values(base, {name: value}, self.options)
            except InputError:
                continue
            for k in moved:
                if alone.get(k) != base.get(k):
                    triggers[k].append(name)
        rules, writes = self.rules(), self.model.rule_writes
        # the rule that moved k: the one declaring it; else those that declare nothing
        movers = {k: [r for r in rules if k in writes.get(r, ())]
                  or [r for r in rules if r not in writes] or list(rules) for k in moved}

        def note(k: str) -> str:
            # a rule's line starts with its setting ("strut = geometry: ...")
            settings = ", ".join(rules[r].split(":")[0] for r in movers[k])
            named = ("the model's rules" if not movers[k] else f"rule {settings}"
                     if len(movers[k]) == 1 else f"the rules in force ({settings})")
            after = f" from {', '.join(triggers[k])}" if triggers[k] else ""
            return f"moved by {named}{after}; {self.source} gives {base[k]:.6g}"

        return {k: {"source_value": base.get(k), "rule": movers[k], "from": triggers[k],
                    "note": note(k)} for k in moved}

    def with_values(self, **values: float) -> Gear:
        """A copy with some parameters replaced, the model's rules applied (validated again).

        Parameters that follow the replaced ones by the model's rules (see
        :meth:`dependent`) are recomputed unless given here too.

        Parameters
        ----------
        **values : float
            Parameter name -> new value (SI units).

        Raises
        ------
        InputError
            A value out of range, or a combination the model's options refuse.
        """
        values = number_values(self.model.Parameters, values, where=self.source)
        merged = self.dependent(values)
        params = validate_parameters(self.model.Parameters, merged, where=self.source)
        try:
            self.model.check(params.values(), self.options)
        except ValueError as exc:
            raise InputError(f"{self.source}: {exc}") from None
        # dataclasses.replace keeps the subclass (the facade's shimmylab.Gear)
        return replace(self, parameters=params, options=dict(self.options),
                       assumed=dict(self.assumed), overrides={**self.overrides, **values})


def preset_names() -> list[str]:
    """Names of the presets that ship with shimmylab."""
    folder = resources.files("shimmylab") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))



def _read_toml(source: str, text: str | None = None) -> tuple[dict[str, Any], str]:
    if text is not None:  # contents read elsewhere (an upload): source is only the label
        label = source
    elif source in preset_names():
        text = (resources.files("shimmylab") / "presets" / f"{source}.toml").read_text("utf-8")
        label = source
    else:
        path = Path(source)
        if path.suffix.lower() != ".toml" and not path.exists():
            raise InputError(
                f"unknown preset or missing file '{source}'{suggest(source, preset_names())};"
                f" presets: {', '.join(preset_names())}")
        try:
            text = path.read_text("utf-8")
        except FileNotFoundError:
            raise InputError(f"{source}: no such file") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{source}: cannot read file ({exc.__class__.__name__})") from None
        label = source
    try:
        return tomllib.loads(text), label
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{label}: malformed TOML ({exc})") from None
    except RecursionError:  # tomllib recurses once per nesting level
        raise InputError(f"{label}: malformed TOML (arrays or tables nested too deeply)") \
            from None



def _validate_options(model: Model, options: Mapping[str, Any], where: str) -> dict[str, str]:
    resolved = {name: allowed[0] for name, allowed in model.options.items()}
    for name, value in options.items():
        if name not in model.options:
            raise InputError(f"{where}: unknown option '{name}' for model '{model.name}'"
                             f"{suggest(name, model.options)}")
        allowed = model.options[name]
        if value not in allowed:
            raise InputError(f"{where}: option {name} = {value!r}: must be one of"
                             f" {', '.join(allowed)}")
        resolved[name] = value
    return resolved



def load_source(source: str | None = None, *, sets: Iterable[str] = (),
                options: Mapping[str, str] | None = None, text: str | None = None,
                values: Mapping[str, Any] | None = None) -> Gear:
    """Load a preset or TOML file, apply ``--set`` overrides and ``values``, validate.

    Parameters
    ----------
    source : str, optional
        Preset name or TOML path; default ``xiao2025-table1``.
    sets : iterable of str
        ``NAME=VALUE`` overrides, applied in order.
    options : mapping, optional
        Model options that override the file's ``[options]`` table.
    text : str, optional
        The TOML contents, read elsewhere (a browser upload); ``source`` is
        then only the name messages use, and nothing is read from disk.
    values : mapping of str to float, optional
        Parameter name -> value (SI), applied after ``sets`` as they are (the
        model's rules follow them; the options' checks see them). Real numbers,
        numpy's scalars too (:func:`~shimmylab.models.parameters.number_values`).

    Returns
    -------
    Gear

    Raises
    ------
    InputError
        Malformed file, unknown model, unknown or missing parameter, bad value.
    """
    source = source or DEFAULT_SOURCE
    data, label = _read_toml(source, text)
    for key in data:
        if key not in _TOP_LEVEL_KEYS:
            raise InputError(f"{label}: unknown key '{key}'{suggest(key, _TOP_LEVEL_KEYS)}")
    if "model" not in data:
        raise InputError(f"{label}: missing key 'model' (for example model = \"xiao2025\")")
    model = get_model(data["model"], where=label)
    params = data.get("parameters")
    if not isinstance(params, dict):
        raise InputError(f"{label}: missing [parameters] table")
    assumed = data.get("assumed", {})
    if not isinstance(assumed, dict) or not all(isinstance(v, str) for v in assumed.values()):
        raise InputError(f"{label}: [assumed] must map parameter names to reasons (strings)")
    for name in assumed:
        if name not in model.Parameters.names():
            raise InputError(f"{label}: [assumed] names unknown parameter '{name}'"
                             f"{suggest(name, model.Parameters.names())}")
    file_options = data.get("options", {})
    if not isinstance(file_options, dict):
        raise InputError(f"{label}: [options] must be a table")
    opts = _validate_options(model, {**file_options, **(options or {})}, label)

    merged = dict(params)
    overrides: dict[str, float] = {}
    for text in sets:
        name, raw = parse_assignment(text)
        if name not in model.Parameters.names():
            raise InputError(f"sets {text}: unknown parameter '{name}'"
                             f"{suggest(name, model.Parameters.names())}")
        overrides[name] = merged[name] = parse_number(raw, what=f"sets {name}")
    where = label if not overrides else f"{label} (with --set)"
    given_values = number_values(model.Parameters, values or {}, where=label)
    overrides.update(given_values)  # the library's values, validated with the file's
    merged.update(given_values)
    if overrides:  # the model's rules (e.g. strut coefficients following Lg) apply to --set
        given = validate_parameters(model.Parameters, params, where=label).values()
        merged = model.dependent_values(given, overrides, opts)
    parameters = validate_parameters(model.Parameters, merged, where=where)
    try:
        model.check(parameters.values(), opts)
    except ValueError as exc:
        raise InputError(f"{where}: {exc}") from None
    if MODELS.get(model.name) is not model:  # a model from outside: its quantities, checked
        check_quantities(model, parameters.values(), opts, where=where)
    return Gear(model=model, parameters=parameters, options=opts, source=label,
                title=str(data.get("title", "")), reference=str(data.get("reference", "")),
                assumed=dict(assumed), overrides=overrides)
