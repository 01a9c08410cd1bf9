"""Fixtures of the explorer tests: the browser harness of tests/report, a running explorer."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
from explorer_harness import Explorer

_HARNESS = Path(__file__).resolve().parents[1] / "report" / "browser_harness.py"
_spec = importlib.util.spec_from_file_location("shimmylab_browser_harness", _HARNESS)
harness = importlib.util.module_from_spec(_spec)
sys.modules["shimmylab_browser_harness"] = harness
_spec.loader.exec_module(harness)


@pytest.fixture(scope="module")
def explorer(tmp_path_factory):
    server = Explorer(cwd=tmp_path_factory.mktemp("explore"))
    yield server
    server.stop()


@pytest.fixture(scope="module")
def browser_ok():
    reason = harness.unavailable()
    if reason:
        pytest.skip(reason)
    return harness
