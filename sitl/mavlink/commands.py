"""MAV_CMD handlers (COMMAND_LONG and COMMAND_INT): one function per command in :data:`COMMANDS`, each returning the
MAV_RESULT that goes back in COMMAND_ACK. Numbers and semantics follow ArduPilot Copter (docs/sitl.md).

A handler takes the vehicle's face (:class:`sitl.mavlink.face.VehicleFace`), the peer that asked and the typed command
(:class:`sitl.mavlink.command_request.CommandRequest`, converted once from COMMAND_LONG or COMMAND_INT) and returns an
:data:`Answer`: a MAV_RESULT for a request it judged itself (a parameter out of range, a message id it does not
know), or what the mode logic said: None (done) or a :class:`~autopilot.events.Refusal`. A refusal becomes its
MAV_RESULT in one place, :func:`answer`, by the command's row of :data:`REFUSED` and the refusal's kind; the mode
logic's events and the refusal's text go out first. No control law here: the mode logic decides.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import mission
from autopilot.events import Refusal, RefusalKind
from autopilot.modes import Mode
from autopilot.setpoint import SETPOINT_YAW
from sitl.mavlink.command_request import CommandRequest, Location, integer
from sitl.mavlink.conventions import MAV_SEVERITY
from sitl.mavlink.face import VehicleFace
from sitl.mavlink.link import Peer
from sitl.mavlink.telemetry import DEFAULT_INTERVALS_S, ENCODERS

M = mavlink2
FORCE_MAGIC = 21196  # param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces

#: What a handler returns: a MAV_RESULT it chose itself, or the mode logic's answer (None: done; a refusal).
Answer = int | Refusal | None
Handler = Callable[[VehicleFace, Peer, CommandRequest], Answer]


def _all(result: int) -> dict[RefusalKind, int]:
    return dict.fromkeys(RefusalKind, result)


#: The MAV_RESULT of each command's refusals, by the refusal's kind: ArduPilot Copter answers each command in its own
#: way (a refused arm FAILED, a refused mode change DENIED), so the row is the command's, the column the reason's.
REFUSED: dict[int, dict[RefusalKind, int]] = {
    M.MAV_CMD_COMPONENT_ARM_DISARM: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_DO_SET_MODE: _all(M.MAV_RESULT_DENIED),
    M.MAV_CMD_NAV_TAKEOFF: {
        RefusalKind.INVALID: M.MAV_RESULT_DENIED,  # the altitude
        RefusalKind.NOT_NOW: M.MAV_RESULT_TEMPORARILY_REJECTED,  # not GUIDED, not armed, flying
        RefusalKind.UNSUPPORTED: M.MAV_RESULT_DENIED,
    },
    M.MAV_CMD_NAV_LAND: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_DO_SET_MISSION_CURRENT: _all(M.MAV_RESULT_DENIED),
    M.MAV_CMD_MISSION_START: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_DO_REPOSITION: _all(M.MAV_RESULT_TEMPORARILY_REJECTED),
    M.MAV_CMD_DO_CHANGE_SPEED: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_CONDITION_YAW: _all(M.MAV_RESULT_TEMPORARILY_REJECTED),
    M.MAV_CMD_DO_FENCE_ENABLE: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_NAV_LOITER_UNLIM: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_DO_LAND_START: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_DO_PAUSE_CONTINUE: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_DO_JUMP_TAG: _all(M.MAV_RESULT_FAILED),
    M.MAV_CMD_DO_RETURN_PATH_START: _all(M.MAV_RESULT_FAILED),
}


def answer(vehicle: VehicleFace, command: int, outcome: Answer) -> int:
    """The MAV_RESULT of ``command``'s ``outcome``: a handler's own result as it is; otherwise the mode logic's events
    go out, then ACCEPTED, or the refusal's STATUSTEXT and its result from :data:`REFUSED`."""
    if isinstance(outcome, int):
        return outcome
    vehicle.announce_events()
    if outcome is None:
        return M.MAV_RESULT_ACCEPTED
    vehicle.statustext(outcome.text, MAV_SEVERITY[outcome.severity])
    return REFUSED[command][outcome.kind]


def set_mode(vehicle: VehicleFace, mode: int) -> int:
    """Change mode (MAV_CMD_DO_SET_MODE and NAV_RETURN_TO_LAUNCH, the SET_MODE message); DENIED for a mode we do not
    fly."""
    if mode < 0:
        return M.MAV_RESULT_DENIED
    refusal = vehicle.modes.set_mode(mode, vehicle.time_s, vehicle.position_m())
    return answer(vehicle, M.MAV_CMD_DO_SET_MODE, refusal)


