"""The mission protocol state machine (sitl.mavlink.missions) without a socket: uploads, downloads, refusals with
ArduPilot's MAV_MISSION_RESULT codes, time-outs that keep the old list."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.missions import (
    CAPACITY,
    REQUEST_RESEND_S,
    UPLOAD_TIMEOUT_S,
    MissionFileError,
    MissionItem,
    MissionProtocol,
    ReplyKind,
    check_item,
    item_from_message,
    load_wpl,
    reply_message,
    save_wpl,
)

M = mavlink2
GCS, OTHER = (255, 190), (254, 1)
MISSION = M.MAV_MISSION_TYPE_MISSION


def _waypoint(seq: int, lat: float = 35.71, lon: float = 139.76, alt: float = 10.0, **changes) -> MissionItem:
    fields = dict(
        seq=seq,
        frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        command=M.MAV_CMD_NAV_WAYPOINT,
        x=int(lat * 1e7),
        y=int(lon * 1e7),
        z=alt,
    )
    fields.update(changes)
    return MissionItem(**fields)


def _upload(protocol: MissionProtocol, items: list[MissionItem], now: float = 0.0):
    replies = protocol.on_count(GCS, len(items), now)
    for item in items:
        assert replies[-1].kind == ReplyKind.REQUEST and replies[-1].value == item.seq
        replies = protocol.on_item(GCS, item, now)
    return replies


def test_upload_then_download_round_trips() -> None:
    protocol = MissionProtocol(MISSION)
    items = [_waypoint(0), _waypoint(1, alt=20.0), _waypoint(2, command=M.MAV_CMD_NAV_LAND, z=0.0)]
    replies = _upload(protocol, items)
    assert [(r.kind, r.value) for r in replies] == [(ReplyKind.ACK, M.MAV_MISSION_ACCEPTED)]
    assert protocol.changed and protocol.items == tuple(items)
    assert protocol.on_request_list(GCS)[0].value == 3
    assert [protocol.on_request(GCS, i)[0].item for i in range(3)] == items
    assert protocol.on_request(GCS, 3)[0].value == M.MAV_MISSION_INVALID_SEQUENCE


def test_item_zero_of_a_mission_downloads_as_home() -> None:
    protocol = MissionProtocol(MISSION)
    protocol.home = _waypoint(0, lat=1.0, lon=2.0, alt=40.0, frame=M.MAV_FRAME_GLOBAL)
    assert protocol.on_request_list(GCS)[0].value == 1  # an empty mission still lists home, as ArduPilot's
    _upload(protocol, [_waypoint(0), _waypoint(1)])
    assert protocol.on_request(GCS, 0)[0].item.x == int(1e7) and protocol.on_request(GCS, 1)[0].item.seq == 1


@pytest.mark.parametrize(
    "change, result",
    [
        (dict(frame=M.MAV_FRAME_LOCAL_NED), M.MAV_MISSION_UNSUPPORTED_FRAME),
        (dict(command=M.MAV_CMD_NAV_VTOL_TAKEOFF), M.MAV_MISSION_UNSUPPORTED),  # a plane's item
        (dict(x=950_000_000), M.MAV_MISSION_INVALID_PARAM5_X),
        (dict(y=-1_900_000_000), M.MAV_MISSION_INVALID_PARAM6_Y),
        (dict(z=math.nan), M.MAV_MISSION_INVALID_PARAM7),
        (dict(param1=math.inf), M.MAV_MISSION_INVALID_PARAM1),
        (dict(param4=-math.inf), M.MAV_MISSION_INVALID_PARAM4),
    ],
)
def test_a_bad_item_gets_its_result_and_the_old_mission_stays(change, result) -> None:
    protocol = MissionProtocol(MISSION)
    _upload(protocol, [_waypoint(0), _waypoint(1)])
    protocol.changed = False
    old = protocol.items
    replies = protocol.on_count(GCS, 3, 0.0)
    replies = protocol.on_item(GCS, _waypoint(0), 0.0)
    replies = protocol.on_item(GCS, _waypoint(1, **change), 0.0)
    assert [(r.kind, r.value) for r in replies] == [(ReplyKind.ACK, result)]
    assert protocol.items == old and not protocol.changed and not protocol.receiving
    assert check_item(_waypoint(1, **change)) == result


def test_nan_params_mean_not_set_and_commands_without_a_position_take_the_mission_frame() -> None:
    assert check_item(_waypoint(1, param4=math.nan)) == M.MAV_MISSION_ACCEPTED  # yaw not set
    jump = MissionItem(3, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_JUMP, param1=1, param2=2)
    assert check_item(jump) == M.MAV_MISSION_ACCEPTED
    assert check_item(_waypoint(1, frame=M.MAV_FRAME_MISSION)) == M.MAV_MISSION_UNSUPPORTED_FRAME


def test_out_of_sequence_items_are_refused_and_the_upload_goes_on() -> None:
    protocol = MissionProtocol(MISSION)
    protocol.on_count(GCS, 2, 0.0)
    assert protocol.on_item(GCS, _waypoint(1), 0.0)[0].value == M.MAV_MISSION_INVALID_SEQUENCE
    assert protocol.receiving
    assert protocol.on_item(GCS, _waypoint(0), 0.0)[0].kind == ReplyKind.REQUEST
    assert protocol.on_item(GCS, _waypoint(1), 0.0)[0].value == M.MAV_MISSION_ACCEPTED


def test_no_space_other_stations_and_clear_all() -> None:
    protocol = MissionProtocol(MISSION)
    assert protocol.on_count(GCS, CAPACITY[MISSION] + 1, 0.0)[0].value == M.MAV_MISSION_NO_SPACE
    protocol.on_count(GCS, 2, 0.0)
    assert protocol.on_count(OTHER, 1, 0.0)[0].value == M.MAV_MISSION_DENIED  # someone else is uploading
    assert protocol.on_item(OTHER, _waypoint(0), 0.0)[0].value == M.MAV_MISSION_DENIED
    assert protocol.on_request_list(OTHER)[0].value == M.MAV_MISSION_DENIED
    assert protocol.on_clear_all(GCS)[0].value == M.MAV_MISSION_ERROR
    assert protocol.on_count(GCS, 1, 0.0)[0].kind == ReplyKind.REQUEST  # the same station restarts
    protocol.on_item(GCS, _waypoint(0), 0.0)
    assert len(protocol.items) == 1
    assert protocol.on_clear_all(GCS)[0].value == M.MAV_MISSION_ACCEPTED and protocol.items == ()
    _upload(protocol, [_waypoint(0)])
    assert protocol.on_count(GCS, 0, 0.0)[0].value == M.MAV_MISSION_ACCEPTED and protocol.items == ()


def test_requests_are_resent_and_a_stalled_upload_is_cancelled_keeping_the_old_list() -> None:
    protocol = MissionProtocol(MISSION)
    _upload(protocol, [_waypoint(0)])
    old = protocol.items
    protocol.on_count(GCS, 3, 100.0)
    protocol.on_item(GCS, _waypoint(0), 100.5)
    assert protocol.update(100.5 + REQUEST_RESEND_S / 2) == []
    resent = protocol.update(100.5 + REQUEST_RESEND_S * 1.5)
    assert [(r.kind, r.value) for r in resent] == [(ReplyKind.REQUEST, 1)]
    cancelled = protocol.update(100.5 + UPLOAD_TIMEOUT_S + 0.1)
    assert [(r.kind, r.value) for r in cancelled] == [(ReplyKind.ACK, M.MAV_MISSION_OPERATION_CANCELLED)]
    assert protocol.items == old and not protocol.receiving and protocol.update(200.0) == []


def test_fence_and_rally_take_their_own_commands() -> None:
    fence = MissionProtocol(M.MAV_MISSION_TYPE_FENCE)
    vertices = [
        MissionItem(
            i,
            M.MAV_FRAME_GLOBAL,
            M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            param1=3,
            x=int((35.71 + 0.001 * (i == 1)) * 1e7),
            y=int((139.76 + 0.001 * (i == 2)) * 1e7),
            mission_type=M.MAV_MISSION_TYPE_FENCE,
        )
        for i in range(3)
    ]
    assert _upload(fence, vertices)[0].value == M.MAV_MISSION_ACCEPTED
    assert _upload(fence, [_waypoint(0, mission_type=M.MAV_MISSION_TYPE_FENCE)])[0].value == M.MAV_MISSION_UNSUPPORTED
    assert len(fence.items) == 3
    rally = MissionProtocol(M.MAV_MISSION_TYPE_RALLY)
    assert rally.on_request_list(GCS)[0].value == 0  # answered, empty


def test_float_items_convert_both_ways() -> None:
    message = M.MAVLink_mission_item_message(
        1,
        1,
        1,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        M.MAV_CMD_NAV_WAYPOINT,
        0,
        1,
        0,
        2.0,
        0,
        math.nan,
        35.7126,
        139.762,
        10.0,
        MISSION,
    )
    item = item_from_message(message)
    assert (item.x, item.y, item.z, item.param2) == (357126000, 1397620000, 10.0, 2.0)
    back = reply_message(MissionProtocol(MISSION)._reply(ReplyKind.ITEM, GCS, 1, item), float_item=True)
    assert back.get_type() == "MISSION_ITEM" and back.x == pytest.approx(35.7126)
    assert reply_message(MissionProtocol(MISSION)._reply(ReplyKind.ITEM, GCS, 1, item)).get_type() == "MISSION_ITEM_INT"


WPL_TEXT = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t35.7126000\t139.7620000\t40.000000\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10\t1
2\t0\t3\t16\t2\t0\t0\t0\t35.7127\t139.762\t10\t1
3\t0\t2\t177\t1\t2\t0\t0\t0\t0\t0\t1
"""


