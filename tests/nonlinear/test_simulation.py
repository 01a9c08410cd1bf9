"""Time-domain simulation: against the linear eigenvalues, physical checks, ensembles."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab import eigenvalues, load_source
from shimmylab.linear.stability import linearisation
from shimmylab.models import Xiao2025
from shimmylab.nonlinear.simulation import (
    Runway,
    ensemble_field,
    integrate_ensemble,
    parse_runway,
    simulate,
)


def _eigen_start(gear, speed, size=1e-4):
    """Initial state along the least stable eigenvector (real part), torsion = size."""
    a = linearisation(gear)(np.array([speed]))[0]
    lam, vec = np.linalg.eig(a)
    i = int(np.argmax(np.where(lam.imag > 0, lam.real, -np.inf)))
    v = vec[:, i] / vec[1, i]
    names = gear.model.state_names
    return {n: float(size * v[k].real) for k, n in enumerate(names)}, lam[i]


@pytest.mark.parametrize("speed, status", [(60.0, "decaying"), (140.0, "decaying"),
                                           (160.0, "growing")])
def test_small_disturbance_matches_the_linear_eigenvalue(table1, speed, status):
    x0, lam = _eigen_start(table1, speed)
    r = simulate(table1, speed=speed, t_end=4.0, x0=x0)
    s = r.summary
    assert s.status == status
    assert s.growth_rate_1_s == pytest.approx(lam.real, rel=0.02)
    assert s.frequency_hz == pytest.approx(lam.imag / (2 * np.pi), rel=0.02)


def test_other_models_match_their_eigenvalues():
    gear = load_source("thota-5dof")
    e = eigenvalues(gear, 30.0)
    i = int(np.argmax(e.eigenvalues.real))
    r = simulate(gear, speed=30.0, t_end=6.0, x0={"psi": 1e-5})
    assert r.summary.status == "growing"
    assert r.summary.frequency_hz == pytest.approx(e.frequency_hz[i], rel=0.02)
    assert r.summary.growth_rate_1_s == pytest.approx(e.eigenvalues[i].real, rel=0.05)


def test_blow_up_stops_cleanly(table1):
    gear = load_source("xiao2025-table1", options={"geometry": "small-angle"})
    r = simulate(gear, speed=200.0, t_end=200.0, dt=0.01)
    assert r.summary.status == "diverged"
    t_stop = r.summary.diverged_at_s
    assert 0 < t_stop < 200 and r.t[-1] <= t_stop
    assert abs(r.x[-1, 1]) <= np.pi / 2 + 1e-9


def test_limit_cycle_status():
    """docs/simulation.md's caption of the 14 m/s run, to its last printed digit."""
    from pathlib import Path

    r = simulate(load_source("thota-5dof"), speed=14.0, t_end=30.0)
    assert r.summary.status == "limit_cycle"
    doc = (Path(__file__).resolve().parents[2] / "docs" / "simulation.md").read_text()
    shown = (f"amplitude {r.summary.amplitude['psi']:.4f} rad, "
             f"{r.summary.frequency_hz:.2f} Hz")
    assert shown == "amplitude 0.1087 rad, 9.14 Hz" and shown in doc.replace("\n", " ")


def test_impulse_is_a_jump_of_the_state(table1):
    a = simulate(table1, speed=80.0, t_end=0.5, dt=1e-3, impulse={"theta_dot": 0.2})
    b = simulate(table1, speed=80.0, t_end=0.5, dt=1e-3, x0={"theta_dot": 0.2})
    assert np.allclose(a.x, b.x)


def test_runway_forcing_frequency(table1):
    """A sinusoidal runway of wavelength L forces the stable gear at V/L."""
    runway = Runway("sine", 0.001, 10.0)
    r = simulate(table1, speed=50.0, t_end=6.0, dt=2e-3, runway=runway, x0={})
    assert r.summary.frequency_hz == pytest.approx(50.0 / 10.0, rel=0.01)
    # the bump input ends: afterwards the stable gear returns to rest
    bump = simulate(table1, speed=50.0, t_end=6.0, dt=2e-3, runway=parse_runway("bump:0.01:2"))
    assert bump.summary.status == "decaying"
    assert np.max(np.abs(bump.x[:100, 2])) > 100 * np.max(np.abs(bump.x[-100:, 2]))


