"""The amplitude limit of a limit-cycle branch is a stopping rule, and only that.

``--amplitude-max 1e3`` once scaled the first orbit's amplitude and every step: two branches
of thota-5dof over [12.5, 48.4] and [10.8, 32.5] m/s, neither from its Hopf point, and with
1e4 "no orbit found near the Hopf point", all exit 0. The branch is checked against
AUTO-07p's (tests/data/auto/cycles_thota-5dof.csv, an independent code and equations written
independently), as in tests/validation/test_auto_reference.py.
"""

from __future__ import annotations

import csv
import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from shimmylab import load_source
from shimmylab.cli import run
from shimmylab.errors import InputError
from shimmylab.nonlinear.collocation import (
    AMPLITUDE_OVERSHOOT,
    check_amplitudes,
    continue_collocation,
)
from shimmylab.nonlinear.orbits import bifurcation, continue_orbits

AUTO = Path(__file__).resolve().parents[1] / "data" / "auto"
#: continuation's orbits against AUTO's branch, interpolated (as BRANCH_RTOL there)
BRANCH_RTOL = 1e-5


@cache
def gear5():
    return load_source("thota-5dof")


@cache
def auto_branch():
    """AUTO's branch: (speed, amplitude, period) splines and the Hopf points."""
    from scipy.interpolate import CubicSpline

    def rows(name):
        lines = (AUTO / name).read_text().splitlines()
        return list(csv.DictReader(ln for ln in lines if not ln.startswith("#")))

    cyc = rows("cycles_thota-5dof.csv")
    v = np.array([float(r["speed_m_s"]) for r in cyc])
    amp = np.array([float(r["amplitude_rad"]) for r in cyc])
    period = np.array([float(r["period_s"]) for r in cyc])
    hopf = [float(r["speed_m_s"]) for r in rows("hopf_thota-5dof.csv")]
    return v, CubicSpline(v, amp ** 2), CubicSpline(v, period), amp.max(), hopf


def assert_on_auto_branch(speed, amplitude, period, least=10):
    v, amp2, per, _top, _hopf = auto_branch()
    inside = (speed > v[0]) & (speed < v[-1]) & (amplitude > 1e-3)
    assert inside.sum() >= least
    assert amplitude[inside] == pytest.approx(np.sqrt(amp2(speed[inside])), rel=BRANCH_RTOL)
    assert period[inside] == pytest.approx(per(speed[inside]), rel=BRANCH_RTOL)


@pytest.mark.parametrize("amplitude_max", [0.3, 3.0])
def test_the_branch_does_not_depend_on_a_limit_it_never_reaches(amplitude_max):
    """The default limit and a large one: the same branch, AUTO's, Hopf point to Hopf point."""
    _v, _amp2, _per, top, hopf = auto_branch()
    result = bifurcation(gear5(), start=9.0, stop=57.0, steps=1000, amplitude_max=amplitude_max)
    assert len(result.branches) == 1
    (b,) = result.branches
    assert b.hopf_speed_m_s == pytest.approx(hopf[1], rel=1e-8)
    assert b.speed[0] == pytest.approx(hopf[1], rel=1e-6)       # starts at its Hopf point
    assert b.end == "reached the equilibrium"
    assert b.joins_hopf_m_s == pytest.approx(hopf[2], rel=1e-8)  # ends at the other one
    assert b.speed[-1] == pytest.approx(hopf[2], rel=1e-3)
    assert b.amplitude.max() == pytest.approx(top, rel=1e-4) and b.stable.all()
    assert_on_auto_branch(b.speed, b.amplitude, b.period)
    default = bifurcation(gear5(), start=9.0, stop=57.0, steps=1000).branches[0]
    # the limit is never reached: the continuation takes the very same steps
    assert np.array_equal(b.speed, default.speed)
    assert np.array_equal(b.amplitude, default.amplitude)


