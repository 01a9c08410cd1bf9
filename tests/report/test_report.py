"""The design-review report: its numbers are the command line's, its commands reproduce them."""

from __future__ import annotations

import json
import re
import shlex
import tomllib
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from clirun import run_captured as cli

import shimmylab as sl
from shimmylab.models import load_source, preset_names
from shimmylab.report import command, describe_gear, gear_toml, source_arguments

SPEC = Path(__file__).resolve().parents[2] / "docs" / "uncertainty-table1.toml"


def cli_json(*args: str) -> dict:
    code, out, err = cli(*args, "--json")
    assert code == 0, err
    return json.loads(out)


class Numbers(HTMLParser):
    """Every element with data-q: name -> (data-value, text); and every src/href."""

    def __init__(self) -> None:
        super().__init__()
        self.values: dict[str, tuple[str | None, str]] = {}
        self.links: list[str] = []
        self._open: list[tuple[str, str | None, list[str]]] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for key in ("src", "href"):
            if a.get(key):
                self.links.append(a[key])
        if "data-q" in a:
            self._open.append((a["data-q"], a.get("data-value"), []))
        elif self._open:
            self._open.append(("", None, []))

    def handle_endtag(self, tag):
        if self._open:
            name, value, text = self._open.pop()
            if name:
                self.values[name] = (value, "".join(text).strip())
            elif self._open:
                self._open[-1][2].extend(text)

    def handle_data(self, data):
        if self._open:
            self._open[-1][2].append(data)


@pytest.fixture(scope="module")
def page(report_file):
    path, _out = report_file
    parser = Numbers()
    parser.feed(path.read_text("utf-8"))
    return parser


def value(page, name: str) -> float:
    return float(page.values[name][0])


def text(page, name: str) -> str:
    return page.values[name][1]


# ------------------------------------------------------------------ the numbers = the CLI's
SRC = ["xiao2025-table1", "--set", "Csh=90"]


def test_critical_speeds_equal_the_cli(page):
    crit = cli_json("critical", *SRC)
    assert len(crit["crossings"]) >= 2
    for i, c in enumerate(crit["crossings"]):
        assert value(page, f"crossing:{i}:speed") == c["speed_m_s"]
        assert value(page, f"crossing:{i}:frequency") == c["frequency_hz"]
        assert text(page, f"crossing:{i}:speed") == f"{c['speed_m_s']:.4f}"
    assert value(page, "critical_speed_m_s") == crit["critical_speed_m_s"]
    # the words are those of the text output of the command the report names
    code, out, _ = cli("critical", *SRC)
    assert f"critical shimmy speed: {text(page, 'critical_speed_m_s')} m/s at " \
           f"{text(page, 'critical_frequency_hz')} Hz" in out


def test_margin_and_design_answers_equal_the_cli(page):
    m = cli_json("design", "margin", *SRC, "--speed", "100.0")
    assert value(page, "margin_value") == m["margin"]
    assert text(page, "verdict") == ("PASS" if m["passes"] else "FAIL")
    d = cli_json("design", "damper", *SRC, "--speed", "100.0")
    s = cli_json("design", "strut", *SRC, "--speed", "100.0")
    assert value(page, "damper_value") == d["value"]
    assert value(page, "strut_value") == s["value"]
    # an independent check of the damper answer: stable up to 100 m/s just above it, not below
    g = sl.load(Csh=90.0)
    above = g.critical(Csh=d["value"] * (1 + 1e-6), vmax=100.0)
    below = g.critical(Csh=d["value"] * (1 - 1e-6), vmax=100.0)
    assert above.critical_speed_m_s is None and below.critical_speed_m_s is not None


def test_parameters_equal_params_show(page):
    shown = cli_json("params", "show", *SRC)
    for name, entry in shown["given"].items():
        assert value(page, f"param:{name}") == entry["value"], name
    for name, entry in shown["derived"].items():
        assert value(page, f"derived:{name}") == entry["value"], name
    for i, entry in enumerate(shown["consistency"]):
        assert value(page, f"consistency:{i}:given") == entry["given"]
        assert value(page, f"consistency:{i}:formula") == entry["formula_value"]


