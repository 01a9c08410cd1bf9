"""A record too short to judge says so: no verdict from one swing or from the ends of a beat."""

from __future__ import annotations

import numpy as np
import pytest

import shimmylab as sl
from shimmylab.cli import run
from shimmylab.linear.stability import linearise
from shimmylab.nonlinear.simulation import JUDGE_MAX_DAMPING, MIN_JUDGE_PERIODS


def _need(gear, speed: float) -> float:
    """MIN_JUDGE_PERIODS periods of the slowest underdamped mode, from numpy's eigenvalues."""
    lam = np.linalg.eigvals(linearise(gear)(np.array([float(speed)]))[0])
    slow = lam[(lam.imag > 0) & (-lam.real < JUDGE_MAX_DAMPING * np.abs(lam))]
    return MIN_JUDGE_PERIODS * 2 * np.pi / slow.imag.min()


@pytest.mark.parametrize("speed, t_end", [(100.0, 0.02), (100.0, 0.05), (155.0, 0.05),
                                          (60.0, 0.03)])
def test_a_record_shorter_than_its_slowest_mode_is_too_short(speed, t_end):
    """Table 1 at 100 m/s read 'growing 96.9 1/s' over 0.02 s (every mode decays), at
    155 m/s 'decaying' over 0.05 s (unstable at +0.22 1/s)."""
    g = sl.load()
    s = g.simulate(speed=speed, t_end=t_end).summary
    assert s.status == "too_short"
    assert s.growth_rate_1_s is None and s.frequency_hz is None and not s.modes
    assert s.judge_s == pytest.approx(_need(g, speed), rel=1e-9)
    assert t_end < s.judge_s


@pytest.mark.parametrize("speed, verdict", [(100.0, "decaying"), (155.0, "growing")])
def test_a_record_as_long_as_needed_is_judged_as_the_eigenvalues_say(speed, verdict):
    g = sl.load()
    lam = np.linalg.eigvals(linearise(g)(np.array([speed]))[0])
    assert (verdict == "growing") == (lam.real.max() > 0)
    s = g.simulate(speed=speed, t_end=1.2 * _need(g, speed)).summary
    assert s.status == verdict and s.judge_s is None


def test_the_command_says_how_long_to_run(capsys):
    code = run(["simulate", "--speed", "100", "--t-end", "0.05"])
    out = capsys.readouterr().out
    assert code == 0
    line = out.splitlines()[0]
    assert "too short to judge" in line and "lengthen --t-end" in line
    assert f"at least {_need(sl.load(), 100.0):.3g} s" in line


def test_no_mode_under_one_cycle_of_its_window_is_called_a_frequency():
    """xiao2025-table2 at 100 m/s over 0.05 s printed 1.27e-16 Hz (a cluster about 0 Hz):
    the frequency is the 118.47 Hz mode's, as numpy's eigenvalues give it."""
    g = sl.load("xiao2025-table2")
    lam = np.linalg.eigvals(linearise(g)(np.array([100.0]))[0])
    f = [x.imag / (2 * np.pi) for x in lam if 100 < x.imag / (2 * np.pi) < 200]
    s = g.simulate(speed=100.0, t_end=0.05).summary
    assert s.frequency_hz == pytest.approx(f[0], rel=1e-4)


def test_no_short_record_gets_the_wrong_verdict():
    """Every run of Table 1 near its crossings, from four disturbances and durations from
    0.15 to 1 s, is either too_short or judged as the eigenvalues say. With 3 periods
    (MIN_JUDGE_PERIODS before) 4 of these runs were wrong: 148 and 150 m/s over 0.25 s from
    theta = y = 0.01 read growing, a fit over two peaks (one period) deciding."""
    g = sl.load()
    for v in (140.0, 148.0, 150.0, 155.0, 160.0):
        lam = np.linalg.eigvals(linearise(g)(np.array([v]))[0])
        truth = "growing" if lam.real.max() > 0 else "decaying"
        for x0 in ({"theta": 0.01}, {"theta": 0.01, "y": 0.01}, {"theta": -0.01, "y": 0.005}):
            for t_end in (0.25, 0.3, 0.5, 0.7):
                s = g.simulate(speed=v, t_end=t_end, x0=x0).summary
                assert s.status in ("too_short", truth), (v, x0, t_end, s.status)
                assert (s.status == "too_short") == (t_end < _need(g, v))


def test_a_slow_exponential_decay_is_no_limit_cycle():
    """Just below its supercritical crossing (151.607 m/s) Table 1 decays at -0.00714 1/s,
    5.6e-4 per cycle: 10 s of it was called a limit cycle (rate -0.0072 1/s printed). The
    rate is the least damped eigenvalue's; thota-5dof's cycle at 30 m/s stays a cycle."""
    g = sl.load()
    lam = np.linalg.eigvals(linearise(g)(np.array([151.5]))[0])
    lead = lam[np.argmax(lam.real)]
    s = g.simulate(speed=151.5, t_end=10.0).summary
    assert s.status == "decaying"
    assert s.frequency_hz == pytest.approx(abs(lead.imag) / (2 * np.pi), rel=1e-3)
    if s.growth_rate_1_s is not None:
        assert s.growth_rate_1_s == pytest.approx(lead.real, rel=0.05)
    assert sl.load("thota-5dof").simulate(speed=30.0, t_end=30.0).summary.status \
        == "limit_cycle"


def test_a_forced_response_has_the_frequency_of_its_steady_part():
    """A 0.1 Hz forcing at 100 m/s read 'forced, frequency 11.49 Hz': the 11.49 Hz mode
    (-4.88 1/s, numpy) is dead after about a second; the steady part holds no peaks, so no
    frequency. A 12 Hz forcing at 60 m/s responds at 12 Hz."""
    g = sl.load()
    lam = np.linalg.eigvals(linearise(g)(np.array([100.0]))[0])
    assert np.any(np.isclose(np.abs(lam.imag) / (2 * np.pi), 11.487, rtol=1e-3))
    s = g.simulate(speed=100.0, t_end=5.0, runway="sine:0.01:1000").summary
    assert s.status == "forced" and s.forced.forcing_frequency_hz == pytest.approx(0.1)
    assert s.frequency_hz is None and s.forced.response_frequency_hz is None
    s = g.simulate(speed=60.0, t_end=3.0, runway="sine:0.005:5").summary
    assert s.forced.response_frequency_hz == pytest.approx(12.0, rel=1e-5)
    assert s.frequency_hz == s.forced.response_frequency_hz
