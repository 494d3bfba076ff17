"""The mission protocol (MAVLink's mission microservice, as ArduPilot's MissionItemProtocol serves it), as a pure
state machine: no socket and no clock of its own (every call takes the wall time it is handed).

One :class:`MissionProtocol` per mission type (MISSION, FENCE, RALLY). What the vehicle must send back is returned as
:class:`Reply` values; the process turns them into MAVLink messages. ArduPilot's semantics, with one difference on
purpose: an upload is staged and replaces the stored list only when it completes, so a partial, refused or timed-out
upload keeps the old list (ArduPilot writes items into its storage as they arrive).

- MISSION_COUNT n: n > capacity → NO_SPACE; n = 0 clears the list (ACCEPTED); otherwise MISSION_REQUEST 0..n−1
  follow, each re-sent after ``REQUEST_RESEND_S`` without an answer; ``UPLOAD_TIMEOUT_S`` without an item cancels
  (OPERATION_CANCELLED). A second ground station's COUNT during an upload is DENIED; the same one restarts.
- MISSION_ITEM_INT: not the requested seq → INVALID_SEQUENCE (the upload goes on); a bad item → its specific
  MAV_MISSION_RESULT and the upload ends; the last item → ACCEPTED and the list is replaced.
- MISSION_REQUEST_LIST → MISSION_COUNT; MISSION_REQUEST_INT seq → MISSION_ITEM_INT (INVALID_SEQUENCE past the end);
  both DENIED during an upload. MISSION_CLEAR_ALL → ACCEPTED (ERROR during an upload).
- Item 0 of a MISSION is home, as in ArduPilot (MAVProxy's ``wp load`` files carry it).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from enum import IntEnum
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from autopilot.fence import FenceZones
from autopilot.mission import COMMANDS as MISSION_COMMANDS
from autopilot.mission import POSITIONED as MISSION_POSITIONED
from autopilot.mission import MissionStep
from sitl.mavlink.command_request import Datum

M = mavlink2
UPLOAD_TIMEOUT_S = 8.0  # ArduPilot's upload_timeout_ms [wall s]
REQUEST_RESEND_S = 1.0  # ArduPilot's wp_recv_timeout_ms (without stream slow-down) [wall s]
CAPACITY = {M.MAV_MISSION_TYPE_MISSION: 700, M.MAV_MISSION_TYPE_FENCE: 100, M.MAV_MISSION_TYPE_RALLY: 10}

#: Frames an item may use: global positions (absolute, relative to home; float or int), and MISSION for commands
#: without a position.
GLOBAL_FRAMES = frozenset(
    {M.MAV_FRAME_GLOBAL, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_FRAME_GLOBAL_INT, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
)
MISSION_FRAMES = GLOBAL_FRAMES | {M.MAV_FRAME_MISSION}
#: Mission items this vehicle cannot act on (it has no camera, gimbal, servo output, relay, gripper, parachute,
#: winch or sprayer): accepted and stored as ArduPilot's AP_Mission stores them, skipped in flight with a STATUSTEXT
#: (docs/sitl.md).
NOT_ACTED_ON = frozenset(
    {
        M.MAV_CMD_DO_SET_RELAY,
        M.MAV_CMD_DO_REPEAT_RELAY,
        M.MAV_CMD_DO_SET_SERVO,
        M.MAV_CMD_DO_REPEAT_SERVO,
        M.MAV_CMD_DO_DIGICAM_CONFIGURE,
        M.MAV_CMD_DO_DIGICAM_CONTROL,
        M.MAV_CMD_DO_MOUNT_CONFIGURE,
        M.MAV_CMD_DO_MOUNT_CONTROL,
        M.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        M.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
        M.MAV_CMD_DO_PARACHUTE,
        M.MAV_CMD_DO_GRIPPER,
        M.MAV_CMD_DO_SPRAYER,
        M.MAV_CMD_DO_WINCH,
        M.MAV_CMD_DO_AUX_FUNCTION,
        M.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
        M.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
        M.MAV_CMD_IMAGE_START_CAPTURE,
        M.MAV_CMD_IMAGE_STOP_CAPTURE,
        M.MAV_CMD_VIDEO_START_CAPTURE,
        M.MAV_CMD_VIDEO_STOP_CAPTURE,
        M.MAV_CMD_SET_CAMERA_ZOOM,
        M.MAV_CMD_SET_CAMERA_FOCUS,
        M.MAV_CMD_NAV_PAYLOAD_PLACE,
    }
)
#: Commands each mission type accepts: for MISSION, those the executor acts on (its one registry,
#: :data:`autopilot.mission.COMMANDS`) and those stored without acting (see docs/sitl.md).
COMMANDS = {
    M.MAV_MISSION_TYPE_MISSION: frozenset(int(command) for command in MISSION_COMMANDS) | NOT_ACTED_ON,
    M.MAV_MISSION_TYPE_FENCE: frozenset(
        {
            M.MAV_CMD_NAV_FENCE_RETURN_POINT,
            M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
            M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
            M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        }
    ),
    M.MAV_MISSION_TYPE_RALLY: frozenset({M.MAV_CMD_NAV_RALLY_POINT}),
}
#: Commands whose x, y, z are a position (checked as latitude, longitude, altitude): the executor's positioned ones,
#: the fence's and the rally point.
POSITIONED = frozenset(int(command) for command in MISSION_POSITIONED) | (
    COMMANDS[M.MAV_MISSION_TYPE_FENCE] | COMMANDS[M.MAV_MISSION_TYPE_RALLY]
)
#: Positioned commands that may also come without a position, in a MISSION frame (QGroundControl's DO_LAND_START).
LOCATION_OPTIONAL = frozenset({M.MAV_CMD_DO_LAND_START})
_INVALID_PARAM = (
    M.MAV_MISSION_INVALID_PARAM1,
    M.MAV_MISSION_INVALID_PARAM2,
    M.MAV_MISSION_INVALID_PARAM3,
    M.MAV_MISSION_INVALID_PARAM4,
)


@dataclass(frozen=True)
class MissionItem:
    """One item as MISSION_ITEM_INT carries it: x, y are latitude, longitude × 1e7 for global frames, z metres."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = M.MAV_MISSION_TYPE_MISSION


