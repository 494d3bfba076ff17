"""AUTO_OPTIONS over MAVLink, in process: with bits 0 and 1 a vehicle in AUTO arms and flies its mission's takeoff at
once (autotest's arming-in-AUTO workflows set them); with the default it is refused, as ArduPilot Copter's."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.sitl.inprocess import InProcessVehicle
from tests.sitl.test_auto_rtl import _upload

M = mavlink2
AUTO = 3


def _arm_in_auto(vehicle: InProcessVehicle) -> int:
    relative = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert _upload(vehicle, [(M.MAV_CMD_NAV_TAKEOFF, relative, 0.0, 0.0, 4.0)]) == M.MAV_MISSION_ACCEPTED
    assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO) == M.MAV_RESULT_ACCEPTED
    while vehicle.process.prearm_failures():
        vehicle.run(0.5)
    return vehicle.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)


def test_auto_options_arm_in_auto_and_take_off_over_mavlink() -> None:
    default = InProcessVehicle.start()
    try:
        assert _arm_in_auto(default) == M.MAV_RESULT_FAILED and not default.process.modes.armed
    finally:
        default.close()
    vehicle = InProcessVehicle.start(AUTO_OPTIONS=3)
    try:
        assert _arm_in_auto(vehicle) == M.MAV_RESULT_ACCEPTED
        vehicle.run(8.0)
        assert vehicle.process.modes.flying and vehicle.position_m[2] > 3.0  # the mission's takeoff, at once
    finally:
        vehicle.close()
