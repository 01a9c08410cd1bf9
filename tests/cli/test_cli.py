"""The command line: outputs, and bad input handled as one line with status 2."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys

import pytest
from clirun import cli

from shimmylab import critical_speeds, load_source
from shimmylab.cli import run


def test_critical_json(capsys):
    code, out, err = cli(capsys, "critical", "--json", "--vmax", "200")
    assert code == 0 and err == ""
    data = json.loads(out)
    for key in ("model", "speed_range_m_s", "stable_at_vmin", "crossings",
                "critical_speed_m_s", "critical_frequency_hz"):
        assert key in data
    assert data["model"] == "xiao2025"
    assert data["speed_range_m_s"] == [0.0, 200.0]
    expected = critical_speeds(load_source(), vmax=200)
    assert data["critical_speed_m_s"] == pytest.approx(expected.critical_speed_m_s)
    speeds = [c["speed_m_s"] for c in data["crossings"]]
    assert speeds == sorted(speeds)
    assert {c["direction"] for c in data["crossings"]} <= {"destabilizing", "stabilizing"}


def test_critical_json_none_and_set(capsys):
    code, out, _ = cli(capsys, "critical", "--json", "--vmax", "100", "--set", "Csh=100")
    data = json.loads(out)
    assert data["critical_speed_m_s"] is None and data["critical_frequency_hz"] is None
    code, out, _ = cli(capsys, "critical", "xiao2025-table1", "--json", "--set", "K1=0")
    expected = critical_speeds(load_source(sets=["K1=0"]))
    assert json.loads(out)["critical_speed_m_s"] == pytest.approx(expected.critical_speed_m_s)


def test_hurwitz_method_cli_agrees(capsys):
    _, a, _ = cli(capsys, "critical", "--json")
    _, b, _ = cli(capsys, "critical", "--json", "--method", "hurwitz")
    sa = [c["speed_m_s"] for c in json.loads(a)["crossings"]]
    sb = [c["speed_m_s"] for c in json.loads(b)["crossings"]]
    assert sa == pytest.approx(sb, rel=1e-10)


def test_analyze_writes_figure(capsys, tmp_path):
    fig = tmp_path / "a.png"
    code, out, err = cli(capsys, "analyze", "--plot", str(fig))
    assert code == 0, err
    assert "critical shimmy speed: 151.6072 m/s at 12.8182 Hz" in out
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("suffix,magic", [(".pdf", b"%PDF"), (".svg", b"<?xml")])
def test_figures_in_the_format_their_extension_names(capsys, tmp_path, suffix, magic):
    fig = tmp_path / f"a{suffix}"
    code, _, err = cli(capsys, "analyze", "--plot", str(fig))
    assert code == 0, err
    assert fig.read_bytes().startswith(magic)


def test_eig_params_formula(capsys):
    code, out, _ = cli(capsys, "eig", "xiao2025-table1", "--speed", "60", "--json")
    data = json.loads(out)
    assert code == 0 and data["stable"] and len(data["modes"]) == 3
    code, out, _ = cli(capsys, "params", "show", "xiao2025-table2")
    assert code == 0
    assert "assumed: no shimmy damper" in out and "Ks1" in out
    code, out, _ = cli(capsys, "params", "show", "--json")
    data = json.loads(out)
    assert data["derived"]["Ks1"]["value"] == pytest.approx(166240.0)
    assert any(r["name"] == "Cs" for r in data["consistency"])
    code, out, _ = cli(capsys, "params", "show", "--set", "E=2.1e11", "--set", "G=8.1e10")
    assert "computed from eqs. (7)-(10)" in out
    code, out, _ = cli(capsys, "formula")
    assert code == 0 and "H_4" in out and "hopf crossing at V = 151.607189" in out
    code, out, _ = cli(capsys, "formula", "--latex")
    assert code == 0 and out.startswith("% shimmylab formula")


def test_sweep_cli(capsys, tmp_path):
    path = tmp_path / "s.csv"
    code, out, err = cli(capsys, "sweep", "--grid", "Csh=50:150:3", "--out", str(path))
    assert code == 0, err
    rows = list(csv.DictReader(path.open()))
    assert list(rows[0]) == ["Csh [N m s/rad]", "critical_speed [m/s]", "critical_frequency [Hz]",
                             "stable_at_vmin [-]", "n_crossings [-]", "unresolved [-]"]
    assert [float(r["Csh [N m s/rad]"]) for r in rows] == [50.0, 100.0, 150.0]
    expected = critical_speeds(load_source(sets=["Csh=100"]))
    assert float(rows[1]["critical_speed [m/s]"]) == pytest.approx(expected.critical_speed_m_s)


BAD = [
    (["critical", "--set", "Kss=1"], "Kss"),
    (["critical", "--set", "m=abc"], "--set m"),
    (["critical", "--set", "m=nan"], "--set m"),
    (["critical", "--set", "m=inf"], "--set m"),
    (["critical", "--set", "m=0"], "'m'"),
    (["critical", "--set", "I=-1"], "'I'"),
    (["critical", "--set", "sigma=0"], "'sigma'"),
    (["critical", "--set", "KDelta=0"], "'KDelta'"),
    (["critical", "--vmin", "50", "--vmax", "50"], "vmin"),
    (["critical", "--vmin", "-1"], "--vmin"),
    (["critical", "--vmax", "abc"], "vmax"),
    (["eig", "--speed", "-3"], "--speed"),
    (["critical", "nosuchpreset"], "nosuchpreset"),
    (["critical", "missing.toml"], "missing.toml"),
    (["critical", "--tire", "square"], "tire"),
    (["critical", "--method", "guess"], "--method"),
    (["sweep", "--grid", "Cshh=1:2:3", "--out", "OUT.csv"], "Cshh"),
    (["sweep", "--grid", "Csh=1:2:0", "--out", "OUT.csv"], "COUNT"),
    (["sweep", "--grid", "m=-1:2:3", "--out", "OUT.csv"], "'m'"),
    (["sweep", "--grid", "Csh=1:2:3", "--out", "OUT.txt"], "--out"),
    (["sweep", "--grid", "Csh=1:2:3", "--vmin", "9", "--vmax", "1", "--out", "OUT.csv"], "vmin"),
    (["analyze", "--set", "m=-1", "--plot", "OUT.png"], "'m'"),
    (["analyze", "--plot", "OUT.docx"], "--plot"),
    (["critical", "--nonsense"], "nonsense"),
]


@pytest.mark.parametrize("args, fragment", BAD)
def test_bad_input_in_process(capsys, tmp_path, args, fragment):
    args = [a.replace("OUT", str(tmp_path / "out")) for a in args]
    code, out, err = cli(capsys, *args)
    assert code == 2
    assert out == ""
    assert err.startswith("error: ") and err.count("\n") == 1
    assert fragment in err
    assert list(tmp_path.iterdir()) == []


def test_bad_files_in_process(capsys, tmp_path):
    cases = {"bad.toml": "model = [", "unknown.toml": 'model = "nope"\n[parameters]\n',
             "missing.toml": 'model = "xiao2025"\n[parameters]\nm = 1.0\n'}
    for name, text in cases.items():
        (tmp_path / name).write_text(text)
        code, out, err = cli(capsys, "critical", str(tmp_path / name))
        assert code == 2 and out == "" and err.count("\n") == 1 and name in err
    unreadable = tmp_path / "dir.toml"
    unreadable.mkdir()
    code, out, err = cli(capsys, "critical", str(unreadable))
    assert code == 2 and "dir.toml" in err and err.count("\n") == 1


def test_bad_input_real_process(tmp_path):
    """The installed console script: exit status 2, one line, no traceback."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    out = tmp_path / "x.csv"
    proc = subprocess.run([sys.executable, "-m", "shimmylab", "sweep", "--grid", "Q=1:2:3",
                           "--out", str(out)], capture_output=True, text=True, env=env,
                          cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert proc.stderr.startswith("error: ") and proc.stderr.count("\n") == 1
    assert "Traceback" not in proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("preset, vmin, vmax", [
    ("xiao2025-table1", 0, 200), ("xiao2025-table2", 0, 50), ("somieski1997", 0.5, 80),
    ("thota-5dof", 0.5, 100), ("thota-7dof", 0.5, 100)])
def test_critical_json_every_model(capsys, preset, vmin, vmax):
    code, out, err = cli(capsys, "critical", preset, "--vmin", str(vmin), "--vmax", str(vmax),
                         "--json")
    assert code == 0, err
    data = json.loads(out)
    gear = load_source(preset)
    assert data["model"] == gear.model.name
    assert data["speed_range_m_s"] == [vmin, vmax]
    expected = critical_speeds(gear, vmin=vmin, vmax=vmax)
    assert data["stable_at_vmin"] == expected.stable_at_vmin
    assert [c["speed_m_s"] for c in data["crossings"]] == pytest.approx(
        [c.speed_m_s for c in expected.crossings])
    for c in data["crossings"]:
        assert set(c) >= {"speed_m_s", "frequency_hz", "direction"}
    assert data["critical_speed_m_s"] == expected.critical_speed_m_s


def test_model_default_speed_range(capsys):
    _, out, _ = cli(capsys, "critical", "thota-7dof", "--json")
    data = json.loads(out)
    assert data["speed_range_m_s"] == [0.5, 100.0]
    assert data["equilibrium"]["beta"] > 0


@pytest.mark.parametrize("args, fragment", [
    (["critical", "thota-5dof", "--option", "force=cubic"], "force"),
    (["critical", "thota-5dof", "--option", "tire=point"], "unknown option 'tire'"),
    (["critical", "thota-5dof", "--option", "force"], "NAME=VALUE"),
    (["critical", "somieski1997", "--set", "kappa=1"], "Somieski's convention"),
    (["critical", "thota-7dof", "--set", "kbeta=0"], "'kbeta'"),
])
def test_bad_model_options(capsys, args, fragment):
    code, out, err = cli(capsys, *args)
    assert code == 2 and out == "" and err.count("\n") == 1 and fragment in err


def test_map_cli(capsys, tmp_path):
    out, bnd, fig = tmp_path / "m.nc", tmp_path / "b.csv", tmp_path / "m.png"
    code, text, err = cli(capsys, "map", "--grid", "V=0:200:41", "--grid", "Csh=20:200:19",
                          "--out", str(out), "--boundary", str(bnd), "--plot", str(fig),
                          "--quiet")
    assert code == 0, err
    assert "boundary curve" in text
    import xarray as xr
    ds = xr.load_dataset(out, engine="h5netcdf")
    assert ds.growth_rate.dims == ("V", "Csh") and ds.growth_rate.attrs["units"] == "1/s"
    rows = list(csv.DictReader(bnd.open()))
    assert rows and list(rows[0]) == ["curve [-]", "kind [-]", "mode [-]", "closed [-]",
                                      "V [m/s]", "Csh [N m s/rad]", "frequency [Hz]",
                                      "l1 [state-scaled]", "criticality [-]",
                                      "inside_unstable [-]"]
    assert fig.read_bytes()[:4] == b"\x89PNG"


def test_study_cli(capsys, tmp_path):
    code, text, err = cli(capsys, "study", "--out", str(tmp_path / "s"), "--points", "13",
                          "--map-speeds", "21", "--quiet")
    assert code == 0, err
    files = {p.name for p in (tmp_path / "s").iterdir()}
    for name in ("Lg", "slenderness", "Ks", "Ktheta", "Cs", "Ctheta", "zeta", "H1", "Csh"):
        assert f"study-{name}.png" in files and f"study-{name}.nc" in files
    assert {"summary.csv", "summary.md", "map-V-Lg.png", "map-V-Csh.png"} <= files
    rows = list(csv.DictReader((tmp_path / "s" / "summary.csv").open()))
    csh = next(r for r in rows if r["parameter [-]"] == "Csh")
    assert csh["direction [-]"] == "raises the critical speed"
    assert float(csh["critical_speed [m/s]"]) == pytest.approx(151.6072, rel=1e-6)
    assert csh["unit [-]"] == "N m s/rad" and float(csh["nominal [axis unit]"]) == 100.0
    assert "strut height Lg" in text


def test_design_cli(capsys):
    code, out, _ = cli(capsys, "design", "margin", "--speed", "100", "--margin", "1.2",
                       "--json")
    data = json.loads(out)
    assert code == 0 and data["passes"] and data["margin"] == pytest.approx(1.516072, rel=1e-5)
    assert data["required"] == 1.2
    # the old name of --margin still works (hidden from --help)
    code, old, _ = cli(capsys, "design", "margin", "--speed", "100", "--required", "1.2",
                       "--json")
    assert code == 0 and json.loads(old) == data
    code, out, _ = cli(capsys, "design", "damper", "--speed", "100", "--margin", "1.2",
                       "--json")
    data = json.loads(out)
    assert data["kind"] == "minimum" and data["critical_speed_at_value_m_s"] == pytest.approx(
        120.0, rel=1e-6)
    code, out, _ = cli(capsys, "design", "strut", "--speed", "100", "--margin", "1.2")
    assert code == 0 and "maximum Lg" in out


@pytest.mark.parametrize("args, fragment", [
    (["map", "--grid", "V=0:200:5", "--out", "OUT.nc"], "exactly two"),
    (["map", "--grid", "Csh=0:200:5", "--grid", "Ks=1e5:2e5:3", "--out", "OUT.nc"], "--speed"),
    (["map", "--grid", "V=-5:200:5", "--grid", "Csh=0:200:5", "--out", "OUT.nc"], "negative"),
    (["map", "--grid", "V=0:200:5", "--grid", "Cs=0:2:5", "--out", "OUT.txt"], "--out"),
    (["map", "--grid", "V=0:200:5", "--grid", "Cs=0:2:5", "--out", "OUT.nc",
      "--plot", "OUT.txt"], "--plot"),
    (["study"], "--out"),
    (["design", "margin", "--speed", "-4"], "--speed"),
    (["design", "damper", "--speed", "100", "--margin", "0.5"], "--margin"),
    (["design", "damper", "--speed", "100", "--param", "Cshh"], "Cshh"),
    (["design", "damper", "--speed", "100", "--range", "5:1"], "--range"),
    (["design", "strut", "thota-5dof", "--speed", "10"], "strut height"),
    (["sweep", "--grid", "Csh=1:2:3", "--out", "OUT.nc", "--workers", "0"], "--workers"),
])
def test_bad_input_new_commands(capsys, tmp_path, args, fragment):
    args = [a.replace("OUT", str(tmp_path / "out")) for a in args]
    code, out, err = cli(capsys, *args)
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert fragment in err
    assert list(tmp_path.iterdir()) == []


def test_simulate_cli(capsys, tmp_path):
    out, fig = tmp_path / "run.csv", tmp_path / "run.png"
    code, text, err = cli(capsys, "simulate", "--speed", "160", "--t-end", "2", "--out",
                          str(out), "--plot", str(fig), "--json")
    assert code == 0, err
    data = json.loads(text)
    assert data["status"] == "growing" and data["growth_rate_1_s"] > 0
    assert set(data["amplitude"]) == {"y", "theta", "Delta", "y_dot", "theta_dot"}
    rows = list(csv.reader(out.open()))
    assert rows[0] == ["t [s]", "y [m]", "theta [rad]", "Delta [m]", "y_dot [m/s]",
                       "theta_dot [rad/s]"]
    assert float(rows[1][2]) == 0.01  # default disturbance: 0.01 rad of torsion
    assert fig.read_bytes()[:4] == b"\x89PNG"
    code, text, _ = cli(capsys, "simulate", "--speed", "200", "--t-end", "100",
                        "--option", "geometry=small-angle", "--json")
    data = json.loads(text)
    assert data["status"] == "diverged" and data["diverged_at_s"] < 100


def test_bifurcation_cli(capsys, tmp_path):
    out, fig = tmp_path / "b.csv", tmp_path / "b.png"
    code, text, err = cli(capsys, "bifurcation", "thota-5dof", "--range", "5:14", "--out",
                          str(out), "--plot", str(fig), "--steps", "25",
                          "--amplitude-max", "0.1")
    assert code == 0, err
    rows = list(csv.DictReader(out.open()))
    assert list(rows[0]) == ["orbit [-]", "branch [-]", "speed [m/s]", "amplitude [rad]",
                             "frequency [Hz]", "stable [-]", "max_multiplier [-]"]
    assert all(r["stable [-]"] == "true" for r in rows)
    assert min(float(r["speed [m/s]"]) for r in rows) == pytest.approx(9.7083, abs=1e-3)
    assert fig.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args, fragment", [
    (["simulate"], "--speed"),
    (["simulate", "--speed", "50", "--t-end", "0"], "--t-end"),
    (["simulate", "--speed", "50", "--x0", "thetaa=1"], "thetaa"),
    (["simulate", "--speed", "50", "--runway", "saw:1:2"], "--runway"),
    (["simulate", "--speed", "50", "--dt", "1e-9", "--t-end", "100"], "rows"),
    (["simulate", "--speed", "50", "--out", "OUT.txt"], "--out"),
    (["simulate", "--speed", "50", "--option", "damper=quadratic"], "needs parameter 'Cq'"),
    (["bifurcation", "--param", "Cshh", "--out", "OUT.nc"], "Cshh"),
    (["bifurcation", "--param", "Csh", "--out", "OUT.nc"], "--speed"),
    (["bifurcation", "--param", "Csh", "--speed", "100", "--out", "OUT.nc"], "--range"),
    (["bifurcation", "--range", "9:1", "--out", "OUT.nc"], "--range"),
])
def test_bad_input_simulation_commands(capsys, tmp_path, args, fragment):
    args = [a.replace("OUT", str(tmp_path / "out")) for a in args]
    code, out, err = cli(capsys, *args)
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert fragment in err
    assert list(tmp_path.iterdir()) == []


