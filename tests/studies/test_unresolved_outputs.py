"""An unresolved point of a sweep carries no stability value in any output a user reads.

The set-up of ``tests/robustness/test_map_conditioning.py``: K1 from 1 to 1e300 N/m
(log axis, every decade by 10) on the xiao2025-table1 gear; from K1 = 1e30 on the
engine cannot resolve the crossings. With ``vmin = 100`` m/s the resolved points hold
both verdicts (K1 = 1: stable at vmin; 1e10, 1e20: already unstable, critical speed
85 m/s), so that a 0 at a resolved point is seen to survive while an unresolved point
has no value (NaN, an empty CSV cell, ``null``) instead of the 0 of "unstable".
The values at resolved points are checked against the batch engine called directly.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pandas as pd
import pytest
import xarray as xr

import shimmylab as sl
from shimmylab import load_source
from shimmylab.linear.stability import model_crossings
from shimmylab.studies.maps import stability_map
from shimmylab.studies.sweeps import CRITICAL_ATTRS, GridAxis, sweep, write_dataset

GEAR = load_source("xiao2025-table1")
VMIN, VMAX = 100.0, 200.0
K1_AXIS = GridAxis("K1", 1.0, 1e300, 31, log=True)


def _engine(k1: np.ndarray, **kwargs):
    """The sweeps' batch engine on the K1 values directly (K1 moves no other parameter)."""
    assert GEAR.moved({"K1": k1}).keys() == {"K1"}
    return model_crossings(GEAR.model, {**GEAR.values(), "K1": k1}, GEAR.options, vmin=VMIN,
                           vmax=VMAX, **kwargs)


@pytest.fixture(scope="module")
def k1_sweep():
    return sweep(GEAR, [K1_AXIS], vmin=VMIN, vmax=VMAX)


@pytest.fixture(scope="module")
def truth(k1_sweep):
    """The engine's verdicts at the resolved points, and its flags over the whole axis."""
    k1 = k1_sweep.K1.values
    flagged = _engine(k1, on_unresolved="flag")
    resolved = flagged.resolved
    # a few resolved points, of both verdicts, and most of the axis unresolved
    assert 3 <= resolved.sum() < k1.size
    exact = _engine(k1[resolved])  # on_unresolved="raise": these are resolved
    stable = exact.stable_at_vmin
    assert stable.any() and not stable.all()
    return {"resolved": resolved, "stable": stable, "speed": exact.critical_speed,
            "n": np.isfinite(exact.speed).sum(axis=1)}


def test_the_dataset_holds_no_stability_value_at_unresolved_points(k1_sweep, truth):
    ds = k1_sweep
    flag = ds.unresolved.values
    assert np.array_equal(flag, ~truth["resolved"])  # the engine's own verdict
    value = ds.stable_at_vmin.values
    assert value.dtype == np.float64
    assert np.isnan(value[flag]).all()
    assert not (value == 0)[flag].any()  # the defect: 0 read as "unstable"
    # resolved points exactly as the engine says: 1.0 stable, 0.0 unstable
    assert np.array_equal(value[~flag], truth["stable"].astype(float))
    assert np.array_equal(ds.critical_speed.values[~flag], truth["speed"], equal_nan=True)
    assert np.array_equal(ds.n_crossings.values[~flag], truth["n"])
    # n_crossings -1 is "no result", said so in the variable's own attributes
    assert (ds.n_crossings.values[flag] == -1).all()
    assert "-1: unresolved, no result" in ds.n_crossings.attrs["long_name"]
    # the representation, stated once, in the variable's attributes
    attrs = ds.stable_at_vmin.attrs
    assert "NaN" in attrs["long_name"] and "unresolved" in attrs["long_name"]
    assert attrs == CRITICAL_ATTRS["stable_at_vmin"]
    # a reader's filter for unstable points picks exactly the engine's unstable ones
    k1 = ds.K1.values
    assert np.array_equal(k1[value == 0], k1[~flag][~truth["stable"]])


def test_netcdf_keeps_no_value_at_unresolved_points(k1_sweep, truth, tmp_path):
    path = tmp_path / "s.nc"
    write_dataset(k1_sweep, str(path))
    with xr.open_dataset(path, engine="h5netcdf") as back:
        value = back.stable_at_vmin.values
        flag = back.unresolved.values.astype(bool)
        assert np.isnan(value[flag]).all()
        assert np.array_equal(value[~flag], truth["stable"].astype(float))
        assert back.stable_at_vmin.attrs["flag_meanings"] == "false true"
        assert "NaN" in back.stable_at_vmin.attrs["long_name"]
        assert (back.n_crossings.values[flag] == -1).all()


