"""The in-process tier: ``sitl`` is a vehicle built from ``sitl-tiltrotor``'s command line and stepped by its ground
station's waits (:mod:`tests.vehicle.stepped`); no subprocess, no wall clock."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.vehicle.stepped import SteppedSitl, start_stepped


@pytest.fixture
def sitl(tmp_path: Path):
    vehicle = start_stepped(tmp_path)
    yield vehicle
    vehicle.stop()


@pytest.fixture(scope="module")
def shared_sitl(tmp_path_factory: pytest.TempPathFactory):
    """One vehicle for the tests of a module that only converse with it; each test gets it back reset
    (:meth:`SteppedSitl.reset`)."""
    vehicle = start_stepped(tmp_path_factory.mktemp("shared"))
    yield vehicle
    vehicle.stop()


@pytest.fixture
def conversing(shared_sitl: SteppedSitl):
    """The module's shared vehicle, reset before the test: disarmed, LOITER, no mission, fence or rally, every
    parameter and stream rate as at boot."""
    shared_sitl.reset()
    return shared_sitl
