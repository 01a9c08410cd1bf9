"""`simulate` under runway inputs: the linear verdict of a forced run, runway content too
fast to integrate, and a runway that starts drifting sideways at a constant velocity.

Each answer is checked by an independent route: the eigenvalues
(:func:`shimmylab.linear.stability.eigenvalues`), the crossing speed
(:func:`shimmylab.linear.stability.critical_speeds`), the steady state of the vector field
found by a root finder, or the message of the guard against the work it counted.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from clirun import cli
from scipy.optimize import fsolve

from shimmylab import InputError, load_source
from shimmylab.linear.stability import critical_speeds, eigenvalues
from shimmylab.nonlinear import simulation
from shimmylab.nonlinear.simulation import (
    MIN_FIT_PERIODS,
    RUNWAY_WORK_ALLOWANCE,
    RUNWAY_WORK_PER_PERIOD,
    Runway,
    parse_runway,
    simulate,
)


# -------------------------------------------- 1. the linear verdict of a forced run: 3-way
@pytest.fixture(scope="module")
def vcr():
    """The seed gear's first crossing speed (151.6 m/s), where an eigenvalue is on the axis."""
    return float(critical_speeds(load_source("xiao2025-table1")).critical_speed_m_s)


def test_forced_run_at_the_crossing_is_marginal(table1, vcr):
    e = eigenvalues(table1, vcr)
    assert e.verdict == "marginal" and not e.stable  # on the axis to rounding
    assert np.min(np.abs(e.eigenvalues.real)) <= e.axis_tol_1_s
    r = simulate(table1, speed=vcr, t_end=2.0, runway=parse_runway("sine:0.005:5"))
    f = r.summary.forced
    assert f is not None and f.linear_verdict == e.verdict == "marginal"
    assert r.summary.to_dict()["forced"]["linear_verdict"] == "marginal"


@pytest.mark.parametrize("speed", [100.0, 160.0])
def test_forced_run_verdict_is_the_eigenvalues(table1, speed):
    r = simulate(table1, speed=speed, t_end=1.0, runway=parse_runway("sine:0.005:5"))
    assert r.summary.forced.linear_verdict == eigenvalues(table1, speed).verdict


def test_cli_prints_marginal_not_unstable(capsys, vcr):
    code, text, err = cli(capsys, "simulate", "--speed", repr(vcr), "--t-end", "2",
                          "--runway", "sine:0.005:5", "--quiet")
    assert code == 0, err
    last = text.splitlines()[-1]
    assert last.endswith("linear stability at this speed: marginal"), last
    code, text, err = cli(capsys, "simulate", "--speed", repr(vcr), "--t-end", "2",
                          "--runway", "sine:0.005:5", "--quiet", "--json")
    assert code == 0, err
    assert json.loads(text)["forced"]["linear_verdict"] == "marginal"


# -------------------------------------------- 2. runway content too fast to integrate
class _Fast:
    """A user's runway input (not a Runway): a 1e9 Hz lateral vibration of 1 mm."""

    frequency_hz = 1e9

    def velocity(self, t, speed):
        w = 2 * np.pi * self.frequency_hz
        return 1e-3 * w * np.cos(w * np.asarray(t))


def _guard_message(gear, **kw):
    with pytest.raises(InputError) as info:
        simulate(gear, **kw)
    text = str(info.value)
    assert "\n" not in text
    return text


def _budget(gear, speed):
    """The evaluations the guard allows per second of simulated time, by its definition."""
    fastest = float(np.max(np.abs(eigenvalues(gear, speed).eigenvalues))) / (2 * math.pi)
    return RUNWAY_WORK_PER_PERIOD * fastest


def test_fast_user_runway_is_refused_by_the_work_budget(table1, monkeypatch):
    calls = []
    real = _Fast.velocity
    monkeypatch.setattr(_Fast, "velocity", lambda self, t, v: calls.append(t) or real(self, t, v))
    text = _guard_message(table1, speed=100.0, t_end=5.0, runway=_Fast())
    assert text.startswith("runway: ")
    assert "faster than the integrator can follow" in text
    # refused as soon as the work exceeds the allowance plus the budget for the time reached
    # (1e9 Hz: a fraction of a nanosecond), not after the 5 s of the run; the evaluation
    # that exceeds it is refused before it evaluates the input
    reached = max(float(np.max(t)) for t in calls)
    assert reached < 1e-6
    assert RUNWAY_WORK_ALLOWANCE <= len(calls) <= RUNWAY_WORK_ALLOWANCE \
        + _budget(table1, 100.0) * reached + 1


