"""The stability map: one route for the Python API and ``shimmylab map``.

``sl.stability_map`` (``Gear.stability_map``, ``stability_map_of``) traces the
map's boundary with :func:`shimmylab.studies.boundary.hopf_curves` (l1, the
codimension-two points), and ``shimmylab map`` is that call plus its files: the
curves the CLI writes are the API's, point for point, and its figure is the
API's figure. Independent routes for the numbers: numpy's eigenvalues at the HH
points (two pairs on the axis), the one-point
:func:`shimmylab.linear.hopf.lyapunov_coefficient` for l1 along the map's curves,
and the Hopf curves traced without a map (other seeds) for the points.
"""

from __future__ import annotations

import csv
import json

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402

import shimmylab as sl  # noqa: E402
from shimmylab import eigenvalues  # noqa: E402
from shimmylab.cli import run  # noqa: E402
from shimmylab.linear.hopf import lyapunov_coefficient  # noqa: E402
from shimmylab.studies.boundary import HopfCurves, hopf_curves  # noqa: E402
from shimmylab.studies.sweeps import GridAxis  # noqa: E402

#: thota-7dof's (V, Fz) plane where the Hopf curves cross twice (HH) and the loop has two
#: GH points (tests/studies/test_boundary.py), on a coarse map grid
V_GRID, FZ_GRID = (0.5, 100.0, 21), (20000.0, 200000.0, 13)
CLI_GRID = ["--grid", "V=0.5:100:21", "--grid", "Fz=20000:200000:13"]


@pytest.fixture(scope="module")
def gear7():
    return sl.load("thota-7dof")


@pytest.fixture(scope="module")
def stages():
    return []


@pytest.fixture(scope="module")
def api_map(gear7, stages):
    return sl.stability_map(gear7, V=sl.linspace(*V_GRID), Fz=sl.linspace(*FZ_GRID),
                            progress=lambda stage, done, total: stages.append(stage))


def drawn(fig):
    """What a map figure shows (saving a figure releases its axes): title, legend, lines."""
    ax = fig.axes[0]
    return (ax.get_title(), ax.get_legend_handles_labels()[1],
            [line.get_xydata().copy() for line in ax.lines])


@pytest.fixture(scope="module")
def cli_map(tmp_path_factory):
    """``shimmylab map`` with --boundary and --plot; the figure it saves is kept."""
    import shimmylab.cli.studies as cli_studies

    tmp = tmp_path_factory.mktemp("cli_map")
    saved = []
    keep = cli_studies.save_figure
    cli_studies.save_figure = lambda fig, path: (saved.append(drawn(fig)), keep(fig, path))
    try:
        code = run(["map", "thota-7dof", *CLI_GRID, "--out", str(tmp / "m.nc"),
                    "--boundary", str(tmp / "b.csv"), "--plot", str(tmp / "m.png"), "--quiet"])
    finally:
        cli_studies.save_figure = keep
    assert code == 0
    with open(tmp / "b.csv") as fh:
        rows = list(csv.DictReader(fh))
    return tmp, rows, saved[0]


def test_api_map_traces_the_hopf_curves(api_map, stages):
    assert isinstance(api_map.boundary, HopfCurves)
    assert api_map.curves is api_map.boundary.curves
    assert api_map.points is api_map.boundary.points
    assert len(api_map.curves) == 2 and all(c.kind == "hopf" for c in api_map.curves)
    assert all(c.l1 is not None and c.others_unstable is not None for c in api_map.curves)
    assert sorted(p.kind for p in api_map.points) == ["GH", "GH", "HH", "HH"]
    assert stages[-1] == "tracing the boundary curves" and "map" in stages


