"""Every MAVLink message and every command the vehicle handles, in process against a fake link (no socket): the real
:class:`VehicleProcess`, its handlers and commands, a ground station that is a :class:`Peer`. The tables must name
every entry of HANDLERS and COMMANDS, so a handler added without a test fails here."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.events import RefusalKind
from autopilot.modes import Mode
from sitl.mavlink.command_request import CommandRequest, Datum, Location
from sitl.mavlink.commands import COMMANDS, REFUSED
from sitl.mavlink.handlers import HANDLERS, dispatch
from sitl.mavlink.params import ParameterStore, vehicle_defaults
from sitl.mavlink.process import VehicleProcess
from tests.examples import examples
from tests.sitl.fake_link import FakeLink
from tests.sitl.inprocess import GCS_SYSTEM as GCS
from tests.sitl.inprocess import HOME

M = mavlink2


@dataclass
class Bench:
    """A fresh vehicle (disarmed on the ground, LOITER), its fake link and one ground station."""

    process: VehicleProcess
    link: FakeLink
    last_sent: tuple = ()

    @property
    def gcs(self):
        return next(iter(self.link.peers.values()))

    def handle(self, message: mavlink2.MAVLink_message) -> list[mavlink2.MAVLink_message]:
        """``message`` as it comes off the wire from the ground station, handled; what the vehicle sent back."""
        wire = message.pack(mavlink2.MAVLink(None, srcSystem=GCS, srcComponent=190))
        self.link.take()
        dispatch(self.process, self.process.link.system_id, self.gcs, mavlink2.MAVLink(None).parse_buffer(wire)[0])
        self.last_sent = tuple(self.link.take())
        return list(self.last_sent)

    def command(self, command: int, *params: float, frame: int | None = None) -> tuple[int, list[str]]:
        """COMMAND_LONG (COMMAND_INT with ``frame``): the ACK's result and the types of everything else sent."""
        p = [*params, *[0.0] * (7 - len(params))]
        if frame is None:
            message = M.MAVLink_command_long_message(1, 1, command, 0, *p)
        else:
            message = M.MAVLink_command_int_message(1, 1, frame, command, 0, 0, *p[:4], int(p[4]), int(p[5]), p[6])
        sent = self.handle(message)
        acks = [m for m in sent if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 and acks[0].command == command and acks[0].target_system == GCS
        return acks[0].result, [m.get_type() for m in sent if m.get_type() != "COMMAND_ACK"]


@pytest.fixture
def bench(tmp_path: Path) -> Bench:
    link = FakeLink()
    link.peer(GCS)
    parameters = ParameterStore(vehicle_defaults(), tmp_path / "vehicle.parm")
    process = VehicleProcess(link, 1.0, HOME, 0.0, parameters, log_dir=tmp_path / "logs")
    return Bench(process, link)


# --- commands ----------------------------------------------------------------------------------------------------

Check = Callable[[Bench], bool]


@dataclass(frozen=True)
class CommandCase:
    command: int
    params: tuple[float, ...]
    result: int
    sent: tuple[str, ...] = ()
    effect: Check = lambda bench: True
    frame: int | None = None


def _cruise_unchanged(bench) -> bool:
    return bench.process.modes.waypoints.speed_m_s == 10.0  # WPNAV_SPEED's default


_FAR_E7 = int((HOME.lat_deg + 1.0) * 1e7)  # a degree north: 111 km, past the 50 km a home may move
COMMAND_CASES = [
    CommandCase(
        M.MAV_CMD_COMPONENT_ARM_DISARM, (1,), M.MAV_RESULT_ACCEPTED, ("STATUSTEXT",), lambda b: b.process.modes.armed
    ),
    CommandCase(M.MAV_CMD_COMPONENT_ARM_DISARM, (2,), M.MAV_RESULT_DENIED),
    CommandCase(
        M.MAV_CMD_DO_SET_MODE,
        (1, 4),
        M.MAV_RESULT_ACCEPTED,
        ("STATUSTEXT",),
        lambda b: b.process.modes.mode == Mode.GUIDED,
    ),
    CommandCase(M.MAV_CMD_DO_SET_MODE, (0, 4), M.MAV_RESULT_DENIED),  # no custom-mode flag
    CommandCase(M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 5.0), M.MAV_RESULT_TEMPORARILY_REJECTED, ("STATUSTEXT",)),
    CommandCase(M.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, 500.0), M.MAV_RESULT_DENIED, ("STATUSTEXT",)),  # too high
    CommandCase(M.MAV_CMD_NAV_LAND, (), M.MAV_RESULT_TEMPORARILY_REJECTED),  # disarmed
    CommandCase(M.MAV_CMD_GET_HOME_POSITION, (), M.MAV_RESULT_ACCEPTED, ("HOME_POSITION",)),
    CommandCase(
        M.MAV_CMD_SET_MESSAGE_INTERVAL,
        (M.MAVLINK_MSG_ID_ATTITUDE, 100_000),
        M.MAV_RESULT_ACCEPTED,
        effect=lambda b: b.gcs.intervals_s[M.MAVLINK_MSG_ID_ATTITUDE] == pytest.approx(0.1),
    ),
    CommandCase(M.MAV_CMD_SET_MESSAGE_INTERVAL, (M.MAVLINK_MSG_ID_ATTITUDE, math.nan), M.MAV_RESULT_DENIED),
    CommandCase(M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_HEARTBEAT,), M.MAV_RESULT_ACCEPTED, ("HEARTBEAT",)),
    CommandCase(M.MAV_CMD_REQUEST_MESSAGE, (1e30,), M.MAV_RESULT_DENIED),  # no message id at all
    CommandCase(M.MAV_CMD_REQUEST_MESSAGE, (435,), M.MAV_RESULT_UNSUPPORTED),  # AVAILABLE_MODES: not in our dialect
    CommandCase(M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,), M.MAV_RESULT_ACCEPTED, ("AUTOPILOT_VERSION",)),
    CommandCase(M.MAV_CMD_DO_SET_MISSION_CURRENT, (0,), M.MAV_RESULT_ACCEPTED, ("MISSION_CURRENT",)),
    CommandCase(M.MAV_CMD_DO_SET_MISSION_CURRENT, (5,), M.MAV_RESULT_FAILED, ("STATUSTEXT",)),  # no item 5
    CommandCase(M.MAV_CMD_DO_SET_MISSION_CURRENT, (-1,), M.MAV_RESULT_ACCEPTED),  # the current one: kept
    *(CommandCase(M.MAV_CMD_DO_SET_MISSION_CURRENT, (p,), M.MAV_RESULT_DENIED) for p in (-2, 0.5, math.nan)),
    CommandCase(M.MAV_CMD_MISSION_START, (), M.MAV_RESULT_FAILED, ("STATUSTEXT",)),  # not armed
    # ArduPilot Copter: a first or last item is DENIED before the state is looked at (FAILED were it looked at)
    *(CommandCase(M.MAV_CMD_MISSION_START, params, M.MAV_RESULT_DENIED) for params in ((1,), (0, 3), (math.nan,))),
    CommandCase(
        M.MAV_CMD_GET_MESSAGE_INTERVAL,
        (M.MAVLINK_MSG_ID_ATTITUDE,),
        M.MAV_RESULT_ACCEPTED,
        ("MESSAGE_INTERVAL",),
        lambda b: (
            [(m.message_id, m.interval_us) for m in b.last_sent if m.get_type() == "MESSAGE_INTERVAL"]
            == [(M.MAVLINK_MSG_ID_ATTITUDE, -1)]
        ),  # sent, not streamed to this ground station
    ),
    CommandCase(
        M.MAV_CMD_GET_MESSAGE_INTERVAL,
        (435,),  # AVAILABLE_MODES: a message this vehicle never sends
        M.MAV_RESULT_ACCEPTED,
        ("MESSAGE_INTERVAL",),
        lambda b: [m.interval_us for m in b.last_sent if m.get_type() == "MESSAGE_INTERVAL"] == [0],
    ),
    CommandCase(M.MAV_CMD_GET_MESSAGE_INTERVAL, (1e30,), M.MAV_RESULT_DENIED),
    CommandCase(M.MAV_CMD_GET_MESSAGE_INTERVAL, (65536,), M.MAV_RESULT_DENIED),  # MESSAGE_INTERVAL's id is 16 bits
    CommandCase(M.MAV_CMD_RUN_PREARM_CHECKS, (), M.MAV_RESULT_ACCEPTED),  # nothing fails: nothing said
    CommandCase(  # the vehicle starts in LOITER: nothing to change, nothing said
        M.MAV_CMD_NAV_LOITER_UNLIM, (), M.MAV_RESULT_ACCEPTED, effect=lambda b: b.process.modes.mode == Mode.LOITER
    ),
    CommandCase(M.MAV_CMD_DO_LAND_START, (), M.MAV_RESULT_FAILED, ("STATUSTEXT",)),  # no landing sequence
    CommandCase(M.MAV_CMD_DO_PAUSE_CONTINUE, (0,), M.MAV_RESULT_FAILED, ("STATUSTEXT",)),  # LOITER: no pause
    CommandCase(M.MAV_CMD_DO_PAUSE_CONTINUE, (2,), M.MAV_RESULT_DENIED),  # neither pause nor continue
    CommandCase(M.MAV_CMD_DO_JUMP_TAG, (3,), M.MAV_RESULT_FAILED, ("STATUSTEXT",)),  # no JUMP_TAG 3
    CommandCase(M.MAV_CMD_DO_JUMP_TAG, (65535,), M.MAV_RESULT_FAILED, ("STATUSTEXT",)),  # the largest: not here
    *(CommandCase(M.MAV_CMD_DO_JUMP_TAG, (tag,), M.MAV_RESULT_DENIED) for tag in (-1, 1.5, math.nan, 65536)),
    CommandCase(M.MAV_CMD_DO_RETURN_PATH_START, (), M.MAV_RESULT_FAILED, ("STATUSTEXT",)),  # no return path
    CommandCase(
        M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN,
        (1,),
        M.MAV_RESULT_ACCEPTED,
        effect=lambda b: b.process.reboot_requested and not b.process.running,  # the command line boots it again
    ),
    CommandCase(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, (0,), M.MAV_RESULT_ACCEPTED, effect=lambda b: b.process.running),
    CommandCase(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, (2,), M.MAV_RESULT_UNSUPPORTED),  # no shutdown in a simulation
    CommandCase(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, (math.nan,), M.MAV_RESULT_DENIED),
    CommandCase(
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        (),
        M.MAV_RESULT_ACCEPTED,
        ("STATUSTEXT",),
        lambda b: b.process.modes.mode == Mode.RTL,
    ),
    CommandCase(M.MAV_CMD_DO_REPOSITION, (0, 0, 0, 0, 35.7, 139.7, 10.0), M.MAV_RESULT_DENIED),  # not GUIDED, no bit
    CommandCase(M.MAV_CMD_DO_REPOSITION, (0, 1, 0, 0, math.nan, 139.7, 10.0), M.MAV_RESULT_DENIED),  # no location
    CommandCase(
        M.MAV_CMD_DO_CHANGE_SPEED,
        (1, 5.0),
        M.MAV_RESULT_ACCEPTED,
        effect=lambda b: b.process.modes.waypoints.speed_m_s == 5.0,
    ),
    CommandCase(M.MAV_CMD_CONDITION_YAW, (90,), M.MAV_RESULT_TEMPORARILY_REJECTED, ("STATUSTEXT",)),  # not flying
    CommandCase(M.MAV_CMD_DO_FLIGHTTERMINATION, (0,), M.MAV_RESULT_FAILED),  # ArduPilot Copter's: param1 > 0.5
    CommandCase(M.MAV_CMD_CONDITION_YAW, (math.inf,), M.MAV_RESULT_FAILED),  # ArduPilot Copter's answers
    CommandCase(M.MAV_CMD_CONDITION_YAW, (720,), M.MAV_RESULT_FAILED),
    CommandCase(M.MAV_CMD_CONDITION_YAW, (-90,), M.MAV_RESULT_FAILED),
    CommandCase(M.MAV_CMD_CONDITION_YAW, (90, 0, 1, 2), M.MAV_RESULT_FAILED),
    CommandCase(M.MAV_CMD_CONDITION_YAW, (math.nan,), M.MAV_RESULT_FAILED),
    *(
        CommandCase(
            M.MAV_CMD_DO_CHANGE_SPEED,
            params,
            M.MAV_RESULT_DENIED,
            effect=lambda b: b.process.modes.waypoints.speed_m_s == 10.0,
        )
        for params in ((1, 0.0), (1, -2.0), (1, math.nan), (4, 5.0), (-1, 5.0))
    ),
    CommandCase(M.MAV_CMD_DO_SET_HOME, (1,), M.MAV_RESULT_ACCEPTED, ("STATUSTEXT", "HOME_POSITION")),
    CommandCase(
        M.MAV_CMD_DO_SET_HOME,
        (0, 0, 0, 0, _FAR_E7, int(HOME.lon_deg * 1e7), 10.0),
        M.MAV_RESULT_FAILED,
        ("STATUSTEXT",),
        frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    ),
    CommandCase(M.MAV_CMD_DO_SET_HOME, (0, 0, 0, 0, 91.0, 10.0, 0.0), M.MAV_RESULT_DENIED),  # no latitude 91°
    CommandCase(
        M.MAV_CMD_DO_FENCE_ENABLE,
        (1,),
        M.MAV_RESULT_ACCEPTED,
        effect=lambda b: b.process.parameters["FENCE_ENABLE"] == 1,
    ),
    CommandCase(M.MAV_CMD_DO_FENCE_ENABLE, (2,), M.MAV_RESULT_DENIED),  # floor only: not supported
    CommandCase(M.MAV_CMD_DO_SET_ROI, (), M.MAV_RESULT_UNSUPPORTED),  # not a command of ours
]