def test_wpl_files_load_save_and_round_trip(tmp_path) -> None:
    path = tmp_path / "m.waypoints"
    path.write_text(WPL_TEXT)
    items = load_wpl(path)
    assert [i.command for i in items] == [16, 22, 16, 177] and items[2].x == 357127000 and items[2].param1 == 2.0
    assert items[3].frame == M.MAV_FRAME_MISSION and (items[3].param1, items[3].param2) == (1.0, 2.0)
    saved = tmp_path / "saved.waypoints"
    save_wpl(saved, items)
    assert load_wpl(saved) == items and not saved.with_suffix(".waypoints.tmp").exists()


@pytest.mark.parametrize(
    "text, reason",
    [
        ("QGC WPL 100\n", r"m.waypoints:1: expected the header 'QGC WPL 110'"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\n", r"m.waypoints:2: expected 12 fields, got 7"),
        ("QGC WPL 110\n0\t1\t0\tsixteen\t0\t0\t0\t0\t35\t139\t40\t1\n", r"m.waypoints:2: invalid literal"),
        ("QGC WPL 110\n1\t1\t0\t16\t0\t0\t0\t0\t35\t139\t40\t1\n", r"m.waypoints:2: item 1 where 0 was expected"),
        (
            "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t95\t139\t40\t1\n",
            r"m.waypoints:2: item 0 refused \(MAV_MISSION_INVALID_PARAM5_X\)",
        ),
    ],
)
def test_bad_wpl_files_are_refused_naming_file_and_line(tmp_path, text, reason) -> None:
    path = tmp_path / "m.waypoints"
    path.write_text(text)
    with pytest.raises(MissionFileError, match=reason):
        load_wpl(path)


@pytest.mark.parametrize(
    "command",
    [
        M.MAV_CMD_NAV_DELAY,
        M.MAV_CMD_CONDITION_DELAY,
        M.MAV_CMD_CONDITION_DISTANCE,
        M.MAV_CMD_DO_LAND_START,
        M.MAV_CMD_DO_SET_ROI_NONE,
        M.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        M.MAV_CMD_DO_DIGICAM_CONTROL,
        M.MAV_CMD_DO_MOUNT_CONTROL,
        M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        M.MAV_CMD_IMAGE_START_CAPTURE,
        M.MAV_CMD_DO_SET_SERVO,
        M.MAV_CMD_DO_SET_RELAY,
        M.MAV_CMD_DO_PARACHUTE,
    ],
)
def test_common_mission_items_upload_as_ardupilot_accepts_them(command: int) -> None:
    """The items a MAVSDK Mission (loiter_time_s: NAV_DELAY; a camera action; a gimbal pitch) or a QGroundControl
    survey (a camera trigger distance) uploads, and the other common ones, are stored: the upload is ACCEPTED (main
    answered UNSUPPORTED and kept the old list). docs/sitl.md lists what each does in flight."""
    protocol = MissionProtocol(MISSION)
    item = MissionItem(1, M.MAV_FRAME_MISSION, command, param1=5.0)
    assert check_item(item) == M.MAV_MISSION_ACCEPTED
    _upload(protocol, [_waypoint(0), item, _waypoint(2)])
    assert [i.command for i in protocol.items][1] == command


def test_positioned_new_items_take_a_global_frame() -> None:
    for command in (M.MAV_CMD_NAV_SPLINE_WAYPOINT, M.MAV_CMD_DO_SET_ROI_LOCATION):
        assert check_item(_waypoint(1, command=command)) == M.MAV_MISSION_ACCEPTED
        assert check_item(_waypoint(1, command=command, frame=M.MAV_FRAME_MISSION)) == M.MAV_MISSION_UNSUPPORTED_FRAME


def test_the_protocol_accepts_the_executors_registry_and_the_stored_only_commands() -> None:
    """One registry (autopilot.mission.COMMANDS) yields what a MISSION upload accepts and which items carry a
    position: a command added there is accepted and checked as positioned without another edit."""
    from autopilot.mission import COMMANDS as EXECUTED
    from sitl.mavlink.missions import COMMANDS, NOT_ACTED_ON, POSITIONED

    mission = COMMANDS[mavlink2.MAV_MISSION_TYPE_MISSION]
    assert mission == {int(c) for c in EXECUTED} | NOT_ACTED_ON
    assert {int(c) for c, spec in EXECUTED.items() if spec.positioned} <= POSITIONED
    assert {int(c) for c, spec in EXECUTED.items() if not spec.positioned}.isdisjoint(POSITIONED)
