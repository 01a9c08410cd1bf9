"""What a gear is, for people: every parameter with unit, meaning and provenance.

Three things a design review needs that the analyses do not give:

* :func:`describe_gear`: the given parameters (unit, meaning, and where each
  value comes from: given by the source, *assumed* with the source's reason,
  or set by the user), the derived quantities and the consistency checks of
  the given values against the source's own formulas, and the model's rules in
  force. The same data as ``shimmylab params show``.
* :func:`command`: the ``shimmylab`` command that reproduces a number for this
  gear (its source, ``--set`` and ``--option``).
* :func:`gear_toml`: the gear as a TOML gear file that ``shimmylab`` loads
  back to the same parameters and options.
"""

from __future__ import annotations

import json
import math
import shlex
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from shimmylab.errors import InputError
from shimmylab.models import Gear, load_source
from shimmylab.models.registry import model_origin
from shimmylab.results import Result

__all__ = ["ParameterRow", "DerivedRow", "ConsistencyRow", "GearDescription", "describe_gear",
           "source_arguments", "command", "gear_toml", "number_text"]

#: provenance of a parameter value
GIVEN, ASSUMED, SET, MOVED, NOT_GIVEN = "given", "assumed", "set", "moved by rule", "not given"


@dataclass(frozen=True)
class ParameterRow(Result):
    """One parameter of a gear.

    Attributes
    ----------
    name : str
        Parameter name, as in gear files and ``--set``.
    value : float or None
        Its value in ``unit`` (None: an optional parameter the source does not give).
    unit : str
        SI unit.
    meaning : str
        What it is (the model's description).
    provenance : {"given", "assumed", "set", "moved by rule", "not given"}
        Given by the source; assumed by the source (``[assumed]``, see ``note``);
        set by the user (``--set``, the explorer); moved from the source's value
        by a model rule because a set value changed (:meth:`Gear.moved_by_rules`,
        see ``note``); or not given.
    note : str
        The reason of an assumed value; how a moved value was moved.
    used : bool
        Whether the model's equations use it (a value kept for the record only: False).
    """

    name: str
    value: float | None
    unit: str
    meaning: str
    provenance: str
    note: str = ""
    used: bool = True


@dataclass(frozen=True)
class DerivedRow(Result):
    """A quantity the model derives from the parameters.

    Attributes
    ----------
    name : str
    value : float
        In ``unit``.
    unit : str
    formula : str
        How it is obtained (the model's words, e.g. an equation of the source).
    """

    name: str
    value: float
    unit: str
    formula: str


@dataclass(frozen=True)
class ConsistencyRow(Result):
    """A given value against the value the source's own formula gives.

    Attributes
    ----------
    name : str
    given : float
        The given (or implied) value.
    formula_value : float
        What the formula gives.
    ratio : float
        ``given / formula_value`` [-] (NaN if the formula gives 0).
    formula : str
    """

    name: str
    given: float
    formula_value: float
    ratio: float
    formula: str


@dataclass(frozen=True)
class GearDescription(Result):
    """Everything ``shimmylab params show`` says about a gear.

    Attributes
    ----------
    title, source, reference : str
        From the gear file.
    model, model_title : str
        The model's name and one-line description.
    options : dict of str -> str
        Model options in force.
    parameters : list of ParameterRow
        Every parameter of the model, in the model's order.
    derived : list of DerivedRow
    consistency : list of ConsistencyRow
    rules : dict of str -> str
        The model's rules in force (how parameters follow others).
    """

    title: str
    source: str
    reference: str
    model: str
    model_title: str
    options: dict[str, str]
    parameters: list[ParameterRow]
    derived: list[DerivedRow]
    consistency: list[ConsistencyRow]
    rules: dict[str, str] = field(default_factory=dict)


def describe_gear(gear: Gear) -> GearDescription:
    """The gear for a design review: parameters with provenance, derived values, checks.

    Parameters
    ----------
    gear : Gear
        The gear (:func:`shimmylab.load` or :func:`shimmylab.models.load_source`).

    Returns
    -------
    GearDescription
        The same values as ``shimmylab params show --json`` for the gear.
    """
    model, values = gear.model, gear.values()
    used = model.used_parameters(values, gear.options)  # under the gear's options
    moved = gear.moved_by_rules()
    rows = []
    for name in model.Parameters.names():
        value = values.get(name)
        if name in gear.overrides:
            prov, note = SET, ""
        elif name in moved:
            # "moved by rule: strut = geometry from Lg; ... gives ..." as the table shows it
            # ("... by the rules in force (...) from Lg" where the model does not say which
            # of several rules writes it: Model.rule_writes)
            prov, note = MOVED, moved[name]["note"].removeprefix("moved by rule ") \
                .removeprefix("moved by ")
        elif name in gear.assumed:
            prov, note = ASSUMED, gear.assumed[name]
        elif value is None:
            prov, note = NOT_GIVEN, ""
        else:
            prov, note = GIVEN, ""
        rows.append(ParameterRow(name, None if value is None else float(value),
                                 model.Parameters.unit(name), model.Parameters.description(name),
                                 prov, note, name in used if value is not None
                                 else model.Parameters.used(name)))
    derived = [DerivedRow(n, float(v), u, how) for n, (v, u, how) in model.derived(values).items()]
    checks = [ConsistencyRow(n, float(a), float(b), float(a) / float(b) if b else math.nan, how)
              for n, a, b, how in model.consistency(values)]
    return GearDescription(title=gear.title, source=gear.source, reference=gear.reference,
                           model=model.name, model_title=getattr(model, "title", ""),
                           options=dict(gear.options), parameters=rows, derived=derived,
                           consistency=checks, rules=gear.rules())


