"""The navigation health's thresholds and the filter's innovation gates are parameters (EK3_*_I_GATE with ArduPilot's
names, units and defaults; NAV_* our own): what they default to, and what setting them does to a vehicle flying on its
EKF (docs/estimation.md, "Health"; docs/sitl.md)."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.estimator import FUSE_GPS_POSITION, INNOVATION_GATES_SIGMA
from autopilot.navigation_health import GATES
from autopilot.parameter_table import BY_NAME, default_values, navigation_gates
from tests.sitl.inprocess import InProcessVehicle


def test_the_defaults_are_the_health_record_gates_and_ardupilots_ekf3_gates() -> None:
    assert navigation_gates(default_values()) == GATES
    assert [BY_NAME[f"EK3_{k}_I_GATE"].default for k in ("POS", "VEL", "HGT", "MAG")] == [500, 500, 500, 300]
    assert GATES.innovation_gate_sigma == INNOVATION_GATES_SIGMA == (5.0, 5.0, 5.0, 3.0)
    assert all(BY_NAME[f"EK3_{k}_I_GATE"].integer for k in ("POS", "VEL", "HGT", "MAG"))


def test_setting_the_thresholds_changes_what_the_vehicle_reports_and_fuses() -> None:
    """On the EKF, aligned on the ground: NAV_GATE_POS_H below the filter's horizontal 1σ makes it unaligned (the
    pre-arm check says so) and scales the ratio FS_EKF_THRESH reads; EK3_POS_I_GATE at 1σ makes the filter refuse
    about a third of the GPS positions (a consistent filter's |ν| exceeds 1σ 32 % of the time), where at 5σ it refuses
    none."""
    vehicle = InProcessVehicle.start(nav="ekf")
    try:
        vehicle.run(8.0)
        health = vehicle.process.health
        assert health.aligned and "EKF not aligned" not in vehicle.process.prearm_failures()
        sigma = health.sigma_horizontal_m
        assert vehicle.process.set_parameter("NAV_GATE_POS_H", round(sigma / 2.0, 3)) is None
        vehicle.run(0.1)
        health = vehicle.process.health
        assert not health.aligned and "EKF not aligned" in vehicle.process.prearm_failures()
        assert health.horizontal_ratio == pytest.approx(health.sigma_horizontal_m / round(sigma / 2.0, 3))
        assert health.horizontal_ratio > 1.5
        estimator = vehicle.process.vehicle._estimator_memory
        rejected = int(estimator.rejected[FUSE_GPS_POSITION])
        tested = rejected + int(estimator.fused[FUSE_GPS_POSITION])
        assert vehicle.process.set_parameter("EK3_POS_I_GATE", 100) is None
        assert vehicle.process.vehicle.estimator.gate_sigma[FUSE_GPS_POSITION] == 1.0
        vehicle.run(20.0)
        refused = int(estimator.rejected[FUSE_GPS_POSITION]) - rejected
        total = int(estimator.rejected[FUSE_GPS_POSITION]) + int(estimator.fused[FUSE_GPS_POSITION]) - tested
        assert total >= 3 * 190  # 20 s of 10 Hz fixes, three axes
        assert 0.2 < refused / total < 0.45, (refused, total)
        assert rejected == 0  # at 5σ none were
    finally:
        vehicle.close()


@pytest.mark.parametrize(
    ("name", "highest"),
    [("EK3_POS_I_GATE", 1000.0), ("NAV_GATE_POS_H", 100.0), ("NAV_GPS_TIMEOUT", 10.0)],
)
def test_an_out_of_range_threshold_is_flown_at_its_bound_and_a_nan_changes_nothing(name: str, highest: float) -> None:
    """As ArduPilot: 1e6 is stored as sent and flown constrained to the range's top; NaN is refused outright."""
    vehicle = InProcessVehicle.start(nav="ekf")
    try:
        before = vehicle.process.vehicle.health_gates
        assert vehicle.process.set_parameter(name, float("nan")) is not None
        assert vehicle.process.vehicle.health_gates == before
        assert np.all(vehicle.process.vehicle.estimator.gate_sigma == np.array(INNOVATION_GATES_SIGMA))
        assert vehicle.process.set_parameter(name, 1e6) is None
        assert vehicle.process.parameters[name] == highest and vehicle.process.parameters.stored[name] == 1e6
        flown = navigation_gates(vehicle.process.parameters.values)
        assert vehicle.process.vehicle.health_gates == flown and flown != before
    finally:
        vehicle.close()
