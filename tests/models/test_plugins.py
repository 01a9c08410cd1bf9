"""Your own model: the contract, the registry, plugins, dask workers, docs/extending.md.

The caster wheel of docs/extending.md is the test model: its module and gear
file are taken from the document itself, so the document is what is tested.
Its critical speeds are checked against a matrix built here by hand from the
equations stated in the document, and against the closed-form Routh-Hurwitz
roots.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq

from shimmylab import InputError, critical_speeds, load_source
from shimmylab.models import MODELS, available_models, get_model, register_model, registry
from shimmylab.models.contract import check_model
from shimmylab.studies.sweeps import GridAxis, executor, sweep

DOC = Path(__file__).resolve().parents[2] / "docs" / "extending.md"
BLOCK = re.compile(r"^```(python|toml)\n(.*?)^```\n(?:\n((?:    [^\n]*\n)+))?", re.S | re.M)


def doc_blocks() -> list[tuple[str, str, str]]:
    """(language, code, expected output) of every top-level fenced block."""
    text = DOC.read_text()
    return [(lang, code, textwrap_dedent(out or "")) for lang, code, out in BLOCK.findall(text)]


def textwrap_dedent(text: str) -> str:
    return "".join(line[4:] + "\n" for line in text.splitlines())


def doc_file(name: str) -> str:
    return next(code for _lang, code, _ in doc_blocks() if code.startswith(f"# {name}\n"))


@pytest.fixture()
def sandbox(tmp_path, monkeypatch):
    """A clean registry, the doc's caster.py and caster.toml in tmp_path, on sys.path."""
    for name in ("_USER", "_BY_PATH", "_RESOLVED"):
        monkeypatch.setattr(registry, name, {})
    monkeypatch.setattr(registry, "_ENTRY_POINTS", None)
    (tmp_path / "caster.py").write_text(doc_file("caster.py"))
    (tmp_path / "caster.toml").write_text(doc_file("caster.toml"))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    sys.modules.pop("caster", None)


def caster_module(sandbox):
    import caster

    return caster


# ----------------------------------------------------------------- the document runs
def test_extending_md_examples_run_and_print_what_it_shows(sandbox):
    blocks = [(code, out) for lang, code, out in doc_blocks()
              if lang == "python" and not code.startswith("# caster.py\n")]
    assert len(blocks) >= 7
    namespace: dict = {"__name__": "extending_md"}
    for code, shown in blocks:
        buffer = io.StringIO()
        with contextlib.redirect_stdout(buffer):
            exec(compile(code, str(DOC), "exec"), namespace)
        if shown:
            assert buffer.getvalue() == shown, code


def test_extending_md_numbers_are_the_computed_ones(sandbox):
    text = DOC.read_text()
    gear = load_source("caster.toml")
    r = critical_speeds(gear, vmin=0.0, vmax=200.0)
    low, high = (c.speed_m_s for c in r.crossings)
    assert f"between {low:.4f} and {high:.4f} m/s" in text
    # (10/3) (V^2 - 191 V + 4860): V = 95.5 -+ sqrt(4260.25)
    assert 95.5 - np.sqrt(4260.25) == pytest.approx(low, rel=1e-12)
    assert 95.5 + np.sqrt(4260.25) == pytest.approx(high, rel=1e-12)
    grid = np.arange(1.0, 201.0)
    from shimmylab.studies.maps import stability_map

    m = stability_map(gear, [GridAxis("V", 1.0, 200.0, 200)])
    unstable = grid[m.growth_rate.values > 0]
    assert f"unstable speeds\nare {unstable[0]:.0f} to {unstable[-1]:.0f} m/s" in text
    assert f"the {unstable.size} unstable speeds" in text


# ----------------------------------------------------------------- an independent check
def hand_matrix(p: dict, speed: float) -> np.ndarray:
    """A(V) of the caster wheel, built from the equations as stated in docs/extending.md."""
    i, k, c, e, a, sigma = (p[n] for n in ("I", "k", "c", "e", "a", "sigma"))
    big_k = (e + p["tp"]) * p["CF"] / (i * sigma)
    return np.array([[0.0, 1.0, 0.0],
                     [-k / i, -c / i, -big_k],
                     [speed, e - a, -speed / sigma]])