def test_study_rows_equal_the_study_command(page, tmp_path):
    code, out, err = cli("study", *SRC, "--points", "21", "--map-speeds", "41", "--no-maps",
                         "--quiet", "--out", str(tmp_path / "study"))
    assert code == 0, err
    import pandas as pd

    table = pd.read_csv(tmp_path / "study" / "summary.csv")
    col = next(c for c in table.columns if c.startswith("critical_speed ["))
    ela = next(c for c in table.columns if c.startswith("elasticity"))
    par = next(c for c in table.columns if c.startswith("parameter"))
    assert len(table) >= 5
    for _, row in table.iterrows():
        for key, column in (("vcr", col), ("elasticity", ela)):
            assert value(page, f"study:{row[par]}:{key}") == \
                pytest.approx(row[column], rel=1e-12, nan_ok=True)


def test_uncertainty_summary_equals_the_uncertainty_command(page, report_file, tmp_path):
    code, out, err = cli("uncertainty", *SRC, "--spec", str(SPEC), "--speed", "100.0",
                         "--quiet", "--out", str(tmp_path / "unc"))
    assert code == 0, err
    md = (tmp_path / "unc" / "summary.md").read_text()
    # the quantiles without a number say why, as the command does (censored or too few)
    html = report_file[0].read_text()
    for word, escaped in (("> vmax", "&gt; vmax"), ("n/a (too few samples)",) * 2):
        assert html.count(f">{escaped}</td>") == md.count(f" {word} |")
    for case in ("tolerances", "leaky-damper", "worn-tire"):
        row = next(line for line in md.splitlines() if line.startswith(f"| {case} |"))
        p = float(row.split("|")[4])
        assert float(text(page, f"uncertainty:{case}:probability")) == pytest.approx(p, rel=1e-3)
    # the probability itself, by an independent count over the samples the command wrote
    import xarray as xr

    ds = xr.open_dataset(tmp_path / "unc" / "samples.nc")
    vcr = ds.critical_speed.sel(case="leaky-damper").values
    assert value(page, "uncertainty:leaky-damper:probability") == np.mean(vcr < 100.0)
    # the failures each probability rests on, counted over those samples; fewer than
    # ROUGH_FAILURES: the page says it is rough in the words of the command's summary.md
    import html as html_lib

    from shimmylab.studies.uncertainty import ROUGH_FAILURES

    for case in ("tolerances", "leaky-damper", "worn-tire"):
        k = int(np.sum(ds.critical_speed.sel(case=case).values < 100.0))
        assert value(page, f"uncertainty:{case}:failures") == k
        assert text(page, f"uncertainty:{case}:failures") == str(k)
        note = next((line[2:] for line in md.splitlines() if line.startswith(f"* {case}:")),
                    None)
        assert (note is not None) == (k < ROUGH_FAILURES), case
        if note is not None:
            assert f"<li>{html_lib.escape(note, quote=False)}</li>" in html, case


def test_time_histories_are_below_and_above_the_critical_speed(page, report_file):
    vcr = value(page, "critical_speed_m_s")
    html = report_file[0].read_text()
    speeds = [float(s) for s in re.findall(r"shimmylab simulate \S+ --set Csh=90.0 --speed "
                                           r"([0-9.]+)", html)]
    assert sorted(set(speeds))[0] < vcr < sorted(set(speeds))[-1]
    assert text(page, "sim:0:status") == "decaying"
    assert text(page, "sim:1:status") in ("growing", "limit cycle", "diverged")
    assert page.values["sim:1:status"][0] in ("growing", "limit_cycle", "diverged")


def test_every_command_in_the_report_runs_and_agrees(report_file, tmp_path, monkeypatch):
    """The commands the report names reproduce its numbers: run the fast ones."""
    monkeypatch.chdir(tmp_path)
    html = report_file[0].read_text()
    commands = sorted(set(re.findall(r'<code class="cmd">(shimmylab [^<#]*?)\s*(?:#|</code>)',
                                     html)))
    import html as htmllib

    commands = [htmllib.unescape(c) for c in commands]
    names = {shlex.split(c)[1] for c in commands}
    assert {"params", "critical", "design", "study", "simulate", "analyze",
            "uncertainty"} <= names
    for c in commands:
        args = shlex.split(c)[1:]
        if args[0] in ("critical", "params", "design"):
            code, out, err = cli(*args)
            assert code == 0, (c, err)
        if args[0] == "critical":
            crit = re.search(r"critical shimmy speed: ([0-9.]+) m/s", out).group(1)
            assert crit in html


