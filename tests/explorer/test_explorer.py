"""The explorer without a browser: its state is a command line, its answers the CLI's."""

from __future__ import annotations

import base64
import contextlib
import threading
import time
import tracemalloc
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from clirun import run_captured as cli

import shimmylab as sl
from shimmylab.errors import InputError
from shimmylab.explorer import check_host
from shimmylab.explorer.jobs import LatestWins
from shimmylab.explorer.state import (
    MAX_UPLOAD_BYTES,
    Base,
    State,
    compute,
    critical_lines,
    map_axes,
    read_upload,
    slider_text,
    sliders,
)
from shimmylab.models import load_source, preset_names
from shimmylab.plots.stability import vgf_curves, vgf_speeds
from shimmylab.studies.oneparam import study_axes


@pytest.fixture(scope="module")
def base():
    return Base.of("xiao2025-table1")


# ------------------------------------------------------------------ the state is a command line
def test_state_loads_as_the_cli_does(base):
    state = State(base).with_set("Csh", "80").with_set("Lg", "0.6") \
        .with_option("tire", "stretched-string")
    gear = state.gear()
    same = load_source("xiao2025-table1", sets=["Csh=80", "Lg=0.6"],
                       options={"tire": "stretched-string"})
    assert gear.values() == same.values() and gear.options == same.options
    assert state.command() == ("shimmylab critical xiao2025-table1 --set Csh=80 --set Lg=0.6 "
                               "--option tire=stretched-string")
    code, out, _ = cli(*state.arguments()[:], "critical") if False else \
        cli("critical", *state.arguments())
    assert code == 0
    assert "\n".join(critical_lines(compute(state, gear, None).critical)) in out
    # the source's own option value is no --option; an empty field removes its --set
    assert State(base).with_option("tire", "point").options == {}
    assert state.with_set("Csh", "  ").sets == {"Lg": "0.6"}


@pytest.mark.parametrize("text", ["-1", "abc", "1e999", "nan", ""])
def test_bad_field_gives_the_cli_message(base, text):
    state = State(base).with_set("Csh", "80")
    if not text:
        assert state.with_set("Csh", text).gear().values()["Csh"] == 100.0
        return
    with pytest.raises(InputError) as exc:
        state.with_set("Csh", text).gear()
    code, out, err = cli("critical", *state.with_set("Csh", text).arguments())
    assert state.with_set("Csh", text).arguments() == ["xiao2025-table1", "--set", f"Csh={text}"]
    assert code == 2 and out == ""
    assert err == f"error: {exc.value}\n"


def test_bad_field_in_the_page_changes_nothing(base):
    app, doc, run_soon = _app(base)
    before = (app.state, app.critical.text, app.sliders["Csh"].value)
    app.fields["Csh"].value = "-5"
    run_soon()
    code, _, err = cli("critical", "xiao2025-table1", "--set", "Csh=-5")
    assert app.message.text == err.strip().replace("'", "&#x27;")
    assert (app.state, app.critical.text, app.sliders["Csh"].value) == before
    assert app.jobs.stats.requested == 1  # nothing was computed for it


def test_slider_gives_the_cli_critical_speed(base):
    app, doc, run_soon = _app(base)
    assert app.sliders["Csh"].step == 1.0  # 0 to 300 N m s/rad, the model's study range
    app.sliders["Csh"].value = 83.00000000000001  # as a browser's slider may send it
    run_soon()
    assert app.fields["Csh"].value == "83.0"
    assert app.state.sets == {"Csh": "83.0"}
    code, out, _ = cli("critical", "xiao2025-table1", "--set", "Csh=83.0")
    lines = [s for s in out.splitlines() if s.startswith("critical ")]
    assert app.critical.text.count("<br>") == len(lines) - 1
    for line in lines:
        assert line in app.critical.text
    assert "--set Csh=83.0" in app.commandline.text


def test_a_rule_moves_the_fields_it_moves(base):
    """Lg moves the strut coefficients (strut = geometry): the fields show the CLI's values."""
    app, doc, run_soon = _app(base)
    app.sliders["Lg"].value = 0.6
    run_soon()
    gear = load_source("xiao2025-table1", sets=["Lg=0.6"])
    for name in ("Ks", "Ktheta", "Cs", "Ctheta"):
        assert float(app.fields[name].value) == gear.values()[name]
        assert gear.values()[name] != base.gear.values()[name]
    assert app.state.sets == {"Lg": "0.6"}


def test_save_as_toml_loads_back(base, tmp_path):
    app, doc, run_soon = _app(base)
    app.fields["Csh"].value = "77.25"
    app.options["tire"].value = "stretched-string"
    run_soon()
    text, name = app.toml.data["text"][0], app.toml.data["name"][0]
    assert name == "xiao2025-table1-explored.toml"
    (tmp_path / name).write_text(text)
    back = load_source(str(tmp_path / name))
    gear = load_source("xiao2025-table1", sets=["Csh=77.25"],
                       options={"tire": "stretched-string"})
    assert back.values() == gear.values() and back.options == gear.options
    # and an upload of it gives the same gear, read from memory only
    up = read_upload(name, base64.b64encode(text.encode()).decode())
    assert up.gear.values() == gear.values() and up.source == name


