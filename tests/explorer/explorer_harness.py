"""A running ``shimmylab explore`` for the explorer tests (imported by name: every test
folder has a ``conftest``, so ``from conftest import ...`` depends on which was imported
last)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

#: the explorer of the browser tests stops by itself after this long [s], whatever happens
LIFETIME_S = 600


class Explorer:
    """``shimmylab explore`` in its own process, on 127.0.0.1 and a free port."""

    def __init__(self, *args: str, cwd: Path):
        pytest.importorskip("bokeh", reason="the explorer needs the extra 'explorer' (bokeh)")
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        if "--quit-after" not in args:
            args = (*args, "--quit-after", str(LIFETIME_S))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "shimmylab", "explore", *args, "--port", "0"], cwd=cwd,
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        match = re.search(r"(http://127\.0\.0\.1:(\d+)/)", line)
        if not match:
            self.stop()
            raise RuntimeError(f"the explorer did not start: {line!r} "
                               f"{self.proc.stderr.read()[-2000:]}")
        self.url, self.port = match.group(1), int(match.group(2))

    def rss_kib(self) -> int:
        """The server's resident memory [KiB]."""
        text = Path(f"/proc/{self.proc.pid}/status").read_text()
        return int(re.search(r"VmRSS:\s+(\d+) kB", text).group(1))

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        return self.proc.stderr.read() if self.proc.stderr else ""


def wait_port_closed(port: int, timeout: float = 10.0) -> bool:
    import socket

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) != 0:
                return True
        time.sleep(0.1)
    return False