def test_ensemble_matches_solve_ivp(table1):
    speeds = np.linspace(120, 170, 8)
    x0 = np.zeros((8, 5))
    x0[:, 1] = 0.01
    t = np.linspace(0, 1.0, 401)
    out, div = integrate_ensemble(ensemble_field(table1, speeds), x0, t, rtol=1e-9, atol=1e-12)
    assert np.all(np.isnan(div))
    for i in (0, 7):
        ref = simulate(table1, speed=speeds[i], t_end=1.0, dt=1.0 / 400, x0={"theta": 0.01})
        assert np.max(np.abs(out[:, i, :] - ref.x)) < 1e-6 * np.max(np.abs(ref.x))


def test_nonlinear_geometry_same_linearisation(table1):
    exact = Xiao2025().linear_coefficients(table1.values(), {"geometry": "exact"})
    small = Xiao2025().linear_coefficients(table1.values(), {"geometry": "small-angle"})
    for k in exact.coefficients:
        assert np.allclose(exact.coefficients[k], small.coefficients[k])
    f = table1.model.vector_field
    x = np.array([0.0, 0.3, 0.0, 0.0, 0.0])
    ex = f(x, 100.0, table1.values(), {**table1.options, "geometry": "exact"})
    sa = f(x, 100.0, table1.values(), {**table1.options, "geometry": "small-angle"})
    assert ex[2] == pytest.approx(100 * np.sin(0.3)) and sa[2] == pytest.approx(100 * 0.3)


@pytest.mark.parametrize("damper, sets", [("quadratic", ["Cq=50"]), ("coulomb", ["Tc=2"]),
                                          ("freeplay", ["b=0.01"])])
def test_damper_laws(damper, sets):
    gear = load_source("xiao2025-table1", sets=sets, options={"damper": damper})
    f = gear.model.vector_field
    p = gear.values()
    w = 0.5  # rad/s
    base = f(np.array([0, 0, 0, 0, 0.0]), 50.0, p, gear.options)
    x = np.array([0, 0, 0, 0, w])
    acc = f(x, 50.0, p, gear.options)
    lin = load_source("xiao2025-table1", sets=["Csh=0"])
    ref = lin.model.vector_field(x, 50.0, lin.values(), lin.options)
    torque = np.linalg.solve(np.array([[15, 0.15], [0.15, 1.0]]), [0, 1.0])
    extra = (acc - ref)[3:] / torque  # damper torque on theta, by the mass matrix
    expected = {"quadratic": -50 * w * np.sqrt(w ** 2 + 1e-6),
                "coulomb": -2 * np.tanh(w / 1e-2), "freeplay": -100 * w}[damper]
    assert extra[1] == pytest.approx(expected, rel=1e-9)
    assert np.allclose(base, 0)
    if damper == "freeplay":  # inside the dead band the torsion spring does nothing
        inside = f(np.array([0, 0.005, 0, 0, 0]), 0.0, p, gear.options)
        outside = f(np.array([0, 0.02, 0, 0, 0]), 0.0, p, gear.options)
        assert abs(inside[4]) < 0.02 * 5400 * 0.005
        assert outside[4] == pytest.approx(-5400 * 0.01 / (1 - 15 * 1e-4) * 1.0, rel=0.02)


def test_forced_response_is_not_a_limit_cycle(table1):
    """A gear stable to 151.6 m/s, driven at 100 m/s by a sine runway, is 'forced' at V/L;
    its free motion (forcing removed) decays, as its eigenvalues say."""
    r = simulate(table1, speed=100.0, t_end=2.0, runway=parse_runway("sine:0.005:5"))
    s = r.summary
    assert s.status == "forced"
    assert s.forced.forcing_frequency_hz == pytest.approx(100.0 / 5.0)
    assert s.forced.response_frequency_hz == pytest.approx(20.0, rel=0.01)
    assert s.forced.free_motion == "decaying"
    assert s.forced.linear_verdict == eigenvalues(table1, 100.0).verdict == "stable"
    assert s.forced.amplitude["theta"] > 0


