"""What `simulate` says a response did: at rest, no motion, failed inputs, short runs.

Each verdict is checked against the time series itself or the linear eigenvalues
(:func:`shimmylab.linear.stability.eigenvalues`), not against numbers copied from a run.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from shimmylab import InputError
from shimmylab.cli import run
from shimmylab.linear.stability import eigenvalues
from shimmylab.nonlinear.simulation import (
    CYCLE_MIN_OSCILLATION,
    MIN_DISTURBANCE,
    MIN_FIT_PERIODS,
    classify,
    parse_runway,
    simulate,
)


def cli(capsys, *args):
    code = run(list(args))
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------ 1. a gear that stops is not a limit cycle
@pytest.mark.parametrize("speed", [0.0, 1e-9])
def test_gear_that_comes_to_rest_deflected_is_at_rest(table1, speed):
    r = simulate(table1, speed=speed, t_end=3.0)
    s = r.summary
    # independently: at V = 0 the linearisation has a zero eigenvalue (a static deflection)
    lam = eigenvalues(table1, 0.0).eigenvalues
    assert np.min(np.abs(lam)) < 1e-9 * np.max(np.abs(lam))
    # the record itself: the rates have died out, the positions hold a non-zero offset
    tail = r.x[-len(r.t) // 5:] - r.equilibrium
    k = table1.model.state_names.index("theta")
    kd = table1.model.state_names.index("theta_dot")
    assert np.max(np.abs(tail[:, kd])) < 1e-6 * np.max(np.abs(r.x[:, kd]))
    assert abs(tail[-1, k]) > 0.01 * 0.01  # theta holds more than 1 % of its 0.01 rad start
    assert np.ptp(tail[:, k]) < CYCLE_MIN_OSCILLATION * np.max(np.abs(r.x[:, k]))
    assert s.status == "at_rest"
    assert s.frequency_hz is None and s.growth_rate_1_s is None
    assert s.offset["theta"] == pytest.approx(tail[-1, k], rel=1e-6)


def test_speed_zero_cli_says_at_rest(capsys, tmp_path):
    out = tmp_path / "run0.csv"
    code, text, err = cli(capsys, "simulate", "--speed", "0", "--t-end", "3", "--out", str(out),
                          "--quiet")
    assert code == 0, err
    first = text.splitlines()[0]
    assert "limit_cycle" not in first and "Hz" not in first and "growth rate" not in first
    assert "at_rest" in first and "comes to rest" in first
    rows = list(csv.reader(out.open()))
    theta_end = float(rows[-1][2])
    assert f"theta {theta_end:.4g} rad" in first  # the offset printed is the CSV's last row


def test_classify_needs_sustained_oscillation():
    """Synthetic records: a settled offset with round-off wiggles is not a cycle; a sine is."""
    t = np.linspace(0.0, 3.0, 3001)
    settle = 8e-4 + 1e-2 * np.exp(-7 * t) * np.cos(2 * np.pi * 21 * t)
    wiggle = 1e-15 * np.sin(2 * np.pi * 21 * t)  # rtol-level ripple on the settled offset
    rest = classify(t, np.column_stack([settle + wiggle]), ["theta"])
    assert rest.status == "at_rest" and rest.frequency_hz is None
    assert rest.offset["theta"] == pytest.approx(8e-4, rel=1e-6)
    cycle = classify(t, np.column_stack([0.1 * np.sin(2 * np.pi * 9 * t)]), ["psi"])
    assert cycle.status == "limit_cycle" and cycle.frequency_hz == pytest.approx(9, rel=1e-3)
    # the same cycle about an offset is still a cycle
    shifted = classify(t, np.column_stack([0.5 + 0.1 * np.sin(2 * np.pi * 9 * t)]), ["psi"])
    assert shifted.status == "limit_cycle"


# ------------------------------------------------------------- 2. tiny initial offsets
def test_tiny_offset_runs_and_is_linear(table1):
    """A 1e-150 rad offset runs: its response is the 1e-6 rad response scaled (linearity)."""
    small = simulate(table1, speed=100.0, t_end=2.0, x0={"theta": 1e-6})
    tiny = simulate(table1, speed=100.0, t_end=2.0, x0={"theta": 1e-150})
    assert tiny.t.shape == small.t.shape
    dx_s = (small.x - small.equilibrium) / 1e-6
    dx_t = (tiny.x - tiny.equilibrium) / 1e-150
    assert np.max(np.abs(dx_t - dx_s)) < 1e-5 * np.max(np.abs(dx_s))
    assert tiny.summary.status == small.summary.status == "decaying"
    assert tiny.summary.growth_rate_1_s == pytest.approx(small.summary.growth_rate_1_s,
                                                         rel=1e-4)


@pytest.mark.parametrize("value", [1e-300, 1e-310])
def test_offset_below_double_precision_is_refused(table1, value):
    with pytest.raises(InputError, match="^x0 theta: ") as info:
        simulate(table1, speed=100.0, t_end=1.0, x0={"theta": value})
    assert "\n" not in str(info.value) and f"{MIN_DISTURBANCE:g}" in str(info.value)
    with pytest.raises(InputError, match="^impulse theta_dot: "):
        simulate(table1, speed=100.0, t_end=1.0, impulse={"theta_dot": value})


def test_offset_below_double_precision_cli(capsys, tmp_path):
    out = tmp_path / "x.csv"
    code, text, err = cli(capsys, "simulate", "--speed", "100", "--t-end", "1", "--x0",
                          "theta=1e-300", "--out", str(out))
    assert code == 2 and text == "" and err.count("\n") == 1
    assert err.startswith("error: --x0 theta: ") and not out.exists()


# ----------------------------------------------------------------------- 3. no motion
@pytest.mark.parametrize("kw", [{"x0": {"theta": 0.0}}, {"runway": parse_runway("sine:0:5")},
                                {"runway": parse_runway("bump:0:1")}])
def test_no_motion_is_said(table1, kw):
    r = simulate(table1, speed=100.0, t_end=1.0, **kw)
    assert np.all(r.x == r.equilibrium)  # the record: nothing moved
    s = r.summary
    assert s.status == "no_motion"
    assert s.growth_rate_1_s is None and s.frequency_hz is None and s.forced is None


def test_no_motion_cli(capsys):
    code, text, err = cli(capsys, "simulate", "--speed", "100", "--t-end", "1", "--x0",
                          "theta=0", "--quiet")
    assert code == 0, err
    first = text.splitlines()[0]
    assert "no_motion" in first and "growth rate" not in first and "decaying" not in first


# -------------------------------------------------- 4. an input the integrator cannot follow
@pytest.mark.parametrize("text, field", [("sine:0.005:1e-300", "WAVELENGTH"),
                                         ("sine:1e300:5", "AMPLITUDE"),
                                         ("bump:0.001:1e-300", "LENGTH")])
def test_runway_beyond_the_integrator_is_refused(table1, text, field):
    with pytest.raises(InputError, match=rf"^runway {field}: ") as info:
        simulate(table1, speed=100.0, t_end=1.0, runway=parse_runway(text))
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text", ["sine:0.005:1e-300", "sine:1e300:5"])
def test_runway_beyond_the_integrator_cli(capsys, tmp_path, text):
    out = tmp_path / "x.csv"
    code, stdout, err = cli(capsys, "simulate", "--speed", "100", "--runway", text, "--out",
                            str(out))
    assert code == 2 and stdout == "" and err.count("\n") == 1, err
    assert err.startswith("error: --runway ") and "diverged" not in err
    assert not out.exists()


class _Gone:
    """A runway input (a RunwayInput, not a Runway) whose signal is lost after 0.2 s."""

    def velocity(self, t, speed):
        return np.where(np.asarray(t) < 0.2, 1e-4 * np.sin(2 * np.pi * 20 * np.asarray(t)),
                        np.nan)


def test_non_finite_input_is_an_error_not_divergence(table1):
    """A runway input that turns NaN (the gear well within its range) is not a divergence."""
    with pytest.raises(InputError, match=r"^runway: the integration failed at t = 0\.2") as info:
        simulate(table1, speed=100.0, t_end=1.0, runway=_Gone())
    assert "did not diverge" in str(info.value) and "\n" not in str(info.value)


def test_lsoda_failure_is_an_error_not_divergence(table1, monkeypatch):
    """LSODA stopping (not an exploding state) is an InputError with its message.

    A 1e-300 offset makes LSODA stop at once (its tolerance is subnormal); the guard that
    refuses it up front (MIN_DISTURBANCE) is lifted here to reach the failure itself.
    """
    from shimmylab.nonlinear import simulation

    monkeypatch.setattr(simulation, "MIN_DISTURBANCE", 0.0)
    with pytest.raises(InputError, match=r"^x0: the integration failed at t = 0 s \(LSODA: ") \
            as info:
        simulate(table1, speed=100.0, t_end=1.0, x0={"theta": 1e-300})
    assert "did not diverge" in str(info.value) and "\n" not in str(info.value)


def test_tolerances_are_checked(table1):
    for kw, name in (({"atol": 1e-320}, "atol"), ({"atol": 0.0}, "atol"),
                     ({"rtol": float("nan")}, "rtol")):
        with pytest.raises(InputError, match=f"^{name}: "):
            simulate(table1, speed=100.0, t_end=1.0, **kw)
    r = simulate(table1, speed=100.0, t_end=1.0, atol=1e-12)  # a small but sane one runs
    assert r.summary.status == "decaying" and r.t[-1] == pytest.approx(1.0, rel=1e-3)


def test_real_divergence_is_still_diverged(table1):
    from shimmylab import load_source

    gear = load_source("xiao2025-table1", options={"geometry": "small-angle"})
    r = simulate(gear, speed=200.0, t_end=20.0, dt=0.01)
    assert r.summary.status == "diverged" and 0 < r.summary.diverged_at_s < 20
    # the record reaches the divergence limit of the torsion angle (pi/2) where it stops
    assert np.max(np.abs(r.x[:, 1])) > 0.5 * np.pi / 2


# ------------------------------------------------------------ 5. runs too short to fit
def test_short_run_gives_no_growth_rate(table1):
    e = eigenvalues(table1, 100.0)
    slowest = float(np.max(e.eigenvalues.real))  # least damped mode: -3.77 1/s
    short = simulate(table1, speed=100.0, t_end=0.5, runway=parse_runway("bump:0.001:1"))
    s = short.summary
    assert s.status == "decaying"
    assert s.growth_rate_1_s is None
    assert s.fit_periods is not None and s.fit_periods < MIN_FIT_PERIODS
    long = simulate(table1, speed=100.0, t_end=3.0, runway=parse_runway("bump:0.001:1")).summary
    assert long.fit_periods >= MIN_FIT_PERIODS
    assert long.growth_rate_1_s == pytest.approx(slowest, rel=0.05)


@pytest.mark.parametrize("t_end", [1.0, 1.5, 2.0, 3.0, 5.0])
def test_growth_rate_when_given_is_the_eigenvalue(table1, t_end):
    """Whenever a bump response's growth rate is given, it is the least damped mode's."""
    slowest = float(np.max(eigenvalues(table1, 100.0).eigenvalues.real))
    s = simulate(table1, speed=100.0, t_end=t_end, runway=parse_runway("bump:0.001:1")).summary
    if s.growth_rate_1_s is not None:
        assert s.growth_rate_1_s == pytest.approx(slowest, rel=0.1)
    else:
        assert s.fit_periods < MIN_FIT_PERIODS


def test_simulation_md_quotes_the_short_run_rates(table1):
    """docs/simulation.md's growth rates against the fit length, as the runs give them."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "simulation.md").read_text()
    doc = " ".join(doc.split())
    slowest = float(np.max(eigenvalues(table1, 100.0).eigenvalues.real))
    assert f"against {slowest:.3f} 1/s for the least damped eigenvalue" in doc
    bump = parse_runway("bump:0.001:1")
    short = simulate(table1, speed=100.0, t_end=0.5, runway=bump).summary
    assert f"from {short.fit_periods} periods (`--t-end 0.5`" in doc
    for t_end in (1.0, 1.5, 3.0, 5.0):
        s = simulate(table1, speed=100.0, t_end=t_end, runway=bump).summary
        assert f"{s.growth_rate_1_s:.2f} from {s.fit_periods} ({t_end:g} s)" in doc


def test_short_run_cli_says_why(capsys):
    code, text, err = cli(capsys, "simulate", "--speed", "100", "--t-end", "0.5", "--runway",
                          "bump:0.001:1", "--quiet")
    assert code == 0, err
    first = text.splitlines()[0]
    assert "growth rate not estimated" in first and "--t-end" in first
    assert "-0.44" not in first