def test_version_and_units_in_help(capsys):
    import importlib.metadata

    code, out, _ = cli(capsys, "--version")
    assert code == 0 and out.strip() == f"shimmylab {importlib.metadata.version('shimmylab')}"
    code, out, _ = cli(capsys, "simulate", "--help")
    assert "Forward speed [m/s]" in out and "Duration [s]" in out


@pytest.mark.parametrize("argv, message, shown", [
    (["simulate"], "t_end: must be positive", "--t-end: must be positive"),
    (["simulate"], "t_end/dt: 3e+09 output rows", "--t-end/--dt: 3e+09 output rows"),
    (["simulate"], "runway LENGTH: must be positive", "--runway LENGTH: must be positive"),
    (["design", "margin"], "margin_: must be at least 1", "--margin: must be at least 1"),
    (["critical"], "vmin, vmax: x", "--vmin, --vmax: x"),
    # not the command's parameters: a model parameter, a gear source, another command's option
    (["design", "margin"], "Csh: must be >= 0", "Csh: must be >= 0"),
    (["critical"], "xiao2025-table1: Ks = 1: x", "xiao2025-table1: Ks = 1: x"),
    (["critical"], "t_end: must be positive", "t_end: must be positive"),
])
def test_library_argument_names_become_the_commands_options(argv, message, shown):
    """The library names Python arguments; the command line shows the options typed."""
    from shimmylab.cli.app import as_flags

    assert as_flags(argv, message) == shown