def test_report_is_self_contained(page, report_file):
    html = report_file[0].read_text()
    assert all(link.startswith(("data:image/png;base64,", "#")) for link in page.links), \
        [x[:40] for x in page.links if not x.startswith(("data:", "#"))]
    assert not re.search(r"(src|href)\s*=\s*[\"']?\s*(https?:|//)", html, re.I)
    assert "@import" not in html and "url(" not in html
    assert html.count("<img ") >= 17
    assert "@media print" in html and "@page" in html


def test_report_says_what_each_value_is(report_file):
    html = report_file[0].read_text()
    assert "<td>set</td>" in html  # Csh=90 set for the report
    table2 = describe_gear(load_source("xiao2025-table2"))
    assumed = [p for p in table2.parameters if p.provenance == "assumed"]
    assert assumed and all(p.note for p in assumed)


def test_cli_stdout_names_the_numbers(report_file, page):
    _path, out = report_file
    assert f"critical shimmy speed {text(page, 'critical_speed_m_s')} m/s" in out
    assert "PASS" in out or "FAIL" in out


# ------------------------------------------------------------------ the header's command
def _report_parser_params(args: list[str]) -> dict:
    """``shimmylab report ARGS`` as the command line parses it: option name -> value."""
    import typer

    import shimmylab.cli  # noqa: F401  (registers the commands on the app)
    from shimmylab.cli.common import app

    command_ = typer.main.get_command(app).commands["report"]  # type: ignore[attr-defined]
    return command_.make_context("report", list(args)).params


def test_header_command_carries_every_setting(report_file):
    """The "made by" line is the command that makes the same report: every option that
    changed the content, here the study grids too (were left out)."""
    from conftest import ARGS

    html = report_file[0].read_text()
    made = re.search(r'<dt>made by</dt><dd><code class="cmd">([^<]*)</code>', html)
    import html as htmllib

    line = htmllib.unescape(made.group(1))
    assert line == ("shimmylab report xiao2025-table1 --set Csh=90.0 --out report.html "
                    "--required 100.0 --uncertainty uncertainty-table1.toml --points 21 "
                    "--map-speeds 41")
    # parsed by the command line, it gives the options the report was made with
    made_with = _report_parser_params([a for a in ARGS if a != "--quiet"] + ["--out", "x.html"])
    again = _report_parser_params(shlex.split(line)[2:])
    for name in ("source", "required", "uncertainty", "points", "map_speeds", "t_end"):
        assert again[name] == made_with[name], name
    assert load_source(again["source"], sets=again["set_"]).values() == \
        load_source(made_with["source"], sets=made_with["set_"]).values()


def test_every_report_setting_is_an_option_of_the_command():
    """A setting of the report (an argument of build_report) is a field of ReportSettings with
    a flag of shimmylab report, and a non-default value comes back through that flag."""
    import dataclasses
    import inspect

    from shimmylab.report import ReportSettings, build_report

    content = set(inspect.signature(build_report).parameters) - {"gear", "source_args",
                                                                  "progress"}
    names = [f.name for f in dataclasses.fields(ReportSettings)]
    assert set(names) == content
    other = {"required": 123.5, "uncertainty": "spec.toml", "points": 7, "map_speeds": 9,
             "t_end": 2.5}
    assert set(other) == set(names)
    for name, value in other.items():
        settings = ReportSettings(**{name: value})
        args = settings.arguments()
        assert args[0] == dataclasses.fields(ReportSettings)[names.index(name)].metadata["flag"]
        parsed = _report_parser_params(["--out", "x.html", *args])
        assert parsed[name] == value, name
    assert ReportSettings().arguments() == []


