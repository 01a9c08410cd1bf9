"""The explorer's server: this machine only, its own pages only, no paths, stops by itself."""

from __future__ import annotations

import asyncio
import http.client
import subprocess
import sys
import time
from pathlib import Path

import pytest
from explorer_harness import Explorer, wait_port_closed


def _listening(port: int) -> list[str]:
    """Local addresses listening on ``port`` (from /proc/net/tcp and tcp6)."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        path = Path(table)
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            local, state = fields[1], fields[3]
            addr, hexport = local.rsplit(":", 1)
            if int(hexport, 16) == port and state == "0A":  # LISTEN
                out.append(addr)
    return out


def test_listens_on_127_0_0_1_only(explorer):
    addrs = _listening(explorer.port)
    if not Path("/proc/net/tcp").exists():
        pytest.skip("no /proc/net/tcp on this system to read the listening address from")
    assert addrs == ["0100007F"], addrs  # 127.0.0.1, and nothing else


def _get(port: int, path: str) -> tuple[int, bytes]:
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=20)
    conn.request("GET", path)
    resp = conn.getresponse()
    return resp.status, resp.read()


def test_the_page_is_served_by_itself(explorer):
    status, body = _get(explorer.port, "/")
    assert status == 200
    page = body.decode()
    assert "/static/js/bokeh" in page
    assert "cdn.bokeh.org" not in page and "https://" not in page.split("<body")[0]


def test_no_path_reaches_the_file_system(explorer):
    for path in ("/static/../../../../etc/passwd", "/static/%2e%2e/%2e%2e/etc/passwd",
                 "/..%2f..%2f..%2fetc%2fpasswd", "/etc/passwd", "/autoload.js?bokeh-absolute-url"
                 "=file:///etc/passwd"):
        status, body = _get(explorer.port, path)
        assert b"root:" not in body, path
        assert status in (200, 400, 403, 404, 405), (path, status)


def test_websocket_refused_from_another_site(explorer):
    from tornado.httpclient import HTTPClientError, HTTPRequest
    from tornado.websocket import websocket_connect

    async def connect(origin: str):
        req = HTTPRequest(f"ws://127.0.0.1:{explorer.port}/ws", headers={"Origin": origin},
                          request_timeout=20)
        try:
            ws = await websocket_connect(req)
        except HTTPClientError as exc:
            return exc.code
        ws.close()
        return 101

    assert asyncio.run(connect("http://evil.example")) == 403
    assert asyncio.run(connect(f"http://127.0.0.1:{explorer.port}")) != 403


def test_stops_by_itself(tmp_path):
    server = Explorer("--quit-after", "2", cwd=tmp_path)
    try:
        server.proc.wait(60)
    except subprocess.TimeoutExpired:
        server.stop()
        pytest.fail("the explorer did not stop after --quit-after")
    assert server.proc.returncode == 0
    assert wait_port_closed(server.port)
    assert "WARNING" not in server.stop()


def test_a_port_in_use_is_refused(explorer, tmp_path):
    run = subprocess.run([sys.executable, "-m", "shimmylab", "explore", "--port",
                          str(explorer.port), "--quit-after", "5"], capture_output=True,
                         text=True, timeout=120, cwd=tmp_path)
    assert run.returncode == 2
    assert run.stderr.startswith(f"error: --port: cannot listen on 127.0.0.1:{explorer.port}")
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize("host, reason", [("999.1.1.1", "Name or service not known"),
                                          ("192.0.2.1", "Cannot assign requested address")])
def test_a_host_it_cannot_listen_on_names_host(host, reason, tmp_path):
    """A host that does not resolve (999.1.1.1) or is no address of this machine (192.0.2.1,
    TEST-NET-1) is the --host's fault, not the --port's: one error line, and no warning
    that the explorer listens there."""
    run = subprocess.run([sys.executable, "-m", "shimmylab", "explore", "--host", host,
                          "--quit-after", "2"], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.count("\n") == 1, run.stderr
    assert run.stderr.startswith(f"error: --host: cannot listen on {host} ({reason})")
    assert "--port" not in run.stderr and "WARNING" not in run.stderr


def test_first_answer_is_fast_after_start(explorer):
    """The server compiled everything before it said where it listens: a page is answered now."""
    t = time.perf_counter()
    status, _ = _get(explorer.port, "/")
    assert status == 200 and time.perf_counter() - t < 5