def test_cli_writes_the_api_curves_point_for_point(api_map, cli_map):
    tmp, rows, _ = cli_map
    expected = [(i, c.kind, c.modes[k], str(bool(c.closed)).lower(), float(x), float(y),
                 float(f), float(c.l1[k]), crit or "-", str(bool(c.others_unstable[k])).lower())
                for i, c in enumerate(api_map.curves)
                for k, (x, y, f, crit) in enumerate(zip(c.x, c.y, c.frequency, c.criticality,
                                                        strict=True))]
    got = [(int(r["curve [-]"]), r["kind [-]"], r["mode [-]"], r["closed [-]"],
            float(r["V [m/s]"]), float(r["Fz [N]"]), float(r["frequency [Hz]"]),
            float(r["l1 [state-scaled]"]), r["criticality [-]"], r["inside_unstable [-]"])
           for r in rows]
    assert len(got) == len(expected) > 50
    assert got == expected  # the CSV holds floats in full precision (repr): exactly equal
    assert {r["criticality [-]"] for r in rows} == {"supercritical", "subcritical"}
    ds = xr.load_dataset(tmp / "m.nc", engine="h5netcdf")
    assert np.array_equal(ds.growth_rate.values, api_map.dataset.growth_rate.values,
                          equal_nan=True)


def test_cli_figure_is_the_api_figure(api_map, cli_map):
    """The CLI's figure is ``MapResult.plot()``: the same curves, points and colour scale."""
    (cli_title, labels, cli_lines), (title, api_labels, api_lines) = (cli_map[2],
                                                                      drawn(api_map.plot()))
    assert cli_title == title and "thota-7dof" in title
    assert labels == api_labels
    assert any(lab.startswith("HH") for lab in labels)
    assert any(lab.startswith("GH") for lab in labels)
    assert len(cli_lines) == len(api_lines) > 2
    for a, b in zip(cli_lines, api_lines, strict=True):
        assert np.array_equal(a, b)


def test_map_curves_l1_matches_the_one_point_formula(gear7, api_map):
    for c in api_map.curves:
        idx = np.linspace(0, len(c.x) - 1, 6).astype(int)
        ref = [lyapunov_coefficient(gear7.with_values(Fz=float(c.y[k])), float(c.x[k]),
                                    eigenvalue=2j * np.pi * c.frequency[k]).l1 for k in idx]
        assert c.l1[idx] == pytest.approx(ref, rel=1e-8, abs=1e-12 * np.max(np.abs(ref)))


def test_map_points_are_those_of_the_curves_without_a_map(gear7, api_map):
    """Seeded by the map's sign changes as well, the tracing finds the same HH and GH points
    (Newton's method on each); at the HH points numpy finds two pairs on the axis."""
    alone = hopf_curves(gear7, GridAxis("V", 0.5, 100.0, 2),
                        GridAxis("Fz", 20000.0, 200000.0, 2))
    assert [p.kind for p in api_map.points] == [p.kind for p in alone.points]
    for p, q in zip(api_map.points, alone.points, strict=True):
        assert (p.x, p.y) == pytest.approx((q.x, q.y), rel=1e-7)
    for p in (q for q in api_map.points if q.kind == "HH"):
        eigs = eigenvalues(gear7.with_values(Fz=p.y), p.x).eigenvalues
        on = eigs[(eigs.imag > 0) & (np.abs(eigs.real) < 1e-9 * np.abs(eigs))]
        assert len(on) == 2


def test_map_result_to_dict_carries_the_boundary(api_map):
    d = api_map.to_dict()
    text = json.dumps(d, allow_nan=False)  # JSON-ready: NaN l1 (if any) as null
    back = json.loads(text)
    assert len(back["boundary"]["curves"]) == len(api_map.curves)
    assert len(back["boundary"]["points"]) == len(api_map.points)
    c0 = back["boundary"]["curves"][0]
    assert c0["l1"] == pytest.approx(api_map.curves[0].l1.tolist())
    # the dataset part is xarray's own dict, read back by xarray
    ds = xr.Dataset.from_dict(d)
    assert ds.growth_rate.dims == ("V", "Fz")
    assert np.allclose(np.asarray(ds.growth_rate.values, float),
                       api_map.dataset.growth_rate.values)


