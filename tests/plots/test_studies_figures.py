"""Study and map figures: axes drawn as the grid was made (linear, log, log10 of values)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from shimmylab.plots.studies import axis_scale, cell_edges, geometric, map_figure  # noqa: E402


def test_geometric_grids_are_recognised():
    assert geometric(np.geomspace(1.0, 1000.0, 30))
    assert not geometric(np.linspace(1.0, 1000.0, 30))
    assert not geometric(np.array([1.0, 2.0]))  # too short to tell
    assert not geometric(np.geomspace(1.0, 1000.0, 5) * -1.0)


def test_cell_edges_centre_the_cells_on_the_grid_values():
    lin = np.linspace(0.0, 10.0, 6)
    np.testing.assert_allclose(cell_edges(lin), np.arange(-1.0, 12.0, 2.0))
    log = np.geomspace(1.0, 1e4, 5)
    edges = cell_edges(log)
    # each value is the geometric mean of its cell's edges
    np.testing.assert_allclose(np.sqrt(edges[:-1] * edges[1:]), log, rtol=1e-12)
    # a grid up to 1e308: half a cell past it would overflow; the cell ends at the value
    far = cell_edges(np.geomspace(1e8, 1e308, 3))
    assert np.all(np.isfinite(far)) and far[-1] == 1e308
    near = cell_edges(np.geomspace(1e-308, 1e-8, 3))
    assert near[0] == 1e-308


@pytest.mark.parametrize("values, scale", [
    (np.linspace(0.5, 100.0, 9), "linear"),
    (np.geomspace(1.0, 1e3, 9), "log"),
    (np.geomspace(1.0, 1e300, 31), "log10"),  # past matplotlib's log scale
])
def test_map_axes_follow_the_grid(values, scale):
    import xarray as xr

    speeds = np.linspace(10.0, 100.0, 4)
    growth = np.outer(values, speeds) * 0.0 + np.linspace(-1.0, 1.0, speeds.size)
    ds = xr.Dataset({"growth_rate": (("K1", "V"), growth)},
                    coords={"K1": ("K1", values, {"units": "N/m"}),
                            "V": ("V", speeds, {"units": "m/s"})})
    fig = map_figure(ds, [], "V", "K1")
    ax = fig.axes[0]
    assert axis_scale(values) == scale
    assert ax.get_yscale() == ("log" if scale == "log" else "linear")
    assert ax.get_xscale() == "linear"
    assert ax.get_ylabel().startswith("log10 of") == (scale == "log10")
    lo, hi = ax.get_ylim()
    expected = np.log10(values) if scale == "log10" else values
    assert lo <= expected[0] and hi >= expected[-1]
    fig.savefig(__import__("io").BytesIO(), format="png")  # draws without overflow


def test_curves_of_one_mode_shape_are_told_apart_by_frequency():
    from shimmylab.plots.studies import curve_name
    from shimmylab.studies.boundary import BoundaryCurve

    x = np.array([1.0, 2.0, 3.0])

    def curve(freq, kind="hopf"):
        return BoundaryCurve(x=x, y=x, frequency=np.asarray(freq, float), kind=kind,
                             closed=False, mode="torsion")

    assert curve_name(curve([9.13, 10.0, 10.57])) == "torsion, 9.13-10.6 Hz"
    assert curve_name(curve([11.7, 11.7, 11.7])) == "torsion, 11.7 Hz"
    assert curve_name(curve([0.0, 0.0, 0.0], kind="divergence")) == "torsion"


def test_no_onset_is_stable_up_to_vmax_only_where_stable_at_vmin():
    """thota-5dof on 0.5-5 m/s: unstable at 0.5 m/s, restabilised at 1.43, no onset up to
    5 m/s. Neither figure may call that "stable up to 5 m/s" (they did, from the NaN critical
    speed alone); a range that starts stable (2-5 m/s) is."""
    import shimmylab as sl
    from shimmylab.plots.studies import study_figure, sweep_figure
    from shimmylab.studies.oneparam import StudyAxis, one_parameter

    gear = sl.load("thota-5dof")
    cpsi = gear.values()["cpsi"]
    for vmin, label in ((0.5, "unstable at 0.5 m/s, no onset up to 5 m/s"),
                        (2.0, "no crossing up to 5 m/s")):
        res = sl.sweep(gear, vmin=vmin, vmax=5.0, cpsi=sl.linspace(0.8 * cpsi, 1.2 * cpsi, 5))
        stable0 = res.dataset.stable_at_vmin.values
        assert np.all(np.isnan(res.dataset.critical_speed.values))
        assert np.all(stable0 == (vmin > 1.5))  # the engine's own verdict, per point
        labels = [t.get_text() for t in sweep_figure(res).axes[0].get_legend().get_texts()]
        assert labels == [label]
    two = sl.sweep(gear, vmin=0.5, vmax=5.0, cpsi=sl.linspace(0.8 * cpsi, 1.2 * cpsi, 3),
                   cdelta=sl.linspace(0.5, 2.0, 3))
    assert np.all(two.dataset.stable_at_vmin.values == 0)
    legend = sweep_figure(two).axes[0].get_legend()
    assert [t.get_text() for t in legend.get_texts()] == [
        "unstable at 0.5 m/s, no onset up to 5 m/s"]
    axis = StudyAxis("cpsi", "torsional damping", "N m s/rad", cpsi, 0.8 * cpsi, 1.2 * cpsi, 5)
    ds = one_parameter(gear, axis, vmin=0.5, vmax=5.0)
    fig = study_figure(ds, axis)
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert texts and all(t == "unstable at 0.5 m/s, no onset up to 5 m/s" for t in texts)


def _codim_markers(fig):
    """The codimension-two points a figure marks: (legend label, x, y) of each marker."""
    from shimmylab.plots.studies import CODIM_TWO_STYLE

    texts = {text for _m, _f, text in CODIM_TWO_STYLE.values()}
    ax = fig.axes[0]
    handles, labels = ax.get_legend_handles_labels()
    styles = {lab: (h.get_marker(), h.get_markerfacecolor()) for h, lab in
              zip(handles, labels, strict=True) if lab in texts}
    marks = sorted((ln.get_marker(), float(ln.get_xdata()[0]), float(ln.get_ydata()[0]))
                   for ln in ax.get_lines()
                   if len(ln.get_xdata()) == 1 and ln.get_linestyle() == "None")
    return styles, marks


def test_study_maps_mark_the_codim_two_points_as_map_does(tmp_path, monkeypatch):
    """``shimmylab study``'s maps computed the HH/GH points and drew none; ``map --plot``
    draws them. Table 1's (V, Lg) map has the HH point where the two curves cross (about
    159 m/s, Lg 0.52 m): the study's map marks it as ``MapResult.plot()`` marks the same
    plane's (the same markers and legend), where ``sl.stability_map`` locates it."""
    import xarray as xr

    import shimmylab as sl
    import shimmylab.cli.studies as cli_studies
    from shimmylab.cli import run

    figures = {}
    monkeypatch.setattr(cli_studies, "save_figure",
                        lambda fig, path: figures.__setitem__(path.rsplit("/", 1)[-1], fig))
    out = tmp_path / "study"
    assert run(["study", "--out", str(out), "--points", "5", "--map-speeds", "41",
                "--quiet"]) == 0
    ds = xr.load_dataset(out / "map-V-Lg.nc", engine="h5netcdf")
    lg, v = ds["Lg"].values, ds["V"].values
    mp = sl.stability_map(sl.load(), V=sl.linspace(float(v[0]), float(v[-1]), v.size),
                          Lg=sl.linspace(float(lg[0]), float(lg[-1]), lg.size))
    assert [p.kind for p in mp.points] == ["HH"]
    styles, marks = _codim_markers(figures["map-V-Lg.png"])
    api_styles, api_marks = _codim_markers(mp.plot())
    assert styles == api_styles and set(styles) == {
        "HH: Hopf-Hopf (two modes on the boundary)"}
    assert len(marks) == len(api_marks) == 1
    for fig in (figures["map-V-Lg.png"], figures["map-V-Csh.png"]):  # legends outside
        _assert_legend_clear(fig)
    (m, x, y), (am, ax_, ay) = marks[0], api_marks[0]
    assert m == am == "s"
    assert (x, y) == pytest.approx((ax_, ay), rel=1e-9)
    assert (x, y) == pytest.approx((mp.points[0].x, mp.points[0].y), rel=1e-12)
    # the HH point: two pairs on the axis there (numpy, the gear at that Lg and speed)
    eigs = sl.load().replace(Lg=y).modes(x).eigenvalues
    on_axis = eigs[(eigs.imag > 0) & (np.abs(eigs.real) < 1e-8 * np.abs(eigs))]
    assert len(on_axis) == 2