def test_caster_critical_speeds_match_a_hand_built_matrix(sandbox):
    gear = load_source("caster.toml")
    p = gear.values()
    result = critical_speeds(gear, vmin=0.0, vmax=200.0)
    assert [c.direction for c in result.crossings] == ["destabilizing", "stabilizing"]

    def growth(v: float) -> float:
        return float(np.linalg.eigvals(hand_matrix(p, v)).real.max())

    scan = np.linspace(0.5, 200.0, 4000)
    g = np.array([growth(v) for v in scan])
    brackets = np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:]))
    roots = [brentq(growth, scan[j], scan[j + 1], xtol=1e-13, rtol=1e-15) for j in brackets]
    assert len(roots) == 2
    for crossing, root in zip(result.crossings, roots, strict=True):
        assert crossing.speed_m_s == pytest.approx(root, rel=1e-9, abs=1e-9)
        lam = np.linalg.eigvals(hand_matrix(p, root))
        assert crossing.frequency_hz == pytest.approx(np.abs(lam.imag).max() / (2 * np.pi),
                                                      rel=1e-8)
    # the engine's linearisation is the hand-built matrix, at any speed
    poly = gear.model.linear_coefficients(p, gear.options)
    for v in (0.0, 17.0, 123.4):
        assert np.allclose(poly(np.array([v]))[0], hand_matrix(p, v), rtol=1e-13, atol=1e-9)


# ----------------------------------------------------------------- the contract
def _replace_force(system, force):
    return dataclasses.replace(system, force=force)


def _broken_models(caster):
    base = caster.CasterWheel
    psi = sp.Symbol("psi", real=True)
    y = sp.Symbol("y", real=True)

    class Undeclared(base):
        name = "caster-undeclared"

        def equations(self, options):
            s = super().equations(options)
            return _replace_force(s, s.force + sp.Matrix([0, sp.Symbol("Cf") * psi, 0]))

    class OtherAssumptions(base):
        name = "caster-assume"

        def equations(self, options):
            s = super().equations(options)
            e = sp.Symbol("e", positive=True)
            return _replace_force(s, s.force.subs(e, sp.Symbol("e")))

    class MissingQuantity(base):
        name = "caster-forgetful"

        def quantities(self, p):
            return {n: v for n, v in super().quantities(p).items() if n != "tp"}

    class NoUnit(base):
        name = "caster-nounit"
        state_units = ("rad", "rad/s")

    class NoName(base):
        name = "caster-noname"
        state_names = ("psi", "", "y")

    class Twice(base):
        name = "caster-twice"
        state_names = ("psi", "psi", "y")

    class QuantityLikeState(base):
        name = "caster-clash"

        def equations(self, options):
            s = super().equations(options)
            clash = sp.Symbol("y", positive=True)
            return dataclasses.replace(s, quantities=(*s.quantities, clash))

        def quantities(self, p):
            return {**super().quantities(p), "y": 1.0}

    class NotSquare(base):
        name = "caster-mass"

        def equations(self, options):
            return dataclasses.replace(super().equations(options), mass=sp.diag(1, 1))

    class Singular(base):
        name = "caster-singular"

        def equations(self, options):
            return dataclasses.replace(super().equations(options), mass=sp.diag(1, 0, 1))

    class MovingMass(base):
        name = "caster-moving"

        def equations(self, options):
            return dataclasses.replace(super().equations(options), mass=sp.diag(1, 1 + psi**2, 1))

    class Undeclaredneeds(base):
        name = "caster-needs"
        needs = {}

    class ReadsOptional(base):
        name = "caster-reads"

        def quantities(self, p):
            return {**super().quantities(p), "Fmax": p["Fmax"]}

    class BadShimmy(base):
        name = "caster-shimmy"
        shimmy_state = "theta"

    class NoAngle(base):
        name = "caster-noangle"
        shimmy_state = None
        state_units = ("m", "m/s", "m")

    class UndefinedFunction(base):
        name = "caster-function"

        def equations(self, options):
            s = super().equations(options)
            return _replace_force(s, s.force + sp.Matrix([0, sp.Function("mu")(y), 0]))

    class NotPolynomial(base):
        name = "caster-exp"

        def equations(self, options):
            s = super().equations(options)
            return _replace_force(s, s.force + sp.Matrix([0, sp.exp(-s.speed) * psi, 0]))

    class Raises(base):
        name = "caster-raises"

        def equations(self, options):
            return super().equations({})

    class Reordered(base):
        name = "caster-order"

        def equations(self, options):
            s = super().equations(options)
            return dataclasses.replace(s, states=(s.states[0], s.states[2], s.states[1]))

    class BadName(base):
        name = "caster wheel"

    class BadNeeds(base):
        name = "caster-badneeds"
        needs = {("force", "saturated"): ("Fmx",)}

    class BadDamping(base):
        name = "caster-baddamping"
        damping_parameters = ("cc",)

    return [
        (Undeclared, "symbol 'Cf' in the equations is not declared"),
        (OtherAssumptions, "symbol 'e' in the equations is not the declared quantity 'e'"),
        (MissingQuantity, "quantities() does not return 'tp', which the equations use"),
        (NoUnit, "state 'y' has no unit"),
        (NoName, "state 1 has no name"),
        (Twice, "state name 'psi' is used twice"),
        (QuantityLikeState, "name 'y' is both a state and a quantity"),
        (NotSquare, "mass matrix must be square, 3 x 3 for 3 states"),
        (Singular, "mass matrix is singular"),
        (MovingMass, "mass matrix depends on 'psi'"),
        (Undeclaredneeds, "the equations use optional parameter 'Fmax' (quantity 'Fmax')"),
        (ReadsOptional, "quantities() reads optional parameter 'Fmax'"),
        (BadShimmy, "shimmy_state = 'theta' is not a state"),
        (NoAngle, "declare shimmy_state"),
        (UndefinedFunction, "undefined function 'mu'"),
        (NotPolynomial, "the linearisation is not a polynomial in the speed 'V'"),
        (Raises, "equations(force=saturated) failed: KeyError: 'force'"),
        (Reordered, "equations() has states (psi, y, psi_dot) but state_names is"),
        (BadName, "'name' must be a non-empty string without spaces or ':'"),
        (BadNeeds, "names unknown parameter 'Fmx'"),
        (BadDamping, "damping_parameters names 'cc', which is not a parameter"),
    ]


