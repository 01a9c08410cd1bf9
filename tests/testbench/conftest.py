"""Rig campaigns built once per test session (each takes seconds to simulate)."""

from __future__ import annotations

import pytest

from shimmylab import load_source
from shimmylab.testbench.rig import rig_campaign


@pytest.fixture(scope="session")
def campaign(tmp_path_factory):
    """The Table 2 gear on the flywheel at 10 and 30 m/s (taxi runs only)."""
    folder = tmp_path_factory.mktemp("rig") / "campaign"
    return rig_campaign(load_source("xiao2025-table2"), folder, speeds=(10.0, 30.0),
                        duration=4.0, noise=1e-6)


@pytest.fixture(scope="session")
def seed_campaign(tmp_path_factory):
    """Rig data of the Table 1 gear with a smaller damper (Csh = 80) than the model's 100,
    with impact runs."""
    folder = tmp_path_factory.mktemp("corr") / "campaign"
    return rig_campaign(load_source(sets=["Csh=80"]), folder, speeds=(90, 100, 105, 110),
                        duration=3.0, impact=0.5, noise=1e-5)


@pytest.fixture(scope="session")
def sigma_campaign(tmp_path_factory):
    """Impact runs of the Table 2 gear with a relaxation length of 0.15 m."""
    folder = tmp_path_factory.mktemp("sigma") / "campaign"
    return rig_campaign(load_source("xiao2025-table2", sets=["sigma=0.15"]), folder,
                        speeds=(5, 15, 25), duration=0.5, impact=20.0, noise=1e-6, fs=20000.0)


@pytest.fixture(scope="session")
def convex_campaign(tmp_path_factory):
    """Impact runs of the Table 1 gear at 40 to 140 m/s: damping falling convexly to 0.01."""
    folder = tmp_path_factory.mktemp("convex") / "campaign"
    return rig_campaign(load_source("xiao2025-table1"), folder, speeds=(40, 80, 120, 140),
                        duration=2.0, impact=1.0)


@pytest.fixture(scope="session")
def paper_campaign(tmp_path_factory):
    """`shimmylab rig simulate` defaults (Table 2 gear, noise 1e-5 m/s) at 5 and 30 m/s."""
    folder = tmp_path_factory.mktemp("paper") / "campaign"
    return rig_campaign(load_source("xiao2025-table2"), folder, speeds=(5.0, 30.0))
