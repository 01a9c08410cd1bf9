"""Stability maps and the continued boundary: they agree with each other and with
the exact engine."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab import InputError, eigenvalues, load_source
from shimmylab.linear.stability import critical_speeds_batch
from shimmylab.studies.boundary import _near, boundary_curves
from shimmylab.studies.maps import least_stable, stability_map
from shimmylab.studies.sweeps import GridAxis


def test_least_stable_picks_the_largest_real_part():
    eigs = np.array([[-1 + 10j, -1 - 10j, 0.5 + 3j, 0.5 - 3j, -7 + 0j]])
    out = least_stable(eigs)
    assert out["growth_rate"][0] == 0.5
    assert out["frequency"][0] == pytest.approx(3 / (2 * np.pi))
    assert out["mode"][0] == 1  # lowest-frequency oscillatory mode
    assert out["damping_ratio"][0] == pytest.approx(-0.5 / abs(0.5 + 3j))
    real = least_stable(np.array([[2.0 + 0j, -1 + 4j, -1 - 4j]]))
    assert real["mode"][0] == 0


def test_map_point_equals_eigenvalues(table1):
    ds = stability_map(table1, [GridAxis("V", 0, 200, 11), GridAxis("Csh", 50, 150, 3)])
    assert ds.growth_rate.dims == ("V", "Csh")
    for v in (40.0, 160.0):
        for csh in (50.0, 150.0):
            e = eigenvalues(table1.with_values(Csh=csh), v)
            got = ds.sel(V=v, Csh=csh)
            assert float(got.growth_rate) == pytest.approx(e.eigenvalues.real.max(), rel=1e-9)


def test_map_of_two_parameters_at_fixed_speed(table1):
    ds = stability_map(table1, [GridAxis("Csh", 20, 200, 4), GridAxis("Ktheta", 2000, 9000, 3)],
                       speed=100.0)
    assert ds.growth_rate.shape == (4, 3)
    e = eigenvalues(table1.with_values(Csh=20.0, Ktheta=9000.0), 100.0)
    assert float(ds.growth_rate[0, 2]) == pytest.approx(e.eigenvalues.real.max(), rel=1e-9)
    with pytest.raises(InputError, match="^speed: required"):
        stability_map(table1, [GridAxis("Csh", 20, 200, 4), GridAxis("Ks", 1e5, 2e5, 3)])


def _check_agreement(gear, xaxis, yaxis, ds, curves):
    """Every sign change of the map's growth rate lies next to a continued curve,
    and the curves are on the imaginary-axis crossing set."""
    names = (xaxis.name, yaxis.name)
    growth = ds.growth_rate.transpose(*names).values
    lo = np.array([xaxis.start, yaxis.start])
    span = np.array([xaxis.stop - xaxis.start, yaxis.stop - yaxis.start])
    scaled = [np.column_stack([(c.x - lo[0]) / span[0], (c.y - lo[1]) / span[1]])
              for c in curves]
    xs = (ds[names[0]].values - lo[0]) / span[0]
    ys = (ds[names[1]].values - lo[1]) / span[1]
    cell = np.hypot(xs[1] - xs[0], ys[1] - ys[0])
    sign = np.sign(np.where(np.abs(growth) < 1e-9 * np.abs(growth).max(), 0, growth))
    checked = 0
    for axis in (0, 1):
        for i, j in np.argwhere(np.abs(np.diff(sign, axis=axis)) == 2):
            mid = np.array([xs[i] + (axis == 0) * (xs[1] - xs[0]) / 2,
                            ys[j] + (axis == 1) * (ys[1] - ys[0]) / 2])
            assert any(_near(c, mid, 1.5 * cell) for c in scaled), (i, j)
            checked += 1
    assert checked > 10
    return checked


def test_seed_boundary_agrees_with_map_and_exact_engine(table1):
    xaxis, yaxis = GridAxis("V", 0, 200, 81), GridAxis("Csh", 10, 300, 60)
    ds = stability_map(table1, [xaxis, yaxis])
    curves = boundary_curves(table1, xaxis, yaxis, grid=ds)
    _check_agreement(table1, xaxis, yaxis, ds, curves)
    # points of the curves are exact crossings: the engine at that Csh finds that V
    c = curves[0]
    idx = np.linspace(1, len(c.x) - 2, 6).astype(int)
    poly = table1.model.linear_coefficients({**table1.values(), "Csh": c.y[idx]},
                                            table1.options)
    batch = critical_speeds_batch(poly, vmin=0, vmax=200)
    for k, v in enumerate(c.x[idx]):
        speeds = batch.speed[k][np.isfinite(batch.speed[k])]
        assert np.min(np.abs(speeds - v)) < 1e-6 * v


def test_thota_boundary_is_a_closed_curve_with_folds():
    """(V, Fz) plane of the 7-state model: a closed loop that folds back in V."""
    gear = load_source("thota-7dof")
    xaxis, yaxis = GridAxis("V", 0.5, 100, 100), GridAxis("Fz", 0, 200000, 60)
    ds = stability_map(gear, [xaxis, yaxis])
    curves = boundary_curves(gear, xaxis, yaxis, grid=ds)
    _check_agreement(gear, xaxis, yaxis, ds, curves)
    loops = [c for c in curves if c.closed]
    assert len(loops) == 1
    loop = loops[0]
    assert np.hypot((loop.x[0] - loop.x[-1]) / 100, (loop.y[0] - loop.y[-1]) / 2e5) < 1e-6
    # folds: V along the loop has an interior minimum and maximum (it turns back)
    assert 5 < loop.x.min() < 15 and 75 < loop.x.max() < 90
    # a line Fz = 100 kN cuts the loop twice; the exact engine finds both speeds
    fz = 1e5
    cuts = []
    for k in range(len(loop.x) - 1):
        (y0, y1), (x0, x1) = loop.y[k:k + 2], loop.x[k:k + 2]
        if (y0 - fz) * (y1 - fz) < 0:
            cuts.append(x0 + (fz - y0) / (y1 - y0) * (x1 - x0))
    assert len(cuts) == 2
    poly = gear.model.linear_coefficients({**gear.values(), "Fz": fz}, gear.options)
    b = critical_speeds_batch(poly, vmin=0.5, vmax=100)
    exact = b.speed[0][np.isfinite(b.speed[0])]
    for v in cuts:
        assert np.min(np.abs(exact - v)) < 1e-2 * v


def test_curve_ends_on_the_plot_edge_are_exact_points_of_the_boundary():
    """Every end of a boundary curve on an edge of the plane is a crossing there,
    found independently by the exact engine at the edge value, with its frequency."""
    gear = load_source("thota-7dof")
    vax, fax = GridAxis("V", 0.5, 100.0, 40), GridAxis("Fz", 1000.0, 100000.0, 40)
    curves = boundary_curves(gear, vax, fax)
    checked = 0
    for c in curves:
        for i in (0, -1):
            v, fz, f = float(c.x[i]), float(c.y[i]), float(c.frequency[i])
            if abs(v - vax.start) < 1e-12 or abs(v - vax.stop) < 1e-12:
                poly = gear.model.linear_coefficients({**gear.values(), "Fz": fz}, gear.options)
                b = critical_speeds_batch(poly, vmin=0.4, vmax=100.5)
                near = np.nanargmin(np.abs(b.speed[0] - v))
                assert b.speed[0, near] == pytest.approx(v, rel=1e-9)
                assert b.frequency[0, near] == pytest.approx(f, rel=1e-9)
                checked += 1
            elif abs(fz - fax.start) < 1e-9 * fax.stop or abs(fz - fax.stop) < 1e-9 * fax.stop:
                poly = gear.model.linear_coefficients({**gear.values(), "Fz": fz}, gear.options)
                b = critical_speeds_batch(poly, vmin=0.5, vmax=100.0)
                near = np.nanargmin(np.abs(b.speed[0] - v))
                assert b.speed[0, near] == pytest.approx(v, rel=1e-9)
                checked += 1
    assert checked >= 2


@pytest.mark.parametrize("axes, names", [
    ({"V": (0.0, 200.0, 11)}, "V"),
    ({"Csh": (0.0, 300.0, 5)}, "Csh"),
    ({"V": (0.0, 200.0, 5), "Csh": (0.0, 300.0, 4), "Ks": (1e5, 3e5, 3)}, "V, Csh, Ks"),
])
def test_api_map_takes_exactly_two_axes_as_the_cli(axes, names, capsys, tmp_path):
    """``stability_map_of`` (``sl.stability_map``, ``Gear.stability_map``) is ``shimmylab map``:
    two axes. One axis is a sweep (or the eigenvalues along V) and three cannot be drawn;
    both were computed, without curves and with a ``plot()`` that raised ValueError. Now
    refused before any work, naming the argument, as the CLI refuses them."""
    import shimmylab as sl
    from shimmylab.cli import run

    gear = sl.load()
    spans = {k: sl.linspace(*v) for k, v in axes.items()}
    speed = None if "V" in axes else 50.0
    out = tmp_path / "m.nc"
    for call in (lambda: sl.stability_map(gear, speed=speed, out=str(out), **spans),
                 lambda: gear.stability_map(speed=speed, **spans)):
        with pytest.raises(InputError, match=rf"^axes: a stability map needs exactly two axes "
                                             rf"\(got {len(axes)}: {names}\)"):
            call()
    assert list(tmp_path.iterdir()) == []  # refused before any work
    grid = [f"--grid={k}={a:g}:{b:g}:{n}" for k, (a, b, n) in axes.items()]
    code = run(["map", *grid, *([] if speed is None else ["--speed", "50"]),
                "--out", str(out)])
    assert code == 2 and "exactly two axes" in capsys.readouterr().err


def test_api_map_of_two_axes_is_drawn(table1):
    import shimmylab as sl

    res = sl.stability_map(table1, V=sl.linspace(0.0, 200.0, 11), Csh=sl.linspace(0, 300, 5))
    assert dict(res.dataset.growth_rate.sizes) == {"V": 11, "Csh": 5}
    assert res.boundary is not None and len(res.curves) == 2
    assert res.plot().axes[0].get_xlabel().startswith("forward speed")


#: Table 1 at 100 m/s in (Csh, Lg): two Hopf curves (9-17 Hz and 20-24 Hz) crossing at an HH
#: point; a 5 x 5 map has a sign change at Csh = 100 between Lg = 0.65 and 0.825 m that only
#: the second curve explains
CSH_LG = (GridAxis("Csh", 0.0, 100.0, 5), GridAxis("Lg", 0.3, 1.0, 5))


def _sign_change_zeros(gear, xaxis, yaxis, ds, speed):
    """Every pair of neighbouring map cells whose growth rate changes sign, with the zero of
    the largest real part between them: Brent's method on numpy's eigenvalues of the public
    ``eigenvalues`` at each point (not the tracer's plane)."""
    from scipy.optimize import brentq

    names = (xaxis.name, yaxis.name)
    growth = ds.growth_rate.transpose(*names).values
    xs, ys = ds[names[0]].values, ds[names[1]].values
    out = []
    for axis in (0, 1):
        for i, j in np.argwhere(np.abs(np.diff(np.sign(growth), axis=axis)) == 2):
            a = np.array([xs[i], ys[j]])
            b = np.array([xs[i + 1], ys[j]]) if axis == 0 else np.array([xs[i], ys[j + 1]])

            def g(t, a=a, b=b):
                x, y = a + t * (b - a)
                return eigenvalues(gear.with_values(**{names[0]: x, names[1]: y}),
                                   speed).eigenvalues.real.max()

            t = brentq(g, 0.0, 1.0, xtol=1e-13)
            out.append((a, b, a + t * (b - a)))
    return out


def _crosses(curve, a, b, lo, span):
    """A curve (scaled polyline) passes through the segment a-b (scaled) within 1e-6."""
    pts = np.column_stack([(curve.x - lo[0]) / span[0], (curve.y - lo[1]) / span[1]])
    return _near(pts, (a - lo) / span, 1e-6) or _polyline_cuts(pts, (a - lo) / span,
                                                                (b - lo) / span)


def _polyline_cuts(pts, a, b):
    p, q = pts[:-1], pts[1:]

    def orient(u, v, w):
        return (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1]) \
            - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])

    return bool(np.any((orient(a, b, p) * orient(a, b, q) <= 0)
                       & (orient(p, q, a) * orient(p, q, b) <= 0)))