def test_every_command_has_a_case() -> None:
    assert set(COMMANDS) <= {case.command for case in COMMAND_CASES}


@pytest.mark.parametrize("case", COMMAND_CASES, ids=lambda c: f"{M.enums['MAV_CMD'][c.command].name}{list(c.params)}")
def test_a_command_is_answered_as_ardupilot_copter_answers_it(bench: Bench, case: CommandCase) -> None:
    result, sent = bench.command(case.command, *case.params, frame=case.frame)
    assert result == case.result
    assert sorted(set(sent)) == sorted(set(case.sent))
    assert case.effect(bench)


def test_command_int_and_command_long_carry_one_location() -> None:
    """A location is read once, in one unit and one altitude reference (above home), whatever carried it."""
    long = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_REPOSITION, 0, -1, 1, 0, 0, 35.0, 139.0, 140.0)
    datum = Datum(HOME.alt_m)
    assert CommandRequest.from_command_long(long, datum).location == Location(35.0, 139.0, 100.0)
    for frame, altitude in ((M.MAV_FRAME_GLOBAL_INT, 100.0), (M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 140.0)):
        command = M.MAVLink_command_int_message(
            1, 1, frame, M.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, 0, 350_000_000, 1_390_000_000, 140.0
        )
        location = CommandRequest.from_command_int(command, datum).location
        assert location == pytest.approx(Location(35.0, 139.0, altitude))
        # Home moved 10 m up (DO_SET_HOME): a RELATIVE_ALT altitude is above it, a GLOBAL one still above the sea.
        moved = CommandRequest.from_command_int(command, Datum(HOME.alt_m, 10.0)).location
        assert moved == pytest.approx(Location(35.0, 139.0, altitude + (10.0 if altitude == 140.0 else 0.0)))
    takeoff = M.MAVLink_command_long_message(1, 1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 0, 7.0)
    request = CommandRequest.from_command_long(takeoff, datum)
    assert request.location is None and request.z == 7.0  # not a location command: params as sent