def _located(item: MissionItem) -> bool:
    """Whether ``item``'s x, y, z are a position."""
    if item.command in LOCATION_OPTIONAL and item.frame not in GLOBAL_FRAMES:
        return False
    return item.command in POSITIONED


def check_item(item: MissionItem) -> int:
    """MAV_MISSION_ACCEPTED, or the result that names what is wrong with ``item`` (frame, command, a parameter)."""
    if item.command not in COMMANDS.get(item.mission_type, ()):
        return M.MAV_MISSION_UNSUPPORTED
    positioned = _located(item)
    if item.frame not in (GLOBAL_FRAMES if positioned else MISSION_FRAMES):
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    for index, value in enumerate((item.param1, item.param2, item.param3, item.param4)):
        if math.isinf(value):  # NaN is MAVLink's "not set"; an infinity is never meant
            return _INVALID_PARAM[index]
    if positioned:
        if not -900_000_000 <= item.x <= 900_000_000:
            return M.MAV_MISSION_INVALID_PARAM5_X
        if not -1_800_000_000 <= item.y <= 1_800_000_000:
            return M.MAV_MISSION_INVALID_PARAM6_Y
        if not math.isfinite(item.z):  # a command without a position may leave z unset (NaN), as MAVSDK does
            return M.MAV_MISSION_INVALID_PARAM7
    return M.MAV_MISSION_ACCEPTED


class ReplyKind(IntEnum):
    """The message a :class:`Reply` stands for."""

    ACK = 0  # MISSION_ACK, value: MAV_MISSION_RESULT
    REQUEST = 1  # MISSION_REQUEST (ArduPilot 4.6 asks with it for INT uploads too), value: the seq asked for
    COUNT = 2  # MISSION_COUNT, value: the number of items
    ITEM = 3  # MISSION_ITEM_INT (or MISSION_ITEM), item


@dataclass(frozen=True)
class Reply:
    """What the vehicle sends back to the ground station ``(system, component)``."""

    kind: ReplyKind
    system: int
    component: int
    mission_type: int
    value: int = 0
    item: MissionItem | None = None


