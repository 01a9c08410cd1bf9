"""A call that must return (or raise) within a time limit, checked in a daemon thread."""

from __future__ import annotations

import threading


def returns_promptly(fn, seconds: float, what: str):
    """Run ``fn`` in a daemon thread; fail the test if it is still running after ``seconds``.

    Returns the exception ``fn`` raised (None if it returned), for the test to inspect.
    """
    box = {}

    def target():
        try:
            fn()
        except Exception as exc:  # noqa: BLE001 - the test inspects it
            box["error"] = exc

    th = threading.Thread(target=target, daemon=True)
    th.start()
    th.join(seconds)
    assert not th.is_alive(), f"{what}: still running after {seconds:g} s"
    return box.get("error")
