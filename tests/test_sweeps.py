"""Grid sweeps: vectorised results equal point-by-point results."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from shimmylab import InputError, critical_speeds
from shimmylab.sweeps import parse_grid, sweep


def test_parse_grid(table1):
    axis = parse_grid("Csh=10:200:5", table1.model.Parameters.names())
    assert (axis.name, axis.start, axis.stop, axis.count) == ("Csh", 10.0, 200.0, 5)
    for bad, fragment in [("Cshh=1:2:3", "did you mean 'Csh'"), ("Csh=1:2", "START:STOP:COUNT"),
                          ("Csh=1:2:0", "at least 1"), ("Csh=a:2:3", "not a number"),
                          ("Csh=1:2:x", "not an integer"), ("Csh=1:inf:3", "finite")]:
        with pytest.raises(InputError, match=fragment):
            parse_grid(bad, table1.model.Parameters.names())


def test_sweep_equals_pointwise(table1, tmp_path):
    axes = [parse_grid("Csh=20:300:4", table1.model.Parameters.names()),
            parse_grid("Lg=0.3:0.9:3", table1.model.Parameters.names())]
    result = sweep(table1, axes, vmin=0, vmax=400, chunk=5)  # several chunks
    ds = result.to_dataset()
    assert ds.critical_speed.shape == (4, 3)
    assert ds.critical_speed.attrs["units"] == "m/s"
    for i, csh in enumerate(axes[0].values):
        for j, lg in enumerate(axes[1].values):
            one = critical_speeds(table1.with_values(Csh=csh, Lg=lg), vmin=0, vmax=400)
            got = float(ds.critical_speed[i, j])
            if one.critical_speed_m_s is None:
                assert np.isnan(got)
            else:
                assert got == pytest.approx(one.critical_speed_m_s, rel=1e-12)
    path = tmp_path / "out.csv"
    result.write(str(path))
    rows = list(csv.DictReader(path.open()))
    assert len(rows) == 12
    assert list(rows[0]) == ["Csh", "Lg", "stable_at_vmin", "critical_speed_m_s",
                             "critical_frequency_hz", "n_crossings"]
    assert float(rows[1]["Lg"]) == pytest.approx(0.6)  # last axis fastest
    assert float(rows[0]["critical_speed_m_s"]) == pytest.approx(float(ds.critical_speed[0, 0]))


def test_sweep_rejects_bad_grid_values(table1):
    axes = [parse_grid("m=-1:10:3", table1.model.Parameters.names())]
    with pytest.raises(InputError, match="parameter 'm'"):
        sweep(table1, axes)