def test_a_library_message_reaches_the_user_with_the_option(capsys, tmp_path, monkeypatch):
    """simulate's t_end check (library wording ``t_end:``) is shown as ``--t-end``."""
    monkeypatch.chdir(tmp_path)
    assert run(["simulate", "--speed", "50", "--t-end", "-1", "--out", "x.csv"]) == 2
    assert capsys.readouterr().err.startswith("error: --t-end")


def test_design_margin_without_a_crossing_is_a_lower_bound(capsys):
    """No crossing up to margin x speed: the margin is at least search/speed, not inf
    (Table 1 first crosses at 151.6 m/s, past the 150 m/s searched for speed 50)."""
    assert critical_speeds(load_source()).critical_speed_m_s > 150.0
    code, out, _ = cli(capsys, "design", "margin", "--speed", "50")
    assert code == 0
    assert "margin > 3.000 (critical speed / 50 m/s; no crossing up to 150 m/s" in out
    assert "inf" not in out


def test_the_headline_says_when_the_gear_is_unstable_at_vmin(capsys):
    """The critical speed is the first onset after vmin (conventions.md); where the gear is
    already unstable at vmin the summary says so before it, so it cannot read as "stable up
    to the critical speed" (160-300 m/s: the eigenvalues at 165 m/s have Re > 0)."""
    from shimmylab import critical_speeds, eigenvalues, load_source

    gear = load_source("xiao2025-table1")
    assert eigenvalues(gear, 165.0).verdict == "unstable"
    lib = critical_speeds(gear, vmin=160.0, vmax=300.0)
    assert not lib.stable_at_vmin
    assert run(["critical", "--vmin", "160", "--vmax", "300"]) == 0
    out = capsys.readouterr().out
    assert "UNSTABLE already just above vmin = 160 m/s\n" in out
    assert (f"critical shimmy speed: {lib.critical_speed_m_s:.4f} m/s at "
            f"{lib.critical_frequency_hz:.4f} Hz (the first onset after vmin)") in out
    assert run(["critical", "--set", "L=-0.07"]) == 0
    out = capsys.readouterr().out
    assert "UNSTABLE already just above vmin = 0 m/s, and at every speed up to 200 m/s" in out
    assert run(["critical"]) == 0
    assert "UNSTABLE" not in capsys.readouterr().out