_ANY_FLOAT = st.one_of(st.floats(width=32), st.sampled_from([0.0, 1.0, -1.0, 21196.0, 2.0**31, math.nan]))


@settings(max_examples=examples(150), deadline=None)
@given(command=st.sampled_from(sorted(COMMANDS)), params=st.lists(_ANY_FLOAT, min_size=7, max_size=7))
def test_any_parameters_of_any_command_get_one_ack_and_never_a_fault(tmp_path_factory, command, params) -> None:
    """Whatever a client puts in the seven floats: one COMMAND_ACK with a MAV_RESULT, no handler fault, every message
    sent packs, and the vehicle's state stays finite."""
    link = FakeLink()
    link.peer(GCS)
    parameters = ParameterStore(vehicle_defaults(), tmp_path_factory.mktemp("p") / "vehicle.parm")
    bench = Bench(VehicleProcess(link, 1.0, HOME, 0.0, parameters), link)
    result, _ = bench.command(command, *params)
    assert result in M.enums["MAV_RESULT"]
    assert not any(m.get_type() == "STATUSTEXT" and "Internal error" in m.text for m in bench.last_sent)
    assert math.isfinite(bench.process.vehicle.state.sum()) and math.isfinite(bench.process.modes.home_m.sum())


# --- messages ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MessageCase:
    message: Callable[[], mavlink2.MAVLink_message]
    sent: tuple[str, ...]
    effect: Check = lambda bench: True


