"""What `simulate` reports, checked against the eigenvalues of A(V); its tolerance bounds and
argument checks.

1. Frequencies: a record's frequency is that of a mode of the modal fit, never the spacing of
   peaks that a creep (a real eigenvalue) or a beating mode moves; the eigenvalues come from
   ``np.linalg.eigvals`` of the linearisation, the limit cycle's from the collocation orbit.
2. Tolerances: ``rtol`` and ``atol`` beyond ``MAX_RTOL`` / ``MAX_ATOL`` are refused; at the
   bounds the verdict, rates and frequencies agree with the eigenvalues, beyond them not.
3. Arguments: a string, list, bool or mapping of the wrong kind is an InputError naming the
   argument; numpy scalars are numbers.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import shimmylab
from shimmylab import InputError, load_source
from shimmylab.cli import run
from shimmylab.linear.stability import linearise
from shimmylab.nonlinear import simulation as sim
from shimmylab.nonlinear.simulation import (
    MAX_ATOL,
    MAX_RTOL,
    MIN_FIT_PERIODS,
    NOISE_FLOOR,
    Runway,
    classify,
    parse_runway,
    primary_state,
    simulate,
)


def eig(gear, speed: float) -> np.ndarray:
    """The eigenvalues of A(V), independently of the engine's eigenvalue routine."""
    return np.linalg.eigvals(np.squeeze(linearise(gear)(float(speed))))


def oscillating(lam: np.ndarray) -> np.ndarray:
    """The oscillating eigenvalues (Im > 0), least damped first."""
    up = lam[lam.imag > 0]
    return up[np.argsort(-up.real)]


def hz(lam: complex) -> float:
    return float(lam.imag / (2 * np.pi))


# ------------------------------------------------- 1. the frequency is a mode's, not the peaks'
@pytest.fixture(scope="module")
def table2():
    return load_source("xiao2025-table2")


@pytest.mark.parametrize("t_end", [0.2, 2.0, 5.0])
def test_oscillation_on_a_creep_has_its_eigenvalue_frequency(table2, t_end):
    """xiao2025-table2 at 100 m/s: the slowest eigenvalue is real (-6.325 1/s), the 118.47 Hz
    mode decays at -105.6 1/s and rides on its creep for five peaks, whose spacing read
    127.38 Hz at every t_end. The frequency is the oscillating eigenvalue's; no rate (the
    peaks span 2 periods), and the record says the oscillation has died out."""
    lam = eig(table2, 100.0)
    assert np.max(lam.real) == pytest.approx(-6.325, abs=1e-3)  # the creep: real, slowest
    assert abs(lam[np.argmax(lam.real)].imag) == 0.0
    shimmy = oscillating(lam)[0]  # -105.6 + 744.39i
    r = simulate(table2, speed=100.0, t_end=t_end)
    s = r.summary
    assert s.status == "decaying"
    assert s.frequency_hz == pytest.approx(hz(shimmy), rel=1e-4)
    assert s.growth_rate_1_s is None and s.fit_periods < MIN_FIT_PERIODS
    # the oscillation ended within the record: no peak above the noise floor after it
    assert s.oscillation_end_s is not None and s.oscillation_end_s < 0.05
    k = primary_state(table2)
    th = r.x[:, k] - r.equilibrium[k]
    after = r.t > s.oscillation_end_s + (r.t[1] - r.t[0])  # past the last peak's sample
    i = np.nonzero(after[1:-1] & (th[1:-1] > th[:-2]) & (th[1:-1] >= th[2:])
                   & (th[1:-1] > NOISE_FLOOR * np.max(np.abs(th))))[0]
    assert i.size == 0


