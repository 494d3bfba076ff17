"""Missions: what AUTO and RTL fly, as a pure executor of mission steps (no I/O, no clock of its own).

The MAVLink layer turns the stored mission items into :class:`MissionStep` values in the seed frame (metres from home,
Z up); :class:`MissionRunner` flies them, one update per batch, and hands back the target to follow
(:class:`autopilot.targets.Target`: legs of :meth:`autopilot.references.Reference.leg`, holds, the landing descent)
with what happened. ArduPilot Copter's semantics (ModeAuto, ModeRTL, AC_WPNav), simplified where said:

- NAV_TAKEOFF: climb straight up to its altitude at WPNAV_SPEED_UP; flown from above that altitude, it holds where
  the vehicle is (ArduPilot Copter's takeoff never descends).
- NAV_WAYPOINT: a straight leg to the point at WPNAV_SPEED (lowered so that its vertical part stays within
  WPNAV_SPEED_UP / WPNAV_SPEED_DN) with WPNAV_ACCEL, arrived when the leg is over and the vehicle is within
  WPNAV_RADIUS; then param1 seconds of hold. An item is reported when it completes, after its hold, as ArduPilot's
  ModeAuto does: MISSION_ITEM_REACHED and "Reached command #n" together. Every waypoint is a stop: ArduPilot's
  S-curves blend through waypoints without a hold, ours do not.
- NAV_LOITER_UNLIM: go there and hold until the mission is changed (never completes, so never reported);
  NAV_LOITER_TIME: hold param1 seconds, reported after the hold.
- NAV_LAND: go over the point (latitude and longitude given) at the current altitude, descend at WPNAV_SPEED_DN to
  LAND_ALT_LOW, then at LAND_SPEED; touchdown disarms (the mode logic's job).
- NAV_RETURN_TO_LAUNCH and the RTL mode: climb to RTL_ALT if lower, fly home at RTL_SPEED (0: WPNAV_SPEED), hold
  RTL_LOIT_TIME, then land as NAV_LAND does.
- NAV_LOITER_TURNS: to the nearest point of the circle (param3 the radius [m], 0: CIRCLE_RADIUS; negative:
  counter-clockwise), then param1 turns around the item's point at CIRCLE_RATE, facing the centre, as Copter's circle
  (its speed and centripetal acceleration kept within WPNAV_ACCEL, as AC_Circle keeps them).
- DO and CONDITION commands run as AP_Mission runs them: those after a navigation command run, in order, while the next
  navigation command flies. Each waits for the one before it to be done; the navigation command completing drops the
  ones not yet run. Most are done at once. CONDITION_DELAY is done after param1 seconds, CONDITION_DISTANCE once the
  vehicle is within param1 metres of the leg's destination. A DO that runs during a leg acts from the next leg or
  hold on, CONDITION_YAW at once. ArduPilot's DO_CHANGE_SPEED also changes the leg being flown.
  - DO_CHANGE_SPEED: param2 > 0 the new speed;
  - CONDITION_YAW: param1 heading [deg, NED], param4 = 1 relative, param3 direction −1/1 for a relative turn;
  - DO_JUMP: param1 the item, param2 repeats, −1 for ever. It is followed when the next command is looked for, as
    AP_Mission's get_next_cmd follows it.
- A position of NaN (the item's latitude and longitude 0, or its altitude 0) means "where the vehicle is".
- A NaN param (MAVLink's "not set") takes its default: no turn for CONDITION_YAW, no hold or delay, 0 turns and
  CIRCLE_RADIUS for LOITER_TURNS, speed type 0 for DO_CHANGE_SPEED (a NaN speed changes nothing), no repeat for
  DO_JUMP and no such item for its target (the mission ends there). Whatever a ground station uploads, the executor
  hands the loop a finite target (a hypothesis test flies arbitrary missions).
- NAV_SPLINE_WAYPOINT: flown as a NAV_WAYPOINT, a straight leg (ArduPilot flies a spline through it; ours is the
  documented straight leg). NAV_DELAY: hold where the vehicle is for param1 seconds (param1 < 0, the time-of-day
  form, holds 0 s and says so).
- DO_SET_ROI_LOCATION (and DO_SET_ROI with a location): the yaw of every leg and hold that follows points from where
  it starts at the region of interest, until DO_SET_ROI_NONE (or a DO_SET_ROI without a location); ArduPilot turns
  continuously as the vehicle moves, ours aims at the start of each leg.
- DO_LAND_START: a marker, done at once. The mode logic's AUTO_RTL flies the mission from the one nearest the vehicle
  (:func:`landing_sequence_seq`). DO_RETURN_PATH_START: a marker too; AUTO_RTL entered by the command
  rejoins the path after it at its navigation item nearest the vehicle (:func:`return_path_seq`).
- JUMP_TAG: a marker named by param1, done at once; DO_JUMP_TAG jumps to the first JUMP_TAG of that name (param2
  repeats, as DO_JUMP's; no such tag: the mission ends there).
- Any other command (a camera, gimbal, servo, relay item) is skipped with a STATUSTEXT, once per item per mission run.
- After the last item the vehicle holds where it is ("Mission complete"), still in AUTO.
- A new list while the mission flies (:meth:`MissionRunner.replace`): the item being flown is completed as it was,
  then the new list goes on from the next sequence number, as AP_Mission reads the next command from storage.
- The RTL mode flies its return as a one-step mission that announces nothing (``announce`` False): no
  MISSION_ITEM_REACHED, "Reached command" or "Mission complete", as ArduPilot's RTL.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from autopilot.events import Event, EventKind
from autopilot.frames import wrap_angle
from autopilot.setpoint import SETPOINT_POSITION, SETPOINT_YAW
from autopilot.targets import Target, hold, leg, moving, orbit, with_yaw

LAND_ALT_LOW_M = 10.0  # LAND_ALT_LOW's default: below it the final descent at LAND_SPEED
FACING_MIN_M = 2.0  # WP_YAW_BEHAVIOR turns the yaw only for a leg longer than this horizontally (a climb keeps it)
MAX_DO_COMMANDS_PER_UPDATE = 64  # a DO_JUMP loop without navigation commands cannot hang the autopilot


class NavCommand(IntEnum):
    """The mission commands the executor flies (MAV_CMD numbers)."""

    WAYPOINT = 16
    SPLINE_WAYPOINT = 82
    DELAY = 93
    DO_SET_ROI_LOCATION = 195
    DO_SET_ROI_NONE = 197
    DO_SET_ROI = 201
    LOITER_UNLIM = 17
    LOITER_TURNS = 18
    LOITER_TIME = 19
    RETURN_TO_LAUNCH = 20
    LAND = 21
    TAKEOFF = 22
    CONDITION_DELAY = 112
    CONDITION_DISTANCE = 114
    CONDITION_YAW = 115
    DO_LAND_START = 189
    DO_RETURN_PATH_START = 188
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    JUMP_TAG = 600
    DO_JUMP_TAG = 601


def _given(value: float, default: float) -> float:
    """A mission param, or ``default`` where it is NaN (MAVLink's "not set")."""
    return default if math.isnan(value) else value


# --- what an item says, typed: converted once from param1..param4 at the edge (MissionStep.from_params) ------------


@dataclass(frozen=True)
class NoContent:
    """An item whose params the executor does not read (its position, if any, is all it says)."""


@dataclass(frozen=True)
class Hold:
    """NAV_WAYPOINT, NAV_SPLINE_WAYPOINT, NAV_LOITER_TIME: the hold after arriving [s] (param1; ≥ 0)."""

    seconds: float


@dataclass(frozen=True)
class Delay:
    """NAV_DELAY: hold where the vehicle is for ``seconds`` (param1; ≥ 0); ``time_of_day`` when param1 < 0 asked for
    the time-of-day form (not supported: 0 s)."""

    seconds: float
    time_of_day: bool


@dataclass(frozen=True)
class Turns:
    """NAV_LOITER_TURNS: ``turns`` (param1, ≥ 0) at ``radius_m`` (|param3|; 0: CIRCLE_RADIUS), counter-clockwise seen
    from above when param3 < 0."""

    turns: float
    radius_m: float
    counter_clockwise: bool


@dataclass(frozen=True)
class Wait:
    """CONDITION_DELAY: done ``seconds`` (param1) after it began."""

    seconds: float


@dataclass(frozen=True)
class Within:
    """CONDITION_DISTANCE: done once the vehicle is within ``metres`` (param1, ≥ 0; not set: inf, done at once) of the
    leg's destination."""

    metres: float


@dataclass(frozen=True)
class YawTo:
    """CONDITION_YAW: ``heading_deg`` (param1, NED; NaN: nothing to turn to), ``relative`` (param4 = 1) a turn by that
    much, counter-clockwise seen from above when ``direction`` (param3) < 0."""

    heading_deg: float
    direction: float
    relative: bool


@dataclass(frozen=True)
class Jump:
    """DO_JUMP: to the item ``target_seq`` (param1; not set: none, the mission ends), ``repeats`` times (param2; −1
    for ever)."""

    target_seq: int
    repeats: int


@dataclass(frozen=True)
class Tag:
    """JUMP_TAG: a marker named ``tag`` (param1, ≥ 0), done at once; DO_JUMP_TAG and the command jump to it."""

    tag: int


@dataclass(frozen=True)
class JumpToTag:
    """DO_JUMP_TAG: to the first JUMP_TAG named ``tag`` (param1; none: the mission ends), ``repeats`` times (param2;
    −1 for ever), as DO_JUMP."""

    tag: int
    repeats: int


@dataclass(frozen=True)
class SpeedChange:
    """DO_CHANGE_SPEED: ``speed_type`` (param1: 0, 1 cruise, 2 climb, 3 descent) and ``speed_m_s`` (param2; ≤ 0 or not
    finite: no change)."""

    speed_type: int
    speed_m_s: float


Content = NoContent | Hold | Delay | Turns | Wait | Within | YawTo | Jump | Tag | JumpToTag | SpeedChange
NO_CONTENT = NoContent()


def _none(p1: float, p2: float, p3: float, p4: float) -> Content:
    return NO_CONTENT


def _hold(p1: float, p2: float, p3: float, p4: float) -> Content:
    return Hold(seconds=max(0.0, _given(p1, 0.0)))


def _delay(p1: float, p2: float, p3: float, p4: float) -> Content:
    return Delay(seconds=max(0.0, _given(p1, 0.0)), time_of_day=p1 < 0.0)


def _turns(p1: float, p2: float, p3: float, p4: float) -> Content:
    return Turns(turns=max(_given(p1, 0.0), 0.0), radius_m=abs(_given(p3, 0.0)), counter_clockwise=p3 < 0.0)


def _wait(p1: float, p2: float, p3: float, p4: float) -> Content:
    return Wait(seconds=_given(p1, 0.0))


def _within(p1: float, p2: float, p3: float, p4: float) -> Content:
    return Within(metres=math.inf if math.isnan(p1) else max(p1, 0.0))


def _yaw(p1: float, p2: float, p3: float, p4: float) -> Content:
    return YawTo(heading_deg=p1, direction=_given(p3, 0.0), relative=p4 == 1.0)


def _jump(p1: float, p2: float, p3: float, p4: float) -> Content:
    return Jump(target_seq=int(_given(p1, -1.0)), repeats=int(_given(p2, 0.0)))


def _tag(p1: float, p2: float, p3: float, p4: float) -> Content:
    return Tag(tag=int(_given(p1, -1.0)))


def _jump_tag(p1: float, p2: float, p3: float, p4: float) -> Content:
    return JumpToTag(tag=int(_given(p1, -1.0)), repeats=int(_given(p2, 0.0)))


def _speed(p1: float, p2: float, p3: float, p4: float) -> Content:
    return SpeedChange(speed_type=int(_given(p1, 0.0)), speed_m_s=float(p2))


class CommandSpec(NamedTuple):
    """What the executor knows of a command: whether it is a navigation command (flown, one at a time), whether its
    x, y, z are a position, and how its param1..param4 become its content."""

    navigation: bool
    positioned: bool
    content: Callable[[float, float, float, float], Content]


#: The one registry of the mission commands the executor acts on (the MAVLink layer's accepted set is these and the
#: ones it stores without acting on; docs/sitl.md).
COMMANDS: dict[NavCommand, CommandSpec] = {
    NavCommand.WAYPOINT: CommandSpec(navigation=True, positioned=True, content=_hold),
    NavCommand.SPLINE_WAYPOINT: CommandSpec(navigation=True, positioned=True, content=_hold),
    NavCommand.LOITER_UNLIM: CommandSpec(navigation=True, positioned=True, content=_none),
    NavCommand.LOITER_TIME: CommandSpec(navigation=True, positioned=True, content=_hold),
    NavCommand.LOITER_TURNS: CommandSpec(navigation=True, positioned=True, content=_turns),
    NavCommand.RETURN_TO_LAUNCH: CommandSpec(navigation=True, positioned=False, content=_none),
    NavCommand.LAND: CommandSpec(navigation=True, positioned=True, content=_none),
    NavCommand.TAKEOFF: CommandSpec(navigation=True, positioned=True, content=_none),
    NavCommand.DELAY: CommandSpec(navigation=True, positioned=False, content=_delay),
    NavCommand.DO_JUMP: CommandSpec(navigation=False, positioned=False, content=_jump),
    NavCommand.DO_CHANGE_SPEED: CommandSpec(navigation=False, positioned=False, content=_speed),
    NavCommand.CONDITION_YAW: CommandSpec(navigation=False, positioned=False, content=_yaw),
    NavCommand.DO_SET_ROI_LOCATION: CommandSpec(navigation=False, positioned=True, content=_none),
    NavCommand.DO_SET_ROI: CommandSpec(navigation=False, positioned=True, content=_none),
    NavCommand.DO_SET_ROI_NONE: CommandSpec(navigation=False, positioned=False, content=_none),
    NavCommand.DO_LAND_START: CommandSpec(navigation=False, positioned=True, content=_none),
    NavCommand.DO_RETURN_PATH_START: CommandSpec(navigation=False, positioned=True, content=_none),
    NavCommand.JUMP_TAG: CommandSpec(navigation=False, positioned=False, content=_tag),
    NavCommand.DO_JUMP_TAG: CommandSpec(navigation=False, positioned=False, content=_jump_tag),
    NavCommand.CONDITION_DELAY: CommandSpec(navigation=False, positioned=False, content=_wait),
    NavCommand.CONDITION_DISTANCE: CommandSpec(navigation=False, positioned=False, content=_within),
}
NAVIGATION = frozenset(command for command, spec in COMMANDS.items() if spec.navigation)
#: Items that mark a place in the mission and do nothing when run.
MARKERS = frozenset({NavCommand.DO_LAND_START, NavCommand.DO_RETURN_PATH_START, NavCommand.JUMP_TAG})
POSITIONED = frozenset(command for command, spec in COMMANDS.items() if spec.positioned)


@dataclass(frozen=True)
class MissionStep:
    """One mission item for the executor: its sequence number, command, position (seed frame [m], Z up from home; NaN
    per component: where the vehicle is) and what its params say, typed (:data:`Content`; built from param1..param4
    by :meth:`from_params`, or from all-zero params when not given)."""

    seq: int
    command: int
    position_m: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    content: Content | None = None

    def __post_init__(self) -> None:
        spec = COMMANDS.get(self.command)  # type: ignore[call-overload]
        expected = spec.content(0.0, 0.0, 0.0, 0.0) if spec is not None else NO_CONTENT
        if self.content is None:
            object.__setattr__(self, "content", expected)
        elif type(self.content) is not type(expected):
            raise ValueError(f"command {self.command} carries {type(expected).__name__}, not {self.content!r}")

    @classmethod
    def from_params(
        cls,
        seq: int,
        command: int,
        position_m: tuple[float, float, float] = (math.nan, math.nan, math.nan),
        param1: float = 0.0,
        param2: float = 0.0,
        param3: float = 0.0,
        param4: float = 0.0,
    ) -> MissionStep:
        """The step of a MAVLink item: its params (MAVLink's units; NaN: not set, each its default) read once,
        here."""
        spec = COMMANDS.get(command)  # type: ignore[call-overload]
        content = spec.content(param1, param2, param3, param4) if spec is not None else NO_CONTENT
        return cls(seq=seq, command=command, position_m=position_m, content=content)


@dataclass(frozen=True)
class WaypointSettings:
    """WPNAV_*, RTL_* and LAND_SPEED in SI units."""

    speed_m_s: float = 10.0  # WPNAV_SPEED
    accel_m_s2: float = 2.5  # WPNAV_ACCEL
    radius_m: float = 2.0  # WPNAV_RADIUS
    speed_up_m_s: float = 2.5  # WPNAV_SPEED_UP
    speed_down_m_s: float = 1.5  # WPNAV_SPEED_DN
    land_speed_m_s: float = 0.5  # LAND_SPEED
    rtl_altitude_m: float = 15.0  # RTL_ALT
    rtl_speed_m_s: float = 0.0  # RTL_SPEED (0: WPNAV_SPEED)
    rtl_loiter_s: float = 5.0  # RTL_LOIT_TIME
    land_alt_low_m: float = LAND_ALT_LOW_M  # LAND_ALT_LOW
    circle_radius_m: float = 10.0  # CIRCLE_RADIUS: NAV_LOITER_TURNS with a radius of 0
    circle_rate_rad_s: float = math.radians(20.0)  # CIRCLE_RATE (its magnitude; the item gives the direction)
    yaw_behavior: int = 0  # WP_YAW_BEHAVIOR: 0 keep the yaw, 1 face the next waypoint, 2 except home, 3 the course


@dataclass
class MissionUpdate:
    """What an update produced: the target to fly, the sequence numbers reached (MISSION_ITEM_REACHED), messages for
    STATUSTEXT, whether the vehicle is on its landing descent, and whether a descent ended on the ground (the mode
    logic then disarms)."""

    target: Target
    reached: list[int] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    landing: bool = False
    touched_down: bool = False


class _Kind(IntEnum):
    GOTO = 0  # a leg to ``point``, done when flown and within WPNAV_RADIUS
    HOLD = 1  # hold for ``duration_s`` (inf: for ever)
    DESCEND = 2  # the final descent at LAND_SPEED, done at touchdown
    ORBIT = 3  # ``turns`` around ``point`` at ``radius_m`` from where the vehicle is on the circle, done when flown


@dataclass(frozen=True)
class _Action:
    kind: _Kind
    point: np.ndarray | None = None  # GOTO: the destination (NaN: keep the current coordinate)
    speed_m_s: float = 0.0  # GOTO: 0 for WPNAV_SPEED
    duration_s: float = 0.0  # HOLD
    radius_m: float = 0.0  # ORBIT: > 0 clockwise seen from above, < 0 counter-clockwise (LOITER_TURNS' param3)
    turns: float = 0.0  # ORBIT


def leg_speed(start_m: np.ndarray, end_m: np.ndarray, speed_m_s: float, settings: WaypointSettings) -> float:
    """The cruise speed [m/s] along a leg from ``start_m`` to ``end_m``: ``speed_m_s``, lowered so that its vertical
    part stays within WPNAV_SPEED_UP (climbing) or WPNAV_SPEED_DN (descending)."""
    delta = np.asarray(end_m, dtype=np.float64) - np.asarray(start_m, dtype=np.float64)
    length = float(np.linalg.norm(delta))
    if length == 0.0 or delta[2] == 0.0:
        return speed_m_s
    vertical_share = abs(float(delta[2])) / length
    if vertical_share == 0.0:  # a climb too small against the leg to count (it underflows)
        return speed_m_s
    limit = settings.speed_up_m_s if delta[2] > 0.0 else settings.speed_down_m_s
    return min(speed_m_s, limit / vertical_share)


def condition_yaw(yaw_rad: float, heading_deg: float, direction: float, relative: bool) -> float:
    """CONDITION_YAW's new seed yaw ψ [rad], continuous with the current ``yaw_rad``: the turn from it as ArduPilot's
    auto-yaw takes it. ``relative``: a turn by ``heading_deg``, counter-clockwise (seen from above, NED) when
    ``direction`` < 0, else clockwise; otherwise the shortest turn to the NED heading ``heading_deg``, or the long way
    round when ``direction`` asks for the other sense. Seed ψ is −heading."""
    heading_rad = math.radians(heading_deg)
    if relative:
        turn = heading_rad * (-1.0 if direction < 0.0 else 1.0)
    else:
        turn = float(wrap_angle(heading_rad + yaw_rad))  # heading − the current heading (−ψ)
        if direction < 0.0 and turn > 0.0:
            turn -= 2.0 * math.pi
        elif direction > 0.0 and turn < 0.0:
            turn += 2.0 * math.pi
    return yaw_rad - turn


def with_speeds(settings: WaypointSettings, speeds: WaypointSettings) -> WaypointSettings:
    """``settings`` with the speeds DO_CHANGE_SPEED and WPNAV_* set (cruise, climb, descent, acceleration) of
    ``speeds``."""
    return replace(
        settings,
        speed_m_s=speeds.speed_m_s,
        speed_up_m_s=speeds.speed_up_m_s,
        speed_down_m_s=speeds.speed_down_m_s,
        accel_m_s2=speeds.accel_m_s2,
    )


def change_speed(settings: WaypointSettings, speed_type: int, speed_m_s: float) -> WaypointSettings:
    """DO_CHANGE_SPEED: ``speed_type`` 0 or 1 (air or ground speed) sets the cruise speed, 2 the climb speed, 3 the
    descent speed; a speed ≤ 0 changes nothing. Raises ``ValueError`` for another type."""
    if speed_m_s <= 0.0 or not math.isfinite(speed_m_s):
        return settings
    if speed_type in (0, 1):
        return replace(settings, speed_m_s=speed_m_s)
    if speed_type == 2:
        return replace(settings, speed_up_m_s=speed_m_s)
    if speed_type == 3:
        return replace(settings, speed_down_m_s=speed_m_s)
    raise ValueError(f"DO_CHANGE_SPEED: speed type {speed_type} not supported")


def landing_sequence_seq(steps: tuple[MissionStep, ...], position_m: np.ndarray) -> int | None:
    """The DO_LAND_START of ``steps`` nearest ``position_m`` horizontally (one without a location counts as at the
    vehicle, as AP_Mission's get_landing_sequence_start counts it), or None without one."""
    starts = [step for step in steps if step.command == NavCommand.DO_LAND_START]
    if not starts:
        return None

    def distance(step: MissionStep) -> float:
        point = np.array(step.position_m[:2], dtype=np.float64)
        return 0.0 if not np.all(np.isfinite(point)) else float(np.hypot(*(point - position_m[:2])))

    return min(starts, key=distance).seq


def return_path_seq(steps: tuple[MissionStep, ...], position_m: np.ndarray) -> int | None:
    """Where AUTO_RTL rejoins the return path: the navigation item with a position after the first
    DO_RETURN_PATH_START of ``steps`` that is nearest ``position_m`` horizontally (ArduPilot rejoins at the closest
    leg), or None without a marker or such an item."""
    start = next((i for i, s in enumerate(steps) if s.command == NavCommand.DO_RETURN_PATH_START), None)
    if start is None:
        return None
    located = [s for s in steps[start + 1 :] if s.command in NAVIGATION and all(map(math.isfinite, s.position_m[:2]))]
    if not located:
        return None
    here = np.asarray(position_m, dtype=np.float64)[:2]
    return min(located, key=lambda s: float(np.hypot(s.position_m[0] - here[0], s.position_m[1] - here[1]))).seq


def tag_seq(steps: tuple[MissionStep, ...], tag: int) -> int | None:
    """The sequence number of the first JUMP_TAG named ``tag`` in ``steps`` (None: there is none)."""
    return next((s.seq for s in steps if isinstance(s.content, Tag) and s.content.tag == tag), None)


def _orbit_actions(
    loiter: Turns, point: np.ndarray, here_m: np.ndarray, default_radius_m: float
) -> tuple[list[_Action], float]:
    """NAV_LOITER_TURNS: a leg to the circle's nearest point (north of the centre from the centre itself), then the
    turns; and the yaw that faces the centre from there (seed ψ [rad])."""
    centre = np.where(np.isnan(point), here_m, point)
    radius = max(loiter.radius_m or default_radius_m, 0.1)
    offset = here_m[:2] - centre[:2]
    angle = math.atan2(offset[1], offset[0]) if np.hypot(*offset) > 1e-6 else 0.0
    edge = centre + np.array([radius * math.cos(angle), radius * math.sin(angle), 0.0])
    signed = -radius if loiter.counter_clockwise else radius
    orbit = _Action(_Kind.ORBIT, centre, radius_m=signed, turns=loiter.turns)
    return [_Action(_Kind.GOTO, edge), orbit], angle + math.pi


def _descent() -> list[_Action]:
    """Down to LAND_ALT_LOW at WPNAV_SPEED_DN (skipped when already below), then the final descent."""
    return [_Action(_Kind.GOTO, np.array([math.nan, math.nan, -math.inf])), _Action(_Kind.DESCEND)]


def facing_heading(behavior: int, start_m: np.ndarray, end_m: np.ndarray, returning: bool) -> float | None:
    """The seed yaw ψ [rad] a leg from ``start_m`` to ``end_m`` faces under WP_YAW_BEHAVIOR ``behavior`` (1 the next
    waypoint, 2 the same except on the way home, 3 along the course: a straight leg's own direction), or None to keep
    the yaw (0, a leg shorter than ``FACING_MIN_M`` horizontally, or returning under 2)."""
    dx, dy = float(end_m[0] - start_m[0]), float(end_m[1] - start_m[1])
    if behavior == 0 or (behavior == 2 and returning) or math.hypot(dx, dy) < FACING_MIN_M:
        return None
    return math.atan2(dy, dx)


class MissionRunner:
    """Flies ``steps`` (in order, DO_JUMP aside) with ``settings``; ``home_m`` the launch point (seed frame)."""

    def __init__(
        self,
        steps: tuple[MissionStep, ...],
        settings: WaypointSettings,
        home_m: np.ndarray | None = None,
        announce: bool = True,
    ) -> None:
        self.steps = tuple(steps)
        self.announce = announce
        self.settings = self._initial_settings = settings
        self.home_m = np.zeros(3) if home_m is None else np.array(home_m, dtype=np.float64)
        self.finished = False
        self._index = 0  # where the search for the next command starts
        self._active: MissionStep | None = None  # the navigation command being flown
        self._actions: list[_Action] = []
        self._queue: list[MissionStep] = []  # DO and CONDITION commands run while the active command flies
        self._condition_since_s = math.nan  # when the condition at the queue's head began
        self._action_start_s = 0.0
        self._destination_m = np.zeros(3)  # where the current leg ends (CONDITION_DISTANCE)
        self._target = hold(np.zeros(3), 0.0, 0.0)
        self._yaw_rad = 0.0
        self._jumps: dict[int, int] = {}  # DO_JUMP index → jumps done
        self._roi_m: np.ndarray | None = None  # DO_SET_ROI_LOCATION's point (seed frame), aimed at by the yaw
        self._skipped: set[int] = set()  # items already reported as not acted on
        self._pending = MissionUpdate(self._target)

    # --- what the mode logic calls -------------------------------------------------------------------------------

    @property
    def current_seq(self) -> int:
        """The sequence number of the navigation item being flown (MISSION_CURRENT, AP_Mission's _nav_cmd.index);
        the last item's once finished."""
        if self._active is not None and not self.finished:
            return self._active.seq
        if not self.steps:
            return 0
        return self.steps[min(self._index, len(self.steps) - 1)].seq

    @property
    def landing(self) -> bool:
        """On the final descent of a NAV_LAND or RTL (ArduPilot's is_landing)."""
        return bool(self._actions) and self._actions[0].kind == _Kind.DESCEND

    @property
    def on_leg(self) -> bool:
        """Flying a leg to a destination, what a pause may stop (ArduPilot pauses AUTO's waypoint navigation only)."""
        return not self.finished and bool(self._actions) and self._actions[0].kind == _Kind.GOTO

    def reshape(self, time_s: float, limits: np.ndarray) -> Target:
        """DO_CHANGE_SPEED on a leg: it becomes a hold at the leg's end shaped by the envelope ``limits`` (the new
        speeds), flown on from where the flown setpoint is; arrived as the leg, within WPNAV_RADIUS. The target."""
        path = self._target.path
        if self.on_leg and path is not None:
            end = path.sample(self._action_start_s + path.duration_s)
            self._target = replace(hold(end[SETPOINT_POSITION], self._yaw_rad, time_s), envelope=limits)
        elif self.on_leg and self._target.shaped:  # reshaped before: the new limits
            self._target = replace(self._target, envelope=limits)
        return self._target

    def resume(self, time_s: float, target: Target) -> Target:
        """Fly the current action again from ``target`` (a pause's hold): the leg from where the vehicle stopped;
        the target to fly now."""
        self._target = target
        if self._actions:
            self._begin(self._actions[0], time_s)
        return self._target

    def start(self, time_s: float, target: Target, seq: int | None = None) -> None:
        """Begin (or restart) at item ``seq`` (default: the first; the next one after it when the list has no such
        item) from the target being flown."""
        self._index = 0 if seq is None else self._index_from(seq)
        self._active = None
        self._queue = []
        self._jumps.clear()
        self._skipped.clear()
        self._roi_m = None
        self.finished = False
        self.settings = self._initial_settings
        now = target.sample(time_s)
        self._yaw_rad = float(now[SETPOINT_YAW])
        self._target = hold(now[SETPOINT_POSITION], self._yaw_rad, time_s)
        self._pending = MissionUpdate(self._target)
        self._load(time_s)

    def replace(self, steps: tuple[MissionStep, ...]) -> None:
        """A new list uploaded while the mission flies: the item being flown is completed as it was, then the new
        list goes on after its sequence number (a finished mission stays finished)."""
        self.steps = tuple(steps)

    def update(self, time_s: float, position_m: np.ndarray, on_ground: bool) -> MissionUpdate:
        """Advance to ``time_s`` with the vehicle at ``position_m`` (seed frame); what to fly now and what happened
        since the last update."""
        self._run_queue(time_s, position_m)
        for _ in range(len(self.steps) + MAX_DO_COMMANDS_PER_UPDATE):
            if self.finished or not self._actions or not self._action_done(time_s, position_m, on_ground):
                break
            action = self._actions.pop(0)
            if action.kind == _Kind.DESCEND:
                self._pending.touched_down = True
            if self._actions:
                self._begin(self._actions[0], time_s)
            else:
                done = self._active
                if self.announce and done is not None:  # the item is complete (ArduPilot's verify_command_callback)
                    self._pending.reached.append(done.seq)
                    reached = Event(f"Reached command #{done.seq}", kind=EventKind.MISSION_ITEM_REACHED)
                    self._pending.events.append(reached)
                self._index = self._index_from(done.seq + 1) if done is not None else len(self.steps)
                self._load(time_s)
                self._run_queue(time_s, position_m)
        update, self._pending = self._pending, MissionUpdate(self._target)
        update.target = self._target
        update.landing = self.landing
        return update

    # --- the steps -------------------------------------------------------------------------------------------------

    def _index_from(self, seq: int) -> int:
        """The index of the first step at or after sequence number ``seq`` (the list's length when none)."""
        return next((i for i, step in enumerate(self.steps) if step.seq >= seq), len(self.steps))

    def _load(self, time_s: float) -> None:
        """Find the next navigation command (following DO_JUMPs), queue the DO commands before it and start it (or
        finish). The queue's commands up to its first condition run before the leg is planned."""
        self._queue = []
        self._condition_since_s = math.nan
        self._active = None
        for _ in range(len(self.steps) + MAX_DO_COMMANDS_PER_UPDATE):
            if self._index >= len(self.steps):
                if not self.finished:
                    self.finished = True
                    self._actions = []
                    here = self._target.sample(time_s)[SETPOINT_POSITION]
                    self._run_queue(time_s, here, before_leg=True)  # AP_Mission starts a DO after the last one
                    self._queue = []
                    self._target = hold(here, self._yaw_rad, time_s)
                    if self.announce:
                        self._pending.events.append(Event("Mission complete", kind=EventKind.MISSION_COMPLETE))
                return
            step = self.steps[self._index]
            if step.command in (NavCommand.DO_JUMP, NavCommand.DO_JUMP_TAG):
                self._jump(step)
            elif step.command in NAVIGATION:
                self._active = step
                here = self._target.sample(time_s)[SETPOINT_POSITION]
                self._run_queue(time_s, here, before_leg=True)  # the DO commands before the first condition
                self._actions = self._plan(step, here)
                self._begin(self._actions[0], time_s)
                return
            else:
                self._queue.append(step)
                self._index += 1
        self._pending.events.append(Event("Mission: too many DO commands in a row, holding"))
        self.finished = True

    def _jump(self, step: MissionStep) -> None:
        jump = step.content
        assert isinstance(jump, (Jump, JumpToTag))  # MissionStep checks each command's content
        done = self._jumps.get(self._index, 0)
        if jump.repeats < 0 or done < jump.repeats:
            self._jumps[self._index] = done + 1
            if isinstance(jump, Jump):
                self._index = next((i for i, s in enumerate(self.steps) if s.seq == jump.target_seq), len(self.steps))
            else:
                tagged = tag_seq(self.steps, jump.tag)
                self._index = len(self.steps) if tagged is None else self._index_from(tagged)
        else:
            self._index += 1

    def _run_queue(self, time_s: float, position_m: np.ndarray, before_leg: bool = False) -> None:
        """Run the queued DO commands in order until a condition that is not yet met (``before_leg``: until any
        condition, which waits for the leg to begin)."""
        while self._queue:
            step = self._queue[0]
            if before_leg and step.command in (NavCommand.CONDITION_DELAY, NavCommand.CONDITION_DISTANCE):
                return
            content = step.content
            if isinstance(content, Wait):
                if math.isnan(self._condition_since_s):
                    self._condition_since_s = time_s
                if time_s - self._condition_since_s < content.seconds:
                    return
            elif isinstance(content, Within):
                if float(np.linalg.norm(np.asarray(position_m) - self._destination_m)) >= content.metres:
                    return
            else:
                self._run_do(step, time_s)
            self._queue.pop(0)
            self._condition_since_s = math.nan

    def _run_do(self, step: MissionStep, time_s: float) -> None:
        content = step.content
        if isinstance(content, SpeedChange):
            try:
                self.settings = change_speed(self.settings, content.speed_type, content.speed_m_s)
            except ValueError as error:
                self._pending.events.append(Event(str(error)))
        elif isinstance(content, YawTo):
            if math.isnan(content.heading_deg):  # no heading given: nothing to turn to
                return
            self._yaw_rad = condition_yaw(self._yaw_rad, content.heading_deg, content.direction, content.relative)
            if self._actions:  # during a leg or a hold: at once
                self._target = with_yaw(self._target, self._yaw_rad)
        elif step.command in (NavCommand.DO_SET_ROI_LOCATION, NavCommand.DO_SET_ROI, NavCommand.DO_SET_ROI_NONE):
            point = np.array(step.position_m, dtype=np.float64)
            located = step.command != NavCommand.DO_SET_ROI_NONE and np.all(np.isfinite(point[:2]))
            self._roi_m = point if located else None
        elif step.command not in MARKERS and step.seq not in self._skipped:
            self._skipped.add(step.seq)
            self._pending.events.append(Event(f"Mission: command {step.command} (item {step.seq}) not acted on"))

    def _plan(self, step: MissionStep, here_m: np.ndarray) -> list[_Action]:
        """The actions of a navigation step flown from ``here_m``."""
        s = self.settings
        point = np.array(step.position_m, dtype=np.float64)
        if step.command == NavCommand.TAKEOFF:  # flown from above its altitude: hold (Copter's never descends)
            return [_Action(_Kind.GOTO, np.array([math.nan, math.nan, max(point[2], float(here_m[2]))]))]
        content = step.content
        if isinstance(content, Delay):
            if content.time_of_day:
                self._pending.events.append(Event("NAV_DELAY: time of day not supported, 0 s"))
            return [_Action(_Kind.HOLD, duration_s=content.seconds)]
        if isinstance(content, Hold):  # WAYPOINT, SPLINE_WAYPOINT, LOITER_TIME
            return [_Action(_Kind.GOTO, point), _Action(_Kind.HOLD, duration_s=content.seconds)]
        if step.command == NavCommand.LOITER_UNLIM:
            return [_Action(_Kind.GOTO, point), _Action(_Kind.HOLD, duration_s=math.inf)]
        if isinstance(content, Turns):
            actions, yaw = _orbit_actions(content, point, here_m, self.settings.circle_radius_m)
            self._yaw_rad = yaw if self._roi_m is None else self._yaw_rad
            return actions
        if step.command == NavCommand.LAND:
            return [_Action(_Kind.GOTO, np.array([point[0], point[1], math.nan])), *_descent()]
        # RETURN_TO_LAUNCH
        altitude = max(float(here_m[2]), s.rtl_altitude_m)
        home = self.home_m
        return [
            _Action(_Kind.GOTO, np.array([math.nan, math.nan, altitude])),
            _Action(_Kind.GOTO, np.array([home[0], home[1], altitude]), s.rtl_speed_m_s),
            _Action(_Kind.HOLD, duration_s=s.rtl_loiter_s),
            *_descent(),
        ]

    # --- the actions ------------------------------------------------------------------------------------------------

    def _begin(self, action: _Action, time_s: float) -> None:
        self._action_start_s = time_s
        here = self._target.sample(time_s)[SETPOINT_POSITION]
        s = self.settings
        self._destination_m = here
        if self._roi_m is not None and math.hypot(*(self._roi_m[:2] - here[:2])) > 1e-6:
            self._yaw_rad = math.atan2(self._roi_m[1] - here[1], self._roi_m[0] - here[0])  # seed ψ: from X, CCW
        if action.kind == _Kind.GOTO:
            assert action.point is not None  # a GOTO has its destination
            end = np.where(np.isnan(action.point), here, action.point)
            returning = self._active is not None and self._active.command == NavCommand.RETURN_TO_LAUNCH
            heading = facing_heading(s.yaw_behavior, here, end, returning) if self._roi_m is None else None
            self._yaw_rad = self._yaw_rad if heading is None else heading
            if end[2] == -math.inf:  # the descent's first part
                end[2] = min(here[2], s.land_alt_low_m)
            end[2] = max(end[2], 0.0)
            speed = leg_speed(here, end, action.speed_m_s or self.settings.speed_m_s, s)
            self._target = leg(here, end, self._yaw_rad, time_s, speed, s.accel_m_s2)
            self._destination_m = end
        elif action.kind == _Kind.HOLD:
            self._target = hold(here, self._yaw_rad, time_s)
        elif action.kind == _Kind.ORBIT:
            assert action.point is not None  # an ORBIT has its centre
            centre = np.array([action.point[0], action.point[1], here[2]])
            offset = here[:2] - centre[:2]
            radius = abs(action.radius_m)
            # AC_Circle's limit: the centripetal acceleration R ω² within WPNAV_ACCEL
            rate = min(s.circle_rate_rad_s, math.sqrt(s.accel_m_s2 / radius), s.speed_m_s / radius)
            start_angle = math.atan2(offset[1], offset[0])
            total = 2.0 * math.pi * action.turns
            self._target = orbit(centre, radius, start_angle, total, action.radius_m < 0.0, time_s, rate, s.accel_m_s2)
            path = self._target.path
            assert path is not None  # an orbit is a path
            self._yaw_rad = float(path.sample(time_s + path.duration_s)[SETPOINT_YAW])
            self._destination_m = self._target.sample(time_s + path.duration_s)[SETPOINT_POSITION]
        else:
            self._target = moving(here, np.array([0.0, 0.0, -s.land_speed_m_s]), self._yaw_rad, time_s)

    def _action_done(self, time_s: float, position_m: np.ndarray, on_ground: bool) -> bool:
        action = self._actions[0]
        if action.kind in (_Kind.GOTO, _Kind.ORBIT):
            path = self._target.path
            over = path is None or time_s >= self._action_start_s + path.duration_s
            end = self._target.sample(time_s)[SETPOINT_POSITION]
            return over and float(np.linalg.norm(np.asarray(position_m) - end)) <= self.settings.radius_m
        if action.kind == _Kind.HOLD:
            return time_s - self._action_start_s >= action.duration_s
        return on_ground