def test_a_coarse_map_traces_every_boundary_the_curves_alone_find(table1):
    """Tester's finding: a 5 x 5 map of (Csh, Lg) at 100 m/s reported one curve (and an HH
    point on `curves=(0,)`) where `boundary` finds two: in a plane of two parameters the map
    seeded the tracer only from its own sign changes, and skipped a sign change that any
    curve passed within 2 cell lengths of (half the plane on a 5 x 5 map). Now every sign
    change between neighbouring cells has a curve through its zero, found here by Brent's
    method on the public eigenvalues, and the curves are those of the plane without a map."""
    import shimmylab as sl
    from shimmylab.studies.boundary import hopf_curves

    xaxis, yaxis = CSH_LG
    res = sl.stability_map(table1, speed=100.0, Csh=sl.linspace(0, 100, 5),
                           Lg=sl.linspace(0.3, 1.0, 5))
    alone = hopf_curves(table1, GridAxis("Csh", 0.0, 100.0, 2), GridAxis("Lg", 0.3, 1.0, 2),
                        speed=100.0)
    assert len(alone.curves) == 2
    assert len(res.curves) == len(alone.curves)
    assert sorted(round(float(c.frequency.max()), 3) for c in res.curves) == \
        sorted(round(float(c.frequency.max()), 3) for c in alone.curves)
    lo, span = np.array([0.0, 0.3]), np.array([100.0, 0.7])
    zeros = _sign_change_zeros(table1, xaxis, yaxis, res.dataset, 100.0)
    assert len(zeros) >= 4
    for a, b, z in zeros:
        assert any(_crosses(c, a, b, lo, span) for c in res.curves), (a, b)
        # and through the zero itself (to the polyline's chord: < 1e-3 of the plane)
        assert any(_near(np.column_stack([(c.x - lo[0]) / span[0], (c.y - lo[1]) / span[1]]),
                         (z - lo) / span, 1e-3) for c in res.curves), (a, b, z)
    assert res.boundary.missed_crossings == []
    hh = [p for p in res.points if p.kind == "HH"]
    assert len(hh) == 1 and sorted(hh[0].curves) == [0, 1]
    # the HH point: two pairs on the axis at the two curves' frequencies (numpy)
    e = eigenvalues(table1.with_values(Csh=hh[0].x, Lg=hh[0].y), 100.0).eigenvalues
    on = np.sort(e[(e.imag > 0) & (np.abs(e.real) < 1e-8 * np.abs(e))].imag / (2 * np.pi))
    assert on == pytest.approx(sorted(hh[0].frequency_hz), rel=1e-8)
    ref = next(p for p in alone.points if p.kind == "HH")
    assert (hh[0].x, hh[0].y) == pytest.approx((ref.x, ref.y), rel=1e-8)