def test_each_contract_violation_is_one_line_naming_model_and_symbol(sandbox):
    caster = caster_module(sandbox)
    cases = _broken_models(caster)
    for cls, fragment in cases:
        with pytest.raises(InputError) as info:
            register_model(cls)
        message = str(info.value)
        assert "\n" not in message, message
        assert fragment in message, (cls.__name__, message)
        if cls.__name__ != "BadName":
            assert message.startswith(f"model '{cls.name}': "), message
        assert cls.name not in registry._USER
    assert len({fragment for _cls, fragment in cases}) == len(cases)


def test_extending_md_error_lines_are_the_real_messages(sandbox):
    caster = caster_module(sandbox)
    messages = []
    for cls, _fragment in _broken_models(caster):
        with pytest.raises(InputError) as info:
            register_model(cls)
        messages.append(str(info.value).replace(f"model '{cls.name}'", "model 'caster'"))
    shown = re.findall(r"^    error: (model 'caster': .*)$", DOC.read_text(), re.M)
    assert len(shown) == 3
    for line in shown:
        assert line in messages, line


def test_the_builtin_models_meet_the_contract():
    for model in MODELS.values():
        check_model(model)


def test_the_doc_model_meets_the_contract_and_a_broken_gear_is_one_line(sandbox):
    caster = caster_module(sandbox)
    check_model(caster.CasterWheel())
    text = (sandbox / "caster.toml").read_text()
    (sandbox / "broken.toml").write_text(text.replace("model = \"caster:CasterWheel\"",
                                                      "model = \"caster:CasterWheelX\""))
    with pytest.raises(InputError, match=r"^broken.toml: model 'caster:CasterWheelX': module"
                                         r" 'caster' has no attribute 'CasterWheelX'$"):
        load_source("broken.toml")
    (sandbox / "broken.toml").write_text(text.replace("Fmax = 4000.0", ""))
    with pytest.raises(InputError, match="option force = saturated needs parameter 'Fmax'"):
        load_source("broken.toml")