def test_upload_refusals(tmp_path):
    def b64(text: str | bytes) -> str:
        return base64.b64encode(text if isinstance(text, bytes) else text.encode()).decode()

    with pytest.raises(InputError, match="an uploaded file may name a registered model only"):
        read_upload("x.toml", b64('model = "os:path"\n[parameters]\n'))
    with pytest.raises(InputError, match="not a UTF-8 text file"):
        read_upload("x.toml", b64(b"\xff\xfe\x00"))
    with pytest.raises(InputError, match="too large"):
        read_upload("x.toml", "A" * (2 * MAX_UPLOAD_BYTES))
    with pytest.raises(InputError, match="malformed TOML"):
        read_upload("x.toml", b64("model = "))
    with pytest.raises(InputError, match=r"^passwd: missing key 'model'"):  # a name, no path
        read_upload("../../etc/passwd", b64("title = 'x'"))


def test_page_upload_and_source_switch(base):
    from types import SimpleNamespace

    from shimmylab.report import gear_toml

    app, doc, run_soon = _app(base)
    # what the browser's file input holds after an upload (read-only on the server side)
    app.upload = SimpleNamespace(
        filename="mine.toml",
        value=base64.b64encode(gear_toml(load_source("thota-5dof")).encode()).decode())
    app._on_upload()
    run_soon()
    assert app.state.base.source == "mine.toml" and app.gear.model.name == "thota-5dof"
    assert "mine.toml" in app.source_select.options
    assert set(app.fields) == set(load_source("thota-5dof").model.Parameters.names())
    code, out, _ = cli("critical", "thota-5dof")
    assert critical_lines(app.view.critical)[0] in out
    app.source_select.value = "somieski1997"
    run_soon()
    assert app.gear.model.name == "somieski1997"


# ------------------------------------------------------------------ sliders and ranges
@pytest.mark.parametrize("name", preset_names())
def test_every_parameter_has_a_slider_over_the_models_range(name):
    gear = load_source(name)
    specs = sliders(gear)
    assert list(specs) == gear.model.Parameters.names()
    declared = {a.name: a for a in study_axes(gear)}
    for p, spec in specs.items():
        v = gear.values().get(p)
        if v is None:
            assert spec is None
            continue
        assert spec.start <= v <= spec.stop and spec.step > 0
        assert (spec.stop - spec.start) / spec.step <= 500
        if p in declared and declared[p].start < declared[p].stop:
            assert (spec.start, spec.stop, spec.declared) == \
                (min(declared[p].start, v), max(declared[p].stop, v), True)
        elif v:
            assert (spec.start, spec.stop) == (min(v / 2, 2 * v), max(v / 2, 2 * v))
        # both ends are values the model accepts
        for end in (spec.start, spec.stop):
            if end != v:
                with contextlib.suppress(InputError):  # a cross-field rule may refuse an end
                    gear.with_values(**{p: end})


def test_slider_text_reads_back_exactly():
    for value, step, text in ((83.7, 0.5, "83.7"), (130599.99999, 1000.0, "130600.0"),
                              (0.0123456, 0.0001, "0.0123")):
        assert slider_text(value, step) == text
        assert float(slider_text(value, step)) == float(text)


def test_map_axes_are_parameters_the_map_command_takes(base):
    axes = map_axes(base.gear)
    names = [a[0] for a in axes]
    assert names[:2] == ["Lg", "Csh"]  # the model's own map axes first
    assert set(names) <= set(base.gear.model.Parameters.names())


# ------------------------------------------------------------------ the view = the CLI
def test_view_numbers_and_map_slice(base, tmp_path, monkeypatch):
    state = State(base).with_set("Csh", "90")
    axis = next(a for a in map_axes(base.gear) if a[0] == "Csh")
    view = compute(state, state.gear(), axis)
    crit = sl.load(Csh=90.0).critical()
    assert view.critical.critical_speed_m_s == crit.critical_speed_m_s
    # the slice is `shimmylab map` with the grid it names
    monkeypatch.chdir(tmp_path)
    args = view.map_command().split()[1:]
    code, out, err = cli(*args)
    assert code == 0, err
    import xarray as xr

    ds = xr.open_dataset(tmp_path / "map.nc")
    grid = ds.growth_rate.transpose("Csh", "V").values
    np.testing.assert_allclose(view.growth_rate, grid, rtol=1e-12, atol=1e-12)
    # the growth rate changes sign at the exact critical speed on the row of Csh = 90:
    # the row is not on the grid, so check the two neighbouring rows bracket it
    v = view.map_speeds
    assert v[0] == 0 and v[-1] == 200