def test_no_boundary_and_out(gear7, tmp_path):
    out = tmp_path / "m.nc"
    mp = gear7.stability_map(boundary=False, V=sl.linspace(0.5, 100, 5),
                             Fz=sl.linspace(20e3, 200e3, 4))
    assert mp.boundary is None and mp.curves == [] and mp.points == []
    assert mp.to_dict()["boundary"] is None
    written = sl.stability_map(gear7, boundary=False, out=str(out), V=sl.linspace(0.5, 100, 5),
                               Fz=sl.linspace(20e3, 200e3, 4))
    ds = xr.load_dataset(out, engine="h5netcdf")
    assert np.array_equal(ds.growth_rate.values, written.dataset.growth_rate.values)
    assert np.array_equal(ds.growth_rate.values, mp.dataset.growth_rate.values)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.nc"]  # no chunk store left


def test_out_refused_before_any_work(gear7, tmp_path):
    with pytest.raises(sl.InputError, match="^out"):
        sl.stability_map(gear7, out=str(tmp_path / "m.txt"), V=sl.linspace(0.5, 100, 5),
                         Fz=sl.linspace(20e3, 200e3, 4))
    assert list(tmp_path.iterdir()) == []


def test_hopf_curves_figure_names_the_gear(gear7):
    from shimmylab.plots.studies import hopf_curves_figure

    res = gear7.hopf_curves(V=sl.linspace(0.5, 100, 2), Fz=sl.linspace(20e3, 120e3, 2))
    title = hopf_curves_figure(res).axes[0].get_title()
    # as the map figure names it: source (model, options), from the result itself; a source
    # that is the model's name is said once (was "thota-7dof (thota-7dof, force magic)")
    assert gear7.source == gear7.model.name == "thota-7dof"
    assert title.startswith("thota-7dof (force magic): Hopf curves")
    assert res.plot().axes[0].get_title() == title


def test_boundary_cli_figure_names_the_gear(tmp_path, monkeypatch):
    import shimmylab.cli.studies as cli_studies

    saved = []
    monkeypatch.setattr(cli_studies, "save_figure",
                        lambda fig, path: saved.append(fig.axes[0].get_title()))
    code = run(["boundary", "thota-7dof", "--grid", "V=0.5:100", "--grid", "Fz=20000:120000",
                "--no-lyapunov", "--plot", str(tmp_path / "b.png")])
    assert code == 0
    assert saved[0].startswith("thota-7dof (force magic): ")


def test_colour_scale_is_symmetric_and_shows_the_weaker_side(api_map):
    """One colour, one |growth rate|, on either side of zero; thota-7dof's stable side
    (down to -0.0167 1/s) is 150 times weaker than its unstable side (2.5 1/s) and is still
    drawn a decade deep, not as deep as the unstable side, nor as white."""
    from shimmylab.plots.studies import growth_norm

    g = api_map.dataset.growth_rate.values
    norm = growth_norm(g)
    top = float(np.nanmax(np.abs(g)))
    assert (norm.vmin, norm.vmax) == (-top, top)
    values = np.abs(g[np.isfinite(g)])
    assert np.allclose(norm(values) + norm(-values), 1.0)  # symmetric about zero
    weak = -float(np.nanmin(g))
    assert 100 < top / weak < 200  # the two sides differ ~150x on this plane
    assert norm.linthresh == pytest.approx(weak / 10)
    # the weaker side's extreme, a decade beyond the linear part: visibly blue, and far
    # less deep than the unstable side's extreme (depth 0.5, the end of the scale)
    depth = 0.5 - float(norm(-weak))
    assert 0.5 - float(norm(-top)) == pytest.approx(0.5)
    assert 0.15 < depth < 0.25
    assert float(norm(-10 * norm.linthresh)) == pytest.approx(float(norm(-weak)))
