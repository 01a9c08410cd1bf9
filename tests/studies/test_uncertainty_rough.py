"""A Monte Carlo probability says how many failures it rests on, and when it is rough.

``shimmylab report --required 100 --uncertainty docs/uncertainty-table1.toml`` printed
P(Vcr < 100) = 2.44e-4 for the tolerances from a single failure in 4096 samples (65536
samples and importance sampling give 1.5e-5 and 2.6e-5) without saying so. The counts are
checked here against the samples themselves, the coefficient of variation against its
binomial formula, the upper bound against scipy's exact interval.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from shimmylab import load_source
from shimmylab.studies.uncertainty import ROUGH_FAILURES, load_spec, monte_carlo

SPEC = Path(__file__).resolve().parents[2] / "docs" / "uncertainty-table1.toml"
REQUIRED = 120.0


@pytest.fixture(scope="module")
def run():
    """128 samples at 120 m/s: the tolerances fail a few times (fewer than 10), the leaky
    damper often, the worn tire never."""
    gear = load_source("xiao2025-table1")
    return monte_carlo(gear, load_spec(SPEC, gear), samples=128, required_speed=REQUIRED)


def _counts(mc) -> dict[str, int]:
    vcr = mc.dataset.critical_speed
    return {str(c): int(np.sum(vcr.sel(case=c).values < REQUIRED)) for c in vcr.case.values}


def _row(text: str, case: str) -> dict[str, str]:
    lines = text.splitlines()
    head = next(x for x in lines if x.startswith("| case"))
    row = next(x for x in lines if x.startswith(f"| {case} |"))
    return dict(zip((x.strip() for x in head.strip("|").split("|")),
                    (x.strip() for x in row.strip("|").split("|")), strict=True))


def test_the_run_is_what_the_test_is_about(run):
    k = _counts(run)
    assert 0 < k["tolerances"] < ROUGH_FAILURES <= k["leaky-damper"] and k["worn-tire"] == 0


def test_the_table_gives_the_failures_each_probability_rests_on(run):
    text = run.to_markdown()
    for case, k in _counts(run).items():
        cells = _row(text, case)
        assert cells["failures"] == f"{k} of 128"
        assert float(cells[f"P(Vcr < {REQUIRED:g} m/s)"]) == pytest.approx(k / 128, rel=2e-3)
        assert run.case(case).failures == k and run.case(case).rough == (k < ROUGH_FAILURES)


def test_a_probability_from_few_failures_is_called_rough_with_what_to_run(run):
    text = run.to_markdown()
    k = _counts(run)["tolerances"]
    p = k / 128
    cov = math.sqrt((1 - p) / (128 * p))  # binomial: sd(k/n) / (k/n)
    note = next(x for x in text.splitlines() if x.startswith("* tolerances:"))
    assert f"rests on {k} failures in 128 samples: a rough estimate" in note
    assert f"fewer than {ROUGH_FAILURES} failures" in note
    assert f"coefficient of variation about {100 * cov:.0f} %" in note
    assert "importance sampling" in note and "--form" in note
    need = int(note.split("--samples ")[1].split()[0].rstrip(","))
    assert need & (need - 1) == 0 and need > 128  # a power of 2, for Sobol' points
    assert need * p >= ROUGH_FAILURES > need * p / 2  # the smallest for 10 at this estimate
    assert run.case("tolerances").probability_note() == note[2:]


def test_no_failure_says_the_upper_bound_and_a_frequent_failure_says_nothing(run):
    text = run.to_markdown()
    note = next(x for x in text.splitlines() if x.startswith("* worn-tire:"))
    high = stats.binomtest(0, 128).proportion_ci(0.95, method="exact").high
    assert f"no failure in 128 samples: P(Vcr < {REQUIRED:g} m/s) is below {high:.3g}" in note
    assert "--form" in note
    assert not any(x.startswith("* leaky-damper:") for x in text.splitlines())
    assert run.case("leaky-damper").probability_note() == ""


def test_the_convergence_dataset_counts_the_failures_of_the_first_n_samples(run):
    conv = run.convergence
    vcr = run.dataset.critical_speed
    for case in conv.case.values:
        fail = vcr.sel(case=case).values < REQUIRED
        want = [int(fail[:n].sum()) for n in conv.n.values]
        assert conv.failures.sel(case=case).values.tolist() == want
        assert np.allclose(conv.probability.sel(case=case).values, np.array(want) / conv.n.values)


def test_uncertainty_md_states_the_rule_and_its_example():
    """docs/uncertainty.md: the count, and the 4096-sample example of the report's default
    run (1 failure), against a run; its 65536-sample and importance-sampling values are the
    worked example's table cells (checked by tests/test_docs.py) to two digits."""
    from shimmylab.report.build import UNCERTAINTY_SAMPLES

    doc = (SPEC.parent / "uncertainty.md").read_text()
    flat = " ".join(doc.split())
    assert f"With fewer than **{ROUGH_FAILURES}** (`ROUGH_FAILURES`)" in flat
    num = r"([0-9.]+e-[0-9]+)"
    import re

    p4k, p64k, p_is, low, high = re.search(
        r"one failure in " + str(UNCERTAINTY_SAMPLES) + r" samples of the worked example's "
        r"tolerances read P\(Vcr < 100 m/s\) = " + num + ", where 65536 samples give " + num
        + " and importance sampling " + num + r" \(its interval, " + num + " to " + num,
        flat).groups()
    gear = load_source("xiao2025-table1")
    c = monte_carlo(gear, load_spec(SPEC, gear), samples=UNCERTAINTY_SAMPLES,
                    required_speed=100.0).case()
    assert c.failures == 1 and c.rough
    for value, shown in ((c.probability, p4k), (c.probability_low, low),
                         (c.probability_high, high)):
        assert f"{value:.{len(shown.split('e')[0]) - 2}e}".replace("e-0", "e-") == shown
    row = next(x for x in doc.splitlines() if x.startswith("| tolerances | 649 |"))
    assert f"{float(row.split('|')[3]):.1e}".replace("e-0", "e-") == p64k
    rare = doc.split("Rare events at 100 m/s")[1]
    cell = next(x for x in rare.splitlines() if x.startswith("| tolerances |")).split("|")[4]
    assert f"{float(cell):.1e}".replace("e-0", "e-") == p_is