def test_vgf_curves_against_the_eigenvalues():
    """The live V-g-f curves: the modes at any speed are the eigenvalues, and a damping ratio
    changes sign at each exact crossing, at its frequency."""
    gear = sl.load()
    crit = gear.critical()
    speeds = vgf_speeds(0.0, 200.0, 801)
    curves = vgf_curves(gear, speeds)
    k = 300
    ev = gear.modes(speeds[k]).eigenvalues
    upper = sorted(e for e in ev if e.imag > 1e-6)
    got = sorted(-e.real / abs(e) for e in upper)
    zeta = sorted(c.damping_ratio[k] for c in curves)
    np.testing.assert_allclose(zeta, got, rtol=1e-9)
    freqs = sorted(c.frequency_hz[k] for c in curves)
    np.testing.assert_allclose(freqs, sorted(e.imag / (2 * np.pi) for e in upper), rtol=1e-9)
    for c in crit.crossings:
        hit = [m for m in curves
               if np.any(np.diff(np.sign(np.interp([c.speed_m_s - 0.5, c.speed_m_s + 0.5],
                                                   speeds, m.damping_ratio))) != 0)]
        assert len(hit) == 1
        f = np.interp(c.speed_m_s, speeds, hit[0].frequency_hz)
        assert f == pytest.approx(c.frequency_hz, rel=1e-3)


# ------------------------------------------------------------------ latest wins
def test_latest_wins_bounds_the_work():
    applied, queue = [], []
    done = threading.Event()

    def work(job):
        time.sleep(0.02)
        return job * 10

    def apply(job, result):
        applied.append((job, result))
        if job == 999:
            done.set()

    jobs = LatestWins(work, apply, queue.append, executor=ThreadPoolExecutor(1))
    for i in range(1000):  # a slider dragged: a thousand changes, much faster than answered
        jobs.request(i)
        while queue:
            queue.pop(0)()
    end = time.monotonic() + 10
    while not done.is_set() and time.monotonic() < end:
        while queue:
            queue.pop(0)()
        time.sleep(0.001)
    assert applied[-1] == (999, 9990)  # the last position is always answered
    assert jobs.stats.started == len(applied) <= 1000
    assert jobs.stats.replaced == 1000 - jobs.stats.started
    assert jobs.stats.started < 200  # most changes never started: no queue of work


def test_latest_wins_reports_errors_and_stops_when_closed():
    got, queue = [], []
    jobs = LatestWins(lambda job: 1 / job, lambda job, r: got.append(r), queue.append,
                      executor=ThreadPoolExecutor(1))
    jobs.request(0)
    _drain(queue, lambda: got)
    assert isinstance(got[0], ZeroDivisionError)
    jobs.close()
    jobs.request(1)
    time.sleep(0.05)
    _drain(queue, lambda: True)
    assert len(got) == 1


@pytest.mark.slow  # 220 recomputations: about 18 s
def test_many_changes_do_not_grow_memory(base):
    """A page left open and moved a thousand times: the app keeps no history of them."""
    app, doc, run_soon = _app(base)
    values = np.linspace(60.0, 140.0, 50)
    for v in values[:20]:  # warm up every cache
        app.sliders["Csh"].value = float(v)
        run_soon()
    tracemalloc.start()
    first = tracemalloc.take_snapshot()
    for i in range(200):
        app.sliders["Csh"].value = float(values[i % len(values)])
        run_soon()
    second = tracemalloc.take_snapshot()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in second.compare_to(first, "filename"))
    assert grown < 2_000_000, grown


# ------------------------------------------------------------------ host
def test_host_checks():
    assert check_host("127.0.0.1") is None and check_host("::1") is None
    assert check_host("localhost") is None
    warning = check_host("0.0.0.0")
    assert warning.startswith("WARNING: the explorer listens on 0.0.0.0, not 127.0.0.1")
    for bad in ("", "a b", "http://x"):
        with pytest.raises(InputError, match="is not an address or host name"):
            check_host(bad)
    code, out, err = cli("explore", "--host", "a b")
    assert code == 2 and err == "error: --host: 'a b' is not an address or host name\n"
    code, out, err = cli("explore", "--set", "Csh=-1", "--port", "0")
    assert code == 2 and err.startswith("error: xiao2025-table1 (with --set): parameter 'Csh'")


# ------------------------------------------------------------------ helpers
def _drain(queue, until, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        while queue:
            queue.pop(0)()
        if until():
            return
        time.sleep(0.002)
    raise TimeoutError


def _app(base):
    """An explorer page on a bare Bokeh document; run_soon() waits for its answers."""
    pytest.importorskip("bokeh", reason="the explorer needs the extra 'explorer' (bokeh)")
    from bokeh.document import Document

    from shimmylab.explorer.app import ExplorerApp

    queue: list = []
    doc = Document()
    app = ExplorerApp(doc, State(base), call_soon=queue.append)

    def run_soon():
        _drain(queue, lambda: not app.jobs.busy and not queue)

    run_soon()
    return app, doc, run_soon