# ----------------------------------------------------------------- the registry
def test_register_model_and_find_it_by_name_and_path(sandbox):
    caster = caster_module(sandbox)
    model = register_model(caster.CasterWheel)
    assert get_model("caster") is model
    assert get_model("caster:CasterWheel") is model           # the same import path: one model
    gear = load_source("caster.toml")
    assert gear.model is model
    listed = {m.name: m for m in available_models()}
    assert set(MODELS) < set(listed)
    assert listed["caster"].states == ("psi", "psi_dot", "y")
    assert listed["caster"].origin == "registered caster.CasterWheel"
    again = register_model(caster.CasterWheel())               # re-registering replaces
    assert get_model("caster") is again and again is not model


def test_registry_errors_are_one_line(sandbox):
    caster = caster_module(sandbox)

    class Taken(caster.CasterWheel):
        name = "xiao2025"

    class NeedsArgs(caster.CasterWheel):
        def __init__(self, scale):
            self.scale = scale

    cases = [
        (lambda: register_model(Taken), "model name 'xiao2025' is taken by a built-in model"),
        (lambda: register_model(int), "builtins.int is not a shimmylab Model"),
        (lambda: register_model(NeedsArgs), "cannot create"),
        (lambda: get_model("no_such_module_xyz:Model"), "cannot import module"),
        (lambda: get_model("caster:CasterParameters"), "is not a shimmylab Model"),
        (lambda: get_model("caster:"), "expected 'package.module:Class'"),
        (lambda: get_model("castr"), "unknown model 'castr'"),
    ]
    for call, fragment in cases:
        with pytest.raises(InputError) as info:
            call()
        assert fragment in str(info.value) and "\n" not in str(info.value)


def write_plugin(site: Path, caster_source: str, *, entry: str = "caster = caster:CasterWheel",
                 dist: str = "caster_wheel-0.1") -> None:
    """A package found by importlib.metadata: the module and a dist-info with its entry point."""
    site.mkdir(exist_ok=True)
    (site / "caster.py").write_text(caster_source)
    info = site / f"{dist}.dist-info"
    info.mkdir()
    name, version = dist.split("-")
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text(f"[shimmylab.models]\n{entry}\n")


def test_entry_point_found_in_process_and_its_errors(sandbox, monkeypatch):
    site = sandbox / "site"
    write_plugin(site, doc_file("caster.py"))
    monkeypatch.syspath_prepend(str(site))
    model = get_model("caster")
    assert type(model).__name__ == "CasterWheel"
    origin = {m.name: m.origin for m in available_models()}["caster"]
    assert origin == "entry point caster:CasterWheel (caster_wheel 0.1)"
    # an entry point whose name is not the model's, and two packages with one name
    monkeypatch.setattr(registry, "_USER", {})
    monkeypatch.setattr(registry, "_BY_PATH", {})
    monkeypatch.setattr(registry, "_ENTRY_POINTS", None)
    other = sandbox / "other"
    other.mkdir()
    write_plugin(other, doc_file("caster.py").replace('"caster"', '"wheel"'),
                 entry="castor = castor_mod:CasterWheel\ncaster = caster2:CasterWheel",
                 dist="other_wheel-0.2")
    (other / "castor_mod.py").write_text((other / "caster.py").read_text())
    (other / "caster2.py").write_text(doc_file("caster.py"))
    monkeypatch.syspath_prepend(str(other))
    with pytest.raises(InputError, match="entry point 'castor' .* the model is named 'wheel'"):
        get_model("castor")
    with pytest.raises(InputError, match="model 'caster' is declared by several entry points"):
        get_model("caster")
    sys.modules.pop("castor_mod", None)
    sys.modules.pop("caster2", None)


# ----------------------------------------------------------------- dask workers
def test_model_registered_at_run_time_runs_on_fresh_workers(sandbox):
    """A class defined in no importable module (a notebook) goes to the workers pickled."""
    namespace = {"__name__": "a_notebook"}
    exec(compile(doc_file("caster.py"), "<notebook>", "exec"), namespace)
    model = register_model(namespace["CasterWheel"])
    assert registry.model_ref(model).kind == "pickle"
    (sandbox / "nb.toml").write_text(doc_file("caster.toml").replace("caster:CasterWheel",
                                                                     "caster"))
    gear = load_source("nb.toml")
    assert gear.model is model
    axes = [GridAxis("c", 10.0, 60.0, 6), GridAxis("k", 3e4, 7e4, 5)]
    serial = sweep(gear, axes, vmin=0.0, vmax=200.0, chunk=6)
    with executor(workers=2) as runner:
        pids = set(runner.client.run(os.getpid).values())
        distributed = sweep(gear, axes, vmin=0.0, vmax=200.0, chunk=6, runner=runner)
    assert os.getpid() not in pids and len(pids) == 2
    assert distributed.identical(serial)
    assert float(serial.critical_speed.sel(c=30.0, k=5e4)) == pytest.approx(
        95.5 - np.sqrt(4260.25), rel=1e-10)


