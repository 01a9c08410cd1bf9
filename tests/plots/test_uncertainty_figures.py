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


def _rough_run():
    """128 samples at 120 m/s: the tolerances' estimates rest on 1, 2, 3 and 5 failures at
    n = 16 to 128 (all rough), the leaky damper's on more than 10 from n = 16 on, the worn
    tire's on none."""
    gear = load_source("xiao2025-table1")
    return monte_carlo(gear, load_spec(SPEC, gear), samples=128, required_speed=120.0)


def test_estimates_from_fewer_than_ten_failures_are_not_joined_and_say_their_count():
    """One failure in n samples is 1/n: joined, such estimates drew a slope of -1 that looked
    like convergence."""
    from shimmylab.studies.uncertainty import ROUGH_FAILURES

    mc = _rough_run()
    conv = mc.convergence
    k = {str(c): conv.failures.sel(case=c).values for c in conv.case.values}
    assert 0 < k["tolerances"].max() < ROUGH_FAILURES <= k["leaky-damper"].min()
    ax = convergence_figure(mc).axes[0]
    enough = {c: set(conv.n.values[v >= ROUGH_FAILURES].tolist()) for c, v in k.items()}
    joined = [x for x in ax.get_lines() if x.get_linestyle() not in ("None", "none", "")
              and len(x.get_xdata()) > 1 and x.get_marker() == "o"]
    assert joined  # the leaky damper's line
    for line in joined:  # only estimates from at least ROUGH_FAILURES failures are joined
        xs, ys = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        where = np.isin(conv.n.values, xs)
        (case,) = [c for c in k if np.array_equal(conv.probability.sel(case=c).values[where],
                                                  ys)]
        assert set(xs.tolist()) <= enough[case], (case, xs)
    rough = k["tolerances"]
    written = sorted(t.get_text() for t in ax.texts if t.get_text().isdigit())
    assert written == sorted(str(int(v)) for v in rough if 0 < v < ROUGH_FAILURES)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"open: fewer than {ROUGH_FAILURES} failures, a rough estimate (not joined; " \
           "beside it: the failures)" in labels
    assert "tolerances" in labels and "leaky-damper" in labels


def test_no_failure_bounds_do_not_cover_the_error_bars_at_the_same_n():
    """The grey "no failure yet" triangles were drawn at the n of the other cases' error
    bars, over them."""
    mc = monte_carlo(load_source("xiao2025-table1"),
                     load_spec(SPEC, load_source("xiao2025-table1")), samples=256,
                     required_speed=120.0)
    fig = convergence_figure(mc)
    ax = fig.axes[0]
    fig.canvas.draw()
    bound = next(x for x in ax.get_lines() if x.get_label().startswith("no failure yet"))
    tri = bound.get_transform().transform(np.column_stack([bound.get_xdata(),
                                                           bound.get_ydata()]))
    bars = [x for x in ax.get_lines() if x.get_marker() == "o"]
    assert bars
    size = bound.get_markersize() * fig.dpi / 72  # the triangle's width [pixels]
    for line in bars:
        pts = line.get_transform().transform(np.column_stack([line.get_xdata(),
                                                              line.get_ydata()]))
        for n, (x, _y) in zip(np.asarray(line.get_xdata(), float), pts, strict=True):
            same = np.asarray(bound.get_xdata(), float) == n
            for tx, _ty in tri[same]:
                assert abs(tx - x) >= size, n  # apart on the page, by a marker or more