def test_curve_labels_are_written_where_they_hold():
    """Each stretch of one crossing-mode label is named on the curve at a point of that
    stretch (the label ``critical`` gives the crossing there): Table 1's curve from Csh = 0
    is torsion at its start and lateral bending further on, and says so in both places."""
    import shimmylab as sl

    res = sl.load().hopf_curves(V=sl.linspace(0, 200, 2), Csh=sl.linspace(0, 300, 2),
                                lyapunov=False)
    for fig in (res.plot(), map_figure(sl.stability_map(
            sl.load(), boundary=False, V=sl.linspace(0, 200, 5),
            Csh=sl.linspace(0, 300, 4)).dataset, res.curves, "V", "Csh")):
        notes = [(t.get_text(), t.xy) for t in fig.axes[0].texts]
        runs = sum(1 + sum(a != b for a, b in zip(c.modes[:-1], c.modes[1:], strict=True))
                   for c in res.curves)
        assert len(notes) == runs
        for text, (x, y) in notes:
            assert any(c.modes[k] == text for c in res.curves
                       for k in np.flatnonzero((c.x == x) & (c.y == y)))
        assert {"torsion", "lateral bending"} <= {t for t, _xy in notes}


def _assert_legend_clear(fig):
    """The legend lies outside the axes (and their x axis, and the colour bar), whole on the
    figure; nothing drawn is cut at the figure's edges. Measured by the Agg renderer."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()
    fig.draw(renderer)
    a = fig.axes[0]
    legend = a.get_legend()
    assert legend is not None
    box = legend.get_window_extent(renderer)
    assert not box.overlaps(a.get_window_extent(renderer))
    assert not box.overlaps(a.xaxis.get_tightbbox(renderer))  # below the tick labels and label
    for other in fig.axes[1:]:  # the colour bar
        assert not box.overlaps(other.get_tightbbox(renderer))
    whole = fig.bbox
    assert whole.x0 <= box.x0 and box.x1 <= whole.x1 and whole.y0 <= box.y0 and box.y1 <= whole.y1
    drawn = fig.get_tightbbox(renderer)  # inches
    w, h = fig.get_size_inches()
    assert drawn.x0 >= -1e-6 and drawn.y0 >= -1e-6 and drawn.x1 <= w + 1e-6 and drawn.y1 <= h + 1e-6
    return [t.get_text() for t in legend.get_texts()]


def test_map_legends_lie_outside_the_axes():
    """Inside the axes (``loc="best"``) the legend of ``map --speed 100 --grid Csh=0:300:5
    --grid Lg=0.25:1:5`` covered the black boundary curve below Lg ~ 0.4 m: the curve seemed
    to end there. The map (MapResult.plot, as ``map --plot``) and the Hopf curves figure
    (``boundary --plot``) draw their legends below the axes, every entry on the figure."""
    import shimmylab as sl
    from shimmylab.plots.studies import hopf_curves_figure

    mp = sl.stability_map(sl.load(), speed=100.0, Csh=sl.linspace(0, 300, 5),
                          Lg=sl.linspace(0.25, 1.0, 5))
    assert len(mp.curves) == 2 and "HH" in [p.kind for p in mp.points]
    for fig in (mp.plot(), hopf_curves_figure(mp.boundary)):
        labels = _assert_legend_clear(fig)
        assert "HH: Hopf-Hopf (two modes on the boundary)" in labels
        assert sum(t.startswith(("boundary: ", "curve ")) for t in labels) == 2
    # the curve the legend hid: drawn below Lg = 0.4 m, where the legend no longer lies
    assert min(float(np.min(c.y)) for c in mp.curves) < 0.4


def test_legend_promises_no_subcritical_stretch_the_figure_does_not_draw():
    """thota-7dof's loop is subcritical only inside the unstable region (no red stretch is
    drawn there): its legend said "partly subcritical"."""
    from types import SimpleNamespace

    from shimmylab.plots.studies import _criticality_words

    sub = np.array([False, True, True, False])
    inside = np.array([False, True, True, True])
    assert _criticality_words(SimpleNamespace(subcritical=sub, others_unstable=inside)) == \
        "supercritical on the boundary; subcritical only inside the unstable region"
    assert _criticality_words(SimpleNamespace(subcritical=sub, others_unstable=~sub)) == \
        "partly subcritical"
    assert _criticality_words(SimpleNamespace(subcritical=~np.ones(4, bool),
                                              others_unstable=inside)) == "supercritical"


def _study_lines(fig):
    """The critical-speed line, the dashed mode-change lines and the frequency line."""
    top, bottom = fig.axes[0], fig.axes[1]
    (speed,) = [ln for ln in top.get_lines() if ln.get_label() == "critical speed"]
    dashed = [ln for ln in top.get_lines() if ln.get_linestyle() == "--"]
    (freq,) = [ln for ln in bottom.get_lines() if len(ln.get_xdata()) > 2]
    return speed, dashed, freq


def test_study_figure_draws_the_corner_at_the_located_switch():
    """study-Lg.png stopped the curve at Lg = 0.5125 m (156.4 m/s), restarted it at 0.525 m
    (154.8 m/s) and put the "critical mode changes" line at the cell's middle, 0.51875 m.
    The critical speed is continuous with a corner at the Hopf-Hopf point, where the
    continued (V, Lg) boundary puts it (158.894 m/s at Lg = 0.5185 m): the curve runs
    through it, unbroken, and the dashed line is there; the frequency curve breaks there
    (two modes)."""
    import shimmylab as sl
    from shimmylab.plots.studies import study_figure
    from shimmylab.studies.oneparam import one_parameter, study_axes

    gear = sl.load()
    axis = next(a for a in study_axes(gear) if a.name == "Lg")
    ds = one_parameter(gear, axis)
    hh = next(p for p in gear.hopf_curves(V=sl.linspace(0, 200, 2), Lg=sl.linspace(0.25, 1, 2),
                                          lyapunov=False).points if p.kind == "HH")
    speed, dashed, freq = _study_lines(study_figure(ds, axis))
    x, v = np.asarray(speed.get_xdata(), float), np.asarray(speed.get_ydata(), float)
    assert np.all(np.isfinite(v))  # no gap anywhere
    near = (x > 0.45) & (x < 0.6)
    k = int(np.argmax(np.where(near, v, -np.inf)))
    assert x[k] == pytest.approx(hh.y, rel=1e-6) and v[k] == pytest.approx(hh.x, rel=1e-6)
    assert np.max(ds.critical_speed.values[(ds.Lg.values > 0.45) & (ds.Lg.values < 0.6)]) \
        < hh.x - 2.0  # the grid alone misses the corner by 2.5 m/s
    (line,) = dashed
    assert list(line.get_xdata()) == pytest.approx([hh.y, hh.y], rel=1e-6)
    fx, fy = np.asarray(freq.get_xdata(), float), np.asarray(freq.get_ydata(), float)
    (gap,) = np.flatnonzero(np.isnan(fy))
    assert fx[gap - 1] == fx[gap + 1] == pytest.approx(hh.y, rel=1e-6)
    assert sorted((fy[gap - 1], fy[gap + 1])) == pytest.approx(sorted(hh.frequency_hz),
                                                               rel=1e-5)


@pytest.mark.parametrize("name", ["Ks", "H1", "Ktheta"])
def test_study_figure_has_no_false_gap_at_a_mode_change(name):
    """study-Ks/H1/Ktheta.png had the same gap: the curve is now continuous through the
    located switch, which the dashed line marks, and critical_speeds (one gear) gives the
    drawn speed there."""
    import shimmylab as sl
    from shimmylab.plots.studies import study_figure
    from shimmylab.studies.oneparam import located, one_parameter, study_axes

    gear = sl.load()
    axis = next(a for a in study_axes(gear) if a.name == name)
    ds = one_parameter(gear, axis)
    (w,) = located(ds, name)[1]
    speed, dashed, _freq = _study_lines(study_figure(ds, axis))
    x, v = np.asarray(speed.get_xdata(), float), np.asarray(speed.get_ydata(), float)
    (k,) = np.flatnonzero(x == w.at)
    assert x[k - 1] == w.lo and x[k + 1] == w.hi
    assert np.all(np.isfinite(v[k - 3:k + 4]))  # no gap around it
    assert [ln.get_xdata()[0] for ln in dashed] == [w.at]
    moved = axis.params(gear, np.array([w.at]))
    one = gear.with_values(**{p: float(a[0]) for p, a in moved.items()})
    assert v[k] == pytest.approx(one.critical(vmin=0, vmax=200).critical_speed_m_s, rel=1e-5)


def test_study_figure_band_starts_at_the_located_edge():
    """Csh: the curve ran to the last grid point with a crossing (125, 197.0 m/s) and the
    "stable up to 200 m/s" band started at the cell's middle (127.5); the crossing leaves
    the speed range at Csh = 126.6: the curve reaches 200 m/s there and the band starts
    there."""
    import shimmylab as sl
    from shimmylab.plots.studies import study_figure
    from shimmylab.studies.oneparam import located, one_parameter, study_axes

    gear = sl.load()
    axis = next(a for a in study_axes(gear) if a.name == "Csh")
    ds = one_parameter(gear, axis)
    (edge,) = located(ds, "Csh")[0]
    fig = study_figure(ds, axis)
    speed, _dashed, _freq = _study_lines(fig)
    x, v = np.asarray(speed.get_xdata(), float), np.asarray(speed.get_ydata(), float)
    last = int(np.flatnonzero(np.isfinite(v))[-1])
    assert x[last] == pytest.approx(edge.at) and v[last] == pytest.approx(200.0, rel=1e-4)
    assert round(edge.at, 1) == 126.6
    (band,) = fig.axes[0].patches
    assert band.get_x() == pytest.approx(edge.at) and \
        band.get_x() + band.get_width() == pytest.approx(300.0)
    just = gear.with_values(Csh=edge.at * (1 - 1e-6)).critical(vmin=0, vmax=200)
    assert just.critical_speed_m_s == pytest.approx(200.0, rel=1e-4)


def test_study_figure_of_a_dataset_without_located_points():
    """A study dataset without the located attributes (made otherwise): the change of mode
    is not located, so both curves break in the middle of the cell, as before."""
    import shimmylab as sl
    from shimmylab.plots.studies import study_figure
    from shimmylab.studies.oneparam import StudyAxis, one_parameter

    gear = sl.load()
    axis = StudyAxis("Lg", "strut height Lg", "m", 0.5, 0.25, 1.0, 61)
    ds = one_parameter(gear, axis)
    ds.attrs = {k: v for k, v in ds.attrs.items()
                if not k.startswith(("mode_switch_", "no_crossing_edge_"))}
    speed, dashed, _freq = _study_lines(study_figure(ds, axis))
    v = np.asarray(speed.get_ydata(), float)
    (gap,) = np.flatnonzero(np.isnan(v))
    mid = 0.5 * (0.5125 + 0.525)  # between the grid points
    assert speed.get_xdata()[gap] == pytest.approx(mid)
    assert [ln.get_xdata()[0] for ln in dashed] == pytest.approx([mid])


def test_study_figure_labels_its_axis_as_every_figure_does():
    """The one-parameter study figure wrote 'Torsional inertia [kg m^2]' (no symbol) where
    the maps write 'torsional inertia Iz [kg m^2]' (plots.common.axis_label)."""
    import shimmylab as sl
    from shimmylab.plots.studies import study_figure
    from shimmylab.studies.oneparam import one_parameter, study_axes

    gear = sl.load("thota-5dof")
    axis = next(a for a in study_axes(gear) if a.name == "Iz")
    axis = type(axis)(axis.name, axis.label, axis.unit, axis.nominal, axis.start, axis.stop, 3)
    fig = study_figure(one_parameter(gear, axis, vmin=0.5, vmax=20.0), axis)
    assert fig.axes[-1].get_xlabel() == "torsional inertia Iz [kg m^2]"


def test_study_figure_marks_a_critical_speed_between_two_points_without_one():
    """thota-5dof, Iz on 5 points: Iz = 50 has a critical speed (9.51 m/s), its neighbour
    70.7 none (unstable at 0.5 m/s); no line reaches it, and it was not drawn at all."""
    import dataclasses

    import shimmylab as sl
    from shimmylab.plots.studies import study_figure
    from shimmylab.studies.oneparam import one_parameter, study_axes

    gear = sl.load("thota-5dof")
    axis = next(a for a in study_axes(gear) if a.name == "Iz")
    axis = dataclasses.replace(axis, count=5)  # the study's own 5 points (geometric)
    ds = one_parameter(gear, axis, vmin=0.5, vmax=100.0)
    x, vcr = ds.Iz.values, ds.critical_speed.values
    assert np.isfinite(vcr[0]) and not np.isfinite(vcr[1])
    # the engine's value there, by the single-gear route
    alone = gear.replace(Iz=float(x[0])).critical(vmin=0.5, vmax=100.0).critical_speed_m_s
    assert vcr[0] == pytest.approx(alone, rel=1e-9)

    def visible(line) -> bool:
        """The point is in ``line`` and drawn: as a marker, or joined to a finite neighbour
        (a lone point of a plain line between NaNs is not drawn)."""
        px, py = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        for i in np.flatnonzero((px == x[0]) & np.isclose(py, vcr[0])):
            near = [py[j] for j in (i - 1, i + 1) if 0 <= j < len(py)]
            if line.get_marker() not in ("None", "", None) or np.isfinite(near).any():
                return True
        return False

    assert any(visible(line) for line in study_figure(ds, axis).axes[0].lines)
