"""Which rule moved a value: a model's rules declare the parameters each writes.

``Gear.moved_by_rules`` puts each value a rule moved down to the rule in force
whose ``rule_writes`` names it. The test model here has two rules writing
different parameters: the damper ``c`` follows the spring ``k`` (a fixed
damping ratio, ``c ~ sqrt(k)``), and the trail ``e`` follows the lever ``a``
(``e ~ a``). Setting both moves ``c`` by the first rule only and ``e`` by
the second only; the values themselves are checked against those closed forms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar

import pytest
import sympy as sp

from shimmylab import InputError, load_source
from shimmylab.models import Model, ParameterSet, SymbolicSystem, param, register_model, registry
from shimmylab.models.contract import check_model


class TwoRuleParameters(ParameterSet):
    """A swivelling wheel of two rules, SI units."""

    I: float = param("kg m^2", "Moment of inertia about the swivel axis", gt=0)  # noqa: E741
    k: float = param("N m/rad", "Centring stiffness", gt=0)
    c: float = param("N m s/rad", "Swivel damping", ge=0)
    a: float = param("m", "Lever length", gt=0)
    e: float = param("m", "Trail", gt=0)


class TwoRules(Model):
    """I psi'' = -c psi' - k psi - e V psi' / a: two rules, each writing one parameter."""

    name: ClassVar[str] = "two-rules"
    title: ClassVar[str] = "Test model with two rules"
    Parameters = TwoRuleParameters
    state_names = ("psi", "psi_dot")
    state_units = ("rad", "rad/s")
    options: ClassVar[dict[str, tuple[str, ...]]] = {"damper": ("tuned", "fixed")}
    rule_writes: ClassVar[dict[str, tuple[str, ...]]] = {"damper": ("c",), "trail": ("e",)}

    def quantities(self, p: Mapping[str, Any]) -> dict[str, Any]:
        return {n: p[n] for n in ("I", "k", "c", "a", "e")}

    def equations(self, options: Mapping[str, str]) -> SymbolicSystem:
        psi, psi_dot, V = sp.symbols("psi psi_dot V", real=True)
        i, k, c, a, e = sp.symbols("I k c a e", positive=True)
        force = sp.Matrix([psi_dot, -c * psi_dot - k * psi - e * V * psi_dot / a])
        return SymbolicSystem(states=(psi, psi_dot), speed=V, quantities=(i, k, c, a, e),
                              mass=sp.diag(1, i), force=force)

    def dependent_values(self, base: Mapping[str, Any], changed: Mapping[str, Any],
                         options: Mapping[str, str]) -> dict[str, Any]:
        out = {**base, **changed}
        if options.get("damper") == "tuned" and "k" in changed and "c" not in changed:
            out["c"] = base["c"] * (out["k"] / base["k"]) ** 0.5
        if "a" in changed and "e" not in changed:
            out["e"] = base["e"] * out["a"] / base["a"]
        return out

    def rules(self, p: Mapping[str, Any], options: Mapping[str, str]) -> dict[str, str]:
        out = {"trail": "trail = lever: e follows a (e ~ a)"}
        if options.get("damper") == "tuned":
            out = {"damper": "damper = tuned: c follows k (c ~ sqrt(k))", **out}
        return out


GEAR = """model = "two-rules"
[parameters]
I = 2.0
k = 1.0e4
c = 40.0
a = 0.2
e = 0.1
"""


@pytest.fixture()
def gear_file(tmp_path, monkeypatch):
    """The test model registered (in a clean registry) and a gear file of it."""
    for name in ("_USER", "_BY_PATH", "_RESOLVED"):
        monkeypatch.setattr(registry, name, {})
    monkeypatch.setattr(registry, "_ENTRY_POINTS", None)
    register_model(TwoRules)
    path = tmp_path / "two.toml"
    path.write_text(GEAR)
    return str(path)


def test_two_rules_each_value_is_put_down_to_the_rule_that_moved_it(gear_file):
    gear = load_source(gear_file, sets=["k=4e4", "a=0.5"])
    # the closed forms: c ~ sqrt(k) (k x 4: c x 2), e ~ a (a x 2.5: e x 2.5)
    assert gear.values()["c"] == pytest.approx(80.0, rel=1e-15)
    assert gear.values()["e"] == pytest.approx(0.25, rel=1e-15)
    moved = gear.moved_by_rules()
    assert set(moved) == {"c", "e"}
    assert moved["c"]["rule"] == ["damper"] and moved["c"]["from"] == ["k"]
    assert moved["e"]["rule"] == ["trail"] and moved["e"]["from"] == ["a"]
    assert moved["c"]["note"] == f"moved by rule damper = tuned from k; {gear_file} gives 40"
    assert moved["e"]["note"] == f"moved by rule trail = lever from a; {gear_file} gives 0.1"
    # one change: only its rule's value moves, named by it
    alone = load_source(gear_file, sets=["a=0.5"]).moved_by_rules()
    assert list(alone) == ["e"] and alone["e"]["rule"] == ["trail"]


def test_a_rule_not_in_force_is_not_named(gear_file):
    gear = load_source(gear_file, sets=["k=4e4", "a=0.5"], options={"damper": "fixed"})
    assert list(gear.rules()) == ["trail"]
    moved = gear.moved_by_rules()
    assert set(moved) == {"e"} and moved["e"]["rule"] == ["trail"]
    assert gear.values()["c"] == 40.0


def test_undeclared_rules_are_named_as_the_candidates(gear_file, monkeypatch):
    """A model that does not declare rule_writes: every rule in force may have moved a value,
    and the note says so (it does not pick one)."""
    monkeypatch.setattr(TwoRules, "rule_writes", {})
    gear = load_source(gear_file, sets=["k=4e4", "a=0.5"])
    moved = gear.moved_by_rules()
    for k, trigger, given in (("c", "k", "40"), ("e", "a", "0.1")):
        assert moved[k]["rule"] == ["damper", "trail"]
        assert moved[k]["note"] == (f"moved by the rules in force (damper = tuned, trail = "
                                    f"lever) from {trigger}; {gear_file} gives {given}")
    # one rule declared: its value is its own; the other value goes to the undeclared one
    monkeypatch.setattr(TwoRules, "rule_writes", {"damper": ("c",)})
    moved = load_source(gear_file, sets=["k=4e4", "a=0.5"]).moved_by_rules()
    assert moved["c"]["rule"] == ["damper"] and moved["e"]["rule"] == ["trail"]


def test_the_seed_model_declares_what_its_strut_rule_writes():
    """xiao2025's strut rule writes the four strut coefficients; a second rule in force (one
    that declares nothing) is not named for them: before, "the rules in force (strut, tire)"."""
    from shimmylab.models import Xiao2025

    assert Xiao2025.rule_writes == {"strut": ("Ks", "Cs", "Ktheta", "Ctheta")}
    gear = load_source("xiao2025-table1", sets=["Lg=1.0"])
    base = load_source("xiao2025-table1").values()
    # eqs. 7-10 at twice the strut height: Ks / 8, Ktheta / 2, Cs / sqrt(8), Ctheta / sqrt(2)
    for k, factor in (("Ks", 1 / 8), ("Ktheta", 1 / 2), ("Cs", 8 ** -0.5),
                      ("Ctheta", 2 ** -0.5)):
        assert gear.values()[k] == pytest.approx(base[k] * factor, rel=1e-12)
    with pytest.MonkeyPatch.context() as mp:
        strut_rules = Xiao2025.rules
        mp.setattr(Xiao2025, "rules", lambda self, p, options: {
            **strut_rules(self, p, options), "tire": "tire = linear: a rule writing nothing"})
        assert list(gear.rules()) == ["strut", "tire"]
        moved = gear.moved_by_rules()
    assert set(moved) == {"Ks", "Cs", "Ktheta", "Ctheta"}
    for k, entry in moved.items():
        assert entry["rule"] == ["strut"] and entry["from"] == ["Lg"]
        assert entry["note"] == (f"moved by rule strut = geometry from Lg; xiao2025-table1 "
                                 f"gives {base[k]:.6g}")
    assert math.isclose(moved["Ks"]["source_value"], 130600.0)


def test_the_contract_checks_rule_writes(gear_file):
    check_model(TwoRules())

    class Unknown(TwoRules):
        name = "two-rules-unknown"
        rule_writes = {"damper": ("cc",)}

    class NotATuple(TwoRules):
        name = "two-rules-text"
        rule_writes = {"damper": "c"}

    for cls, fragment in ((Unknown, "rule_writes['damper'] names 'cc', which is not a "
                                    "parameter (did you mean 'c'?)"),
                          (NotATuple, "rule_writes['damper'] must be a tuple of parameter "
                                      "names (got 'c')")):
        with pytest.raises(InputError) as info:
            register_model(cls)
        assert str(info.value) == f"model '{cls.name}': {fragment}"