def test_unstable_gear_under_forcing_still_grows(table1):
    r = simulate(table1, speed=160.0, t_end=2.0, runway=parse_runway("sine:0.005:5"))
    assert r.summary.status in ("growing", "limit_cycle", "diverged")
    assert r.summary.forced is not None
    assert r.summary.forced.linear_verdict == eigenvalues(table1, 160.0).verdict == "unstable"
    assert r.summary.forced.free_motion == r.summary.status


# ----------------------------------------------------------------- far out, runaway, V = 0
# the divergence limits, by their definition (an angle, unit rad: a quarter turn; any other
# state: 1e3 in its SI unit), written out here rather than read from the module
QUARTER_TURN = np.pi / 2


@pytest.mark.parametrize("given, state, limit", [
    ({"x0": {"theta": 3.0}}, "theta", "1.571 rad"),
    ({"x0": {"theta": 2.0}}, "theta", "1.571 rad"),
    ({"x0": {"theta": 1.6}}, "theta", "1.571 rad"),
    ({"x0": {"theta": -np.pi}}, "theta", "1.571 rad"),
    ({"x0": {"theta": 100.0}}, "theta", "1.571 rad"),
    ({"x0": {"theta": -1e6}}, "theta", "1.571 rad"),
    ({"impulse": {"theta": 4.0}}, "theta", "1.571 rad"),
    ({"x0": {"theta": np.nextafter(QUARTER_TURN, 4.0)}}, "theta", "1.571 rad"),
    ({"x0": {"y": 1e3}}, "y", "1000 m"),
    ({"x0": {"y": 1e300}}, "y", "1000 m"),
    ({"impulse": {"theta_dot": 1e200}}, "theta_dot", "1000 rad/s"),
    ({"impulse": {"theta_dot": -1e3}}, "theta_dot", "1000 rad/s")])
def test_start_beyond_the_limits_is_refused(table1, monkeypatch, given, state, limit):
    """A start at or past the divergence limits would stop as diverged at t = 0: no result.
    It is refused naming the argument, the state and its limit, before any work (neither
    the equilibrium nor an eigenvalue is computed)."""
    from shimmylab import InputError
    from shimmylab.nonlinear import simulation as sim

    def no_work(*_a, **_k):
        raise AssertionError("work done before the start was checked")

    monkeypatch.setattr(sim, "eigenvalues", no_work)
    monkeypatch.setattr(table1.model, "equilibrium", no_work)
    what = next(iter(given))
    with pytest.raises(InputError, match=f"^{what} {state}: an initial offset of ") as info:
        simulate(table1, speed=100.0, t_end=1.0, **given)
    text = str(info.value)
    assert "\n" not in text and f"divergence limit of {limit}" in text, text


def test_start_from_x0_and_impulse_names_both(table1):
    """x0 and impulse on one state add up: 1 + 1 rad is past the quarter turn."""
    from shimmylab import InputError

    with pytest.raises(InputError, match=r"^x0, impulse theta: an initial offset \(the sum "
                                         r"of both\) of 2 rad "):
        simulate(table1, speed=100.0, t_end=1.0, x0={"theta": 1.0}, impulse={"theta": 1.0})
    # opposite offsets cancel: a start at the equilibrium, inside the limits
    r = simulate(table1, speed=100.0, t_end=0.2, x0={"theta": 1.0}, impulse={"theta": -1.0})
    assert r.summary.status == "no_motion"


def test_start_just_inside_the_limits_runs(table1):
    """Just inside the limits a run starts: 1.5 rad decays at 100 m/s (stable there), and
    999 m runs away (the lateral rate passes 1e3 m/s) but only after t = 0."""
    # (0.6 s: over 0.2 s, less than five periods of its 11.5 Hz mode, it is too_short)
    r = simulate(table1, speed=100.0, t_end=0.6, x0={"theta": 1.5})
    assert r.t.size > 1 and r.summary.diverged_at_s is None
    assert eigenvalues(table1, 100.0).verdict == "stable" and r.summary.status == "decaying"
    r = simulate(table1, speed=100.0, t_end=0.2, x0={"y": 999.0})
    assert r.summary.status == "diverged" and r.summary.diverged_at_s > 0.0