def test_csv_has_an_empty_cell_at_unresolved_points(k1_sweep, truth, tmp_path):
    path = tmp_path / "s.csv"
    write_dataset(k1_sweep, str(path))
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == K1_AXIS.count
    flag = np.array([r["unresolved [-]"] == "true" for r in rows])
    assert np.array_equal(flag, ~truth["resolved"])
    cells = [r["stable_at_vmin [-]"] for r in rows]
    assert all(c == "" for c, f in zip(cells, flag, strict=True) if f)
    assert [float(c) for c, f in zip(cells, flag, strict=True) if not f] == \
        truth["stable"].astype(float).tolist()
    assert all(r["critical_speed [m/s]"] == "" and r["n_crossings [-]"] == "-1"
               for r, f in zip(rows, flag, strict=True) if f)
    # pandas reads the column as numbers with NaN; "== 0" is the engine's unstable set
    df = pd.read_csv(path)
    unstable = df.loc[df["stable_at_vmin [-]"] == 0, "K1 [N/m]"].to_numpy()
    expected = k1_sweep.K1.values[truth["resolved"]][~truth["stable"]]
    assert np.array_equal(unstable, expected)


def test_to_dict_and_json_hold_null_at_unresolved_points(truth):
    result = sl.sweep(GEAR, K1=sl.logspace(1.0, 1e300, 31), vmin=VMIN, vmax=VMAX)
    for data in (result.to_dict(), json.loads(result.to_json())):
        values = data["data_vars"]["stable_at_vmin"]["data"]
        flag = np.array(data["data_vars"]["unresolved"]["data"])
        assert np.array_equal(flag, ~truth["resolved"])
        assert all(v is None for v, f in zip(values, flag, strict=True) if f)
        assert [v for v, f in zip(values, flag, strict=True) if not f] == \
            truth["stable"].astype(float).tolist()
    df = result.to_pandas()
    assert df["stable_at_vmin"].isna().to_numpy().tolist() == (~truth["resolved"]).tolist()


def test_a_resumed_store_of_the_older_form_gets_no_value_either(tmp_path, truth):
    """Chunks stored before stable_at_vmin was float (bool, False at unresolved points)."""
    out = str(tmp_path / "s.nc")
    sweep(GEAR, [K1_AXIS], vmin=VMIN, vmax=VMAX, chunk=8, out=out)  # store kept: no finish
    chunks = sorted((tmp_path / "s.nc.partial").glob("chunk-*.npz"))
    assert len(chunks) == 4
    for path in chunks:
        with np.load(path) as stored:
            data = dict(stored)
        data["stable_at_vmin"] = np.nan_to_num(data["stable_at_vmin"]) > 0  # the old form
        np.savez(path, **data)
    resumed = sweep(GEAR, [K1_AXIS], vmin=VMIN, vmax=VMAX, chunk=8, out=out)
    value = resumed.stable_at_vmin.values
    assert np.isnan(value[~truth["resolved"]]).all()
    assert np.array_equal(value[truth["resolved"]], truth["stable"].astype(float))


def test_a_map_of_a_1_over_v_model_gives_no_mode_rank_at_v_0():
    """At V = 0 a model with 1/V terms is not defined: NaN values, rank -1 (not the 0 of
    a real eigenvalue); the other speeds are unchanged."""
    gear = load_source("somieski1997")
    ds = stability_map(gear, [GridAxis("V", 0.0, 50.0, 3)])
    assert np.isnan(ds.growth_rate.values[0]) and not ds.unresolved.values[0]
    assert int(ds.least_stable_mode_rank.values[0]) == -1
    rest = stability_map(gear, [GridAxis("V", 25.0, 50.0, 2)])
    assert np.array_equal(ds.least_stable_mode_rank.values[1:], rest.least_stable_mode_rank.values)
    assert np.array_equal(ds.growth_rate.values[1:], rest.growth_rate.values)
    # the rank of the least stable mode at V > 0, from the eigenvalues directly
    for k, v in enumerate(rest.V.values):
        lam = sl.eigenvalues(gear, speed=float(v)).eigenvalues
        top = lam[np.argmax(lam.real)]
        assert float(rest.growth_rate[k]) == pytest.approx(top.real, rel=1e-9, abs=1e-12)
