"""The forms of one linear result agree: EigenResult against the stability map, and
``to_dict`` / ``to_pandas().attrs`` / ``to_xarray().attrs`` of CriticalSpeedResult and
EigenResult (the same metadata under the same names, the xarray form writable to netCDF)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import xarray as xr

import shimmylab as sl
from shimmylab.cli import run
from shimmylab.linear.stability import critical_speeds, eigenvalues

#: the seed gear at rest (the tire's zero eigenvalue, +7e-16 1/s) and at its first crossing
#: (the Hopf pair within rounding of the axis): both marginal
_MARGINAL_SPEEDS = (0.0, 151.6071896080103)


# -- damping ratio of an eigenvalue on the axis to rounding ----------------------------------
@pytest.mark.parametrize("speed", _MARGINAL_SPEEDS)
def test_an_eigenvalue_on_the_axis_has_damping_ratio_0_as_in_the_map(table1, speed):
    """At V = 0 the zero eigenvalue came out +7.5e-16 1/s and its damping ratio -1.0 (the
    sign of a growing mode) while the map said 0 at the same point; now both say 0."""
    result = eigenvalues(table1, speed)
    assert result.verdict == "marginal"
    on_axis = np.abs(result.eigenvalues.real) <= result.axis_tol_1_s
    assert on_axis.sum() == 1 and on_axis[0]  # least stable first
    assert result.damping_ratio[0] == 0.0
    # every other mode keeps -Re/|lambda|, recomputed here from the eigenvalues
    lam = result.eigenvalues[~on_axis]
    np.testing.assert_allclose(result.damping_ratio[~on_axis],
                               -lam.real / np.hypot(lam.real, lam.imag), rtol=1e-14)
    # the map at the same point (its own eigenvalue solve and sign test) agrees
    ds = sl.stability_map(table1, V=sl.linspace(speed, speed + 1.0, 2),
                          Csh=sl.linspace(table1.values()["Csh"], 2 * table1.values()["Csh"], 2),
                          boundary=False).dataset
    point = ds.sel(V=speed, Csh=table1.values()["Csh"])
    assert not bool(point.unresolved)
    assert float(point.damping_ratio) == result.damping_ratio[0] == 0.0
    assert float(point.growth_rate) == 0.0
    # the dict, the frame and the dataset carry the same 0
    assert result.to_dict()["modes"][0]["damping_ratio"] == 0.0
    assert result.to_pandas()["damping_ratio"].iloc[0] == 0.0
    assert float(result.to_xarray()["damping_ratio"][0]) == 0.0


def test_eig_table_and_json_show_damping_ratio_0_at_rest(capsys):
    assert run(["eig", "--speed", "0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["verdict"] == "marginal"
    assert data["modes"][0]["damping_ratio"] == 0.0
    assert abs(data["modes"][0]["real_1_s"]) <= data["axis_tol_1_s"]
    assert run(["eig", "--speed", "0"]) == 0
    rows = [line.split("|") for line in capsys.readouterr().out.splitlines()
            if line.startswith("|    1 ")]
    assert len(rows) == 1 and rows[0][5].strip() == "0.0000"  # was -1.0000


def test_a_mode_off_the_axis_keeps_its_sign(table1):
    """Beyond rounding the damping ratio is -Re/|lambda| with its sign (negative: growing)."""
    result = eigenvalues(table1, 180.0)
    assert result.verdict == "unstable"
    lam = result.eigenvalues
    assert (np.abs(lam.real) > result.axis_tol_1_s).all()
    np.testing.assert_allclose(result.damping_ratio, -lam.real / np.abs(lam), rtol=1e-14)
    assert (result.damping_ratio[lam.real > 0] < 0).all()


# -- the same metadata in to_dict, to_pandas().attrs and to_xarray().attrs -------------------
def _netcdf_form(attrs: dict) -> dict:
    """The netCDF encoding of dict-form metadata, written out here independently of the
    library: bool -> 0/1, None -> NaN, a tuple -> list, ``options`` -> ``option_NAME`` (as
    the study datasets' base attributes), ``equilibrium`` -> ``equilibrium_STATE``."""
    out: dict = {}
    prefixes = {"options": "option", "equilibrium": "equilibrium"}
    for key, value in attrs.items():
        if key in prefixes:
            out |= {f"{prefixes[key]}_{k}": v for k, v in value.items()}
        elif isinstance(value, bool):
            out[key] = int(value)
        elif value is None:
            out[key] = math.nan
        elif isinstance(value, tuple):
            out[key] = list(value)
        else:
            out[key] = value
    return out


def _same(got: dict, want: dict) -> None:
    assert set(got) == set(want)
    for key, value in want.items():
        g = got[key]
        if isinstance(value, float) and math.isnan(value):
            assert isinstance(g, float) and math.isnan(g), key
        else:
            assert type(g) is type(value) and g == value, key


@pytest.mark.parametrize("vmax", [200.0, 50.0])  # two crossings; none (None -> NaN)
def test_critical_result_forms_carry_the_same_metadata(table1, vmax, tmp_path):
    result = critical_speeds(table1, vmin=0.0, vmax=vmax)
    d = result.to_dict()
    frame_attrs = {k: v for k, v in result.to_pandas().attrs.items() if k != "units"}
    assert frame_attrs == {k: v for k, v in d.items() if k != "crossings"}
    ds = result.to_xarray()
    _same(dict(ds.attrs), _netcdf_form(frame_attrs))
    assert ds.attrs["speed_range_m_s"] == [0.0, vmax]
    assert ds.attrs["option_tire"] == table1.options["tire"]
    assert "vmin_m_s" not in ds.attrs and "vmax_m_s" not in ds.attrs
    path = tmp_path / "critical.nc"
    ds.to_netcdf(path)
    with xr.open_dataset(path) as back:
        assert back.attrs["stable_at_vmin"] == int(result.stable_at_vmin)
        assert list(back.attrs["speed_range_m_s"]) == [0.0, vmax]
        assert {k[len("equilibrium_"):]: float(v) for k, v in back.attrs.items()
                if k.startswith("equilibrium_")} == result.equilibrium
        np.testing.assert_array_equal(back["speed_m_s"].values, ds["speed_m_s"].values)


@pytest.mark.parametrize("speed", [0.0, 60.0, 180.0])  # marginal, stable, unstable
def test_eigen_result_forms_carry_the_same_metadata(table1, speed, tmp_path):
    result = eigenvalues(table1, speed)
    d = result.to_dict()
    frame_attrs = {k: v for k, v in result.to_pandas().attrs.items() if k != "units"}
    assert frame_attrs == {k: v for k, v in d.items() if k != "modes"}
    ds = result.to_xarray()
    _same(dict(ds.attrs), _netcdf_form(frame_attrs))
    assert ds.attrs["stable"] == int(result.stable) and ds.attrs["verdict"] == result.verdict
    assert {f"equilibrium_{k}" for k in result.equilibrium} <= set(ds.attrs)
    path = tmp_path / "modes.nc"
    ds.to_netcdf(path)
    with xr.open_dataset(path) as back:
        assert back.attrs["stable"] == int(result.stable)
        assert back.attrs["verdict"] == result.verdict
        np.testing.assert_array_equal(back["damping_ratio"].values, result.damping_ratio)