def number_text(value: float) -> str:
    """``value`` as the shortest text that reads back as the same float (``repr``).

    Parameters
    ----------
    value : float
        The number.
    """
    return repr(float(value))


def source_arguments(gear: Gear, *, base_options: Mapping[str, str] | None = None,
                     source: str | None = None) -> list[str]:
    """The command-line arguments that load ``gear``: SOURCE, ``--set``, ``--option``.

    Parameters
    ----------
    gear : Gear
        The gear.
    base_options : mapping, optional
        The options the source itself gives (defaults filled in); options that
        differ from these become ``--option``. Default: read from the source
        again (a preset or file).
    source : str, optional
        The SOURCE argument (default ``gear.source``).

    Returns
    -------
    list of str
    """
    if base_options is None:
        try:
            base_options = load_source(gear.source).options
        except InputError:  # the source is gone or was an upload: name every option
            base_options = {}
    args = [source or gear.source]
    for name, value in gear.overrides.items():
        args += ["--set", f"{name}={number_text(value)}"]
    for name, choice in gear.options.items():
        if base_options.get(name) != choice:
            args += ["--option", f"{name}={choice}"]
    return args


def command(name: str, gear: Gear | Sequence[str], *extra: str) -> str:
    """The ``shimmylab`` command ``name`` on ``gear``, as one shell line.

    Parameters
    ----------
    name : str
        The command, e.g. ``"critical"`` or ``"design margin"``.
    gear : Gear or list of str
        The gear, or its :func:`source_arguments`.
    *extra : str
        Further arguments, e.g. ``"--speed", "100"``.

    Returns
    -------
    str
        Quoted for a POSIX shell.

    Examples
    --------
    >>> import shimmylab as sl
    >>> command("critical", sl.load(Csh=80.0))
    'shimmylab critical xiao2025-table1 --set Csh=80.0'
    """
    args = source_arguments(gear) if isinstance(gear, Gear) else list(gear)
    return shlex.join(["shimmylab", *name.split(), *args, *extra])


def _toml_string(text: str) -> str:
    # a JSON string is a TOML basic string (same escapes), once non-ASCII is escaped too
    return json.dumps(text, ensure_ascii=True)


def _toml_key(name: str) -> str:
    bare = name and all(c.isascii() and (c.isalnum() or c in "-_") for c in name)
    return name if bare else _toml_string(name)


def _toml_float(value: float) -> str:
    if math.isnan(value):
        return "nan"
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return number_text(value)


def gear_toml(gear: Gear, *, note: str = "") -> str:
    """The gear as a TOML gear file (``docs/models.md``) that loads back to the same gear.

    Every parameter value is written in full (shortest round-trip text), so a
    value set by the user or moved by a model rule is kept exactly; the
    options in force, the title, reference and ``[assumed]`` reasons too.

    Parameters
    ----------
    gear : Gear
        The gear.
    note : str
        A comment for the top of the file (one or more lines).

    Returns
    -------
    str

    Examples
    --------
    >>> import tomllib
    >>> import shimmylab as sl
    >>> text = gear_toml(sl.load(Csh=80.0))
    >>> tomllib.loads(text)["parameters"]["Csh"]
    80.0
    """
    values = gear.values()
    model = gear.model
    lines = [f"# {line}".rstrip() for line in note.splitlines()]
    if gear.overrides:
        changed = ", ".join(f"{k} = {number_text(v)}" for k, v in gear.overrides.items())
        lines.append(f"# from {gear.source}, with {changed}")
    lines.append("# SI units throughout; written by shimmylab")
    origin = model_origin(model)
    # a model loaded from "package.module:Class" is written so, to load in a new process too
    model_ref = origin[len("module "):] if origin.startswith("module ") else model.name
    lines += [f"model = {_toml_string(model_ref)}"]
    if gear.title:
        lines.append(f"title = {_toml_string(gear.title)}")
    if gear.reference:
        lines.append(f"reference = {_toml_string(gear.reference)}")
    if gear.options:
        lines += ["", "[options]"]
        lines += [f"{_toml_key(k)} = {_toml_string(str(v))}" for k, v in gear.options.items()]
    lines += ["", "[parameters]"]
    for name in model.Parameters.names():
        value = values.get(name)
        if value is None:
            continue
        entry = f"{_toml_key(name)} = {_toml_float(float(value))}"
        lines.append(f"{entry:<28}# {model.Parameters.unit(name)}")
    assumed = {k: v for k, v in gear.assumed.items() if k not in gear.overrides}
    if assumed:
        lines += ["", "[assumed]"]
        lines += [f"{_toml_key(k)} = {_toml_string(v)}" for k, v in assumed.items()]
    return "\n".join(lines) + "\n"
