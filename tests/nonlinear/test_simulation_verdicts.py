"""What `simulate` says a response did: at rest, no motion, failed inputs, short runs.

Each verdict is checked against the time series itself or the linear eigenvalues
(:func:`shimmylab.linear.stability.eigenvalues`), not against numbers copied from a run.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest
from clirun import cli

from shimmylab import InputError
from shimmylab.linear.stability import eigenvalues
from shimmylab.nonlinear.simulation import (
    CYCLE_MIN_OSCILLATION,
    MIN_DISTURBANCE,
    MIN_FIT_PERIODS,
    classify,
    parse_runway,
    simulate,
)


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
    assert "limit cycle" not in first and "Hz" not in first and "growth rate" not in first
    assert ": at rest (" in first and "comes to rest" in first and "_" not in first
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
    assert ": no motion (" in first and "growth rate" not in first and "decaying" not in first
    assert "_" not in first  # words for people; the machine value no_motion is --json's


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


# ------------------------------------------------ 6. beating modes: the rate of one mode
def _upper(e):
    """The eigenvalues with Im >= 0 (each oscillatory mode once)."""
    return e.eigenvalues[e.eigenvalues.imag >= 0]


def _nearest(e, frequency_hz):
    """The eigenvalue whose frequency is nearest ``frequency_hz``."""
    lam = _upper(e)
    return lam[int(np.argmin(np.abs(lam.imag / (2 * np.pi) - frequency_hz)))]


@pytest.mark.parametrize("speed", [100.0, 120.0])
def test_beating_record_gives_the_least_damped_mode(table1, speed):
    """The default run's shimmy angle holds the 11.5 and 23 Hz modes: the peak fit mixed
    them (-4.891 1/s at 19.89 Hz at 100 m/s, no mode there; -2.782 at 12.11 Hz at 120,
    the 23 Hz mode's rate at the 12 Hz mode's frequency). The modal fit gives the least
    damped eigenvalue, at its own frequency, and the other mode found is the other
    eigenvalue."""
    e = eigenvalues(table1, speed)
    slowest = e.eigenvalues[int(np.argmax(e.eigenvalues.real))]
    s = simulate(table1, speed=speed, t_end=2.0).summary
    assert s.status == "decaying"
    assert s.growth_rate_1_s == pytest.approx(slowest.real, rel=0.01)
    assert s.frequency_hz == pytest.approx(abs(slowest.imag) / (2 * np.pi), rel=0.01)
    assert len(s.modes) == 2 and s.fit_residual < 1e-3
    for m in s.modes:  # each mode found is an eigenvalue of the linearisation
        lam = _nearest(e, m.frequency_hz)
        assert m.frequency_hz == pytest.approx(lam.imag / (2 * np.pi), rel=0.01)
        assert m.growth_rate_1_s == pytest.approx(lam.real, rel=0.02)
    assert s.modes[0].growth_rate_1_s > s.modes[1].growth_rate_1_s  # slowest first


def test_beating_record_cli_names_both_modes(capsys, table1):
    e = eigenvalues(table1, 100.0)
    code, text, err = cli(capsys, "simulate", "--speed", "100", "--t-end", "2", "--quiet")
    assert code == 0, err
    first = text.splitlines()[0]
    lam = sorted(_upper(e), key=lambda v: -v.real)[:2]  # least damped, then the next
    assert f"growth rate {lam[0].real:.4g} 1/s, frequency {lam[0].imag / 2 / np.pi:.4g} Hz" \
        in first, first
    assert f"{lam[1].real:.4g} 1/s at {lam[1].imag / 2 / np.pi:.4g} Hz" in first, first
    assert "19.89" not in first


# where the 10 % promise of docs/simulation.md is checked: presets x speeds x run lengths
PROMISE_CASES = [("xiao2025-table1", 60.0, 2.0), ("xiao2025-table1", 100.0, 5.0),
                 ("xiao2025-table1", 120.0, 5.0), ("xiao2025-table1", 148.0, 2.0),
                 ("xiao2025-table1", 155.0, 2.0), ("thota-5dof", 60.0, 5.0),
                 ("thota-7dof", 60.0, 5.0), ("somieski1997", 80.0, 1.0)]


@pytest.mark.parametrize("source, speed, t_end", PROMISE_CASES)
def test_growth_rate_wherever_printed_is_an_eigenvalue(source, speed, t_end):
    """The promise of docs/simulation.md: a printed growth rate is within 10 % of the real
    part of the eigenvalue at the printed frequency; that is the least damped eigenvalue
    wherever the least damped mode moves the shimmy angle (every preset here but
    thota-7dof, whose least damped mode, at 15.5 Hz, barely moves it)."""
    from shimmylab import load_source

    gear = load_source(source)
    e = eigenvalues(gear, speed)
    s = simulate(gear, speed=speed, t_end=t_end).summary
    assert s.growth_rate_1_s is not None  # each case prints one
    lam = _nearest(e, s.frequency_hz)
    assert s.frequency_hz == pytest.approx(lam.imag / (2 * np.pi), rel=0.01)
    assert s.growth_rate_1_s == pytest.approx(lam.real, rel=0.1)
    if source != "thota-7dof":
        assert lam.real == pytest.approx(float(np.max(e.eigenvalues.real)), rel=1e-12)


def test_modal_fit_recovers_a_known_sum_of_damped_modes():
    """Two damped sines and a decaying real exponential, built here: the fit gives their
    exponents, shares and no residual; a weak third sine (share below MODE_MIN_SHARE) is
    not listed."""
    from shimmylab.nonlinear.simulation import MODE_MIN_SHARE, modal_fit

    t = np.linspace(0.0, 2.0, 2000)  # MODE_MAX_SAMPLES: not decimated
    a = np.exp(-4.9 * t) * np.cos(2 * np.pi * 11.5 * t)
    b = 0.6 * np.exp(-3.8 * t) * np.sin(2 * np.pi * 23.0 * t + 0.3)
    c = 0.3 * np.exp(-10.0 * t)
    weak = 0.02 * np.exp(-1.0 * t) * np.cos(2 * np.pi * 40.0 * t)
    x = np.column_stack([a + b + c + weak, 2 * a - b])
    modes, residual = modal_fit(t, x, primary=0)
    assert residual < 1e-8
    found = {round(m.frequency_hz, 6): m for m in modes}
    assert set(found) == {0.0, 11.5, 23.0}
    for f, rate in ((11.5, -4.9), (23.0, -3.8), (0.0, -10.0)):
        assert found[f].growth_rate_1_s == pytest.approx(rate, rel=1e-8)
    power = np.mean(x[:, 0] ** 2)
    assert found[23.0].share == pytest.approx(np.mean(b ** 2) / power, rel=1e-6)
    assert np.mean(weak ** 2) / power < MODE_MIN_SHARE
    assert [m.growth_rate_1_s for m in modes] == sorted((m.growth_rate_1_s for m in modes),
                                                        reverse=True)


def test_record_that_is_no_sum_of_modes_gets_no_rate(capsys):
    """Decaying noise (a fixed seed) has peaks but no modes: the fit leaves most of it
    unexplained, and no rate is given; the CLI says why."""
    import shimmylab.cli.nonlinear as cmd
    from shimmylab.nonlinear.simulation import MODE_MIN_SHARE

    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.0, 4001)
    x = (np.exp(-t) * rng.standard_normal(t.size))[:, None]
    s = classify(t, x, ["theta"])
    assert s.status == "decaying" and s.fit_periods >= MIN_FIT_PERIODS
    assert s.fit_residual ** 2 >= MODE_MIN_SHARE
    assert s.growth_rate_1_s is None and s.modes == ()
    line = cmd._status_line("noise", 1.0, s, {"theta": "rad"})
    assert "not a sum of damped modes" in line
    # a fit that explains the record but whose modes each carry too little of the shimmy
    # state is not called "no sum of modes" (that would state a residual the fit did not have)
    import dataclasses

    good = dataclasses.replace(s, fit_residual=0.5 * MODE_MIN_SHARE ** 0.5)
    line = cmd._status_line("weak", 1.0, good, {"theta": "rad"})
    assert "not a sum of damped modes" not in line
    assert f"no mode of the modal fit carries {MODE_MIN_SHARE:g} of the shimmy" in line


def test_simulation_md_quotes_the_modal_fit(capsys):
    """docs/simulation.md's modal-fit line at 100 m/s and its nonlinear example, as run."""
    from pathlib import Path

    from shimmylab import load_source

    doc = " ".join((Path(__file__).resolve().parents[2] / "docs" / "simulation.md")
                   .read_text().split())
    code, text, err = cli(capsys, "simulate", "--speed", "100", "--t-end", "2", "--quiet")
    assert code == 0, err
    shown = text.splitlines()[0].split(": ", 1)[1]
    assert f"`{shown}`" in doc, shown
    gear = load_source("thota-5dof")
    s = simulate(gear, speed=30.0, t_end=10.0).summary
    lam = float(np.max(eigenvalues(gear, 30.0).eigenvalues.real))
    assert f"10 s: {s.growth_rate_1_s:.3f} 1/s against the eigenvalue's {lam:.3f})" in doc
