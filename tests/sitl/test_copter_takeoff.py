"""Takeoff as ArduPilot Copter flies it, over MAVLink in process: GUIDED's NAV_TAKEOFF climbs at WPNAV_SPEED_UP
(Copter's auto-takeoff speed; this vehicle climbed at 1 m/s before), to its altitude above home where home is now (a
DO_SET_HOME moves the datum of every RELATIVE_ALT altitude, mission items included, and item 0 follows home)."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.sitl.inprocess import HOME, InProcessVehicle
from tests.sitl.test_auto_rtl import _upload

M = mavlink2


def test_guided_takeoff_climbs_at_wpnav_speed_up_to_its_altitude() -> None:
    vehicle = InProcessVehicle.start(WPNAV_SPEED_UP=250)
    try:
        vehicle.take_off(12.0)  # 12 m, then 17 s to settle: the climb lasts about 6 s
        climb = [m.vz for m in vehicle.received if m.get_type() == "GLOBAL_POSITION_INT"]
        assert -min(climb) / 100.0 == pytest.approx(2.5, abs=0.15)  # cm/s, NED: up is negative
        assert vehicle.position_m[2] == pytest.approx(12.0, abs=0.05)
        assert "Takeoff complete" in [m.text for m in vehicle.received if m.get_type() == "STATUSTEXT"]
    finally:
        vehicle.close()


def test_takeoff_and_relative_items_are_above_home_after_it_moved() -> None:
    vehicle = InProcessVehicle.start()
    try:
        # Home 5 m above the local origin (COMMAND_LONG's altitude is above mean sea level, as ArduPilot reads it).
        result = vehicle.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, HOME.lat_deg, HOME.lon_deg, HOME.alt_m + 5.0)
        assert result == M.MAV_RESULT_ACCEPTED
        home_item = vehicle.process.missions[M.MAV_MISSION_TYPE_MISSION].listed()[0]
        assert home_item.z == pytest.approx(HOME.alt_m + 5.0)  # item 0 is home, as AP_Mission's
        relative = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
        assert _upload(vehicle, [(M.MAV_CMD_NAV_WAYPOINT, relative, 10.0, 0.0, 10.0)]) == M.MAV_MISSION_ACCEPTED
        assert vehicle.process.modes.mission[0].position_m[2] == pytest.approx(15.0)
        vehicle.take_off(3.0)
        assert vehicle.position_m[2] == pytest.approx(8.0, abs=0.05)  # 3 m above home, 8 m above the origin
    finally:
        vehicle.close()