@pytest.mark.parametrize("method", ["collocation", "shooting"])
def test_a_limit_reached_stops_the_branch_within_a_tenth_of_it(method):
    """amplitude_max = 0.05 rad, below the branch's 0.117: the branch up to there, AUTO's."""
    _v, _amp2, _per, _top, hopf = auto_branch()
    steps = 200 if method == "collocation" else 30
    b = continue_orbits(gear5(), hopf[1], amplitude_max=0.05, steps=steps,
                        speed_range=(9.0, 57.0), method=method)
    assert b.end == "amplitude cap"
    assert b.speed[0] == pytest.approx(hopf[1], rel=1e-6)
    # the step is cut at AMPLITUDE_OVERSHOOT of the limit, predicted from the amplitude's rate
    # (a secant or tangent: a little more may come out)
    assert 0.05 < b.amplitude[-1] <= 0.05 * (AMPLITUDE_OVERSHOOT + 0.05)
    assert np.all(b.amplitude[:-1] <= 0.05)
    if method == "collocation":
        assert_on_auto_branch(b.speed, b.amplitude, b.period, least=5)
        full = continue_orbits(gear5(), hopf[1], amplitude_max=3.0, steps=steps,
                               speed_range=(9.0, 57.0), method=method)
        # until a step is cut for the limit (if one is), the very same steps
        differ = np.flatnonzero(b.speed != full.speed[:len(b.speed)])
        same = int(differ[0]) if differ.size else len(b.speed)
        assert same >= 5 and np.array_equal(b.amplitude[:same], full.amplitude[:same])
    else:
        v, amp2, per, _t, _h = auto_branch()
        inside = (b.speed > v[0]) & (b.amplitude > 1e-3)
        assert inside.sum() >= 3
        assert b.amplitude[inside] == pytest.approx(np.sqrt(amp2(b.speed[inside])),
                                                    rel=BRANCH_RTOL)


@pytest.mark.parametrize("value", [3.2, 1e3, 1e4, math.inf, -1.0, 0.0])
def test_an_amplitude_limit_beyond_half_a_turn_is_refused(value):
    with pytest.raises(InputError, match=r"^amplitude_max: "):
        bifurcation(gear5(), start=9.0, stop=57.0, amplitude_max=value)
    with pytest.raises(InputError, match=r"^amplitude_max: "):
        continue_orbits(gear5(), 9.708345009, amplitude_max=value, method="shooting")
    with pytest.raises(InputError, match=r"^amplitude_max: "):
        continue_collocation(gear5(), 9.708345009, amplitude_max=value)


def test_an_amplitude_limit_at_the_first_orbit_is_refused():
    with pytest.raises(InputError, match=r"^amplitude_max: .*first orbit"):
        continue_orbits(gear5(), 9.708345009, amplitude_max=1e-3, amplitude_min=1e-3)
    # the largest one allowed: pi
    b = continue_orbits(gear5(), 9.708345009, amplitude_max=math.pi, steps=3)
    assert len(b.speed) == 3 and b.end == "step limit"


def test_cli_refuses_amplitude_max_above_pi(capsys):
    code = run(["bifurcation", "thota-5dof", "--range", "9:57", "--json", "--quiet",
                "--amplitude-max", "1e3"])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.startswith("error: --amplitude-max: 1000 rad is more than pi")
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "3.2", "1e-5"])
def test_cli_amplitude_max_refusal_is_the_library_s(capsys, value):
    """One check (check_amplitudes, called by every library entry point): the CLI prints
    the library's message, its argument name shown as the flag (cli.app.as_flags)."""
    with pytest.raises(InputError) as refused:
        check_amplitudes(gear5(), float(value))
    code = run(["bifurcation", "thota-5dof", "--json", "--quiet", "--amplitude-max", value])
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    message = str(refused.value)
    assert message.startswith("amplitude_max: ")
    assert err == f"error: --amplitude-max: {message.removeprefix('amplitude_max: ')}\n"


def test_cli_large_amplitude_max_gives_the_default_branch(capsys):
    branches = {}
    for value in ("0.3", "3"):
        code = run(["bifurcation", "thota-5dof", "--range", "9:57", "--steps", "1000",
                    "--json", "--quiet", "--amplitude-max", value])
        out, err = capsys.readouterr()
        assert code == 0, err
        branches[value] = json.loads(out)["branches"]
    assert branches["3"] == branches["0.3"] and len(branches["3"]) == 1
    (b,) = branches["3"]
    assert b["end"] == "reached the equilibrium"
    assert b["parameter_range"][0] == pytest.approx(auto_branch()[4][1], rel=1e-6)
    assert b["joins_hopf_point"] == pytest.approx(auto_branch()[4][2], rel=1e-8)


def test_simulation_md_states_the_step_constants():
    from shimmylab.nonlinear import collocation

    text = " ".join((Path(__file__).resolve().parents[2] / "docs" / "simulation.md")
                    .read_text().split())
    assert f"`AMPLITUDE_SCALE = {collocation.AMPLITUDE_SCALE:g}` rad" in text
    assert f"`AMPLITUDE_MIN = {collocation.AMPLITUDE_MIN:.0e}`".replace("e-05", "e-5") in text
    assert "above pi (half a turn) is refused" in text
    assert f"`AMPLITUDE_OVERSHOOT = {collocation.AMPLITUDE_OVERSHOOT:g}`" in text
