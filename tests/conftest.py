"""Shared fixtures: the Table 1 gear and random parameter sets around it."""

from __future__ import annotations

import numpy as np
import pytest

from shimmylab import load_source

# Factors that keep each parameter physical (positive ones stay positive).
POSITIVE = ("m", "I", "Ks", "Cs", "Ktheta", "Ctheta", "K1", "C1", "KDelta", "CDelta",
            "Kphi", "Cphi", "sigma", "Csh", "L", "Lg", "H1", "R")


@pytest.fixture(scope="session")
def table1():
    return load_source("xiao2025-table1")


def random_values(rng: np.random.Generator, base: dict, size: int, spread: float = 3.0) -> dict:
    """Log-uniform perturbations of ``base`` by factors in [1/spread, spread]."""
    out = {}
    for name, value in base.items():
        if name in POSITIVE and value > 0:
            out[name] = value * np.exp(rng.uniform(-np.log(spread), np.log(spread), size))
        else:
            out[name] = np.full(size, value)
    out["Lcg"] = base["Lcg"] * rng.uniform(-3, 3, size)
    out["I"] = np.maximum(out["I"], 2 * out["m"] * out["Lcg"] ** 2)
    return out


@pytest.fixture()
def rng():
    return np.random.default_rng(20251212)