def arm_disarm(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    force = abs(c.param2 - FORCE_MAGIC) < 0.5
    if c.param1 == 1.0:
        return vehicle.modes.arm(vehicle.time_s, vehicle.prearm_failures(), force, vehicle.position_m())
    if c.param1 == 0.0:
        return vehicle.modes.disarm(force)
    return M.MAV_RESULT_DENIED


def do_set_mode(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    return set_mode(
        vehicle,
        integer(c.param2) if integer(c.param1) > 0 and integer(c.param1) & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else -1,
    )


def nav_takeoff(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    return vehicle.modes.takeoff(float(c.z), vehicle.time_s, vehicle.position_m())


def nav_land(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    if not vehicle.modes.armed:
        return M.MAV_RESULT_TEMPORARILY_REJECTED
    return vehicle.modes.land(vehicle.time_s, vehicle.position_m())


def get_home_position(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    vehicle.send_now(M.MAVLINK_MSG_ID_HOME_POSITION, peer)
    return M.MAV_RESULT_ACCEPTED


#: The shortest message interval [s]: ArduPilot's set_ap_message_interval sends at most at 80 % of the main loop rate,
#: in whole milliseconds; Copter's loop runs at 400 Hz (SCHED_LOOP_RATE), so 2500 µs / 800 = 3 ms.
MIN_MESSAGE_INTERVAL_S = 0.003


def set_message_interval(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """param1 message id, param2 interval [µs]: −1 off, 0 the default, > 0 that interval, capped as ArduPilot caps it
    (``MIN_MESSAGE_INTERVAL_S``: at most 333 Hz)."""
    message_id, interval_us = integer(c.param1), c.param2
    if message_id not in ENCODERS:
        return M.MAV_RESULT_DENIED if message_id not in M.mavlink_map else M.MAV_RESULT_UNSUPPORTED
    if interval_us == -1.0:
        interval_s = 0.0
    elif interval_us == 0.0:
        interval_s = DEFAULT_INTERVALS_S.get(message_id, 0.0)
    elif math.isfinite(interval_us) and interval_us > 0.0:
        interval_s = max(interval_us * 1e-6, MIN_MESSAGE_INTERVAL_S, vehicle.step_s)
    else:
        return M.MAV_RESULT_DENIED
    vehicle.set_interval(peer, message_id, interval_s)
    return M.MAV_RESULT_ACCEPTED


#: The largest message id MESSAGE_INTERVAL carries (its message_id field is a uint16).
MESSAGE_INTERVAL_ID_MAX = 0xFFFF


def _send_message_interval(vehicle: VehicleFace, peer: Peer, message_id: int) -> None:
    """MESSAGE_INTERVAL of ``message_id`` as streamed to ``peer``: its interval [µs], −1 when not streamed, 0 for a
    message this vehicle never sends (MAVLink's "not available")."""
    interval = peer.intervals_s.get(message_id, 0.0)
    interval_us = int(interval * 1e6) if interval > 0 else (-1 if message_id in ENCODERS else 0)
    vehicle.send(M.MAVLink_message_interval_message(message_id, interval_us), [peer])


def request_message(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """param1 message id (MESSAGE_INTERVAL: param2 the message asked about); the message goes out before the ACK."""
    message_id = integer(c.param1)
    if message_id == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
        asked = integer(c.param2)
        if not 0 <= asked <= MESSAGE_INTERVAL_ID_MAX:
            return M.MAV_RESULT_DENIED
        _send_message_interval(vehicle, peer, asked)
        return M.MAV_RESULT_ACCEPTED
    if message_id not in ENCODERS:  # a message id (24 bits) we do not send, or no message id at all
        return M.MAV_RESULT_UNSUPPORTED if 0 <= message_id < 1 << 24 else M.MAV_RESULT_DENIED
    vehicle.send_now(message_id, peer)
    return M.MAV_RESULT_ACCEPTED


def get_message_interval(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """MAV_CMD_GET_MESSAGE_INTERVAL: param1 the message id; answered with MESSAGE_INTERVAL before the ACK. An id that
    MESSAGE_INTERVAL cannot carry (outside 0 … 65535, its 16 bits) is DENIED."""
    message_id = integer(c.param1)
    if not 0 <= message_id <= MESSAGE_INTERVAL_ID_MAX:
        return M.MAV_RESULT_DENIED
    _send_message_interval(vehicle, peer, message_id)
    return M.MAV_RESULT_ACCEPTED


def run_prearm_checks(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """MAV_CMD_RUN_PREARM_CHECKS, as ArduPilot: armed, TEMPORARILY_REJECTED; otherwise every failing check is said
    ("PreArm: …", critical) and the command is ACCEPTED whatever the verdict (SYS_STATUS's PREARM_CHECK carries it)."""
    if vehicle.modes.armed:
        return M.MAV_RESULT_TEMPORARILY_REJECTED
    for failure in vehicle.prearm_failures():
        vehicle.statustext(f"PreArm: {failure}", M.MAV_SEVERITY_CRITICAL)
    return M.MAV_RESULT_ACCEPTED


def nav_loiter_unlim(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_NAV_LOITER_UNLIM as a command: LOITER, as ArduPilot Copter (FAILED when the mode cannot be entered)."""
    return vehicle.modes.set_mode(Mode.LOITER, vehicle.time_s, vehicle.position_m())


def do_land_start(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_DO_LAND_START as a command: fly the mission's landing sequence from its nearest DO_LAND_START (AUTO_RTL,
    ArduPilot Copter's jump_to_landing_sequence_auto_RTL); FAILED without one or when not flying."""
    if vehicle.modes.mode == Mode.AUTO_RTL:
        return None
    return vehicle.modes.set_mode(Mode.AUTO_RTL, vehicle.time_s, vehicle.position_m())


def do_pause_continue(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_DO_PAUSE_CONTINUE: param1 0 pauses (a braking hold), 1 continues; FAILED where the mode cannot (as
    ArduPilot Copter: GUIDED, AUTO and AUTO_RTL on a leg can), DENIED for another param1."""
    if c.param1 not in (0.0, 1.0):
        return M.MAV_RESULT_DENIED
    return vehicle.modes.pause(c.param1 == 1.0, vehicle.time_s)


#: The largest jump tag (AP_Mission's tags are 16 bits): a larger one is DENIED, as ArduPilot's InvalidJumpTags test.
JUMP_TAG_MAX = 0xFFFF


def do_jump_tag(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_DO_JUMP_TAG as a command: param1 the tag (a whole number in 0 … 65535, else DENIED); the mission goes
    on from its first JUMP_TAG of that tag (FAILED without one)."""
    tag = integer(c.param1)
    if not 0 <= tag <= JUMP_TAG_MAX or c.param1 != tag:
        return M.MAV_RESULT_DENIED
    return vehicle.modes.jump_to_tag(tag, vehicle.time_s, vehicle.position_m())


def do_return_path_start(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_DO_RETURN_PATH_START as a command: AUTO_RTL rejoining the mission's return path (after its
    DO_RETURN_PATH_START) at its nearest item; FAILED without one or when not flying."""
    return vehicle.modes.return_path_start(vehicle.time_s, vehicle.position_m())


def set_mission_current(vehicle: VehicleFace, seq: int) -> int:
    """Make item ``seq`` of the mission the current one (AUTO would fly it next); FAILED past the end (AP_Mission's
    set_current_cmd fails), DENIED for a negative one."""
    count = len(vehicle.missions[M.MAV_MISSION_TYPE_MISSION].listed())
    if seq < 0:
        return M.MAV_RESULT_DENIED
    if seq >= count:
        vehicle.statustext(f"Mission: no item {seq} ({count} items)", M.MAV_SEVERITY_WARNING)
        return M.MAV_RESULT_FAILED
    refusal = vehicle.modes.set_mission_item(seq, vehicle.time_s, vehicle.position_m()) if seq > 0 else None
    if refusal is None:
        vehicle.mission_current = seq
    return answer(vehicle, M.MAV_CMD_DO_SET_MISSION_CURRENT, refusal)


def do_set_mission_current(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """MAV_CMD_DO_SET_MISSION_CURRENT, as ArduPilot Copter answers it: param1 the item (−1: the current one, kept),
    param2 = 1 resets the mission (its jump counters: the item is flown again from its start, as a new run);
    another negative or not whole param1 DENIED, one past the end FAILED."""
    if not math.isfinite(c.param1) or c.param1 != integer(c.param1):
        return M.MAV_RESULT_DENIED
    seq = integer(c.param1)
    if seq == -1:
        seq = vehicle.mission_current
        if c.param2 != 1.0:
            return M.MAV_RESULT_ACCEPTED
    result = set_mission_current(vehicle, seq)
    if result == M.MAV_RESULT_ACCEPTED:
        vehicle.send_now(M.MAVLINK_MSG_ID_MISSION_CURRENT, peer)
    return result


def mission_start(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_MISSION_START: AUTO from the first item. As ArduPilot Copter, a first or last item (param1, param2 not
    0, NaN included) is DENIED before the vehicle's state is looked at."""
    if c.param1 != 0.0 or c.param2 != 0.0:
        return M.MAV_RESULT_DENIED
    return vehicle.modes.start_mission(vehicle.time_s, vehicle.position_m())


def nav_return_to_launch(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """MAV_CMD_NAV_RETURN_TO_LAUNCH: the RTL mode."""
    return set_mode(vehicle, Mode.RTL)


def _seed_position(vehicle: VehicleFace, location: Location) -> np.ndarray:
    """``location`` in the seed frame [m]."""
    north, east = vehicle.home.to_local(location.lat_deg, location.lon_deg)
    return np.array([north, -east, location.alt_m])


def do_reposition(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_DO_REPOSITION: param1 ground speed [m/s] (≤ 0: WPNAV_SPEED), param2 bit 1 switches to GUIDED, param4
    yaw [deg, NED] (NaN: unchanged), then the location. Outside GUIDED without the bit: DENIED (ArduPilot's)."""
    location = c.location
    if location is None or not location.finite:
        return M.MAV_RESULT_DENIED
    if vehicle.modes.mode != Mode.GUIDED:
        if integer(c.param2) < 0 or not integer(c.param2) & M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE:
            return M.MAV_RESULT_DENIED
        if set_mode(vehicle, Mode.GUIDED) != M.MAV_RESULT_ACCEPTED:
            return M.MAV_RESULT_DENIED
    yaw = -math.radians(c.param4) if math.isfinite(c.param4) else None
    if vehicle.modes.outside_fence(_seed_position(vehicle, location)):  # ArduPilot's set_destination refuses it
        vehicle.statustext("Reposition refused: outside the fence", M.MAV_SEVERITY_WARNING)
        return M.MAV_RESULT_FAILED
    speed = c.param1 if math.isfinite(c.param1) and c.param1 > 0 else None
    return vehicle.modes.goto(_seed_position(vehicle, location), vehicle.time_s, speed, yaw)


def do_change_speed(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_DO_CHANGE_SPEED: param1 speed type (0 air, 1 ground: cruise; 2 climb; 3 descent), param2 [m/s]. As
    ArduPilot Copter: a speed that is not positive, or another type, is DENIED."""
    if not (math.isfinite(c.param2) and c.param2 > 0.0) or integer(c.param1) not in (0, 1, 2, 3):
        return M.MAV_RESULT_DENIED
    return vehicle.modes.change_speed(integer(c.param1), c.param2, vehicle.time_s)


#: ArduPilot Copter's ATC_SLEW_YAW default [deg/s]: the turn rate of a CONDITION_YAW whose param2 asks for none.
YAW_SLEW_DEFAULT_DEG_S = 60.0


def condition_yaw(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_CONDITION_YAW in GUIDED: param1 heading [deg, NED], param2 the turn rate [deg/s] (0, negative or not
    finite: ATC_SLEW_YAW's 60), param3 direction (−1 counter-clockwise, 1 clockwise) and param4 = 1 for a turn
    relative to the current heading. As ArduPilot Copter: a heading outside 0–360° or a param4 other than 0 and 1
    FAILED."""
    if not (0.0 <= c.param1 <= 360.0 and c.param4 in (0.0, 1.0)):
        return M.MAV_RESULT_FAILED
    current = float(vehicle.modes.target.sample(vehicle.time_s)[SETPOINT_YAW])
    yaw = mission.condition_yaw(current, c.param1, c.param3, c.param4 == 1.0)
    rate_deg_s = c.param2 if math.isfinite(c.param2) and c.param2 > 0.0 else YAW_SLEW_DEFAULT_DEG_S
    return vehicle.modes.set_yaw(yaw, vehicle.time_s, math.radians(rate_deg_s))


#: A home further than this from the local origin is refused (ArduPilot's EKF_ORIGIN_MAX_DIST_M) [m].
HOME_MAX_DISTANCE_M = 50_000.0
#: A home more than this above or below the local origin is refused [m].
HOME_MAX_ALTITUDE_M = 10_000.0


def do_set_home(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """MAV_CMD_DO_SET_HOME: param1 = 1 (or latitude = longitude = 0) here, else the location; RTL returns there,
    HOME_POSITION reports it. The local frame's origin (GPS_GLOBAL_ORIGIN) does not move, as ArduPilot's EKF origin.
    As ArduPilot's handle_command_do_set_home: a location that is not one (non-finite, latitude outside ±90°,
    longitude outside ±180°) is DENIED; one too far from the origin (``HOME_MAX_DISTANCE_M``, or
    ``HOME_MAX_ALTITUDE_M`` above or below it) FAILED."""
    location = c.location if c.location is not None else Location(math.nan, math.nan, math.nan)
    if c.param1 == 1.0 or location.unset:
        home = vehicle.position_m().copy()
        home[2] = 0.0
    elif location.valid:
        home = _seed_position(vehicle, location)
        if math.hypot(home[0], home[1]) > HOME_MAX_DISTANCE_M or abs(home[2]) > HOME_MAX_ALTITUDE_M:
            vehicle.statustext("Home refused: too far from the origin", M.MAV_SEVERITY_WARNING)
            return M.MAV_RESULT_FAILED
    else:
        return M.MAV_RESULT_DENIED
    vehicle.set_home(home)
    return M.MAV_RESULT_ACCEPTED


def do_fence_enable(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> Answer:
    """MAV_CMD_DO_FENCE_ENABLE: param1 0 off, 1 on (FENCE_ENABLE); 2 (the floor only) is not supported."""
    if c.param1 not in (0.0, 1.0):
        return M.MAV_RESULT_DENIED
    return vehicle.set_parameter("FENCE_ENABLE", c.param1)


def request_autopilot_capabilities(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    vehicle.send_now(M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, peer)
    return M.MAV_RESULT_ACCEPTED


def do_flight_termination(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """MAV_CMD_DO_FLIGHTTERMINATION: param1 > 0.5 stops the motors at once, in flight too (ArduPilot Copter's
    handle_flight_termination: a disarm); otherwise FAILED."""
    if not c.param1 > 0.5:
        return M.MAV_RESULT_FAILED
    vehicle.modes.disarm(force=True)
    vehicle.statustext("Flight terminated: motors stopped", M.MAV_SEVERITY_CRITICAL)
    return M.MAV_RESULT_ACCEPTED


def preflight_reboot_shutdown(vehicle: VehicleFace, peer: Peer, c: CommandRequest) -> int:
    """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: param1 1 (or 3, the bootloader's, which a simulation has not) reboots the
    vehicle in place once the ACK is out, as ArduPilot SITL restarts (parameters, lists and signing kept, a new boot
    time, the same ports); refused while armed (FAILED, with a STATUSTEXT); 0 asks nothing of the autopilot (ACCEPTED);
    2, a shutdown, is not something a simulated vehicle does (UNSUPPORTED); anything else DENIED."""
    if c.param1 == 0.0:
        return M.MAV_RESULT_ACCEPTED
    if c.param1 == 2.0:
        return M.MAV_RESULT_UNSUPPORTED
    if c.param1 not in (1.0, 3.0):
        return M.MAV_RESULT_DENIED
    if vehicle.modes.armed:
        vehicle.statustext("Reboot refused: disarm first", M.MAV_SEVERITY_WARNING)
        return M.MAV_RESULT_FAILED
    vehicle.request_reboot()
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
    M.MAV_CMD_DO_FLIGHTTERMINATION: do_flight_termination,
    M.MAV_CMD_GET_MESSAGE_INTERVAL: get_message_interval,
    M.MAV_CMD_RUN_PREARM_CHECKS: run_prearm_checks,
    M.MAV_CMD_NAV_LOITER_UNLIM: nav_loiter_unlim,
    M.MAV_CMD_DO_LAND_START: do_land_start,
    M.MAV_CMD_DO_PAUSE_CONTINUE: do_pause_continue,
    M.MAV_CMD_DO_JUMP_TAG: do_jump_tag,
    M.MAV_CMD_DO_RETURN_PATH_START: do_return_path_start,
    M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: preflight_reboot_shutdown,
}


def execute(vehicle: VehicleFace, peer: Peer, command: CommandRequest) -> int:
    """Run ``command``; its MAV_RESULT (UNSUPPORTED for a command not in :data:`COMMANDS`)."""
    handler = COMMANDS.get(command.command)
    if handler is None:
        return M.MAV_RESULT_UNSUPPORTED
    return answer(vehicle, command.command, handler(vehicle, peer, command))
