"""The convergence figure draws what its legend lists, each thing once."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402

from shimmylab import load_source  # noqa: E402
from shimmylab.plots.uncertainty import convergence_figure  # noqa: E402
from shimmylab.studies.uncertainty import load_spec, monte_carlo  # noqa: E402

SPEC = Path(__file__).resolve().parents[2] / "docs" / "uncertainty-table1.toml"


def test_cases_with_no_failure_share_one_upper_bound_series_and_list_no_line():
    """Two cases with no failure drew identical upper-bound markers on one another, and each
    had a legend line with nothing drawn."""
    gear = load_source("xiao2025-table1")
    mc = monte_carlo(gear, load_spec(SPEC, gear), samples=256, required_speed=100.0)
    conv = mc.convergence
    failures = {str(c): bool((conv.sel(case=c).probability.values > 0).any())
                for c in conv.case.values}
    quiet = [c for c, any_ in failures.items() if not any_]
    assert len(quiet) >= 2 and any(failures.values())  # what the test is about
    ax = convergence_figure(mc).axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert [x for x in labels if x in failures] == [c for c, f in failures.items() if f]
    bound = [x for x in labels if x.startswith("no failure yet")]
    assert bound == [f"no failure yet, upper bound ({', '.join(quiet)})"]
    line = next(x for x in ax.get_lines() if x.get_label() == bound[0])
    for case in quiet:  # every case's own bound is on the one series
        c = conv.sel(case=case)
        none = c.probability.values == 0
        xs, ys = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        for n, hi in zip(conv.n.values[none], c.probability_high.values[none], strict=True):
            assert ys[xs == n] == [hi]