def test_fast_builtin_sine_is_refused_naming_its_wavelength(table1):
    # V / wavelength = 100 / 1e-7 = 1e9 Hz; the wavelength passes the older guard (its 1e-9 s
    # per wavelength is more than RUNWAY_MIN_STEPS of the smallest steps)
    runway = parse_runway("sine:0.005:1e-7")
    assert runway.length / 100.0 > simulation.RUNWAY_MIN_STEPS * simulation.MIN_STEP * 1.0
    text = _guard_message(table1, speed=100.0, t_end=1.0, runway=runway)
    assert text.startswith("runway WAVELENGTH: ") and "1e+09 Hz" in text


def test_fast_runway_cli_is_one_line_and_writes_nothing(capsys, tmp_path):
    out = tmp_path / "x.csv"
    code, stdout, err = cli(capsys, "simulate", "--speed", "100", "--t-end", "1", "--runway",
                            "sine:0.005:1e-7", "--out", str(out), "--quiet")
    assert code == 2 and stdout == "" and err.count("\n") == 1, err
    assert err.startswith("error: --runway WAVELENGTH: ") and not out.exists()


def test_budget_is_far_above_what_a_normal_runway_needs(table1, monkeypatch):
    """A forced run at 20 Hz (and one at 10 times the fastest mode) counts its evaluations:
    they are well within the budget, so the guard changes nothing there."""
    import scipy.integrate

    real = scipy.integrate.solve_ivp
    counted: list[tuple[int, float]] = []

    def counting(fun, span, *a, **kw):
        n = [0]

        def f(t, x):
            n[0] += 1
            return fun(t, x)

        sol = real(f, span, *a, **kw)
        counted.append((n[0], float(span[1])))
        return sol

    monkeypatch.setattr(scipy.integrate, "solve_ivp", counting)
    fastest = _budget(table1, 100.0) / RUNWAY_WORK_PER_PERIOD
    for wavelength, t_end in ((5.0, 2.0), (100.0 / (10 * fastest), 0.6)):
        counted.clear()
        r = simulate(table1, speed=100.0, t_end=t_end, runway=Runway("sine", 0.005, wavelength))
        assert r.summary.status == "forced"
        n, span = counted[0]  # the forced run (then the free run, without a runway)
        assert n < 0.2 * (RUNWAY_WORK_ALLOWANCE + _budget(table1, 100.0) * span)


# -------------------------------------------- 3. a runway that starts drifting sideways
class _Drift:
    """The runway moves sideways at a constant ``v`` [m/s] from ``t0``: y_g = v (t - t0)."""

    def __init__(self, v: float, t0: float = 0.0):
        self.v, self.t0 = v, t0

    def velocity(self, t, speed):
        return np.where(np.asarray(t) >= self.t0, self.v, 0.0)


def _forced_steady_state(gear, speed, v):
    """The state where every rate vanishes under the constant runway velocity ``v``."""
    p, opts = gear.values(), gear.options
    eq = gear.model.equilibrium(p, opts, speed=speed)[0]
    return fsolve(lambda x: gear.model.vector_field(x, speed, p, opts, ground=v), eq,
                  xtol=1e-13) - eq


@pytest.mark.parametrize("t_end", [1.0, 2.0, 5.0])
def test_drifting_runway_settles_to_the_forced_steady_state(table1, t_end):
    """The gear tracks the drifting runway at a steady deflection (the wheel steered by
    asin(v/V)): the motion about that steady state decays at the least damped eigenvalue's
    rate; it is neither a limit cycle nor a slow decay toward the unforced equilibrium."""
    v, speed = 0.1, 100.0
    steady = _forced_steady_state(table1, speed, v)
    k = table1.model.state_names.index("theta")
    assert steady[k] == pytest.approx(math.asin(v / speed), rel=1e-9)  # V sin(theta) = v
    s = simulate(table1, speed=speed, t_end=t_end, runway=_Drift(v)).summary
    assert s.status in ("decaying", "at_rest")
    for name, value in s.offset.items():  # the level it settles to is the steady state
        i = table1.model.state_names.index(name)
        assert value == pytest.approx(steady[i], rel=0.02)
    assert s.offset["theta"] == pytest.approx(math.asin(v / speed), rel=0.02)
    if s.status == "decaying" and s.fit_periods >= MIN_FIT_PERIODS:
        # the motion about the steady state is the free decay from the unforced equilibrium
        # to it (the model is linear in the runway velocity, and near-linear at 1e-3 rad)
        free = simulate(table1, speed=speed, t_end=t_end,
                        x0=dict(zip(table1.model.state_names, -steady, strict=True))).summary
        assert free.status == "decaying" and not free.offset
        assert s.growth_rate_1_s == pytest.approx(free.growth_rate_1_s, rel=0.05)
        slowest = float(np.max(eigenvalues(table1, speed).eigenvalues.real))
        assert s.growth_rate_1_s == pytest.approx(slowest, rel=0.1)
    assert t_end < 5.0 or s.status == "at_rest"  # by 5 s it has stopped, at that offset