def plugin_cli(tmp_path):
    """A plugin package (dist-info on PYTHONPATH), its gear files, and a CLI runner."""
    site = tmp_path / "site"
    write_plugin(site, doc_file("caster.py"))
    by_path = tmp_path / "caster.toml"
    by_path.write_text(doc_file("caster.toml"))
    by_name = tmp_path / "by-name.toml"
    by_name.write_text(doc_file("caster.toml").replace("caster:CasterWheel", "caster"))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(site), *filter(None, [os.environ.get("PYTHONPATH")])]), "PYTHONWARNINGS": "ignore"}

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "shimmylab", *args], env=env,
                              capture_output=True, text=True, cwd=tmp_path, timeout=300)

    return cli, by_path, by_name


def test_plugin_package_through_the_cli(tmp_path):
    """An installed plugin: `shimmylab models`, `critical` by entry-point name and by path."""
    cli, by_path, by_name = plugin_cli(tmp_path)
    listed = cli("models", "--json")
    assert listed.returncode == 0, listed.stderr
    models = {m["name"]: m for m in json.loads(listed.stdout)}
    assert set(MODELS) < set(models)
    entry = models["caster"]
    assert entry["states"] == ["psi", "psi_dot", "y"] and entry["units"] == ["rad", "rad/s", "m"]
    assert entry["origin"] == "entry point caster:CasterWheel (caster_wheel 0.1)"
    assert entry["title"] == "Towed caster wheel with a stretched-string tire"
    low = 95.5 - np.sqrt(4260.25)
    for source in (by_path, by_name):
        out = cli("critical", str(source), "--vmin", "0", "--vmax", "200", "--json")
        assert out.returncode == 0, out.stderr
        data = json.loads(out.stdout)
        assert data["model"] == "caster"
        assert data["critical_speed_m_s"] == pytest.approx(low, rel=1e-10)
    bad = cli("models", "caster:Nope")
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == ("error: models caster:Nope: model 'caster:Nope': module 'caster' has"
                          " no attribute 'Nope'\n")


def test_plugin_sweep_on_two_workers(tmp_path):
    """`shimmylab sweep --workers 2` on a plugin model: fresh worker processes find it."""
    cli, _by_path, by_name = plugin_cli(tmp_path)
    csv = tmp_path / "x.csv"
    out = cli("sweep", str(by_name), "--grid", "c=10:60:6", "--vmin", "0", "--vmax", "200",
              "--workers", "2", "--chunk-size", "2", "--quiet", "--out", str(csv))
    assert out.returncode == 0, out.stderr
    rows = csv.read_text().splitlines()
    assert rows[0].startswith("c [N m s/rad],critical_speed [m/s],")
    values = {float(r.split(",")[0]): r.split(",")[1] for r in rows[1:]}
    assert float(values[30.0]) == pytest.approx(95.5 - np.sqrt(4260.25), rel=1e-10)
    assert values[60.0] == ""
    serial = tmp_path / "serial.csv"
    assert cli("sweep", str(by_name), "--grid", "c=10:60:6", "--vmin", "0", "--vmax", "200",
               "--quiet", "--out", str(serial)).returncode == 0
    assert serial.read_text() == csv.read_text()


@pytest.mark.slow
def test_extending_md_commands_run(sandbox):
    """Every `$ PYTHONPATH=. shimmylab ...` line of docs/extending.md, in a fresh process."""
    commands = re.findall(r"^    \$ PYTHONPATH=\. shimmylab (.*)$", DOC.read_text(), re.M)
    assert len(commands) >= 6
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(sandbox), *filter(None, [os.environ.get("PYTHONPATH")])]), "PYTHONWARNINGS": "ignore"}
    for command in commands:
        out = subprocess.run([sys.executable, "-m", "shimmylab", *command.split()], env=env,
                             capture_output=True, text=True, cwd=sandbox, timeout=300)
        assert out.returncode == 0, (command, out.stderr)
    assert (sandbox / "bif.png").stat().st_size > 10000