class MissionProtocol:
    """The stored list of one mission type and its upload in progress."""

    def __init__(self, mission_type: int, items: tuple[MissionItem, ...] = ()) -> None:
        self.mission_type = mission_type
        self.items: tuple[MissionItem, ...] = items
        self.capacity = CAPACITY[mission_type]
        self._staged: list[MissionItem] | None = None  # the upload in progress
        self._expected = 0
        self._count = 0
        self._peer = (0, 0)
        self._last_receive_s = 0.0
        self._last_request_s = 0.0
        #: Set when an upload completed (the process saves the list, tells the executor); cleared by the process.
        self.changed = False
        #: MISSION only: item 0 as downloads give it (home, set by the process), as ArduPilot's list always has it.
        self.home: MissionItem | None = None

    def listed(self) -> tuple[MissionItem, ...]:
        """The items as a download gives them: for a MISSION, item 0 is the current home."""
        if self.home is None:
            return self.items
        return (replace(self.home, seq=0),) + self.items[1:]

    @property
    def count(self) -> int:
        """How many items a download gives (without building them)."""
        return len(self.items) if self.home is None else 1 + max(0, len(self.items) - 1)

    @property
    def receiving(self) -> bool:
        """Whether an upload is in progress."""
        return self._staged is not None

    def _reply(self, kind: ReplyKind, peer: tuple[int, int], value: int = 0, item: MissionItem | None = None) -> Reply:
        return Reply(kind, peer[0], peer[1], self.mission_type, value, item)

    def on_count(self, peer: tuple[int, int], count: int, now_s: float) -> list[Reply]:
        """MISSION_COUNT from ``peer`` (system, component)."""
        if self.receiving and peer != self._peer:
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_DENIED)]
        if count > self.capacity:
            self._staged = None
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_NO_SPACE)]
        if count == 0:
            self._staged = None
            self._commit(())
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_ACCEPTED)]
        self._staged, self._expected, self._count, self._peer = [], 0, count, peer
        self._last_receive_s = self._last_request_s = now_s
        return [self._reply(ReplyKind.REQUEST, peer, 0)]

    def on_item(self, peer: tuple[int, int], item: MissionItem, now_s: float) -> list[Reply]:
        """MISSION_ITEM_INT (or MISSION_ITEM converted) from ``peer``."""
        if not self.receiving:
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_ERROR)]
        if peer != self._peer:
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_DENIED)]
        if item.seq != self._expected:
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_INVALID_SEQUENCE)]
        result = check_item(item)
        if result != M.MAV_MISSION_ACCEPTED:
            self._staged = None  # the upload ends; the stored list is untouched
            return [self._reply(ReplyKind.ACK, peer, result)]
        assert self._staged is not None
        self._staged.append(replace(item, mission_type=self.mission_type))
        self._expected += 1
        self._last_receive_s = self._last_request_s = now_s
        if self._expected == self._count:
            staged, self._staged = self._staged, None
            self._commit(tuple(staged))
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_ACCEPTED)]
        return [self._reply(ReplyKind.REQUEST, peer, self._expected)]

    def on_request_list(self, peer: tuple[int, int]) -> list[Reply]:
        """MISSION_REQUEST_LIST: the number of stored items."""
        if self.receiving:
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_DENIED)]
        return [self._reply(ReplyKind.COUNT, peer, len(self.listed()))]

    def on_request(self, peer: tuple[int, int], seq: int) -> list[Reply]:
        """MISSION_REQUEST_INT (or MISSION_REQUEST) for item ``seq``."""
        if self.receiving:
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_DENIED)]
        listed = self.listed()
        if not 0 <= seq < len(listed):
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_INVALID_SEQUENCE)]
        return [self._reply(ReplyKind.ITEM, peer, seq, listed[seq])]

    def on_clear_all(self, peer: tuple[int, int]) -> list[Reply]:
        """MISSION_CLEAR_ALL."""
        if self.receiving:
            return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_ERROR)]
        self._commit(())
        return [self._reply(ReplyKind.ACK, peer, M.MAV_MISSION_ACCEPTED)]

    def update(self, now_s: float) -> list[Reply]:
        """Re-send the pending request, or cancel a stalled upload (wall time ``now_s``)."""
        if not self.receiving:
            return []
        if now_s - self._last_receive_s > UPLOAD_TIMEOUT_S:
            self._staged = None
            return [self._reply(ReplyKind.ACK, self._peer, M.MAV_MISSION_OPERATION_CANCELLED)]
        if now_s - self._last_request_s > REQUEST_RESEND_S:
            self._last_request_s = now_s
            return [self._reply(ReplyKind.REQUEST, self._peer, self._expected)]
        return []

    def _commit(self, items: tuple[MissionItem, ...]) -> None:
        self.items = items
        self.changed = True


def to_fixed(value: float, frame: int) -> int:
    """x or y as MISSION_ITEM_INT carries it: degrees × 1e7 in a global frame, else the number itself; a value that
    does not fit (or is not finite) becomes INT32_MAX, which :func:`check_item` refuses for a position."""
    scaled = value * (1e7 if frame in GLOBAL_FRAMES else 1.0)
    return int(round(scaled)) if math.isfinite(scaled) and abs(scaled) < 2**31 else 2**31 - 1


