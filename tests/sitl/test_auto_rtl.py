"""AUTO_RTL (mode 27) over MAVLink, in process: a mission with a DO_LAND_START uploaded with the mission protocol,
DO_SET_MODE 27 in flight, the HEARTBEAT's custom mode, the landing sequence flown to touchdown; refused without one."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from tests.sitl.inprocess import HOME, InProcessVehicle

M = mavlink2
AUTO_RTL = 27


def _upload(vehicle: InProcessVehicle, points: list[tuple[int, int, float, float, float]]) -> int:
    """(command, frame, north [m], east [m], altitude [m]) items after home, over MISSION_COUNT / _ITEM_INT; the ACK."""
    items = [(M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, 0.0, 0.0, HOME.alt_m), *points]
    vehicle.drain()
    first = len(vehicle.received)
    vehicle.send(M.MAVLink_mission_count_message(1, 1, len(items), M.MAV_MISSION_TYPE_MISSION))
    for seq, (command, frame, north, east, alt) in enumerate(items):
        vehicle.run(0.05)
        lat, lon = frames.global_from_local(HOME.lat_deg, HOME.lon_deg, north, east)
        x, y = (int(round(lat * 1e7)), int(round(lon * 1e7))) if (north, east) != (0.0, 0.0) or seq == 0 else (0, 0)
        vehicle.send(
            M.MAVLink_mission_item_int_message(
                1, 1, seq, frame, command, 0, 1, 0, 0, 0, 0, x, y, alt, M.MAV_MISSION_TYPE_MISSION
            )
        )
    vehicle.run(0.2)
    acks = [m for m in vehicle.received[first:] if m.get_type() == "MISSION_ACK"]
    return acks[-1].type


def _texts(vehicle: InProcessVehicle) -> list[str]:
    return [m.text for m in vehicle.received if m.get_type() == "STATUSTEXT"]


def test_auto_rtl_flies_the_landing_sequence_of_the_mission_over_mavlink() -> None:
    vehicle = InProcessVehicle.start(LAND_SPEED=100)
    try:
        vehicle.take_off(6.0)
        assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_RTL) == (
            M.MAV_RESULT_DENIED  # a mode change refused, as docs/sitl.md's command table says
        )
        # ArduPilot's words, cut at STATUSTEXT's 50 characters
        assert "Mode change to AUTO RTL failed: No landing sequence found"[:50] in _texts(vehicle)
        relative = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
        ack = _upload(
            vehicle,
            [
                (M.MAV_CMD_NAV_TAKEOFF, relative, 0.0, 0.0, 6.0),
                (M.MAV_CMD_NAV_WAYPOINT, relative, 30.0, 0.0, 6.0),
                (M.MAV_CMD_DO_LAND_START, M.MAV_FRAME_MISSION, 0.0, 0.0, 0.0),
                (M.MAV_CMD_NAV_WAYPOINT, relative, 0.0, 8.0, 6.0),
                (M.MAV_CMD_NAV_LAND, relative, 0.0, 8.0, 0.0),
            ],
        )
        assert ack == M.MAV_MISSION_ACCEPTED
        assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO_RTL) == (
            M.MAV_RESULT_ACCEPTED
        )
        vehicle.run(0.5)
        beats = [m for m in vehicle.received if m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1]
        assert beats[-1].custom_mode == AUTO_RTL and "Landing sequence start" in _texts(vehicle)
        while vehicle.process.modes.armed:
            vehicle.run(1.0)
            assert vehicle.time_s < 200.0, "the landing sequence never touched down"
        reached = [m.seq for m in vehicle.received if m.get_type() == "MISSION_ITEM_REACHED"]
        assert reached[-2:] == [4, 5]
        north, east = vehicle.position_m[0], -vehicle.position_m[1]  # seed Y is west
        assert math.hypot(north - 0.0, east - 8.0) < 0.5
    finally:
        vehicle.close()


def test_do_land_start_as_a_command_jumps_to_the_landing_sequence() -> None:
    """ArduPilot Copter's MAV_CMD_DO_LAND_START: FAILED without a landing sequence; with one, the mission flies from
    its DO_LAND_START in AUTO_RTL (autotest's DO_LAND_START tests expect ACCEPTED and the mode)."""
    vehicle = InProcessVehicle.start(LAND_SPEED=100)
    try:
        vehicle.take_off(6.0)
        assert vehicle.command(M.MAV_CMD_DO_LAND_START) == M.MAV_RESULT_FAILED
        relative = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
        ack = _upload(
            vehicle,
            [
                (M.MAV_CMD_NAV_TAKEOFF, relative, 0.0, 0.0, 6.0),
                (M.MAV_CMD_DO_LAND_START, M.MAV_FRAME_MISSION, 0.0, 0.0, 0.0),
                (M.MAV_CMD_NAV_LAND, relative, 0.0, 5.0, 0.0),
            ],
        )
        assert ack == M.MAV_MISSION_ACCEPTED
        assert vehicle.command(M.MAV_CMD_DO_LAND_START) == M.MAV_RESULT_ACCEPTED
        vehicle.run(0.5)
        assert vehicle.process.modes.mode == AUTO_RTL and "Landing sequence start" in _texts(vehicle)
        assert vehicle.command(M.MAV_CMD_DO_LAND_START) == M.MAV_RESULT_ACCEPTED  # already flying it
    finally:
        vehicle.close()


def _mis_total(vehicle: InProcessVehicle) -> float:
    vehicle.drain()
    first = len(vehicle.received)
    vehicle.send(M.MAVLink_param_request_read_message(1, 1, b"MIS_TOTAL", -1))
    vehicle.run(0.01)
    values = [m for m in vehicle.received[first:] if m.get_type() == "PARAM_VALUE" and m.param_id == "MIS_TOTAL"]
    return values[-1].param_value


def test_mis_total_reports_the_missions_items_and_refuses_a_write() -> None:
    """AP_Mission's MIS_TOTAL: the mission's items, home included (1 with no mission), read only (a PARAM_SET is
    refused and answered with the value kept, as ArduPilot's read-only parameters)."""
    vehicle = InProcessVehicle.start()
    try:
        assert _mis_total(vehicle) == 1.0
        relative = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
        items = [(M.MAV_CMD_NAV_TAKEOFF, relative, 0.0, 0.0, 6.0), (M.MAV_CMD_NAV_LAND, relative, 0.0, 5.0, 0.0)]
        assert _upload(vehicle, items) == M.MAV_MISSION_ACCEPTED
        assert _mis_total(vehicle) == 3.0
        vehicle.send(M.MAVLink_param_set_message(1, 1, b"MIS_TOTAL", 7.0, M.MAV_PARAM_TYPE_INT32))
        vehicle.run(0.01)
        assert "Param write denied (MIS_TOTAL): read-only" in _texts(vehicle) and _mis_total(vehicle) == 3.0
        vehicle.send(M.MAVLink_mission_clear_all_message(1, 1, M.MAV_MISSION_TYPE_MISSION))
        vehicle.run(0.05)
        assert _mis_total(vehicle) == 1.0
    finally:
        vehicle.close()