_LOCAL = M.MAV_FRAME_LOCAL_NED
_KEEP = [65535] * 7 + [0] * 10  # RC_CHANNELS_OVERRIDE's channels 2–18 left as they are
MESSAGE_CASES = {
    M.MAVLINK_MSG_ID_RC_CHANNELS_OVERRIDE: MessageCase(
        lambda: M.MAVLink_rc_channels_override_message(1, 1, 1700, *_KEEP),
        (),
        lambda b: b.process.rc.channels_us(b.process.wall_clock())[0] == 1700,  # from SYSID_MYGCS: channel 1 held
    ),
    M.MAVLINK_MSG_ID_MANUAL_CONTROL: MessageCase(
        lambda: M.MAVLink_manual_control_message(1, 0, 0, 1000, 0, 0),
        (),
        lambda b: (
            b.process.rc.channels_us(b.process.wall_clock())[2] == 1900  # full throttle on RCMAP_THROTTLE
            and math.isfinite(b.process.last_gcs_wall)
        ),  # and a heartbeat of the ground station
    ),
    M.MAVLINK_MSG_ID_HEARTBEAT: MessageCase(
        lambda: M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3),
        (),
        lambda b: math.isfinite(b.process.last_gcs_wall),  # SYSID_MYGCS (255) heard
    ),
    M.MAVLINK_MSG_ID_COMMAND_LONG: MessageCase(
        lambda: M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, 242, 0, 0, 0, 0, 0, 0),
        ("HOME_POSITION", "COMMAND_ACK"),
    ),
    M.MAVLINK_MSG_ID_COMMAND_INT: MessageCase(
        lambda: M.MAVLink_command_int_message(1, 1, 0, M.MAV_CMD_DO_SET_HOME, 0, 0, 1, 0, 0, 0, 0, 0, 0),
        ("STATUSTEXT", "HOME_POSITION", "COMMAND_ACK"),
    ),
    M.MAVLINK_MSG_ID_SET_MODE: MessageCase(
        lambda: M.MAVLink_set_mode_message(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4),
        ("STATUSTEXT",),
        lambda b: b.process.modes.mode == Mode.GUIDED,
    ),
    M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: MessageCase(
        lambda: M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_POSITION, 5, 1),
        (),
        lambda b: b.gcs.intervals_s[M.MAVLINK_MSG_ID_LOCAL_POSITION_NED] == pytest.approx(0.2),
    ),
    M.MAVLINK_MSG_ID_TIMESYNC: MessageCase(lambda: M.MAVLink_timesync_message(0, 123456789), ("TIMESYNC",)),
    M.MAVLINK_MSG_ID_PING: MessageCase(lambda: M.MAVLink_ping_message(5, 7, 0, 0), ("PING",)),
    M.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: MessageCase(
        lambda: M.MAVLink_file_transfer_protocol_message(0, 1, 1, [0, 0, 0, 3] + [0] * 247), ("FILE_TRANSFER_PROTOCOL",)
    ),
    M.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: MessageCase(
        lambda: M.MAVLink_mission_request_list_message(1, 1, M.MAV_MISSION_TYPE_MISSION), ("MISSION_COUNT",)
    ),
    M.MAVLINK_MSG_ID_MISSION_COUNT: MessageCase(
        # MissionItemProtocol::queued_request_send asks with MISSION_REQUEST, for INT uploads too
        lambda: M.MAVLink_mission_count_message(1, 1, 2, M.MAV_MISSION_TYPE_MISSION),
        ("MISSION_REQUEST",),
    ),
    M.MAVLINK_MSG_ID_MISSION_ITEM_INT: MessageCase(  # current = 2: a GUIDED "go there", refused on the ground
        lambda: M.MAVLink_mission_item_int_message(
            1,
            1,
            0,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_NAV_WAYPOINT,
            2,
            1,
            0,
            0,
            0,
            0,
            357126000,
            1397620000,
            10,
        ),
        ("MISSION_ACK",),
    ),
    M.MAVLINK_MSG_ID_MISSION_ITEM: MessageCase(  # the float form of the same
        lambda: M.MAVLink_mission_item_message(
            1, 1, 0, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, 2, 1, 0, 0, 0, 0, 35.7126, 139.762, 10
        ),
        ("MISSION_ACK",),
    ),
    M.MAVLINK_MSG_ID_SET_HOME_POSITION: MessageCase(
        lambda: M.MAVLink_set_home_position_message(1, 357127000, 1397621000, 41000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0),
        ("STATUSTEXT", "HOME_POSITION"),
        lambda b: b.process.modes.home_m[0] == pytest.approx(11.1, abs=0.1),  # 1e-4° north
    ),
    M.MAVLINK_MSG_ID_SETUP_SIGNING: MessageCase(
        lambda: M.MAVLink_setup_signing_message(1, 1, bytes(range(32)), 1000),
        ("STATUSTEXT",),
        lambda b: b.link.key == bytes(range(32)),
    ),
    M.MAVLINK_MSG_ID_LOG_REQUEST_LIST: MessageCase(
        lambda: M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF), ("LOG_ENTRY",)
    ),
    M.MAVLINK_MSG_ID_LOG_REQUEST_DATA: MessageCase(  # no log 1: one LOG_DATA with count 0
        lambda: M.MAVLink_log_request_data_message(1, 1, 1, 0, 90), ("LOG_DATA",)
    ),
    M.MAVLINK_MSG_ID_LOG_ERASE: MessageCase(lambda: M.MAVLink_log_erase_message(1, 1), ("STATUSTEXT",)),
    M.MAVLINK_MSG_ID_LOG_REQUEST_END: MessageCase(
        lambda: M.MAVLink_log_request_end_message(1, 1), (), lambda b: b.process.storage.download_peer is None
    ),
    M.MAVLINK_MSG_ID_MISSION_REQUEST_INT: MessageCase(
        lambda: M.MAVLink_mission_request_int_message(1, 1, 0, M.MAV_MISSION_TYPE_MISSION), ("MISSION_ITEM_INT",)
    ),
    M.MAVLINK_MSG_ID_MISSION_REQUEST: MessageCase(
        lambda: M.MAVLink_mission_request_message(1, 1, 0, M.MAV_MISSION_TYPE_MISSION), ("MISSION_ITEM",)
    ),
    M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: MessageCase(
        # the cleared list is stored and announced ("Mission: 1 items stored") before its ACK goes out
        lambda: M.MAVLink_mission_clear_all_message(1, 1, M.MAV_MISSION_TYPE_MISSION),
        ("MISSION_ACK", "STATUSTEXT"),
    ),
    M.MAVLINK_MSG_ID_MISSION_SET_CURRENT: MessageCase(
        lambda: M.MAVLink_mission_set_current_message(1, 1, 0), ("MISSION_CURRENT",)
    ),
    M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: MessageCase(
        lambda: M.MAVLink_param_request_list_message(1, 1), ("PARAM_VALUE",)
    ),
    M.MAVLINK_MSG_ID_PARAM_REQUEST_READ: MessageCase(
        lambda: M.MAVLink_param_request_read_message(1, 1, b"WPNAV_SPEED", -1), ("PARAM_VALUE",)
    ),
    M.MAVLINK_MSG_ID_PARAM_SET: MessageCase(
        lambda: M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 500.0, M.MAV_PARAM_TYPE_REAL32),
        ("PARAM_VALUE",),
        lambda b: b.process.parameters["WPNAV_SPEED"] == 500.0,
    ),
    M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED: MessageCase(  # not in GUIDED: ignored without a word
        lambda: M.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, _LOCAL, 0x0DF8, 5, 0, -5, 0, 0, 0, 0, 0, 0, 0, 0
        ),
        (),
        lambda b: b.process.modes.mode == Mode.LOITER,
    ),
    M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: MessageCase(  # a frame we do not fly: said
        lambda: M.MAVLink_set_position_target_global_int_message(0, 1, 1, 12, 0x0DF8, 0, 0, 10, 0, 0, 0, 0, 0, 0, 0, 0),
        ("STATUSTEXT",),
    ),
}


