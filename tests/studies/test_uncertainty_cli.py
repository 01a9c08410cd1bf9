"""The uncertainty commands: outputs with units, refusals that write nothing, resume."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

import shimmylab as sl
from shimmylab.cli import run
from shimmylab.studies.uncertainty import load_spec, monte_carlo

SPEC = """title = "three tolerances and a leak"
required_speed = 120.0
[parameters]
Ktheta = { distribution = "normal", tolerance = "15%" }
I = { distribution = "uniform", tolerance = "10%" }
Csh = { distribution = "lognormal", tolerance = "30%" }
[scenarios.leak]
description = "the damper loses up to half its damping"
Csh = { factor = { distribution = "uniform", low = 0.5, high = 1.0 } }
"""


@pytest.fixture()
def spec(tmp_path):
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return path


def _units_everywhere(ds: xr.Dataset) -> None:
    for name in [*ds.coords, *ds.data_vars]:
        assert "units" in ds[name].attrs and "long_name" in ds[name].attrs, name


def test_uncertainty_writes_results_with_units(spec, tmp_path, capsys):
    out = tmp_path / "u"
    code = run(["uncertainty", "--spec", str(spec), "--samples", "512", "--out", str(out),
                "--form", "--is-samples", "512", "--quiet"])
    text = capsys.readouterr().out
    assert code == 0
    for name in ("samples.nc", "cdf.nc", "convergence.nc", "summary.md", "cdf.png",
                 "convergence.png", "distributions.png", "reliability.csv"):
        assert (out / name).is_file(), name
    assert not Path(f"{out}.partial").exists()
    with xr.open_dataset(out / "samples.nc") as ds:
        _units_everywhere(ds)
        assert ds.critical_speed.attrs["units"] == "m/s"
        assert list(ds.case.values) == ["tolerances", "leak"]
        assert ds.sizes["sample"] == 512
        # the summary's probability is the count in the file
        p = float(np.mean(ds.critical_speed.sel(case="leak").values < 120.0))
    assert "| leak |" in text and f"{p:.3g}" in text
    for name in ("cdf.nc", "convergence.nc"):
        with xr.open_dataset(out / name) as ds:
            _units_everywhere(ds)
    with open(out / "reliability.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0][:3] == ["case [-]", "method [-]", "probability [-]"]
    assert {r[1] for r in rows[1:]} == {"FORM", "importance sampling", "Monte Carlo"}


@pytest.mark.parametrize("method", ["morris", "sobol"])
def test_sensitivity_writes_indices_with_units(spec, tmp_path, capsys, method):
    out = tmp_path / method
    samples = "4" if method == "morris" else "64"
    code = run(["sensitivity", "--spec", str(spec), "--method", method, "--samples", samples,
                "--scenario", "leak", "--out", str(out), "--quiet", "--resamples", "20"])
    text = capsys.readouterr().out
    assert code == 0
    with xr.open_dataset(out / "indices.nc") as ds:
        _units_everywhere(ds)
        assert "leak:Csh" in list(ds.variable.values)
        assert "elasticity" in ds
    with open(out / "indices.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert header[0] == "variable [-]" and all(h.endswith("]") for h in header)
    assert (out / "indices.png").is_file() and "Most influential first" in text


def _refused(argv, tmp_path, capsys, piece):
    before = {p.name for p in tmp_path.iterdir()}
    code = run(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error: "), err
    assert piece in err[0], err[0]
    assert {p.name for p in tmp_path.iterdir()} == before  # nothing written
    return err[0]


def test_refusals_with_a_real_spec_write_nothing(spec, tmp_path, capsys):
    out = str(tmp_path / "o")
    _refused(["uncertainty", "--spec", str(spec), "--out", out, "--scenario", "lek",
              "--samples", "64"], tmp_path, capsys, "--scenario: unknown scenario 'lek'")
    _refused(["uncertainty", "--spec", str(spec), "--out", out, "--speed", "250",
              "--samples", "64"], tmp_path, capsys, "--speed: 250 m/s is above vmax")
    _refused(["uncertainty", "--spec", str(spec), "--out", out, "--samples", str(2 ** 23)],
             tmp_path, capsys, "--samples: 16,777,216 points")
    _refused(["sensitivity", "--spec", str(spec), "--out", out, "--scenario", "leak+x"],
             tmp_path, capsys, "--scenario: unknown scenario 'x'")
    bad = tmp_path / "bad.toml"
    bad.write_text('[parameters]\nI = { distribution = "uniform", low = 1e-4, high = 1 }\n')
    _refused(["uncertainty", "--spec", str(bad), "--out", out, "--samples", "256"],
             tmp_path, capsys, "refused by the model")
    bad.write_text('\n[parameters]\nCsh = { distribution = "normal", std = 60.0 }\n')
    _refused(["uncertainty", "--spec", str(bad), "--out", out], tmp_path, capsys,
             f"{bad}:3: parameters.Csh")


@pytest.mark.parametrize("slash", ["", "/"])
def test_a_killed_run_resumes_to_the_same_result(spec, tmp_path, capsys, slash):
    """Also for ``--out r/``: the store is r.partial beside the folder, not r/.partial in it."""
    out = tmp_path / "r"
    gear = sl.load()
    uspec = load_spec(str(spec), gear)
    store = Path(f"{out}.partial")
    # the first part of a run that was killed: some chunks on disk, no output
    monte_carlo(gear, uspec, samples=1024, chunk=256, out=str(store / "montecarlo"))
    chunks = sorted((store / "montecarlo.partial").glob("chunk-*.npz"))
    for c in chunks[1:]:
        c.unlink()
    code = run(["uncertainty", "--spec", str(spec), "--samples", "1024", "--chunk-size", "256",
                "--out", f"{out}{slash}"])
    cap = capsys.readouterr()
    assert code == 0 and "resuming: 1 of 4 chunks already done" in cap.err
    ref = monte_carlo(gear, uspec, samples=1024, chunk=1024)
    with xr.open_dataset(out / "samples.nc") as ds:
        np.testing.assert_array_equal(ds.critical_speed.values,
                                      ref.dataset.critical_speed.values)
    assert not store.exists()


@pytest.mark.parametrize("argv, stage", [
    (["uncertainty", "--samples", "1024"], "montecarlo"),
    (["sensitivity", "--method", "morris", "--samples", "8"], "morris"),
])
def test_an_output_that_cannot_be_written_keeps_the_chunks(spec, tmp_path, capsys,
                                                           monkeypatch, argv, stage):
    """A failing last output (a full disk) loses no chunk: the same command resumes."""
    import shimmylab.cli.uncertainty as cu
    from shimmylab._io import WriteError

    out = tmp_path / "r"
    cmd = [*argv, "--spec", str(spec), "--chunk-size", "256", "--out", str(out)]
    write_md = cu._write_md

    def full(path, text):
        raise WriteError(f"{path}: cannot write (no space left on device); nothing was written")

    monkeypatch.setattr(cu, "_write_md", full)
    assert run(cmd) == 2
    said, err = capsys.readouterr()
    assert "written to" not in said  # the outputs never got there
    store = Path(f"{out}.partial")
    chunks = sorted((store / f"{stage}.partial").glob("chunk-*.npz"))
    assert chunks and "the same command resumes" in err and not out.exists()
    monkeypatch.setattr(cu, "_write_md", write_md)
    assert run(cmd) == 0
    cap = capsys.readouterr()
    assert f"resuming: {len(chunks)} of {len(chunks)} chunks already done" in cap.err
    assert (out / "summary.md").exists() and not store.exists()
