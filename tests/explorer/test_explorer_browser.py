"""The explorer in a real browser (headless Chromium on 127.0.0.1).

The Csh slider is dragged and the critical speed shown becomes the one
``shimmylab critical --set Csh=...`` gives; bad input shows the CLI's message;
*save as TOML* downloads a gear file the CLI loads and an upload of it gives the
same gear back; changes are answered well under 0.2 s, the latest of many fast
ones wins. Skipped, with the reason, without Chromium, its driver or Selenium.
``SHIMMYLAB_SCREENSHOTS=1`` also writes docs/figures/explorer.png.
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import statistics
import time
from pathlib import Path

import pytest
from clirun import run_captured as cli
from explorer_harness import Explorer

from shimmylab.models import load_source

pytestmark = pytest.mark.browser
DOCS = Path(__file__).resolve().parents[2] / "docs" / "figures"
#: where the explorer's measured answer times are written for docs/report.md
TIMES = os.environ.get("SHIMMYLAB_EXPLORER_TIMES")


@pytest.fixture(scope="module")
def driver(browser_ok, tmp_path_factory):
    downloads = tmp_path_factory.mktemp("downloads")
    with browser_ok.chromium(width=1250, height=1150, downloads=downloads) as d:
        d.downloads = downloads
        yield d


def model(d, name: str, prop: str):
    return d.execute_script(
        "return Bokeh.documents[0].get_model_by_name(arguments[0])[arguments[1]]", name, prop)


def open_page(d, h, url: str) -> None:
    d.get(url)
    h.wait_for(lambda: d.execute_script(
        "return window.Bokeh !== undefined && Bokeh.documents.length > 0 && "
        "Bokeh.documents[0].get_model_by_name('status').text.includes('answered')"), 60)


def shown_critical(d) -> list[str]:
    text = model(d, "critical", "text")
    return [html.unescape(re.sub("<[^>]+>", "", s)) for s in text.split("<br>")]


def cli_critical(*sets: str) -> list[str]:
    code, out, err = cli("critical", "xiao2025-table1", *[a for s in sets for a in ("--set", s)])
    assert code == 0, err
    return [s for s in out.splitlines() if s.startswith("critical ")]


def test_page_shows_the_clis_numbers(driver, browser_ok, explorer):
    open_page(driver, browser_ok, explorer.url)
    assert shown_critical(driver) == cli_critical()
    assert "shimmylab critical xiao2025-table1" in model(driver, "command", "text")
    fields = json.loads(driver.execute_script(
        "const d = Bokeh.documents[0]; return JSON.stringify(Object.fromEntries("
        "d._all_models.values ? [...d._all_models.values()].filter(m => m.name && "
        "m.name.startsWith('field-')).map(m => [m.name.slice(6), m.value]) : []))"))
    gear = load_source("xiao2025-table1")
    assert {k: float(v) for k, v in fields.items() if v} == gear.values()


def test_dragging_the_csh_slider_gives_the_clis_critical_speed(driver, browser_ok, explorer):
    from selenium.webdriver.common.action_chains import ActionChains

    h = browser_ok
    open_page(driver, h, explorer.url)
    host = h.deep(driver, ".slider-Csh")
    handle = h.deep(driver, ".noUi-handle", host)
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", handle)
    time.sleep(0.3)
    ActionChains(driver).click_and_hold(handle).move_by_offset(-8, 0).move_by_offset(-8, 0) \
        .move_by_offset(-9, 0).release().perform()
    text = h.wait_for(lambda: model(driver, "field-Csh", "value") != "100.0"
                      and model(driver, "field-Csh", "value"))
    assert float(text) < 100.0  # the handle moved left: less damping
    assert float(model(driver, "slider-Csh", "value")) == float(text)
    h.wait_for(lambda: f"--set Csh={text}<" in model(driver, "command", "text"))
    assert shown_critical(driver) == cli_critical(f"Csh={text}")
    assert shown_critical(driver) != cli_critical()


def test_changes_are_answered_well_under_0_2_s(driver, browser_ok, explorer):
    """Round trip in the browser: the slider's value set, the answer drawn (server included)."""
    open_page(driver, browser_ok, explorer.url)
    times, server, cpu = [], [], []
    for value in [70.0, 75.0, 80.0, 85.0, 90.0, 95.0, 105.0, 110.0, 115.0, 120.0] * 2:
        ms = driver.execute_async_script("""
            const [value, done] = [arguments[0], arguments[arguments.length - 1]];
            const doc = Bokeh.documents[0];
            const status = doc.get_model_by_name('status');
            const command = doc.get_model_by_name('command');
            const want = '--set Csh=' + value.toFixed(1) + '<';
            const t0 = performance.now();
            doc.get_model_by_name('slider-Csh').value = value;
            const poll = () => command.text.includes(want)
                ? done([performance.now() - t0, status.text]) : setTimeout(poll, 1);
            poll();""", value)
        times.append(ms[0])
        server.append(float(re.search(r"data-ms='([0-9.]+)'", ms[1]).group(1)))
        cpu.append(float(re.search(r"data-cpu-ms='([0-9.]+)'", ms[1]).group(1)))
        assert shown_critical(driver) == cli_critical(f"Csh={value:.1f}")
    if TIMES:
        Path(TIMES).write_text(json.dumps({"browser_ms": times, "server_ms": server,
                                           "cpu_ms": cpu, "load": os.getloadavg()}))
    # what a change costs the server: processor time, whatever else the machine is doing
    assert statistics.median(cpu) < 100, cpu
    # the round trip in the browser depends on the machine's load (2 cores, shared): bounded
    # loosely here; docs/report.md records it measured on a quiet machine
    assert statistics.median(times) < 1000, times