def from_fixed(value: int, frame: int) -> float:
    """The inverse of :func:`to_fixed`: degrees in a global frame, else the number itself."""
    return value * (1e-7 if frame in GLOBAL_FRAMES else 1.0)


def item_from_message(message: mavlink2.MAVLink_message) -> MissionItem:
    """A MISSION_ITEM_INT, or a MISSION_ITEM (float latitude and longitude, converted to × 1e7), as an item."""
    x, y = message.x, message.y
    if message.get_msgId() == M.MAVLINK_MSG_ID_MISSION_ITEM:
        x, y = to_fixed(x, message.frame), to_fixed(y, message.frame)
    return MissionItem(
        seq=message.seq,
        frame=message.frame,
        command=message.command,
        current=message.current,
        autocontinue=message.autocontinue,
        param1=message.param1,
        param2=message.param2,
        param3=message.param3,
        param4=message.param4,
        x=int(x),
        y=int(y),
        z=message.z,
        mission_type=getattr(message, "mission_type", M.MAV_MISSION_TYPE_MISSION),
    )


def reply_message(reply: Reply, float_item: bool = False) -> mavlink2.MAVLink_message:
    """The MAVLink message of a reply (``float_item``: MISSION_ITEM rather than MISSION_ITEM_INT, for a ground
    station that asked with MISSION_REQUEST)."""
    if reply.kind == ReplyKind.ACK:
        return M.MAVLink_mission_ack_message(reply.system, reply.component, reply.value, reply.mission_type)
    if reply.kind == ReplyKind.REQUEST:
        return M.MAVLink_mission_request_message(reply.system, reply.component, reply.value, reply.mission_type)
    if reply.kind == ReplyKind.COUNT:
        return M.MAVLink_mission_count_message(reply.system, reply.component, reply.value, reply.mission_type)
    item = reply.item
    assert item is not None
    if float_item:
        return M.MAVLink_mission_item_message(
            reply.system,
            reply.component,
            item.seq,
            item.frame,
            item.command,
            item.current,
            item.autocontinue,
            item.param1,
            item.param2,
            item.param3,
            item.param4,
            from_fixed(item.x, item.frame),
            from_fixed(item.y, item.frame),
            item.z,
            item.mission_type,
        )
    return M.MAVLink_mission_item_int_message(
        reply.system,
        reply.component,
        item.seq,
        item.frame,
        item.command,
        item.current,
        item.autocontinue,
        item.param1,
        item.param2,
        item.param3,
        item.param4,
        item.x,
        item.y,
        item.z,
        item.mission_type,
    )


WPL_HEADER = "QGC WPL 110"


class MissionFileError(ValueError):
    """A mission file that cannot be read: names the file and the line."""


def load_wpl(path: Path) -> tuple[MissionItem, ...]:
    """The items of a QGC WPL 110 file (MAVProxy's ``wp save``, QGroundControl's plain-text export): per line, tab or
    space separated, seq, current, frame, command, param1..4, latitude, longitude [deg] (or x, y), altitude [m],
    autocontinue. Each item must be one the vehicle accepts (:func:`check_item`); the seqs count up from 0."""
    lines = path.read_text().splitlines()
    if not lines or lines[0].strip() != WPL_HEADER:
        raise MissionFileError(f"{path}:1: expected the header '{WPL_HEADER}'")
    items: list[MissionItem] = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split()
        try:
            if len(fields) != 12:
                raise ValueError(f"expected 12 fields, got {len(fields)}")
            seq, current, frame, command = (int(f) for f in fields[0:4])
            p1, p2, p3, p4, x, y, z = (float(f) for f in fields[4:11])
            autocontinue = int(fields[11])
        except ValueError as error:
            raise MissionFileError(f"{path}:{number}: {error}") from None
        item = MissionItem(
            seq=seq,
            frame=frame,
            command=command,
            current=current,
            autocontinue=autocontinue,
            param1=p1,
            param2=p2,
            param3=p3,
            param4=p4,
            x=to_fixed(x, frame),
            y=to_fixed(y, frame),
            z=z,
        )
        if seq != len(items):
            raise MissionFileError(f"{path}:{number}: item {seq} where {len(items)} was expected")
        result = check_item(item)
        if result != M.MAV_MISSION_ACCEPTED:
            name = M.enums["MAV_MISSION_RESULT"][result].name
            raise MissionFileError(f"{path}:{number}: item {seq} refused ({name})")
        items.append(item)
    return tuple(items)


