"""Your own gear: params template (loads back as a valid gear) and params check (every problem)."""

from __future__ import annotations

import re
import tomllib

import pytest
from clirun import cli

from shimmylab import load_source
from shimmylab.models import MODELS, preset_names


def _presets_of(name: str) -> list[str]:
    return [p for p in preset_names() if load_source(p).model.name == name]


@pytest.mark.parametrize("name", sorted(MODELS))
def test_template_loads_back_as_the_models_preset(capsys, tmp_path, name):
    code, text, err = cli(capsys, "params", "template", name)
    assert code == 0 and err == ""
    path = tmp_path / "gear.toml"
    path.write_text(text)
    gear = load_source(str(path))
    assert gear.model.name == name
    # the values are those of the model's (default) preset, exactly
    preset = load_source("xiao2025-table1" if name == "xiao2025" else _presets_of(name)[0])
    assert gear.values() == preset.values()
    assert gear.options == preset.options
    # and params check finds nothing wrong
    code, out, err = cli(capsys, "params", "check", str(path))
    assert code == 0 and err == "" and f"a valid gear for model {name}" in out


@pytest.mark.parametrize("name", sorted(MODELS))
def test_template_names_every_parameter_with_unit_meaning_and_every_option(capsys, name):
    model = MODELS[name]
    _, text, _ = cli(capsys, "params", "template", name)
    data = tomllib.loads(text)
    params = model.Parameters
    for p in params.names():
        line = next((ln for ln in text.splitlines()
                     if re.match(rf"^(# )?{re.escape(p)} = ", ln)), None)
        assert line is not None, p
        assert f"[{params.unit(p)}] {params.description(p).rstrip('.')}" in line, line
        if p in params.required_names():  # required: given, not commented out
            assert p in data["parameters"]
        else:
            assert "optional" in line
    for option, allowed in model.options.items():
        assert data["options"][option] in allowed
        assert f"# {option}: one of {', '.join(allowed)}" in text


def test_template_optional_parameters_say_which_option_needs_them(capsys, tmp_path):
    _, text, _ = cli(capsys, "params", "template", "xiao2025")
    line = next(ln for ln in text.splitlines() if ln.startswith("# Cq = "))
    assert "needed by option damper = quadratic" in line
    h = next(ln for ln in text.splitlines() if ln.startswith("H = "))
    assert "not used by the equations" in h
    # uncommenting an optional parameter with its example value gives a valid gear
    path = tmp_path / "g.toml"
    path.write_text(text.replace("# Cq = ", "Cq = ").replace('damper = "linear"',
                                                            'damper = "quadratic"'))
    gear = load_source(str(path))
    assert gear.options["damper"] == "quadratic" and gear.values()["Cq"] == 50.0


def test_template_to_file_and_errors(capsys, tmp_path):
    out = tmp_path / "gear.toml"
    code, text, _ = cli(capsys, "params", "template", "thota-5dof", "--out", str(out))
    assert code == 0 and str(out) in text
    assert load_source(str(out)).model.name == "thota-5dof"
    code, text, err = cli(capsys, "params", "template", "nosuchmodel")
    assert code == 2 and text == "" and err.startswith("error: ") and "nosuchmodel" in err
    code, text, err = cli(capsys, "params", "template", "xiao2025", "--out",
                          str(tmp_path / "x.txt"))
    assert code == 2 and "--out" in err and not (tmp_path / "x.txt").exists()


BAD = """\
model = "xiao2025"
titel = "typo"

[options]
tire = "square"
damping = "linear"

[parameters]
m = -15.0
R = 0.1
delta = 2.0
Kss = 1.0
zeta = "half"
I = 1.0
Ks = 130600.0
sigma = 0.0
Csh = inf

[assumed]
Lx = "why"
"""


def _line(text: str, start: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if ln.startswith(start))


