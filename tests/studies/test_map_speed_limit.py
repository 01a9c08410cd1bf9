"""A map's speeds (a V axis, or the fixed ``speed``) are limited as the engine's are: up to
``MAX_SPEED``, refused beyond it with the message of ``critical``/``modes`` naming the axis
or argument (the map took V up to 1e16 m/s, which ``modes`` and ``critical`` refuse)."""

from __future__ import annotations

import re

import numpy as np
import pytest

import shimmylab as sl
from shimmylab import InputError, eigenvalues
from shimmylab.linear.stability import MAX_SPEED, critical_speeds
from shimmylab.studies.boundary import hopf_curves
from shimmylab.studies.maps import stability_map
from shimmylab.studies.sweeps import GridAxis

_BEYOND = 10 * MAX_SPEED


def _engine_message(name: str, table1) -> str:
    """What ``modes`` says of a speed beyond MAX_SPEED, with ``speed`` replaced by ``name``."""
    with pytest.raises(InputError) as exc:
        eigenvalues(table1, _BEYOND)
    text = str(exc.value)
    assert text.startswith("speed: ")
    return f"{name}: {text.removeprefix('speed: ')}"


@pytest.mark.parametrize("ends", [(0.0, _BEYOND), (_BEYOND, 0.0), (50.0, np.nextafter(
    MAX_SPEED, np.inf))])
def test_a_v_axis_beyond_max_speed_is_refused_naming_the_axis(table1, ends):
    want = _engine_message("axes V", table1).replace(f"{_BEYOND:g}", f"{max(ends):g}")
    with pytest.raises(InputError, match=f"^{re.escape(want)}$"):
        stability_map(table1, [GridAxis("V", *ends, 3), GridAxis("Csh", 50.0, 150.0, 2)])
    # critical says the same of the same speed (its argument named)
    with pytest.raises(InputError, match=re.escape(want.removeprefix("axes V: "))):
        critical_speeds(table1, vmin=0.0, vmax=max(ends))


def test_a_fixed_speed_beyond_max_speed_is_refused_as_modes_refuses_it(table1):
    want = _engine_message("speed", table1)
    axes = [GridAxis("Csh", 50.0, 150.0, 2), GridAxis("K1", 5e4, 1e5, 2)]
    with pytest.raises(InputError, match=f"^{re.escape(want)}$"):
        stability_map(table1, axes, speed=_BEYOND)
    # the boundary of the same plane checks its speed by the same rule
    with pytest.raises(InputError, match=f"^{re.escape(want)}$"):
        hopf_curves(table1, *axes, speed=_BEYOND)


@pytest.mark.parametrize("boundary", [False, True])
def test_the_facade_map_refuses_before_any_work(table1, boundary, tmp_path):
    want = _engine_message("axes V", table1)
    out = tmp_path / "map.nc"
    with pytest.raises(InputError, match=f"^{re.escape(want)}$"):
        sl.stability_map(table1, V=sl.linspace(0.0, _BEYOND, 3),
                         Csh=sl.linspace(50.0, 150.0, 2), boundary=boundary, out=str(out))
    with pytest.raises(InputError, match=f"^{re.escape(want)}$"):
        sl.load().stability_map(V=sl.linspace(0.0, _BEYOND, 3), Csh=sl.linspace(50.0, 150.0, 2),
                                boundary=boundary)
    assert list(tmp_path.iterdir()) == []


def test_a_v_axis_up_to_max_speed_is_kept(table1):
    """The limit is inclusive, as for ``critical`` (``vmax <= MAX_SPEED``)."""
    ds = stability_map(table1, [GridAxis("V", 0.0, MAX_SPEED, 2),
                                GridAxis("Csh", 50.0, 150.0, 2)])
    assert ds["V"].values.tolist() == [0.0, MAX_SPEED]
    critical_speeds(table1, vmin=0.0, vmax=MAX_SPEED)  # accepted there too


@pytest.mark.parametrize("ends", [(0.0, np.inf), (np.nan, 10.0)])
def test_a_v_axis_that_is_not_finite_is_refused(table1, ends):
    """Such an axis gave a map of NaN speeds (all refused as 'unresolved', naming Csh)."""
    with pytest.raises(InputError, match=r"^axes V: speeds must be finite "):
        stability_map(table1, [GridAxis("V", *ends, 3), GridAxis("Csh", 50.0, 150.0, 2)])
