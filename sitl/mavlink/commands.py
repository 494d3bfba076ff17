"""MAV_CMD handlers (COMMAND_LONG and COMMAND_INT): one function per command in :data:`COMMANDS`, each returning the
MAV_RESULT that goes back in COMMAND_ACK. Numbers and semantics follow ArduPilot Copter (docs/sitl.md).

A handler takes the process (:class:`sitl.mavlink.process.VehicleProcess`), the peer that asked and the seven params
(COMMAND_INT's x, y as floats). No control law here: the mode logic decides, the handler translates its answer.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.modes import Mode
from sitl.mavlink.link import Peer
from sitl.mavlink.telemetry import DEFAULT_INTERVALS_S, ENCODERS

if TYPE_CHECKING:
    from sitl.mavlink.process import VehicleProcess

M = mavlink2
FORCE_MAGIC = 21196  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces

Handler = Callable[["VehicleProcess", Peer, list[float]], int]


def _result(process: VehicleProcess, reason: str | None, failure: int) -> int:
    process.announce_events()
    if reason:
        process.statustext(reason, M.MAV_SEVERITY_WARNING)
        return failure
    return M.MAV_RESULT_ACCEPTED


def set_mode(process: VehicleProcess, mode: int) -> int:
    """Change mode (also the SET_MODE message); DENIED for a mode we do not fly."""
    if mode < 0:
        return M.MAV_RESULT_DENIED
    return _result(process, process.modes.set_mode(mode, process.vehicle.time_s, process.position_m()),
                   M.MAV_RESULT_DENIED)


def arm_disarm(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    force = abs(p[1] - FORCE_MAGIC) < 0.5
    if p[0] == 1.0:
        reason = process.modes.arm(process.vehicle.time_s, process.prearm_failures(), force)
    elif p[0] == 0.0:
        reason = process.modes.disarm(force)
    else:
        return M.MAV_RESULT_DENIED
    process.announce_events()
    if reason:
        process.statustext(reason, M.MAV_SEVERITY_CRITICAL)
        return M.MAV_RESULT_FAILED
    return M.MAV_RESULT_ACCEPTED


def do_set_mode(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    return set_mode(process, int(p[1]) if int(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else -1)


def nav_takeoff(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    reason = process.modes.takeoff(float(p[6]), process.vehicle.time_s, process.position_m())
    return _result(process, reason, M.MAV_RESULT_DENIED if reason and "altitude" in reason
                   else M.MAV_RESULT_TEMPORARILY_REJECTED)


def nav_land(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    if not process.modes.armed:
        return M.MAV_RESULT_TEMPORARILY_REJECTED
    return _result(process, process.modes.land(process.vehicle.time_s, process.position_m()), M.MAV_RESULT_FAILED)


def get_home_position(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    process.send_now(M.MAVLINK_MSG_ID_HOME_POSITION, peer)
    return M.MAV_RESULT_ACCEPTED


def set_message_interval(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """param1 message id, param2 interval [µs]: −1 off, 0 the default, > 0 that interval (at most one per tick)."""
    message_id, interval_us = int(p[0]), p[1]
    if message_id not in ENCODERS:
        return M.MAV_RESULT_DENIED if message_id not in M.mavlink_map else M.MAV_RESULT_UNSUPPORTED
    if interval_us == -1.0:
        interval_s = 0.0
    elif interval_us == 0.0:
        interval_s = DEFAULT_INTERVALS_S.get(message_id, 0.0)
    elif math.isfinite(interval_us) and interval_us > 0.0:
        interval_s = max(interval_us * 1e-6, process.vehicle.step_s)
    else:
        return M.MAV_RESULT_DENIED
    process.set_interval(peer, message_id, interval_s)
    return M.MAV_RESULT_ACCEPTED


def request_message(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """param1 message id (MESSAGE_INTERVAL: param2 the message asked about); the message goes out before the ACK."""
    message_id = int(p[0])
    if message_id == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
        asked = int(p[1])
        interval = peer.intervals_s.get(asked, 0.0)
        process.link.send(M.MAVLink_message_interval_message(asked, int(interval * 1e6) if interval > 0 else -1),
                          [peer])
        return M.MAV_RESULT_ACCEPTED
    if message_id not in ENCODERS:
        return M.MAV_RESULT_UNSUPPORTED if message_id in M.mavlink_map else M.MAV_RESULT_DENIED
    process.send_now(message_id, peer)
    return M.MAV_RESULT_ACCEPTED


def set_mission_current(process: VehicleProcess, seq: int) -> int:
    """Make item ``seq`` of the mission the current one (AUTO would fly it next); DENIED past the end."""
    count = len(process.missions[M.MAV_MISSION_TYPE_MISSION].listed())
    if not 0 <= seq < count:
        process.statustext(f"Mission: no item {seq} ({count} items)", M.MAV_SEVERITY_WARNING)
        return M.MAV_RESULT_DENIED
    reason = process.modes.set_mission_item(seq, process.vehicle.time_s, process.position_m()) if seq > 0 else None
    if reason:
        process.statustext(reason, M.MAV_SEVERITY_WARNING)
        return M.MAV_RESULT_DENIED
    process.mission_current = seq
    return M.MAV_RESULT_ACCEPTED


def do_set_mission_current(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """param1: the item (ArduPilot's MAV_CMD_DO_SET_MISSION_CURRENT)."""
    result = set_mission_current(process, int(p[0]) if math.isfinite(p[0]) else -1)
    if result == M.MAV_RESULT_ACCEPTED:
        process.send_now(M.MAVLINK_MSG_ID_MISSION_CURRENT, peer)
    return result


def mission_start(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """MAV_CMD_MISSION_START: AUTO from item param1 (0: the first); param2 (the last item) is not used."""
    first = int(p[0]) if math.isfinite(p[0]) and p[0] > 0 else None
    reason = process.modes.start_mission(process.vehicle.time_s, process.position_m(), first)
    return _result(process, reason, M.MAV_RESULT_FAILED)


def nav_return_to_launch(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """MAV_CMD_NAV_RETURN_TO_LAUNCH: the RTL mode."""
    return set_mode(process, Mode.RTL)


def request_autopilot_capabilities(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    process.send_now(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, peer)
    return M.MAV_RESULT_ACCEPTED


#: MAV_CMD → handler; anything else is answered UNSUPPORTED.
COMMANDS: dict[int, Handler] = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: arm_disarm,
    M.MAV_CMD_DO_SET_MODE: do_set_mode,
    M.MAV_CMD_NAV_TAKEOFF: nav_takeoff,
    M.MAV_CMD_NAV_LAND: nav_land,
    M.MAV_CMD_GET_HOME_POSITION: get_home_position,
    M.MAV_CMD_SET_MESSAGE_INTERVAL: set_message_interval,
    M.MAV_CMD_REQUEST_MESSAGE: request_message,
    M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: request_autopilot_capabilities,
    M.MAV_CMD_DO_SET_MISSION_CURRENT: do_set_mission_current,
    M.MAV_CMD_MISSION_START: mission_start,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: nav_return_to_launch,
}


def execute(process: VehicleProcess, peer: Peer, command: int, params: list[float]) -> int:
    """Run ``command``; its MAV_RESULT."""
    handler = COMMANDS.get(command)
    return handler(process, peer, params) if handler is not None else M.MAV_RESULT_UNSUPPORTED