def test_every_handled_message_has_a_case() -> None:
    assert set(HANDLERS) == set(MESSAGE_CASES)


@pytest.mark.parametrize("message_id", sorted(MESSAGE_CASES), ids=lambda i: M.mavlink_map[i].msgname)
def test_a_message_gets_its_answer(bench: Bench, message_id: int) -> None:
    case = MESSAGE_CASES[message_id]
    sent = bench.handle(case.message())
    assert sorted({m.get_type() for m in sent}) == sorted(set(case.sent))
    assert case.effect(bench)


def test_a_message_for_another_system_is_not_ours(bench: Bench) -> None:
    assert bench.handle(M.MAVLink_param_request_list_message(7, 1)) == []
    assert (
        bench.handle(M.MAVLink_command_long_message(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)) == []
    )
    assert not bench.process.modes.armed


def test_a_refusal_becomes_its_commands_result_in_one_place(bench: Bench) -> None:
    """REFUSED names every kind for each command that can be refused; the result follows the command's row and the
    refusal's kind: takeoff to an altitude out of range is the request's fault (DENIED), takeoff while disarmed the
    moment's (TEMPORARILY_REJECTED), and each refusal is said."""
    assert set(REFUSED) <= set(COMMANDS) and all(set(row) == set(RefusalKind) for row in REFUSED.values())
    assert bench.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.GUIDED)[0] == (
        M.MAV_RESULT_ACCEPTED
    )
    too_high = bench.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 1e6)
    disarmed = bench.command(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 5.0)
    assert too_high == (REFUSED[M.MAV_CMD_NAV_TAKEOFF][RefusalKind.INVALID], ["STATUSTEXT"])
    assert disarmed == (REFUSED[M.MAV_CMD_NAV_TAKEOFF][RefusalKind.NOT_NOW], ["STATUSTEXT"])
    assert (too_high[0], disarmed[0]) == (M.MAV_RESULT_DENIED, M.MAV_RESULT_TEMPORARILY_REJECTED)
    unknown_mode = bench.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 99)
    assert unknown_mode == (REFUSED[M.MAV_CMD_DO_SET_MODE][RefusalKind.UNSUPPORTED], ["STATUSTEXT"])


