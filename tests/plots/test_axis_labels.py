"""One quantity, one axis label in every figure (plots.common.axis_label).

``map`` said "Shimmy damper damping [N m s/rad]", the study's maps "shimmy damper
damping Csh", ``boundary`` "V [m/s]" where ``map`` said "forward speed".
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402

import shimmylab as sl  # noqa: E402
from shimmylab.plots.common import axis_label, parameter_meaning  # noqa: E402
from shimmylab.plots.studies import (  # noqa: E402
    hopf_curves_figure,
    limit_figure,
    map_figure,
    sweep_figure,
)

CSH = "shimmy damper damping Csh [N m s/rad]"
SPEED = "forward speed V [m/s]"


@pytest.mark.parametrize(("args", "label"), [
    (("Csh", "N m s/rad", "Shimmy damper damping"), CSH),  # a model's description
    (("Csh", "N m s/rad", "shimmy damper damping Csh"), CSH),  # a study axis: symbol once
    (("V", "m/s", "forward speed"), SPEED), (("V", "m/s"), SPEED),
    (("V", "m/s", "taxi speed"), "taxi speed V [m/s]"),
    (("slenderness", "-", "slenderness Lg/d"), "slenderness Lg/d [-]"),
    (("zeta", "1", "Damping ratio of the strut material (eqs. 8, 10)"),
     "damping ratio of the strut material (eqs. 8, 10) zeta [-]"),
    (("Ks", "N/m", "Ks"), "Ks [N/m]"), (("Fz", "N"), "Fz [N]"),
    (("x", "", "GH value"), "GH value x [-]"),  # an acronym keeps its capitals
])
def test_axis_label(args, label):
    assert axis_label(*args) == label


def test_log10_axes_say_so():
    assert axis_label("Ks", "N/m", "Lateral bending stiffness of the strut", scale="log10") \
        == "log10 of lateral bending stiffness of the strut Ks [N/m]"


def test_the_meaning_is_the_models_description():
    gear = sl.load("xiao2025-table1")
    assert parameter_meaning("xiao2025", "Csh") == gear.model.Parameters.description("Csh")
    assert parameter_meaning("xiao2025", "V") == "forward speed"
    assert parameter_meaning("no-such-model", "Csh") == parameter_meaning("xiao2025", "nope") \
        == ""


@pytest.fixture(scope="module")
def gear():
    return sl.load("xiao2025-table1")


def test_map_study_map_sweep_design_and_boundary_label_csh_and_v_alike(gear):
    from shimmylab.studies.design import minimum_damper
    from shimmylab.studies.oneparam import study_axes, study_maps

    labels = []
    m = gear.stability_map(V=sl.linspace(20, 200, 5), Csh=sl.linspace(0, 300, 5),
                           boundary=False)
    ax = map_figure(m.dataset, [], "V", "Csh").axes[0]  # shimmylab map
    labels.append((ax.get_xlabel(), ax.get_ylabel()))
    csh = next(a for a in study_axes(gear, count=5) if a.name == "Csh")
    ((_axis, ds, _curves),) = study_maps(gear, [csh], vmin=0.0, vmax=200.0, speeds=5)
    ax = map_figure(ds, [], "V", "Csh").axes[0]  # shimmylab study's map-V-Csh.png
    labels.append((ax.get_xlabel(), ax.get_ylabel()))
    assert labels == [(SPEED, CSH)] * 2
    ax = sweep_figure(gear.sweep(Csh=sl.linspace(20, 300, 4))).axes[0]
    assert ax.get_xlabel() == CSH
    ax = limit_figure(minimum_damper(gear, speed=100.0)).axes[0]
    assert ax.get_xlabel() == CSH


def test_the_boundary_figure_names_its_axes_and_its_gear_once():
    gear = sl.load("thota-7dof")
    curves = gear.hopf_curves(V=sl.linspace(0.5, 100, 2), Fz=sl.linspace(20000, 160000, 2),
                              lines=5, lyapunov=False)
    ax = hopf_curves_figure(curves).axes[0]
    fz = gear.model.Parameters.description("Fz")
    assert ax.get_xlabel() == SPEED
    assert ax.get_ylabel() == f"{fz[0].lower()}{fz[1:]} Fz [N]"
    title = ax.get_title()
    assert title.startswith("thota-7dof (force magic): ") and title.count("thota-7dof") == 1