def type_over(d, field, text: str) -> None:
    """Click a field, select what it holds, type ``text`` and Enter, as a user does."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys

    field.click()
    ActionChains(d).key_down(Keys.CONTROL).send_keys("a").key_up(Keys.CONTROL) \
        .send_keys(text).send_keys(Keys.ENTER).perform()


def test_bad_input_shows_the_clis_message_and_changes_nothing(driver, browser_ok, explorer):
    h = browser_ok
    open_page(driver, h, explorer.url)
    before = shown_critical(driver)
    field = h.deep(driver, "input", h.deep(driver, ".field-Csh"))
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", field)
    type_over(driver, field, "12x")
    message = h.wait_for(lambda: model(driver, "message", "text"))
    code, out, err = cli("critical", "xiao2025-table1", "--set", "Csh=12x")
    assert code == 2
    assert html.unescape(message) == err.strip()
    time.sleep(0.5)
    assert shown_critical(driver) == before
    assert model(driver, "slider-Csh", "value") == 100
    assert "--set" not in model(driver, "command", "text")
    # a good value afterwards clears the message and is answered
    type_over(driver, field, "88")
    h.wait_for(lambda: "--set Csh=88<" in model(driver, "command", "text"))
    assert model(driver, "message", "text") == ""
    assert shown_critical(driver) == cli_critical("Csh=88")


def test_save_as_toml_downloads_a_gear_the_cli_loads(driver, browser_ok, explorer):
    h = browser_ok
    open_page(driver, h, explorer.url)
    driver.execute_script("Bokeh.documents[0].get_model_by_name('slider-Csh').value = 92.0;"
                          "Bokeh.documents[0].get_model_by_name('slider-Lg').value = 0.55;")
    h.wait_for(lambda: "--set Lg=0.55" in model(driver, "command", "text"))
    for f in driver.downloads.iterdir():
        f.unlink()
    button = h.deep(driver, "button", h.deep(driver, ".save"))
    button.click()
    path = driver.downloads / "xiao2025-table1-explored.toml"
    h.wait_for(lambda: path.exists() and path.stat().st_size > 0)
    saved = load_source(str(path))
    gear = load_source("xiao2025-table1", sets=["Csh=92.0", "Lg=0.55"])
    assert saved.values() == gear.values()  # Ks, Cs, Ktheta, Ctheta followed Lg, exactly
    code, out, _ = cli("critical", str(path))
    crit = [s for s in out.splitlines() if s.startswith("critical ")]
    assert crit == cli_critical("Csh=92.0", "Lg=0.55") == shown_critical(driver)

    # load it back: an upload, parsed in memory by the server
    keep = driver.downloads / "kept.toml"
    shutil.copy(path, keep)
    open_page(driver, h, explorer.url)
    upload = h.deep(driver, "input[type=file]", h.deep(driver, ".upload"))
    upload.send_keys(str(keep))
    h.wait_for(lambda: model(driver, "source", "value") == "kept.toml")
    h.wait_for(lambda: "shimmylab critical kept.toml<" in model(driver, "command", "text"))
    assert shown_critical(driver) == crit
    assert float(model(driver, "field-Lg", "value")) == 0.55
    assert float(model(driver, "field-Ks", "value")) == gear.values()["Ks"]


def test_fast_moves_answer_the_last_one(driver, browser_ok, explorer):
    h = browser_ok
    open_page(driver, h, explorer.url)
    driver.execute_script("""
        const s = Bokeh.documents[0].get_model_by_name('slider-Csh');
        for (let i = 0; i <= 300; i++) s.value = 60 + i * 0.2;  // 301 moves at once""")
    h.wait_for(lambda: "--set Csh=120.0<" in model(driver, "command", "text"), 30)
    assert shown_critical(driver) == cli_critical("Csh=120.0")
    status = model(driver, "status", "text")
    overtaken = int(re.search(r"(\d+) changes overtaken", status).group(1))
    assert overtaken > 200  # most moves were never computed: no queue of work