def test_run_prearm_checks_says_each_failure_and_is_refused_while_armed(bench: Bench) -> None:
    """ArduPilot's MAV_CMD_RUN_PREARM_CHECKS (arducopter.py's EKF-health test runs it and waits for the failure's
    text): ACCEPTED whatever the verdict, every failing check said as "PreArm: …"; TEMPORARILY_REJECTED while
    armed."""
    assert bench.process.set_parameter("GAIT_SCALE", 1) is None  # the walk at n = 1 is singular at level
    result, sent = bench.command(M.MAV_CMD_RUN_PREARM_CHECKS)
    texts = [m.text for m in bench.last_sent if m.get_type() == "STATUSTEXT"]
    assert result == M.MAV_RESULT_ACCEPTED and sent == ["STATUSTEXT"]
    assert len(texts) == 1 and texts[0].startswith("PreArm: gait walk T=1s n=1 is singular")  # 50 characters
    assert bench.process.set_parameter("GAIT_SCALE", 0) is None
    assert bench.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == M.MAV_RESULT_ACCEPTED
    assert bench.command(M.MAV_CMD_RUN_PREARM_CHECKS) == (M.MAV_RESULT_TEMPORARILY_REJECTED, [])


def test_nav_loiter_unlim_switches_to_loiter(bench: Bench) -> None:
    """GCS_MAVLINK_Copter's handling of MAV_CMD_NAV_LOITER_UNLIM: set_mode(LOITER), ACCEPTED."""
    assert bench.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.GUIDED)[0] == (
        M.MAV_RESULT_ACCEPTED
    )
    assert bench.command(M.MAV_CMD_NAV_LOITER_UNLIM) == (M.MAV_RESULT_ACCEPTED, ["STATUSTEXT"])
    assert bench.process.modes.mode == Mode.LOITER