def test_a_grid_axis_the_equations_do_not_use_is_noted(capsys, tmp_path):
    """Csh under damper = quadratic: a flat sweep, said on stderr (the CSV is the proof)."""
    out = tmp_path / "s.csv"
    base = ["--option", "damper=quadratic", "--set", "Cq=50", "--quiet"]
    code, _, err = cli(capsys, "sweep", *base, "--grid", "Csh=0:100:3", "--out", str(out))
    assert code == 0
    assert "note: --grid Csh: not used by the equations of model xiao2025 with options " \
           "damper quadratic; nothing changes along this axis" in err
    with open(out, newline="") as f:
        speeds = {row["critical_speed [m/s]"] for row in csv.DictReader(f)}
    assert len(speeds) == 1
    code, _, err = cli(capsys, "sweep", "--quiet", "--grid", "Csh=0:100:3", "--out", str(out))
    assert code == 0 and "nothing changes along" not in err
    # a gear file with damper = quadratic: the axis is noted once, not also as the file's value
    # (the grid replaces it)
    assert cli(capsys, "params", "template", "xiao2025", "--out", str(tmp_path / "g.toml"))[0] == 0
    text = (tmp_path / "g.toml").read_text().replace('damper = "linear"', 'damper = "quadratic"')
    (tmp_path / "g.toml").write_text(text.replace("# Cq = ", "Cq = "))
    code, _, err = cli(capsys, "critical", str(tmp_path / "g.toml"))
    assert code == 0 and err.count("note:") == 1 and "these values: Csh;" in err
    code, _, err = cli(capsys, "sweep", str(tmp_path / "g.toml"), "--quiet", "--grid",
                       "Csh=0:100:3", "--out", str(out))
    assert code == 0 and err.count("note:") == 1 and "note: --grid Csh:" in err


def test_a_library_warning_is_one_warning_line(capsys, monkeypatch):
    """A Python warning raised inside a command (BoundaryWarning from a study map, say) is
    one line ``warning: ...`` on stderr, not a file:line dump with a source line."""
    import warnings

    import shimmylab.linear.stability as stability

    original = stability.critical_speeds

    def warns(*args, **kwargs):
        warnings.warn("a curve may be missing:\n  between two cells", UserWarning,
                      stacklevel=2)
        return original(*args, **kwargs)

    monkeypatch.setattr(stability, "critical_speeds", warns)
    before = warnings.showwarning, list(warnings.filters)
    code, out, err = cli(capsys, "critical")
    assert code == 0 and "critical shimmy speed" in out
    assert err == "warning: a curve may be missing: between two cells\n"
    assert (warnings.showwarning, list(warnings.filters)) == before  # the caller's again