def test_longer_run_adds_no_peaks_and_the_cli_says_so(capsys, table2):
    short = simulate(table2, speed=100.0, t_end=0.2).summary
    long = simulate(table2, speed=100.0, t_end=5.0).summary
    assert long.fit_periods == short.fit_periods  # lengthening gives nothing more
    assert run(["simulate", "xiao2025-table2", "--speed", "100", "--t-end", "2",
                "--quiet"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "a longer run adds none" in first and "lengthen" not in first, first
    assert f"frequency {hz(oscillating(eig(table2, 100.0))[0]):.4g} Hz" in first, first
    assert "127.4" not in first


def test_creep_under_a_long_oscillation_is_listed_after_it():
    """A record built here: a creep exp(-t) with a 20 Hz oscillation decaying at -3 1/s on
    it, 60 periods. The rate and frequency are the oscillation's (they were the creep's:
    -1 1/s at 0 Hz), the creep is the other mode."""
    t = np.linspace(0.0, 3.0, 6001)
    w = 2 * np.pi * 20.0
    creep, osc = np.exp(-t), 0.3 * np.exp(-3 * t) * np.cos(w * t)
    rate = -np.exp(-t) + 0.3 * np.exp(-3 * t) * (-3 * np.cos(w * t) - w * np.sin(w * t))
    s = classify(t, np.column_stack([creep + osc, rate]), ["a", "a_dot"])
    assert s.status == "decaying" and s.fit_periods >= MIN_FIT_PERIODS
    assert s.growth_rate_1_s == pytest.approx(-3.0, rel=1e-6)
    assert s.frequency_hz == pytest.approx(20.0, rel=1e-6)
    assert len(s.modes) == 2 and s.modes[1].frequency_hz == 0.0
    assert s.modes[1].growth_rate_1_s == pytest.approx(-1.0, rel=1e-6)


@pytest.mark.parametrize("speed, t_end", [(148.0, 0.5), (155.0, 0.45)])
def test_short_run_status_is_the_slowest_eigenvalue_sign(table1, speed, t_end):
    """Two periods of beating modes: the slope of their peaks had the wrong sign (148 m/s:
    growing, 155 m/s: decaying); the modal fit's slowest mode has the eigenvalue's, and the
    frequency is that eigenvalue's."""
    slowest = oscillating(eig(table1, speed))[0]
    s = simulate(table1, speed=speed, t_end=t_end).summary
    assert s.status == ("growing" if slowest.real > 0 else "decaying")
    assert s.growth_rate_1_s is None
    assert s.frequency_hz == pytest.approx(hz(slowest), rel=1e-3)


def test_diverged_frequency_is_the_fastest_growing_eigenvalue(table1):
    """At 250 m/s the 25.0 and 14.4 Hz modes both grow: the peaks' spacing read 22.32 Hz,
    no mode's. The fit over the first half of the peaks gives the fastest-growing one."""
    fastest = oscillating(eig(table1, 250.0))[0]
    assert fastest.real > 0
    s = simulate(table1, speed=250.0, t_end=3.0).summary
    assert s.status == "diverged" and s.growth_rate_1_s is None
    assert s.frequency_hz == pytest.approx(hz(fastest), rel=1e-3)


def test_limit_cycle_frequency_is_the_orbits():
    """thota-5dof at 14 m/s: the cycle's last five peaks against the collocation orbit (the
    later half of the peaks, growth onto the cycle included, read 9.1423 Hz: 4.5e-4 off)."""
    from shimmylab.nonlinear.collocation import continue_collocation, orbit_at

    gear = load_source("thota-5dof")
    branch = continue_collocation(gear, 9.708345009, s_range=(9.0, 57.0))
    orbit = orbit_at(gear, branch, 14.0)
    s = simulate(gear, speed=14.0, t_end=30.0).summary
    assert s.status == "limit_cycle"
    assert s.frequency_hz == pytest.approx(1.0 / orbit.period, rel=5e-5)


# ------------------------------------------------------------------- 2. tolerance bounds
@pytest.mark.parametrize("kw, name", [({"rtol": 1.0}, "rtol"), ({"rtol": 0.1}, "rtol"),
                                      ({"rtol": 1e-3}, "rtol"), ({"rtol": 2 * MAX_RTOL}, "rtol"),
                                      ({"atol": 1.0}, "atol"), ({"atol": 1e-3}, "atol"),
                                      ({"atol": 2 * MAX_ATOL}, "atol")])
def test_loose_tolerances_are_refused(kw, name):
    with pytest.raises(InputError, match=f"^{name}: .*looser than") as info:
        shimmylab.load().simulate(speed=60, t_end=3, **kw)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("speed, t_end", [(60.0, 3.0), (100.0, 2.0), (148.0, 5.0),
                                          (155.0, 5.0)])
def test_at_the_bounds_the_rates_are_the_eigenvalues(table1, speed, t_end):
    """Both tolerances at their bounds: the verdict is the least damped eigenvalue's sign,
    its rate within 3 % and its frequency within 1 % (measured: 1.6 % and 0.05 % at most)."""
    slowest = oscillating(eig(table1, speed))[0]
    s = simulate(table1, speed=speed, t_end=t_end, rtol=MAX_RTOL, atol=MAX_ATOL).summary
    assert s.status == ("growing" if slowest.real > 0 else "decaying")
    assert s.growth_rate_1_s == pytest.approx(slowest.real, rel=0.03)
    assert s.frequency_hz == pytest.approx(hz(slowest), rel=0.01)


@pytest.mark.parametrize("speed, t_end, kw", [(60.0, 3.0, {"rtol": 1.0}),
                                              (155.0, 5.0, {"rtol": 1e-2}),
                                              (60.0, 3.0, {"atol": 1e-5})])
def test_beyond_the_bounds_the_answers_are_wrong(monkeypatch, table1, speed, t_end, kw):
    """With the bounds lifted, looser tolerances give a wrong verdict (rtol 1: growing, for
    a decaying gear) or rates far from the eigenvalue (rtol 1e-2: 42 %, atol 1e-5: 13 %)."""
    monkeypatch.setattr(sim, "MAX_RTOL", np.inf)
    monkeypatch.setattr(sim, "MAX_ATOL", np.inf)
    slowest = oscillating(eig(table1, speed))[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # LSODA's complaints at rtol 1
        s = simulate(table1, speed=speed, t_end=t_end, **kw).summary
    wrong_verdict = s.status != ("growing" if slowest.real > 0 else "decaying")
    wrong_rate = s.growth_rate_1_s is not None \
        and abs(s.growth_rate_1_s / slowest.real - 1) > 0.1
    assert wrong_verdict or wrong_rate, s


# ------------------------------------------------------------------- 3. argument checks
BAD_ARGUMENTS = [
    ({"speed": "60"}, "speed"), ({"speed": [60]}, "speed"), ({"speed": True}, "speed"),
    ({"speed": np.array([60.0])}, "speed"), ({"t_end": True}, "t_end"),
    ({"t_end": "2"}, "t_end"), ({"dt": "0.01"}, "dt"), ({"dt": True}, "dt"),
    ({"x0": {"theta": "0.01"}}, "x0 theta"), ({"x0": {"theta": True}}, "x0 theta"),
    ({"x0": [0, 0.01, 0, 0, 0]}, "x0"), ({"x0": {1: 0.01}}, "x0"),
    ({"impulse": {"theta_dot": np.bool_(True)}}, "impulse theta_dot"),
    ({"impulse": (("theta_dot", 0.5),)}, "impulse"),
    ({"runway": 5}, "runway"), ({"runway": [0.005, 5]}, "runway"),
    ({"runway": "sine:0.005"}, "runway"),
    ({"runway": Runway("sine", "0.005", 5.0)}, "runway AMPLITUDE"),  # type: ignore[arg-type]
    ({"runway": Runway("sine", 0.005, 0.0)}, "runway WAVELENGTH"),
    ({"runway": Runway("ramp", 0.005, 5.0)}, "runway"),
    ({"rtol": "1e-9"}, "rtol"), ({"atol": True}, "atol"),
]


@pytest.mark.parametrize("kw, name", BAD_ARGUMENTS)
def test_bad_arguments_name_the_argument(table1, kw, name):
    args = {"speed": 60.0, "t_end": 0.5, **kw}
    with pytest.raises(InputError) as info:
        simulate(table1, **args)
    message = str(info.value)
    assert message.startswith(f"{name}") and message[len(name)] in ": ", message
    assert "\n" not in message


def test_gear_simulate_checks_too():
    with pytest.raises(InputError, match="^speed: must be a finite number"):
        shimmylab.load().simulate(speed="60")
    with pytest.raises(InputError, match="^x0: must be a mapping"):
        shimmylab.load().simulate(speed=60, x0=[0, 0.01, 0, 0, 0])


def test_numpy_scalars_are_numbers(table1):
    base = simulate(table1, speed=60.0, t_end=0.5, x0={"theta": 0.01})
    for speed, t_end, value in ((np.float32(60), np.int64(1) / 2, np.float64(0.01)),
                                (np.int32(60), np.float16(0.5), np.float32(0.01))):
        r = simulate(table1, speed=speed, t_end=t_end, x0={"theta": value})
        assert r.speed_m_s == 60.0 and isinstance(r.speed_m_s, float)
        # the same run where the values are the same doubles (np.float32(0.01) is not 0.01)
        if float(value) == 0.01:
            np.testing.assert_array_equal(r.x, base.x)
        assert r.summary.status == base.summary.status


def test_runway_spec_string_is_the_parsed_runway(table1):
    spec = "sine:0.005:5"
    a = simulate(table1, speed=60.0, t_end=0.5, runway=spec)
    b = simulate(table1, speed=60.0, t_end=0.5, runway=parse_runway(spec))
    np.testing.assert_array_equal(a.x, b.x)
    assert a.summary == b.summary
