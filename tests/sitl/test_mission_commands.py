"""Mission commands as ArduPilot Copter takes them, over MAVLink in process: JUMP_TAG, DO_JUMP_TAG and
DO_RETURN_PATH_START items are accepted in an upload and flown; DO_PAUSE_CONTINUE brakes a GUIDED goto to a hold and
continues it to the same place (the ground station's pause button)."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from tests.sitl.inprocess import HOME, InProcessVehicle
from tests.sitl.test_auto_rtl import _upload

M = mavlink2
RELATIVE = M.MAV_FRAME_GLOBAL_RELATIVE_ALT


def test_tag_and_return_path_items_are_taken_and_the_jump_flown() -> None:
    vehicle = InProcessVehicle.start()
    try:
        items = [
            (M.MAV_CMD_NAV_WAYPOINT, RELATIVE, 10.0, 0.0, 10.0),
            (M.MAV_CMD_JUMP_TAG, M.MAV_FRAME_MISSION, 0.0, 0.0, 0.0),
            (M.MAV_CMD_DO_JUMP_TAG, M.MAV_FRAME_MISSION, 0.0, 0.0, 0.0),
            (M.MAV_CMD_DO_RETURN_PATH_START, RELATIVE, 0.0, 0.0, 0.0),
            (M.MAV_CMD_NAV_WAYPOINT, RELATIVE, 0.0, 10.0, 10.0),
        ]
        assert _upload(vehicle, items) == M.MAV_MISSION_ACCEPTED
        commands = [step.command for step in vehicle.process.modes.mission]
        assert commands == [16, 600, 601, 188, 16]
        # The tag (param1 0 as uploaded): the command finds it; a tag the mission lacks is FAILED.
        assert vehicle.command(M.MAV_CMD_DO_JUMP_TAG, 0) == M.MAV_RESULT_ACCEPTED
        assert vehicle.process.modes.resume_seq == 2  # where AUTO starts next (not flying yet)
        assert vehicle.command(M.MAV_CMD_DO_JUMP_TAG, 4) == M.MAV_RESULT_FAILED
        assert vehicle.command(M.MAV_CMD_DO_RETURN_PATH_START) == M.MAV_RESULT_FAILED  # not flying
    finally:
        vehicle.close()


def test_pause_and_continue_a_guided_goto_over_mavlink() -> None:
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(5.0)
        lat, lon = frames.global_from_local(HOME.lat_deg, HOME.lon_deg, 40.0, 0.0)
        goto = (2.0, 0, 0, float("nan"), lat, lon, HOME.alt_m + 5.0)  # 2 m/s, above mean sea level
        assert vehicle.command(M.MAV_CMD_DO_REPOSITION, *goto) == M.MAV_RESULT_ACCEPTED
        leg = vehicle.process.modes.target
        assert leg.path is not None
        place = leg.sample(leg.time_s + leg.path.duration_s)[0:3]  # 40 m north, to COMMAND_LONG's float precision
        vehicle.run(6.0)
        assert vehicle.command(M.MAV_CMD_DO_PAUSE_CONTINUE, 0) == M.MAV_RESULT_ACCEPTED
        vehicle.run(6.0)
        stopped = vehicle.position_m
        assert np.linalg.norm(vehicle.velocity_m_s) < 0.05 and 5.0 < stopped[0] < 20.0
        vehicle.run(3.0)
        assert np.linalg.norm(vehicle.position_m - stopped) < 0.05  # held
        assert vehicle.command(M.MAV_CMD_DO_PAUSE_CONTINUE, 1) == M.MAV_RESULT_ACCEPTED
        vehicle.run(30.0)
        assert vehicle.position_m == pytest.approx(place, abs=0.05)  # the goto's place, flown on
    finally:
        vehicle.close()