def test_check_reports_every_problem_with_its_line(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(BAD)
    code, out, err = cli(capsys, "params", "check", str(path))
    assert code == 2 and out == ""
    lines = err.splitlines()
    assert all(ln.startswith(f"error: {path}:") for ln in lines)
    found = {}
    for ln in lines:
        m = re.match(rf"error: {re.escape(str(path))}:(\d+): (.*)$", ln)
        assert m, ln
        found.setdefault(int(m.group(1)), []).append(m.group(2))
    expected_at = {"titel": _line(BAD, "titel"), "tire = 'square'": _line(BAD, "tire"),
                   "'damping'": _line(BAD, "damping"), "'m' = -15": _line(BAD, "m ="),
                   "'delta' = 2": _line(BAD, "delta"), "'Kss'": _line(BAD, "Kss"),
                   "'zeta' = 'half'": _line(BAD, "zeta"), "'sigma' = 0": _line(BAD, "sigma"),
                   "'Csh' = inf": _line(BAD, "Csh"), "'Lx'": _line(BAD, "Lx")}
    for fragment, line in expected_at.items():
        assert any(fragment in msg for msg in found.get(line, [])), (fragment, line, found)
    # every missing required parameter, each once, on the line of [parameters]
    table = _line(BAD, "[parameters]")
    given = {"m", "R", "delta", "zeta", "I", "Ks", "sigma", "Csh"}
    missing = [n for n in MODELS["xiao2025"].Parameters.required_names() if n not in given]
    reported = [re.search(r"missing required parameter '(\w+)'", m).group(1)
                for m in found[table]]
    assert sorted(reported) == sorted(missing) and len(missing) == 14
    assert len(lines) == len(expected_at) + len(missing)
    # load_source stops at the first problem; check found them all
    with pytest.raises(Exception, match="bad.toml"):
        load_source(str(path))


def test_check_rules_between_values_and_option_needs(capsys, tmp_path):
    _, text, _ = cli(capsys, "params", "template", "xiao2025")
    path = tmp_path / "g.toml"
    path.write_text(text.replace("I = 1.0 ", "I = 0.0001 ").replace(
        'damper = "linear"', 'damper = "coulomb"'))
    code, out, err = cli(capsys, "params", "check", str(path))
    table = _line(path.read_text(), "[parameters]")
    assert code == 2 and out == ""
    assert f"{path}:{table}: I must exceed m*Lcg^2" in err
    assert f"{path}:{table}: option damper = coulomb needs parameter 'Tc'" in err
    assert err.count("\n") == 2


def test_check_malformed_and_missing_files(capsys, tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text('model = "xiao2025"\n[parameters]\nm = [\n')
    code, out, err = cli(capsys, "params", "check", str(path))
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.startswith(f"error: {path}:") and "malformed TOML" in err
    code, out, err = cli(capsys, "params", "check", str(tmp_path / "none.toml"))
    assert code == 2 and "no such file" in err and err.count("\n") == 1
    path.write_text('model = "nosuch"\n[parameters]\n')
    code, out, err = cli(capsys, "params", "check", str(path))
    assert code == 2 and f"{path}:1:" in err and "nosuch" in err


def test_unused_parameter_is_optional_and_marked(capsys, tmp_path):
    """H is not in the seed model's equations: a gear without it loads, params show says so."""
    _, text, _ = cli(capsys, "params", "template", "xiao2025")
    path = tmp_path / "noH.toml"
    path.write_text("\n".join(ln for ln in text.splitlines() if not ln.startswith("H = ")))
    gear = load_source(str(path))
    assert "H" not in gear.values()
    with_h = load_source("xiao2025-table1")
    from shimmylab import critical_speeds

    assert critical_speeds(gear).critical_speed_m_s == critical_speeds(with_h).critical_speed_m_s
    code, out, _ = cli(capsys, "params", "show")
    row = next(ln for ln in out.splitlines() if ln.startswith("| H "))
    assert "not used by the equations" in row
    code, out, _ = cli(capsys, "params", "show", "--json")
    import json

    given = json.loads(out)["given"]
    assert given["H"]["used_by_equations"] is False and given["m"]["used_by_equations"]


def test_gear_files_md_check_example_is_current(capsys, tmp_path, monkeypatch):
    """docs/gear-files.md: its params check example is what the command prints."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "gear-files.md").read_text()
    shown = re.search(r"```\n\$ shimmylab params check mygear.toml\n(.*?)```", doc, re.S)
    assert shown
    _, text, _ = cli(capsys, "params", "template", "xiao2025")
    # the edits the page describes: a negative mass, a misspelt Ks, no sigma, tire "radial"
    lines = []
    for ln in text.splitlines():
        if ln.startswith("sigma = "):
            continue
        ln = re.sub(r"^m = 15.0 ", "m = -15.0", ln)
        ln = re.sub(r"^Ks = ", "Kss = ", ln)
        ln = ln.replace('tire = "point"', 'tire = "radial"')
        lines.append(ln)
    monkeypatch.chdir(tmp_path)
    Path("mygear.toml").write_text("\n".join(lines) + "\n")
    code, out, err = cli(capsys, "params", "check", "mygear.toml")
    assert code == 2 and out == ""
    assert err == shown.group(1)


def test_template_without_a_preset_marks_every_value_to_give(tmp_path):
    """A model with no preset (here: the preset left out): 'nan' to fill in, each reported."""
    from shimmylab.models.templates import check_gear_file, gear_template

    text = gear_template("somieski1997", preset="")
    path = tmp_path / "new.toml"
    path.write_text(text)
    problems, gear = check_gear_file(str(path))
    required = MODELS["somieski1997"].Parameters.required_names()
    assert gear is None and len(problems) == len(required)
    for name, p in zip(required, problems, strict=True):
        assert p.message.startswith(f"parameter '{name}' = nan: must be a finite number")
        assert p.line == _line(text, f"{name} = nan")


# -- values the equations do not use under the gear's options --------------------------------
def _coulomb_file(capsys, tmp_path):
    _, text, _ = cli(capsys, "params", "template", "xiao2025")
    path = tmp_path / "coulomb.toml"
    path.write_text(text.replace('damper = "linear"', 'damper = "coulomb"')
                    .replace("# Tc = ", "Tc = "))
    return path


def test_a_damper_coefficient_the_damper_law_does_not_use_is_noted(capsys):
    import json

    quad = ["--option", "damper=quadratic", "--set", "Cq=50"]
    runs = [cli(capsys, "critical", *quad, "--set", f"Csh={c}") for c in (0, 100, 1000)]
    assert all(code == 0 for code, _, _ in runs)
    assert runs[0][1] == runs[1][1] == runs[2][1]  # Csh has no effect: the same answer
    for _, _, err in runs:
        assert err.count("\n") == 1 and err.startswith("note: ")
        assert "Csh (--set)" in err and "damper quadratic" in err and "Cq" not in err
    # --json: stdout stays one JSON object, the note goes to stderr
    code, out, err = cli(capsys, "critical", *quad, "--set", "Csh=0", "--json")
    assert code == 0 and json.loads(out)["critical_speed_m_s"] > 0 and "Csh" in err
    code, out, err = cli(capsys, "eig", "--speed", "50", *quad, "--set", "Csh=0", "--json")
    assert code == 0 and json.loads(out) and "Csh (--set)" in err
    sim = [cli(capsys, "simulate", *quad, "--set", f"Csh={c}", "--speed", "100", "--t-end",
               "0.2", "--json", "--quiet") for c in (0, 1000)]
    assert sim[0][0] == sim[1][0] == 0 and json.loads(sim[0][1]) == json.loads(sim[1][1])
    assert all("Csh (--set)" in err and err.count("\n") == 1 for _, _, err in sim)
    # under the linear damper Csh is used: it changes the answer, and no note
    lin = [cli(capsys, "critical", "--set", f"Csh={c}") for c in (0, 1000)]
    assert lin[0][1] != lin[1][1] and lin[0][2] == lin[1][2] == ""
    # nor for the preset's own values, or a --set the equations use
    code, _, err = cli(capsys, "critical", *quad)
    assert code == 0 and err == ""


def test_a_set_value_no_option_uses_is_noted_too(capsys):
    code, out, err = cli(capsys, "critical", "--set", "zeta=0.3")  # Cs, Ctheta given: no use
    assert code == 0 and "zeta (--set)" in err and "the default options" in err
    assert out == cli(capsys, "critical")[1]


def test_a_gear_file_names_what_its_options_leave_unused(capsys, tmp_path):
    import json

    path = _coulomb_file(capsys, tmp_path)
    code, out, err = cli(capsys, "critical", str(path))
    assert code == 0 and err.count("\n") == 1 and err.startswith("note: ")
    # Csh, which the linear damper would use; not H or zeta, which no option uses
    named = err.split(": ", 2)[2]
    assert named.startswith("Csh;") and "zeta" not in err and "H" not in named
    code, out, err = cli(capsys, "params", "check", str(path))
    assert code == 0 and err == ""
    assert out.splitlines()[-1] == "not used by the equations: zeta, H, Csh"
    code, out, err = cli(capsys, "params", "show", str(path))
    assert code == 0 and err == ""
    row = next(ln for ln in out.splitlines() if ln.startswith("| Csh "))
    assert "not used by the equations" in row
    code, out, _ = cli(capsys, "params", "show", str(path), "--json")
    given = json.loads(out)["given"]
    assert given["Csh"]["used_by_equations"] is False and given["Tc"]["used_by_equations"]
    # the same file with the linear damper: Csh used, and nothing to note
    code, out, err = cli(capsys, "critical", str(path), "--option", "damper=linear")
    assert code == 0 and "Csh" not in err


def test_show_lists_values_moved_by_the_strut_rule_apart(capsys):
    import json

    base = load_source("xiao2025-table1")
    gear = load_source("xiao2025-table1", sets=["Lg=1.0"])
    moved = {k for k, v in gear.values().items() if k != "Lg" and v != base.values()[k]}
    assert moved == {"Ks", "Cs", "Ktheta", "Ctheta"}
    code, out, err = cli(capsys, "params", "show", "--set", "Lg=1.0")
    assert code == 0 and err == ""
    lines = out.splitlines()
    assert f"rule: {gear.rules()['strut']}" in lines
    start = lines.index("moved by the rules (--set changed what they follow)")
    assert lines.index("given") < start
    given_rows = {ln.split("|")[1].strip() for ln in lines[lines.index("given"):start]
                  if ln.startswith("| ")}
    assert "Lg" in given_rows and not moved & given_rows
    end = lines.index("derived")
    rows = {cells[0]: cells for cells in ([c.strip() for c in ln.split("|")[1:-1]]
                                          for ln in lines[start:end] if ln.startswith("| "))}
    assert set(rows) - {"name"} == moved
    for k in moved:
        # eqs. 7-10 at twice the strut height: Ks / 8, Ktheta / 2, Cs and Ctheta by their roots
        factor = {"Ks": 1 / 8, "Ktheta": 1 / 2, "Cs": 8 ** -0.5, "Ctheta": 2 ** -0.5}[k]
        assert gear.values()[k] == pytest.approx(base.values()[k] * factor, rel=1e-12)
        assert float(rows[k][1]) == pytest.approx(gear.values()[k], rel=1e-5)
        assert rows[k][4] == (f"moved by rule strut = geometry from Lg; xiao2025-table1 gives "
                              f"{base.values()[k]:.6g}")
    code, out, _ = cli(capsys, "params", "show", "--set", "Lg=1.0", "--json")
    shown = json.loads(out)
    assert shown["rules"] == gear.rules()
    assert set(shown["moved_by_rules"]) == moved and not moved & set(shown["given"])
    for k in moved:
        entry = shown["moved_by_rules"][k]
        assert entry["value"] == gear.values()[k] and entry["source_value"] == base.values()[k]
        assert entry["rule"] == ["strut"] and entry["from"] == ["Lg"] and not entry["set"]
    # strut = given: nothing moves; a --set that moves nothing: nothing moved either
    for sets, options in ((["Lg=1.0"], {"strut": "given"}), (["Csh=1"], {})):
        args = [a for s in sets for a in ("--set", s)] + [
            a for k, v in options.items() for a in ("--option", f"{k}={v}")]
        code, out, _ = cli(capsys, "params", "show", *args, "--json")
        shown = json.loads(out)
        assert shown["moved_by_rules"] == {} and len(shown["given"]) == len(base.values())
        assert shown["rules"] == load_source(sets=sets, options=options).rules()


@pytest.mark.parametrize(("name", "value"), [("Ks", "1e200"), ("m", "1e-320")])
def test_check_reports_values_beyond_double_precision_as_critical_refuses_them(
        capsys, tmp_path, name, value):
    """A file every value of which is valid on its own, but which critical refuses."""
    _, text, _ = cli(capsys, "params", "template", "xiao2025")
    path = tmp_path / "g.toml"
    path.write_text(re.sub(rf"^{name} = \S+", f"{name} = {value}", text, flags=re.M))
    assert tomllib.loads(path.read_text())["parameters"][name] == float(value)
    code, out, err = cli(capsys, "critical", str(path))
    assert code == 2 and out == "" and "double precision" in err
    refusal = err.removeprefix(f"error: {path}: ")
    assert refusal != err and err.count("\n") == 1
    code, out, err = cli(capsys, "params", "check", str(path))
    assert code == 2 and out == ""
    # one problem, on the line of the parameter it names, with critical's own words
    assert err == f"error: {path}:{_line(path.read_text(), f'{name} = ')}: {refusal}"
    assert f"{name} = {float(value):g}: " in err


def test_check_takes_the_speed_range_critical_will_run(capsys, tmp_path):
    """--vmin/--vmax: the precision is checked up to the speeds asked for. A relaxation
    length of 1e-139 m keeps every |A_k V^k| below MAX_ENTRY over the default range but not
    up to 1e12 m/s: params check passed it, then `critical --vmax 1e12` refused it."""
    import numpy as np

    from shimmylab.linear.stability import MAX_ENTRY, linearise

    _, text, _ = cli(capsys, "params", "template", "xiao2025")
    path = tmp_path / "g.toml"
    path.write_text(re.sub(r"^sigma = \S+", "sigma = 1e-139", text, flags=re.M))
    gear = load_source(str(path))
    # the case is what it claims, by the bound itself: A(V) = A_0 + A_1 V
    poly = linearise(gear)
    assert sorted(poly.coefficients) == [0, 1]
    a0, a1 = (float(np.abs(poly.coefficients[k]).max()) for k in (0, 1))
    top = gear.model.speed_range[1]
    assert max(a0, a1 * top) < MAX_ENTRY < a1 * 1e12
    code, out, err = cli(capsys, "params", "check", str(path))
    assert (code, err) == (0, "") and "a valid gear" in out
    code, out, err = cli(capsys, "critical", str(path), "--vmax", "1e12")
    assert code == 2 and out == "" and err.count("\n") == 1
    refusal = err.removeprefix(f"error: {path}: ")
    assert refusal != err and "sigma = 1e-139: " in refusal and "double precision" in refusal
    code, out, err = cli(capsys, "params", "check", str(path), "--vmax", "1e12")
    assert code == 2 and out == ""
    assert err == f"error: {path}:{_line(path.read_text(), 'sigma = ')}: {refusal}"
    # --vmin is the range's other end: given alone, the default top still passes
    code, out, err = cli(capsys, "params", "check", str(path), "--vmin", "10")
    assert (code, err) == (0, "")


@pytest.mark.parametrize(("args", "message"), [
    (["--vmax", "-1"], "error: --vmax: speeds must not be negative (got -1.0)\n"),
    (["--vmin", "50", "--vmax", "10"],
     "error: --vmin/--vmax: the lowest speed (50) must be less than the highest (10)\n"),
    (["--vmax", "1e20"], "error: --vmax: 1e+20 m/s is beyond the 1e+15 m/s the engine "
                         "resolves in double precision (MAX_SPEED); use a smaller speed\n"),
])
def test_check_refuses_a_bad_range_as_critical_does(capsys, tmp_path, args, message):
    """A bad range is the command line's error (critical's words), not a problem of a line."""
    _, text, _ = cli(capsys, "params", "template", "xiao2025")
    path = tmp_path / "g.toml"
    path.write_text(text)
    assert cli(capsys, "critical", str(path), *args) == (2, "", message)
    assert cli(capsys, "params", "check", str(path), *args) == (2, "", message)