@pytest.mark.parametrize("args", [["--x0", "theta=2"], ["--x0", "theta=1.6"],
                                  ["--x0", "y=1e3"], ["--x0", "y=1e300"],
                                  ["--impulse", "theta_dot=1e200"]])
def test_start_beyond_the_limits_cli_writes_nothing(capsys, tmp_path, args):
    from shimmylab.cli import run

    out = tmp_path / "big.csv"
    code = run(["simulate", "--speed", "100", *args, "--out", str(out), "--quiet"])
    stdout, err = capsys.readouterr()
    assert code == 2 and stdout == "" and err.count("\n") == 1, err
    state = args[1].split("=")[0]
    assert err.startswith(f"error: {args[0]} {state}: an initial offset ") and not out.exists()
    assert "divergence limit" in err and "diverged (stopped" not in err


@pytest.mark.parametrize("amplitude", [1e300, 1e20])
def test_runaway_runway_input_is_refused_promptly(table1, amplitude):
    """A runway whose lateral velocity (2 pi A V / L: 3e22 m/s and more) would carry the gear
    past its range within the smallest step is refused at once: it is the input, not a
    divergence of the gear (see test_simulation_verdicts.py)."""
    import time

    from shimmylab import InputError

    t0 = time.perf_counter()
    with pytest.raises(InputError, match="^runway AMPLITUDE: "):
        simulate(table1, speed=50.0, t_end=1.0, runway=Runway("sine", amplitude, 1.0))
    assert time.perf_counter() - t0 < 10.0


def test_moderate_runway_is_not_cut_short(table1):
    # the runaway guards never bind on a normal forced response
    r = simulate(table1, speed=50.0, t_end=2.0, runway=Runway("sine", 0.01, 5.0))
    assert r.summary.status != "diverged" and r.t[-1] == pytest.approx(2.0, rel=1e-3)


@pytest.mark.parametrize("source", ["thota-5dof", "thota-7dof"])
def test_speed_zero_on_a_model_with_inverse_speed_terms(source):
    from shimmylab import InputError

    with pytest.raises(InputError, match="1/V terms and is not defined at V = 0; use V > 0"):
        simulate(load_source(source), speed=0.0, t_end=0.1)


def test_non_finite_offsets_are_refused(table1):
    from shimmylab import InputError

    with pytest.raises(InputError, match="^x0 theta: must be a finite number"):
        simulate(table1, speed=50.0, x0={"theta": float("nan")})


@pytest.mark.parametrize("text, field", [("sine:0.01:0", "WAVELENGTH"), ("bump:0.01:-1", "LENGTH")])
def test_runway_names_the_field_as_written(text, field):
    from shimmylab import InputError
    from shimmylab.nonlinear.simulation import parse_runway

    with pytest.raises(InputError, match=rf"^runway {field}: must be positive"):
        parse_runway(text)


def test_rate_and_displacement_offsets_are_not_bounded_by_pi(table1):
    """A rate of 4 rad/s or a displacement of 4 m is a start: their limit is 1e3, not the
    quarter turn of an angle."""
    for x0 in ({"theta_dot": 4.0}, {"y": 4.0}):
        assert simulate(table1, speed=100.0, t_end=0.2, x0=x0).summary is not None


def test_rig_impact_beyond_the_limits_names_impact(table1, tmp_path):
    """The rig's impact is an impulse on the torsion rate: past its limit (1e3 rad/s) it is
    refused naming impact (not simulate's impulse), before any run, nothing written."""
    from shimmylab import InputError
    from shimmylab.testbench.rig import rig_campaign

    out = tmp_path / "rig"
    with pytest.raises(InputError, match=r"^impact: 1000 is at or beyond the divergence limit "
                                         r"of theta_dot \(1000 in SI units\)"):
        rig_campaign(table1, out, speeds=(10.0,), impact=1e3, duration=0.5)
    assert not out.exists()