def test_sim_speedup_is_the_processs_speed_and_sets_it_while_running(bench: Bench) -> None:
    """ArduPilot SITL's SIM_SPEEDUP (libraries/SITL/SITL.cpp; sim_vehicle.py's --speedup sets it): it reads the
    speed the vehicle was started with (--speedup), and a PARAM_SET changes the pace from then on, answered with the
    new value."""
    assert bench.process.parameters["SIM_SPEEDUP"] == bench.process.pacer.speedup == 1.0
    sent = bench.handle(M.MAVLink_param_set_message(1, 1, b"SIM_SPEEDUP", 40.0, M.MAV_PARAM_TYPE_REAL32))
    assert [m.param_value for m in sent if m.get_type() == "PARAM_VALUE"] == [40.0]
    assert bench.process.pacer.speedup == 40.0


def test_the_rc_stream_carries_rc_channels_and_servo_outputs_as_ardupilots(bench: Bench) -> None:
    """ArduPilot's STREAM_RC_CHANNELS (ArduCopter/GCS_Mavlink.cpp's stream lists): REQUEST_DATA_STREAM RC_CHANNELS
    (MAVProxy's and autotest's stream requests) streams RC_CHANNELS and SERVO_OUTPUT_RAW at the rate asked; off
    until asked (SR*_RC_CHAN's default)."""
    assert bench.gcs.intervals_s.get(M.MAVLINK_MSG_ID_RC_CHANNELS, 0.0) == 0.0
    bench.handle(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_RC_CHANNELS, 4, 1))
    for message_id in (M.MAVLINK_MSG_ID_RC_CHANNELS, M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW):
        assert bench.gcs.intervals_s[message_id] == pytest.approx(0.25)
