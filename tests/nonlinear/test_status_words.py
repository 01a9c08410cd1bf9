"""The status is said in words where people read it, kept as the machine value in JSON.

``simulate`` printed ``limit_cycle`` (an identifier) in its line and its figure's title.
"""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

from shimmylab import load_source  # noqa: E402
from shimmylab.cli import run  # noqa: E402
from shimmylab.nonlinear.simulation import simulate  # noqa: E402
from shimmylab.plots.nonlinear import time_history_figure  # noqa: E402

#: thota-5dof at 14 m/s settles on its limit cycle (docs/simulation.md)
ARGS = ["simulate", "thota-5dof", "--speed", "14", "--t-end", "30", "--quiet"]


def test_a_limit_cycle_is_said_in_words_and_kept_as_its_value_in_json(capsys):
    assert run(ARGS) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert ": limit cycle, " in first and "limit_cycle" not in first
    assert run([*ARGS, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "limit_cycle"


def test_the_figure_title_says_limit_cycle_in_words():
    gear = load_source("thota-5dof")
    r = simulate(gear, speed=14.0, t_end=30.0)
    assert r.summary.status == "limit_cycle"
    title = time_history_figure(gear, r).axes[0].get_title()
    assert title.endswith(": limit cycle") and "_" not in title.split(":")[-1]
