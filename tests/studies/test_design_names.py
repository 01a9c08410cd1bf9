"""design.margin's refusals name its own arguments (speed, required), not those of the
functions it calls (vmax, margin_)."""

from __future__ import annotations

import pytest

from shimmylab import load_source
from shimmylab.errors import InputError
from shimmylab.studies.design import margin, maximum_strut, minimum_damper


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"speed": 50.0, "required": 0.5}, r"^required: must be at least 1 \(got 0.5\)"),
    # the search to 3 x required x speed past MAX_SPEED was "vmax: 3e+20 m/s is beyond"
    ({"speed": 1e20}, r"^speed: 1e\+20 m/s: the search would run to 3e\+20 m/s"),
    ({"speed": 50.0, "required": 2e13}, r"^speed: 50 m/s: the search would run to 3e\+15"),
])
def test_margin_names_its_arguments(kwargs, message):
    with pytest.raises(InputError, match=message):
        margin(load_source("xiao2025-table1"), **kwargs)


@pytest.mark.parametrize("call", [minimum_damper, maximum_strut])
def test_limit_searches_check_their_reach_before_any_work(call, monkeypatch):
    """The scan runs to SEARCH x margin x speed: past MAX_SPEED it is refused in the library
    (it was checked by the CLI alone), before any critical speed is computed."""
    import shimmylab.studies.design as design

    def no_work(*args, **kwargs):
        raise AssertionError("a scan ran")

    monkeypatch.setattr(design, "_scan", no_work)
    gear = load_source("xiao2025-table1")
    with pytest.raises(InputError, match=r"^speed: 1e\+15 m/s: the search would run to 3e\+15 "
                                         r"m/s.*use a smaller speed$"):
        call(gear, speed=1e15)
    with pytest.raises(InputError, match=r"^speed: 50 m/s: .* 1\.5e\+16 m/s.*speed or margin$"):
        call(gear, speed=50.0, margin_=1e14)
