"""MAV_CMD handlers (COMMAND_LONG and COMMAND_INT): one function per command in :data:`COMMANDS`, each returning the
MAV_RESULT that goes back in COMMAND_ACK. Numbers and semantics follow ArduPilot Copter (docs/sitl.md).

A handler takes the process (:class:`sitl.mavlink.process.VehicleProcess`), the peer that asked and the seven params
(COMMAND_INT's x, y as floats). No control law here: the mode logic decides, the handler translates its answer.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import mission
from autopilot.events import Refusal, RefusalKind, invalid
from autopilot.modes import Mode
from autopilot.setpoint import SETPOINT_YAW
from sitl.mavlink.conventions import MAV_SEVERITY
from sitl.mavlink.link import Peer
from sitl.mavlink.telemetry import DEFAULT_INTERVALS_S, ENCODERS

if TYPE_CHECKING:
    from sitl.mavlink.process import VehicleProcess

M = mavlink2
FORCE_MAGIC = 21196  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces

Handler = Callable[["VehicleProcess", Peer, list[float]], int]


def integer(param: float) -> int:
    """A command parameter that carries an integer (a mode, a message id, flags): NaN, ±inf or a value beyond
    int32 is -1, which no handler accepts (a float parameter can hold anything a client puts in it)."""
    return int(param) if math.isfinite(param) and abs(param) < 2**31 else -1


def _result(process: VehicleProcess, refusal: Refusal | None, failure: int) -> int:
    """ACCEPTED, or ``failure`` with the refusal's STATUSTEXT; the mode logic's events go out first."""
    process.announce_events()
    if refusal is not None:
        process.statustext(refusal.text, MAV_SEVERITY[refusal.severity])
        return failure
    return M.MAV_RESULT_ACCEPTED


def set_mode(process: VehicleProcess, mode: int) -> int:
    """Change mode (also the SET_MODE message); DENIED for a mode we do not fly."""
    if mode < 0:
        return M.MAV_RESULT_DENIED
    return _result(
        process, process.modes.set_mode(mode, process.vehicle.time_s, process.position_m()), M.MAV_RESULT_DENIED
    )


def arm_disarm(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    force = abs(p[1] - FORCE_MAGIC) < 0.5
    if p[0] == 1.0:
        refusal = process.modes.arm(process.vehicle.time_s, process.prearm_failures(), force)
    elif p[0] == 0.0:
        refusal = process.modes.disarm(force)
    else:
        return M.MAV_RESULT_DENIED
    return _result(process, refusal, M.MAV_RESULT_FAILED)


def do_set_mode(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    return set_mode(
        process, integer(p[1]) if integer(p[0]) > 0 and integer(p[0]) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else -1
    )


def nav_takeoff(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    refusal = process.modes.takeoff(float(p[6]), process.vehicle.time_s, process.position_m())
    invalid_request = refusal is not None and refusal.kind is RefusalKind.INVALID  # the altitude
    return _result(process, refusal, M.MAV_RESULT_DENIED if invalid_request else M.MAV_RESULT_TEMPORARILY_REJECTED)


def nav_land(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    if not process.modes.armed:
        return M.MAV_RESULT_TEMPORARILY_REJECTED
    return _result(process, process.modes.land(process.vehicle.time_s, process.position_m()), M.MAV_RESULT_FAILED)


def get_home_position(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    process.send_now(M.MAVLINK_MSG_ID_HOME_POSITION, peer)
    return M.MAV_RESULT_ACCEPTED


def set_message_interval(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """param1 message id, param2 interval [µs]: −1 off, 0 the default, > 0 that interval (at most one per tick)."""
    message_id, interval_us = integer(p[0]), p[1]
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
    message_id = integer(p[0])
    if message_id == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
        asked = integer(p[1])
        interval = peer.intervals_s.get(asked, 0.0)
        process.link.send(
            M.MAVLink_message_interval_message(asked, int(interval * 1e6) if interval > 0 else -1), [peer]
        )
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
    refusal = process.modes.set_mission_item(seq, process.vehicle.time_s, process.position_m()) if seq > 0 else None
    if refusal is not None:
        process.statustext(refusal.text, MAV_SEVERITY[refusal.severity])
        return M.MAV_RESULT_DENIED
    process.mission_current = seq
    return M.MAV_RESULT_ACCEPTED


def do_set_mission_current(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """param1: the item (ArduPilot's MAV_CMD_DO_SET_MISSION_CURRENT)."""
    result = set_mission_current(process, integer(p[0]))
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


#: Commands whose params 5, 6, 7 are a location: the handlers get latitude, longitude [deg] and the altitude above
#: home [m], whatever COMMAND_INT frame or COMMAND_LONG carried them (see :func:`location_params`).
LOCATION_COMMANDS = frozenset({M.MAV_CMD_DO_REPOSITION, M.MAV_CMD_DO_SET_HOME})
RELATIVE_FRAMES = frozenset({M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})


def location_params(process: VehicleProcess, params: list[float], frame: int | None) -> list[float]:
    """``params`` with 5, 6, 7 as latitude, longitude [deg] and altitude above home [m]: COMMAND_INT carries degE7
    and an altitude in its frame (GLOBAL: above mean sea level; RELATIVE_ALT: above home); COMMAND_LONG degrees and
    an altitude above mean sea level (ArduPilot's reading of DO_SET_HOME)."""
    out = list(params)
    if frame is not None:
        out[4], out[5] = params[4] * 1e-7, params[5] * 1e-7
    if frame not in RELATIVE_FRAMES:
        out[6] = params[6] - process.home.alt_m
    return out


def _seed_position(process: VehicleProcess, p: list[float]) -> np.ndarray:
    """The location params (5, 6, 7 after :func:`location_params`) in the seed frame [m]."""
    north, east = process.home.to_local(p[4], p[5])
    return np.array([north, -east, p[6]])


def do_reposition(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """MAV_CMD_DO_REPOSITION: param1 ground speed [m/s] (≤ 0: WPNAV_SPEED), param2 bit 1 switches to GUIDED, param4
    yaw [deg, NED] (NaN: unchanged), then the location. Outside GUIDED without the bit: DENIED (ArduPilot's)."""
    if not all(math.isfinite(x) for x in p[4:7]):
        return M.MAV_RESULT_DENIED
    if process.modes.mode != Mode.GUIDED:
        if integer(p[1]) < 0 or not integer(p[1]) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
            return M.MAV_RESULT_DENIED
        if set_mode(process, Mode.GUIDED) != M.MAV_RESULT_ACCEPTED:
            return M.MAV_RESULT_DENIED
    yaw = -math.radians(p[3]) if math.isfinite(p[3]) else None
    if process.modes.outside_fence(_seed_position(process, p)):  # ArduPilot's set_destination refuses it
        process.statustext("Reposition refused: outside the fence", M.MAV_SEVERITY_WARNING)
        return M.MAV_RESULT_FAILED
    reason = process.modes.goto(
        _seed_position(process, p), process.vehicle.time_s, p[0] if math.isfinite(p[0]) and p[0] > 0 else None, yaw
    )
    return _result(process, reason, M.MAV_RESULT_TEMPORARILY_REJECTED)


def do_change_speed(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """MAV_CMD_DO_CHANGE_SPEED: param1 speed type (0 air, 1 ground: cruise; 2 climb; 3 descent), param2 [m/s]."""
    if not math.isfinite(p[1]):
        return M.MAV_RESULT_DENIED
    return _result(process, process.modes.change_speed(integer(p[0]), p[1]), M.MAV_RESULT_DENIED)


def condition_yaw(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """MAV_CMD_CONDITION_YAW in GUIDED: param1 heading [deg, NED], param3 direction (−1 counter-clockwise, 1
    clockwise) and param4 = 1 for a turn relative to the current heading; param2 (the turn rate) is not used."""
    if not math.isfinite(p[0]):
        return M.MAV_RESULT_DENIED
    current = float(process.modes.target.sample(process.vehicle.time_s)[SETPOINT_YAW])
    yaw = mission.condition_yaw(current, p[0], p[2], p[3] == 1.0)
    return _result(process, process.modes.set_yaw(yaw, process.vehicle.time_s), M.MAV_RESULT_TEMPORARILY_REJECTED)


#: A home further than this from the local origin is refused (ArduPilot's EKF_ORIGIN_MAX_DIST_M) [m].
HOME_MAX_DISTANCE_M = 50_000.0
#: A home more than this above or below the local origin is refused [m].
HOME_MAX_ALTITUDE_M = 10_000.0


def do_set_home(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """MAV_CMD_DO_SET_HOME: param1 = 1 (or latitude = longitude = 0) here, else the location; RTL returns there,
    HOME_POSITION reports it. The local frame's origin (GPS_GLOBAL_ORIGIN) does not move, as ArduPilot's EKF origin.
    As ArduPilot's handle_command_do_set_home: a location that is not one (non-finite, latitude outside ±90°,
    longitude outside ±180°) is DENIED; one too far from the origin (``HOME_MAX_DISTANCE_M``, or
    ``HOME_MAX_ALTITUDE_M`` above or below it) FAILED."""
    if p[0] == 1.0 or (p[4] == 0.0 and p[5] == 0.0):
        home = process.position_m().copy()
        home[2] = 0.0
    elif all(math.isfinite(x) for x in p[4:7]) and -90.0 <= p[4] <= 90.0 and -180.0 <= p[5] <= 180.0:
        home = _seed_position(process, p)
        if math.hypot(home[0], home[1]) > HOME_MAX_DISTANCE_M or abs(home[2]) > HOME_MAX_ALTITUDE_M:
            process.statustext("Home refused: too far from the origin", M.MAV_SEVERITY_WARNING)
            return M.MAV_RESULT_FAILED
    else:
        return M.MAV_RESULT_DENIED
    process.set_home(home)
    return M.MAV_RESULT_ACCEPTED


def do_fence_enable(process: VehicleProcess, peer: Peer, p: list[float]) -> int:
    """MAV_CMD_DO_FENCE_ENABLE: param1 0 off, 1 on (FENCE_ENABLE); 2 (the floor only) is not supported."""
    if p[0] not in (0.0, 1.0):
        return M.MAV_RESULT_DENIED
    reason = process.set_parameter("FENCE_ENABLE", p[0])
    return _result(process, invalid(reason) if reason else None, M.MAV_RESULT_FAILED)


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
    M.MAV_CMD_DO_REPOSITION: do_reposition,
    M.MAV_CMD_DO_CHANGE_SPEED: do_change_speed,
    M.MAV_CMD_CONDITION_YAW: condition_yaw,
    M.MAV_CMD_DO_SET_HOME: do_set_home,
    M.MAV_CMD_DO_FENCE_ENABLE: do_fence_enable,
}


def execute(process: VehicleProcess, peer: Peer, command: int, params: list[float], frame: int | None = None) -> int:
    """Run ``command`` (``frame``: COMMAND_INT's, None for COMMAND_LONG); its MAV_RESULT."""
    handler = COMMANDS.get(command)
    if handler is None:
        return M.MAV_RESULT_UNSUPPORTED
    if command in LOCATION_COMMANDS:
        params = location_params(process, params, frame)
    return handler(process, peer, params)