# ------------------------------------------------------------------ refusals
@pytest.mark.parametrize("args, message", [
    (["--out", "r.txt"], "error: --out r.txt: unsupported file type (use .html or .htm)"),
    (["--out", "r.html", "--required", "-1"], "error: --required: must be greater than 0"),
    (["--out", "r.html", "--required", "300", "--uncertainty", str(SPEC)],
     "error: --required: 300 m/s must lie in (0, 200] m/s"),
    (["--out", "r.html", "--uncertainty", "missing.toml"], "error: missing.toml: no such spec"),
    (["--out", "r.html", "--set", "Csh=-1"], "error: xiao2025-table1 (with --set): parameter "
                                             "'Csh' = -1.0"),
    ([], "error: --out: an output file (.html) is required"),
    (["--out", "r.html", "--t-end", "0"], "error: --t-end: must be greater than 0"),
])
def test_bad_input_refused_and_nothing_written(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = cli("report", *args)
    assert code == 2
    assert err.startswith(message), err
    assert "Traceback" not in err and out == ""
    assert list(tmp_path.iterdir()) == []


class _Reached(Exception):
    """The report got past its checks of the arguments (its first stage started)."""


def _no_work(*_args, **_kwargs):
    raise AssertionError("work done before the arguments were checked")


@pytest.mark.parametrize("args, message", [
    (["--points", "1"], "error: --points: at least 3 (got 1)\n"),
    (["--points", "2"], "error: --points: at least 3 (got 2)\n"),
    (["--map-speeds", "0"], "error: --map-speeds: at least 3 (got 0)\n"),
    (["--points", "100000", "--map-speeds", "100000"],
     "error: --points/--map-speeds: 10,000,000,000 points (about 960 GB of results) exceed the "
     "limit of 10,000,000 points (MAX_POINTS); use fewer points\n"),
])
def test_grid_sizes_refused_before_any_work(args, message, tmp_path, monkeypatch):
    """--points and --map-speeds are checked first: no stage line, one error line, nothing
    computed (not even the critical speed) and nothing written."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sl.api.Gear, "critical", _no_work)
    code, out, err = cli("report", "--out", "r.html", *args)
    assert (code, out, err) == (2, "", message)
    assert list(tmp_path.iterdir()) == []


def _history_intervals() -> list[tuple[float, float]]:
    """(speed, default output interval) of the report's time histories, worked out here:
    0.9 and 1.1 times the critical speed (four digits), and 1/40 of the period of the
    oscillatory eigenvalue with the largest real part at each speed."""
    vcr = sl.critical_speeds(load_source("xiao2025-table1")).critical_speed_m_s
    out = []
    for factor in (0.9, 1.1):
        speed = float(f"{factor * vcr:.4g}")
        lam = sl.eigenvalues(load_source("xiao2025-table1"), speed).eigenvalues
        osc = lam[lam.imag > 0]
        f = osc[np.argmax(osc.real)].imag / (2 * np.pi)
        out.append((speed, float(1.0 / (40 * f))))
    return out


@pytest.mark.parametrize("side", ["short", "long"])
def test_t_end_the_histories_cannot_use_refused_before_any_stage(side, tmp_path, monkeypatch):
    """A --t-end shorter than a time history's output interval, or a million intervals and
    more, was refused only after the studies: now before the first stage (the critical
    speed, which sets the histories' speeds, is the only work done)."""
    import shimmylab.report.build as build

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(build, "describe_gear", _no_work)
    monkeypatch.setattr(build, "run_study", _no_work)
    runs = _history_intervals()
    shortest = min(step for _, step in runs)
    t_end = float(0.999 * shortest if side == "short" else 1.001 * 1_000_000 * shortest)
    code, out, err = cli("report", "--out", "r.html", "--t-end", repr(t_end))
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert err.startswith(f"error: --t-end: {t_end:g} s does not suit the time history at ")
    speed, step = next((v, dt) for v, dt in runs if f" at {v:g} m/s " in err)
    assert f"its output interval is {step:.4g} s" in err, (speed, err)
    assert list(tmp_path.iterdir()) == []


def test_t_end_the_histories_can_use_passes_the_checks(tmp_path, monkeypatch):
    """Just inside both bounds the checks pass: the first stage starts."""
    import shimmylab.report.build as build

    def reached(*_args, **_kwargs):
        raise _Reached

    monkeypatch.setattr(build, "describe_gear", reached)
    runs = _history_intervals()
    for t_end in (1.001 * max(step for _, step in runs),
                  0.999 * 1_000_000 * min(step for _, step in runs)):
        with pytest.raises(_Reached):
            build.build_report(load_source("xiao2025-table1"), t_end=t_end)


def test_library_grid_sizes_name_the_parameters():
    """build_report names its parameters; a float or a boolean is not a count."""
    from shimmylab.report import build_report

    gear = load_source("xiao2025-table1")
    for kwargs, message in [({"points": 2}, "^points: at least 3 \\(got 2\\)$"),
                            ({"map_speeds": 5.5},
                             "^map_speeds: must be an integer of at least 3 \\(got 5.5\\)$"),
                            ({"points": True},
                             "^points: must be an integer of at least 3 \\(got True\\)$")]:
        with pytest.raises(sl.InputError, match=message):
            build_report(gear, **kwargs)


# ------------------------------------------------------------------ the gear helpers
@pytest.mark.parametrize("name", preset_names())
def test_gear_toml_loads_back_to_the_same_gear(name, tmp_path):
    gear = load_source(name)
    axis = next(n for n, v in gear.values().items() if v and v > 0)
    changed = load_source(name, sets=[f"{axis}={gear.values()[axis] * 1.37!r}"])
    path = tmp_path / "gear.toml"
    path.write_text(gear_toml(changed))
    back = load_source(str(path))
    assert back.values() == changed.values()
    assert back.options == changed.options and back.assumed == {
        k: v for k, v in changed.assumed.items() if k not in changed.overrides}
    assert back.title == changed.title and back.model is changed.model
    # and it is the same gear to the analyses
    a = sl.critical_speeds(back)
    b = sl.critical_speeds(changed)
    assert a.critical_speed_m_s == b.critical_speed_m_s


def test_gear_toml_keeps_odd_text_and_options(tmp_path):
    gear = load_source("xiao2025-table1", options={"tire": "stretched-string"})
    odd = replace(gear, title='a "quoted"\ttitle\n\u00e9', reference="back\\slash")
    path = tmp_path / "g.toml"
    path.write_text(gear_toml(odd, note="two\nlines"))
    back = load_source(str(path))
    assert back.title == odd.title and back.reference == odd.reference
    assert back.options["tire"] == "stretched-string"
    assert tomllib.loads(path.read_text())["model"] == "xiao2025"


def test_describe_gear_matches_params_show_for_every_preset():
    for name in preset_names():
        shown = cli_json("params", "show", name, "--set", _first_set(name))
        d = describe_gear(load_source(name, sets=[_first_set(name)]))
        rows = {p.name: p for p in d.parameters}
        for k, entry in shown["given"].items():
            r = rows[k]
            assert (r.value, r.unit) == (entry["value"], entry["unit"]), (name, k)
            assert (r.provenance == "set") == entry["set"]
            assert (r.provenance == "assumed") == (entry["assumed"] is not None)
            assert r.used == entry["used_by_equations"]
        assert [(x.name, x.value) for x in d.derived] == \
            [(k, v["value"]) for k, v in shown["derived"].items()]
        assert len(d.consistency) == len(shown["consistency"])


def _first_set(name: str) -> str:
    gear = load_source(name)
    k, v = next((k, v) for k, v in gear.values().items() if v)
    return f"{k}={v * 0.9!r}"


def test_command_reproduces_the_gear():
    gear = load_source("xiao2025-table1", sets=["Lg=0.6", "Csh=80"],
                       options={"tire": "stretched-string"})
    line = command("critical", gear)
    assert line == ("shimmylab critical xiao2025-table1 --set Lg=0.6 --set Csh=80.0 "
                    "--option tire=stretched-string")
    code, out, _ = cli(*shlex.split(line)[1:], "--json")
    assert json.loads(out)["critical_speed_m_s"] == \
        sl.critical_speeds(gear).critical_speed_m_s
    assert source_arguments(gear, source="my gear.toml")[0] == "my gear.toml"
    assert "'my gear.toml'" in command("critical", source_arguments(gear, source="my gear.toml"))
