"""Shared fixtures: the parameter sets and a reproducible random generator (no global random state)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.vehicle_parameters import AUTHORS_SIMULINK, SEED, VehicleParameters


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, fresh for every test."""
    return np.random.default_rng(20261214)


@pytest.fixture(params=["seed", "authors_simulink"])
def params(request: pytest.FixtureRequest) -> VehicleParameters:
    """Each named parameter set in turn."""
    return {"seed": SEED, "authors_simulink": AUTHORS_SIMULINK}[request.param]