@pytest.mark.parametrize("count", [3, 5, 8, 20])
def test_the_boundary_does_not_depend_on_the_map_count(table1, count):
    from shimmylab.studies.boundary import hopf_curves

    xaxis, yaxis = GridAxis("Csh", 0.0, 100.0, count), GridAxis("Lg", 0.3, 1.0, count)
    ds = stability_map(table1, [xaxis, yaxis], speed=100.0)
    res = hopf_curves(table1, xaxis, yaxis, speed=100.0, grid=ds)
    assert len(res.curves) == 2 and res.missed_crossings == []
    assert sorted(p.kind for p in res.points) == ["GH", "HH"]


def test_a_sign_change_no_curve_explains_is_warned_naming_the_cells(table1, monkeypatch,
                                                                    capsys, tmp_path):
    """Where a curve cannot be traced through a sign change of the map, the result says so
    (``missed_crossings``, a ``BoundaryWarning`` naming the cells, one ``warning:`` line in
    ``shimmylab map``), never a silent missing curve. Here the tracer is made to fail on the
    20-24 Hz mode: the 5 x 5 map's sign change at Csh = 100 between Lg = 0.65 and 0.825 m
    is named, and so is the HH point whose second curve is missing."""
    from shimmylab.cli import run
    from shimmylab.studies import boundary

    real = boundary._trace_pair

    def failing(plane, u0, lam0, **kw):
        if abs(lam0.imag) / (2 * np.pi) > 19.0:  # no curve for the 20-24 Hz mode
            return u0[None], np.array([lam0]), plane.eigs(u0), False
        return real(plane, u0, lam0, **kw)

    monkeypatch.setattr(boundary, "_trace_pair", failing)
    xaxis, yaxis = CSH_LG
    ds = stability_map(table1, [xaxis, yaxis], speed=100.0)
    with pytest.warns(boundary.BoundaryWarning) as caught:
        res = boundary.hopf_curves(table1, xaxis, yaxis, speed=100.0, grid=ds)
    assert len(res.curves) == 1
    missed = [(tuple(a), tuple(b)) for a, b in res.missed_crossings]
    assert ((100.0, 0.65), (100.0, 0.825)) in [
        (tuple(np.round(a, 6)), tuple(np.round(b, 6))) for a, b in missed]
    text = " ".join(str(w.message) for w in caught)
    assert "Csh = 100" in text and "Lg = 0.65" in text and "Lg = 0.825" in text
    hh = [p for p in res.points if p.kind == "HH"]
    assert all(len(p.curves) == 1 for p in hh) and "HH" in text
    assert all("\n" not in str(w.message) for w in caught)
    code = run(["map", "--grid", "Csh=0:100:5", "--grid", "Lg=0.3:1:5", "--speed", "100",
                "--out", str(tmp_path / "m.csv"), "--boundary", str(tmp_path / "b.csv")])
    err = capsys.readouterr().err
    assert code == 0
    lines = [x for x in err.splitlines() if x.startswith("warning:")]
    assert len(lines) == 2, err  # the map's crossings and the HH point, one line each
    assert "Lg = 0.825" in lines[0] and "UserWarning" not in err and "BoundaryWarning" not in err