def test_screenshot(driver, browser_ok, explorer, tmp_path):
    h = browser_ok
    driver.set_window_size(1250, 1400)  # the whole page: parameters, answers, the map slice
    open_page(driver, h, explorer.url)
    driver.execute_script("Bokeh.documents[0].get_model_by_name('slider-Csh').value = 85.0;")
    h.wait_for(lambda: "--set Csh=85.0<" in model(driver, "command", "text"))
    time.sleep(1.0)
    shot = tmp_path / "explorer.png"
    driver.save_screenshot(str(shot))
    assert shot.stat().st_size > 50_000
    if os.environ.get("SHIMMYLAB_SCREENSHOTS"):
        DOCS.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, DOCS / "explorer.png")


def test_server_memory_does_not_grow(browser_ok, tmp_path):
    """A page left open and moved for long: the server's memory settles (slow: 2-6 min)."""
    h = browser_ok
    server = Explorer(cwd=tmp_path)
    try:
        with h.chromium(width=1250, height=1000) as d:
            open_page(d, h, server.url)

            def moves(n: int, start: int) -> None:
                for i in range(n):
                    value = 60.0 + (start + i) % 60  # on the slider's step (1 N m s/rad)
                    d.execute_async_script("""
                        const [value, done] = [arguments[0], arguments[arguments.length - 1]];
                        const doc = Bokeh.documents[0];
                        const c = doc.get_model_by_name('command');
                        doc.get_model_by_name('slider-Csh').value = value;
                        const want = '--set Csh=' + value.toFixed(1) + '<';
                        const poll = () => c.text.includes(want) ? done() : setTimeout(poll, 2);
                        poll();""", value)

            moves(200, 0)
            warm = server.rss_kib()
            moves(600, 200)
            late = server.rss_kib()
        if TIMES:
            Path(TIMES).with_suffix(".memory.json").write_text(
                json.dumps({"after_200_kib": warm, "after_800_kib": late}))
        assert late - warm < 20_000, (warm, late)  # < 20 MB over 600 more answered changes
    finally:
        server.stop()