def wpl_text(items: tuple[MissionItem, ...]) -> str:
    """The QGC WPL 110 text of ``items`` (what :func:`load_wpl` reads back)."""
    rows = [WPL_HEADER]
    for item in items:
        rows.append(
            "\t".join(
                [
                    str(item.seq),
                    str(item.current),
                    str(item.frame),
                    str(item.command),
                    *(f"{v:.8g}" for v in (item.param1, item.param2, item.param3, item.param4)),
                    f"{from_fixed(item.x, item.frame):.10f}",
                    f"{from_fixed(item.y, item.frame):.10f}",
                    f"{item.z:.6f}",
                    str(item.autocontinue),
                ]
            )
        )
    return "\n".join(rows) + "\n"


def save_wpl(path: Path, items: tuple[MissionItem, ...]) -> None:
    """Write ``items`` to ``path`` atomically and durably (a temporary file flushed to the disk, then a rename): a
    crash never leaves half a file, and a file the caller has reported written is on the disk."""
    temporary = path.with_suffix(path.suffix + ".tmp")
    with open(temporary, "w", encoding="utf-8") as file:
        file.write(wpl_text(items))
        file.flush()
        os.fsync(file.fileno())
    os.replace(temporary, path)


def mission_steps(
    items: tuple[MissionItem, ...], origin_lat_deg: float, origin_lon_deg: float, datum: Datum
) -> tuple[MissionStep, ...]:
    """The executor's steps (:mod:`autopilot.mission`, seed frame) of a stored MISSION: every item after item 0 (home).
    Latitude and longitude both 0 mean "where the vehicle is" (NaN), as an altitude of 0 does (ArduPilot's defaults);
    GLOBAL frames' altitudes are above mean sea level, the RELATIVE_ALT ones above home as it is (``datum``)."""
    steps = []
    for item in items[1:]:
        north = east = up = math.nan
        if _located(item):
            if item.x != 0 or item.y != 0:
                north, east = frames.local_from_global(origin_lat_deg, origin_lon_deg, item.x * 1e-7, item.y * 1e-7)
            if item.z != 0.0:
                up = datum.up_m(item.z, item.frame)
        steps.append(
            MissionStep.from_params(
                item.seq, item.command, (north, -east, up), item.param1, item.param2, item.param3, item.param4
            )
        )
    return tuple(steps)


def rally_points(
    items: tuple[MissionItem, ...], origin_lat_deg: float, origin_lon_deg: float, datum: Datum
) -> tuple[tuple[float, float, float], ...]:
    """The rally points (seed frame [m]) of stored RALLY items: where RTL may return instead of home."""
    return tuple((*_seed_xy(item, origin_lat_deg, origin_lon_deg), datum.up_m(item.z, item.frame)) for item in items)


def _seed_xy(item: MissionItem, origin_lat_deg: float, origin_lon_deg: float) -> tuple[float, float]:
    """The seed frame's X, Y [m] (north, west) of ``item``'s latitude and longitude [degE7]."""
    north, east = frames.local_from_global(origin_lat_deg, origin_lon_deg, item.x * 1e-7, item.y * 1e-7)
    return north, -east


def fence_zones(items: tuple[MissionItem, ...], home_lat_deg: float, home_lon_deg: float) -> FenceZones:
    """The geofence's zones (:mod:`autopilot.fence`, seed frame) from stored FENCE items: runs of polygon vertices
    (param1 the vertex count of their polygon) and circles (param1 the radius [m]); the return point is not used."""

    def seed_xy(item: MissionItem) -> tuple[float, float]:
        return _seed_xy(item, home_lat_deg, home_lon_deg)

    polygons: dict[int, list[np.ndarray]] = {
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: [],
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: [],
    }
    circles: dict[int, list[tuple[float, float, float]]] = {
        M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: [],
        M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: [],
    }
    index = 0
    while index < len(items):
        item = items[index]
        if item.command in polygons:
            count = max(3, int(item.param1))
            run = [seed_xy(v) for v in items[index : index + count] if v.command == item.command]
            if len(run) >= 3:
                polygons[item.command].append(np.array(run))
            index += len(run) or 1
            continue
        if item.command in circles:
            circles[item.command].append((*seed_xy(item), float(item.param1)))
        index += 1
    return FenceZones(
        tuple(polygons[M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION]),
        tuple(polygons[M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION]),
        tuple(circles[M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION]),
        tuple(circles[M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION]),
    )
