"""The report's parameter table says which values a rule moved, as params show does."""

from __future__ import annotations

import json

import pytest

from shimmylab.cli import run
from shimmylab.models import load_source
from shimmylab.report.gear import MOVED, SET, describe_gear


def test_values_the_strut_rule_moved_are_not_called_given(capsys):
    gear = load_source("xiao2025-table1", sets=["Lg=1.0"])
    moved = gear.moved_by_rules()
    base = load_source("xiao2025-table1").values()
    # eqs. 7-10 at twice the strut height: Ks / 8, Ktheta / 2, Cs / sqrt(8), Ctheta / sqrt(2)
    for name, factor in (("Ks", 1 / 8), ("Ktheta", 1 / 2), ("Cs", 8 ** -0.5),
                         ("Ctheta", 2 ** -0.5)):
        assert moved[name]["source_value"] == base[name]
        assert gear.values()[name] == pytest.approx(base[name] * factor, rel=1e-12)
        assert moved[name]["from"] == ["Lg"] and moved[name]["rule"] == ["strut"]
    assert set(moved) == {"Ks", "Ktheta", "Cs", "Ctheta"}
    rows = {r.name: r for r in describe_gear(gear).parameters}
    assert rows["Lg"].provenance == SET
    assert {n for n, r in rows.items() if r.provenance == MOVED} == set(moved)
    assert f"{rows['Ks'].provenance}: {rows['Ks'].note}" == \
        "moved by rule: strut = geometry from Lg; xiao2025-table1 gives 130600"
    assert run(["params", "show", "--set", "Lg=1.0", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)["moved_by_rules"]
    assert {k: v["note"] for k, v in shown.items()} == \
        {n: f"moved by rule {rows[n].note}" for n in moved}
    assert load_source("xiao2025-table1").moved_by_rules() == {}


def test_a_second_rule_in_force_is_not_named_for_what_the_strut_rule_moved(monkeypatch):
    """``moved_by_rules`` named every rule in force as the one that moved each value: right
    for xiao2025's one rule, wrong for two. A rule declares what it writes
    (``Model.rule_writes``): with a second rule in force, the strut coefficients are still
    put down to the strut rule alone, in the table as in the note."""
    gear = load_source("xiao2025-table1", sets=["Lg=1.0"])
    one = gear.moved_by_rules()
    assert all(e["rule"] == ["strut"] and "rules in force" not in e["note"]
               for e in one.values())
    model = type(gear.model)
    strut_rules = model.rules
    monkeypatch.setattr(model, "rules", lambda self, p, options: {
        **strut_rules(self, p, options), "tire": "tire = linear: a second rule, moving nothing"})
    assert list(gear.rules()) == ["strut", "tire"]
    two = gear.moved_by_rules()
    base = load_source("xiao2025-table1").values()
    assert two == one
    rows = {r.name: r for r in describe_gear(gear).parameters}
    for k, e in two.items():
        assert e["note"] == f"moved by rule strut = geometry from Lg; xiao2025-table1 gives " \
                            f"{base[k]:.6g}"
        assert f"{rows[k].provenance}: {rows[k].note}" == \
            f"moved by rule: strut = geometry from Lg; xiao2025-table1 gives {base[k]:.6g}"