def test_drifting_runway_cli_names_the_steady_offset(capsys, tmp_path):
    """Through the command line: the runway is a library input, so the CLI is checked on the
    summary it prints from the library's answer."""
    import shimmylab.cli.nonlinear as cmd

    gear = load_source("xiao2025-table1")
    s = simulate(gear, speed=100.0, t_end=2.0, runway=_Drift(0.1)).summary
    line = cmd._status_line("gear", 100.0, s, dict(zip(gear.model.state_names,
                                                       gear.model.state_units, strict=True)))
    assert "decaying" in line and "steady offset" in line
    assert f"theta {s.offset['theta']:.4g} rad" in line
    assert f"growth rate {s.growth_rate_1_s:.4g} 1/s" in line


def test_simulation_md_quotes_the_drifting_runway(table1):
    """docs/simulation.md's numbers of the drifting runway, as the runs give them."""
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[2] / "docs" / "simulation.md").read_text()
    doc = " ".join(doc.split())
    v, speed = 0.1, 100.0
    steady = _forced_steady_state(table1, speed, v)
    s = simulate(table1, speed=speed, t_end=2.0, runway=_Drift(v)).summary
    free = simulate(table1, speed=speed, t_end=2.0,
                    x0=dict(zip(table1.model.state_names, -steady, strict=True))).summary
    slowest = float(np.max(eigenvalues(table1, speed).eigenvalues.real))
    o = s.offset
    assert (f"`decaying` about theta {o['theta']:.3f} rad, y {o['y']:.2g} m, Delta "
            f"{o['Delta']:.2g} m (the forced steady state, to 0.1 %), at "
            f"{s.growth_rate_1_s:.2f} 1/s after 2 s (the free decay from the equilibrium to "
            f"that state gives {free.growth_rate_1_s:.2f}, the least damped eigenvalue "
            f"{slowest:.2f})") in doc
    for name, value in o.items():
        assert value == pytest.approx(steady[table1.model.state_names.index(name)], rel=1e-3)
    assert simulate(table1, speed=speed, t_end=3.0, runway=_Drift(v)).summary.status \
        == "at_rest"


# -------------------------------------------- 4. a runway given to a model without one
@pytest.mark.parametrize("source", ["thota-5dof", "thota-7dof", "somieski1997"])
def test_runway_on_a_model_without_runway_input_is_refused(source):
    gear = load_source(source)
    assert not gear.model.system_info(gear.options).ground  # the equations have no input
    with pytest.raises(InputError, match="^runway: .*has no runway input") as info:
        simulate(gear, speed=30.0, t_end=1.0, runway=parse_runway("bump:0.01:1"))
    assert "\n" not in str(info.value)
    with pytest.raises(InputError, match="^runway: "):  # a user's input object too
        simulate(gear, speed=30.0, t_end=1.0, runway=_Drift(0.1))


def test_runway_on_a_model_without_runway_input_cli(capsys, tmp_path):
    out = tmp_path / "x.csv"
    code, stdout, err = cli(capsys, "simulate", "thota-5dof", "--speed", "30", "--runway",
                            "bump:0.01:1", "--out", str(out), "--quiet")
    assert code == 2 and stdout == "" and err.count("\n") == 1, err
    assert err.startswith("error: --runway: ") and "no runway input" in err
    assert not out.exists()
    # the seed model has one, and moves under it
    gear = load_source("xiao2025-table1")
    assert gear.model.system_info(gear.options).ground
    s = simulate(gear, speed=30.0, t_end=1.0, runway=parse_runway("bump:0.01:1")).summary
    assert s.status != "no_motion"
