"""One naming rule for every result's pandas frame (docs/conventions.md, Units).

A derived quantity's column carries its SI unit as a suffix (``speed_m_s``); a
parameter or axis is named exactly as the model names it (``V``, ``Csh``);
dimensionless numbers, counts, flags and text have no suffix; every frame has
``attrs["units"]``: every column and named index level -> its unit ("1" for the
unitless). Each kind of result is built cheaply and its frames checked against the
rule; the suffix of each unit is written out here by hand (not computed by the
library's :func:`unit_suffix`), and the units against the xarray ``units``
attributes and the model's parameter units.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import shimmylab as sl
from shimmylab.nonlinear.orbits import brute_force_cycles
from shimmylab.results import PER_ROW, dataset_frame, unit_frame, unit_suffix
from shimmylab.studies.design import limit_value
from shimmylab.studies.oneparam import StudyAxis, StudySummary, one_parameter, summary_table
from shimmylab.testbench.correlation import (
    Calibration,
    CorrelationResult,
    CorrelationRow,
    Mode,
    ModeTrack,
    extrapolate_damping,
    identify_modes,
)
from shimmylab.testbench.files import Campaign, Channel, Recording, Run
from shimmylab.testbench.spectra import amplitude_spectrum, find_peaks, psd

ROOT = Path(__file__).resolve().parents[1]
SPEC = str(ROOT / "docs" / "uncertainty-table1.toml")

#: every unit the frames use and its suffix, written out by hand (the rule's examples)
SUFFIX = {"m/s": "m_s", "Hz": "hz", "1/m": "1_m", "1/s": "1_s", "rad/s": "rad_s",
          "rad": "rad", "m": "m", "s": "s", "m/s^2": "m_s2", "N": "n", "kg": "kg",
          "N/m": "n_m", "N s/m": "n_s_m", "N m/rad": "n_m_rad", "N m s/rad": "n_m_s_rad",
          "kg m^2": "kg_m2", "(m)^2/Hz": "m2_hz", "(m/s)^2/Hz": "m2_s2_hz",
          "(m/s^2)^2/Hz": "m2_s4_hz"}
#: units that give no suffix: unitless, and l1's, which is not a unit of SI
NO_SUFFIX = {"1", "state-scaled"}


def test_unit_suffix_is_the_rule_s():
    for unit, suffix in SUFFIX.items():
        assert unit_suffix(unit) == suffix, unit
    for unit in ("1", "-", "", None, "state-scaled", "per row: unit"):
        assert unit_suffix(unit) == ""


def check(frame, axes):
    """``frame`` follows the rule; ``axes``: its parameter/axis names -> SI unit."""
    assert isinstance(frame, pd.DataFrame | pd.Series)
    columns = [frame.name] if isinstance(frame, pd.Series) else list(frame.columns)
    names = [*(n for n in frame.index.names if n is not None), *columns]
    units = frame.attrs["units"]
    assert sorted(units) == sorted(set(names)), "attrs['units'] names every column and level"
    assert set(axes) <= set(names)
    for name in names:
        unit = units[name]
        assert isinstance(unit, str) and unit and unit == unit.strip(), (name, unit)
        if name in axes:  # a parameter or axis: the model's name, its SI unit
            assert unit == axes[name], (name, unit)
        elif unit.startswith(PER_ROW):  # the unit changes from row to row: a column says it
            assert unit.split()[-1] in names and units[unit.split()[-1]] == "1", name
        elif unit in NO_SUFFIX:
            assert not any(name.endswith(f"_{s}") for s in SUFFIX.values()
                           if s not in ("m", "s", "n")), (name, unit)
        else:
            assert unit in SUFFIX, f"{name}: unit {unit!r} not in this test's table"
            assert name.endswith(f"_{SUFFIX[unit]}"), (name, unit)


def param_units(gear, names):
    out = {}
    for n in names:
        u = gear.model.Parameters.unit(n)
        out[n] = "1" if u in ("", "-") else u
    return out


@pytest.fixture(scope="module")
def gear():
    return sl.load()


def test_linear_results(gear):
    res = gear.critical(vmin=0, vmax=200)
    df = res.to_pandas()
    check(df, {})
    assert df.attrs["units"]["speed_m_s"] == "m/s" and df.attrs["model"] == "xiao2025"
    assert df["speed_m_s"].tolist() == [c.speed_m_s for c in res.crossings]
    ds = res.to_xarray()  # the frame's units are the dataset's
    assert all(df.attrs["units"][k] == ds[k].attrs["units"] for k in ds.data_vars
               if "units" in ds[k].attrs)
    modes = gear.modes(speed=60).to_pandas()
    check(modes, {})
    table = gear.critical(Csh=np.array([50.0, 80.0]))
    df = table.to_pandas()
    check(df, param_units(gear, ["Csh"]))
    assert np.array_equal(df["critical_speed_m_s"], table.critical_speed_m_s)


def test_sweep_map_and_boundary(gear):
    sw = sl.sweep(gear, Csh=sl.linspace(50, 100, 2), Lg=sl.linspace(0.5, 0.6, 2))
    df = sw.to_pandas()
    check(df, param_units(gear, ["Csh", "Lg"]))
    assert np.array_equal(df["critical_speed_m_s"].to_numpy(),
                          sw.dataset.critical_speed.values.ravel(), equal_nan=True)
    assert df.attrs["units"]["Csh"] == sw.dataset.Csh.attrs["units"]
    mp = gear.stability_map(V=sl.linspace(0, 200, 5), Csh=sl.linspace(0, 300, 3))
    axes = {"V": "m/s", **param_units(gear, ["Csh"])}
    check(mp.to_pandas(), axes)
    assert "growth_rate_1_s" in mp.to_pandas().columns
    check(mp.boundary.to_pandas(), axes)
    check(mp.boundary.points_frame(), axes)  # no points here: the columns all the same


def test_hopf_curves_with_points():
    seven = sl.load("thota-7dof")
    hc = seven.hopf_curves(V=sl.linspace(0.5, 100, 2), Fz=sl.linspace(20e3, 200e3, 2))
    axes = {"V": "m/s", "Fz": "N"}
    curves, points = hc.to_pandas(), hc.points_frame()
    check(curves, axes)
    check(points, axes)
    assert len(points) == len(hc.points) == 4
    assert points["frequency_hz"].tolist() == [p.frequency_hz[0] for p in hc.points]
    assert points.attrs["units"]["l1"] == "state-scaled" and "only its sign" in points.attrs["l1"]


def test_nonlinear_results(gear):
    sim = gear.simulate(speed=160, t_end=0.1)
    df = sim.to_pandas()
    check(df, {})
    ds = sim.to_xarray()
    assert [df.attrs["units"][c] for c in df.columns] == [ds[n].attrs["units"]
                                                          for n in sim.state_names]
    assert np.array_equal(df["theta_rad"], ds.theta.values)
    steady = brute_force_cycles(gear, np.array([140.0]), np.array([1e-5, 0.05]), periods=5)
    df = steady.to_pandas()
    check(df, {"V": "m/s"})
    assert np.array_equal(df["amplitude_rad"], steady.amplitude.ravel())
    five = sl.load("thota-5dof")
    br = five.bifurcation("V", 9.0, 15.0, steps=3)
    df = br.to_pandas()
    check(df, {"V": "m/s"})
    assert np.array_equal(df["V"], br.dataset.speed.values)
    fz = five.bifurcation("Fz", 20000, 120000, speed=20.0, steps=3)
    check(fz.to_pandas(), {"Fz": "N"})


def test_study_and_design_results(gear):
    axis = StudyAxis("Csh", "Csh", "N m s/rad", 100.0, 50.0, 200.0, count=5)
    rows = summary_table(gear, [axis], [one_parameter(gear, axis)])
    df = StudySummary("t", "s", "m", (0.0, 200.0), rows, {}).to_pandas()
    check(df, {})
    assert df.attrs["units"]["nominal"] == "per row: unit" and df["unit"].tolist() == [
        "N m s/rad"]
    limit = limit_value(gear, StudyAxis("Csh", "Csh", "N m s/rad", 100, 0, 500), speed=100.0,
                        points=11)
    df = limit.to_pandas()
    check(df, {"Csh": "N m s/rad"})
    assert np.array_equal(df["Csh"], limit.scan)


def test_uncertainty_results(gear):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mc = gear.uncertainty(SPEC, samples=16, speed=100.0)
        sobol = gear.sensitivity(SPEC, samples=16)
        morris = gear.sensitivity(SPEC, method="morris", samples=4)
    df = mc.to_pandas()
    inputs = [str(k) for k, v in mc.dataset.data_vars.items() if v.dims == ("sample",)]
    values = [n for n in inputs if ":" not in n]  # a scenario's factor is dimensionless
    check(df, {**param_units(gear, values), **{n: "1" for n in inputs if ":" in n}})
    assert "critical_speed_m_s" in df.columns and len(values) >= 5
    check(sobol.to_pandas(), {})
    df = morris.to_pandas()
    check(df, {})
    assert df.attrs["units"]["mu_star_m_s"] == "m/s"


def test_testbench_results(gear, tmp_path):
    fs = 1000.0
    t = np.arange(2000) / fs
    x = np.exp(-2 * t) * np.sin(2 * np.pi * 12 * t) + 1e-3 * np.sin(2 * np.pi * 40 * t)
    ch = Channel("a1", "velocity", 1 / fs, x, "synthetic")
    frames = [ch.to_pandas(),
              Recording("x", (ch, Channel("d1", "displacement", 1 / fs, np.sin(t)))).to_pandas()]
    spec = amplitude_spectrum(ch)
    for q in ("displacement", "velocity", "acceleration"):
        frames.append(psd(ch, quantity=q).to_pandas())
    frames += [spec.to_pandas(), find_peaks(spec).to_pandas(),
               Campaign("m.toml", (Run("f.csv", "a1", 5.0),)).to_pandas()]
    modes = identify_modes(ch)
    trend = extrapolate_damping([10, 20, 30], [0.05, 0.04, 0.03])
    frames += [modes.to_pandas(), trend.to_pandas()]
    same = ModeTrack((10.0, 20.0), (Mode(12.0, 0.05, 1e-3), Mode(12.5, 0.04, 1e-3)), ("a", "b"),
                     ("m/s", "m/s"))
    mixed = ModeTrack(same.speeds_m_s, same.modes, same.files, ("m", "m/s"))
    cal = Calibration(["Csh", "sigma"], np.array([80.0, 0.1]), np.array([1.0, 0.01]),
                      np.array([[78.0, 82.0], [0.08, 0.12]]), 0.01, gear, ["N m s/rad", "m"])
    rows = (CorrelationRow(10.0, 12.0, 0.05, 12.1, 0.051, "a"),
            CorrelationRow(20.0, 12.5, 0.04, 12.4, 0.041, "b"))
    corr = CorrelationResult(rows, same, trend, 150.0, (0.0, 200.0), cal, rows, 140.0)
    frames += [same.to_pandas(), mixed.to_pandas(), cal.to_pandas(), corr.to_pandas()]
    for frame in frames:
        check(frame, {})
    assert frames[0].name == "a1_m_s" and frames[0].index.name == "t_s"
    assert list(frames[1].columns) == ["a1_m_s", "d1_m"]
    assert [f.name for f in frames[2:5]] == ["displacement_psd_m2_hz", "velocity_psd_m2_s2_hz",
                                             "acceleration_psd_m2_s4_hz"]
    assert modes.unit == "m/s" and modes.to_pandas()["amplitude_m_s"].tolist() == [
        m.amplitude for m in modes]
    assert "amplitude_m_s" in same.to_pandas() and mixed.to_pandas()["unit"].tolist() == [
        "m", "m/s"]


def test_rig_campaign_frames(tmp_path):
    """The rig's campaign, its manifest, summary and tracked mode (the files' own units)."""
    from shimmylab.testbench.correlation import track_mode
    from shimmylab.testbench.files import read_manifest
    from shimmylab.testbench.rig import rig_campaign
    from shimmylab.testbench.spectra import campaign_summary

    rc = rig_campaign(sl.load("xiao2025-table2"), tmp_path / "c", speeds=(10.0,), duration=0.5,
                      impact=20.0, fs=2000.0)
    camp = read_manifest(str(rc))
    for frame in (rc.to_pandas(), camp.to_pandas(), campaign_summary(camp.taxi).to_pandas(),
                  track_mode(camp.impact).to_pandas()):
        check(frame, {})


def test_the_helper_refuses_a_column_without_a_unit():
    frame = pd.DataFrame({"speed": [1.0], "kind": ["x"]})
    with pytest.raises(ValueError, match="'kind': no unit"):
        unit_frame(frame, {"speed": "m/s"})
    out = unit_frame(frame, {"speed": "m/s", "kind": ""})
    assert list(out.columns) == ["speed_m_s", "kind"]
    assert out.attrs["units"] == {"speed_m_s": "m/s", "kind": "1"}
    import xarray as xr

    bare = xr.Dataset({"growth": ("V", [0.1])}, coords={"V": ("V", [1.0], {"units": "m/s"})})
    with pytest.raises(ValueError, match="'growth': no units"):
        dataset_frame(bare)
