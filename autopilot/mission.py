"""Missions: what AUTO and RTL fly, as a pure executor of mission steps (no I/O, no clock of its own).

The MAVLink layer turns the stored mission items into :class:`MissionStep` values in the seed frame (metres from home,
Z up); :class:`MissionRunner` flies them, one update per batch, and hands back the target to follow
(:class:`autopilot.targets.Target`: legs of :meth:`autopilot.references.Reference.leg`, holds, the landing descent)
with what happened. ArduPilot Copter's semantics (ModeAuto, ModeRTL, AC_WPNav), simplified where said:

- NAV_TAKEOFF: climb straight up to its altitude at WPNAV_SPEED_UP.
- NAV_WAYPOINT: a straight leg to the point at WPNAV_SPEED (lowered so that its vertical part stays within
  WPNAV_SPEED_UP / WPNAV_SPEED_DN) with WPNAV_ACCEL, arrived when the leg is over and the vehicle is within
  WPNAV_RADIUS; then param1 seconds of hold. An item is reported when it completes, after its hold, as ArduPilot's
  ModeAuto does: MISSION_ITEM_REACHED and "Reached command #n" together. Every waypoint is a stop: ArduPilot's
  S-curves blend through waypoints without a hold, ours do not.
- NAV_LOITER_UNLIM: go there and hold until the mission is changed (never completes, so never reported);
  NAV_LOITER_TIME: hold param1 seconds, reported after the hold.
- NAV_LAND: go over the point (latitude and longitude given) at the current altitude, descend at WPNAV_SPEED_DN to
  LAND_ALT_LOW_M, then at LAND_SPEED; touchdown disarms (the mode logic's job).
- NAV_RETURN_TO_LAUNCH and the RTL mode: climb to RTL_ALT if lower, fly home at RTL_SPEED (0: WPNAV_SPEED), hold
  RTL_LOIT_TIME, then land as NAV_LAND does.
- DO_CHANGE_SPEED (param2 > 0: the new speed), CONDITION_YAW (param1 heading [deg, NED], param4 = 1 relative, param3
  direction −1/1 for a relative turn), DO_JUMP (param1 the item, param2 repeats, −1 for ever): run as they come, before
  the next navigation command (ArduPilot runs them while that command flies; for these three the effect is the same).
- A position of NaN (the item's latitude and longitude 0, or its altitude 0) means "where the vehicle is".
- NAV_SPLINE_WAYPOINT: flown as a NAV_WAYPOINT, a straight leg (ArduPilot flies a spline through it; ours is the
  documented straight leg). NAV_DELAY: hold where the vehicle is for param1 seconds (param1 < 0, the time-of-day
  form, holds 0 s and says so).
- DO_SET_ROI_LOCATION (and DO_SET_ROI with a location): the yaw of every leg and hold that follows points from where
  it starts at the region of interest, until DO_SET_ROI_NONE (or a DO_SET_ROI without a location); ArduPilot turns
  continuously as the vehicle moves, ours aims at the start of each leg.
- Any other command (a camera, gimbal, servo, relay item; DO_LAND_START, CONDITION_DELAY, CONDITION_DISTANCE for
  now) is skipped with a STATUSTEXT, once per item per mission run.
- After the last item the vehicle holds where it is ("Mission complete"), still in AUTO.
- The RTL mode flies its return as a one-step mission that announces nothing (``announce`` False): no
  MISSION_ITEM_REACHED, "Reached command" or "Mission complete", as ArduPilot's RTL.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

from autopilot.events import Event
from autopilot.setpoint import SETPOINT_POSITION, SETPOINT_YAW
from autopilot.targets import Target, hold, leg, moving

LAND_ALT_LOW_M = 10.0  # ArduPilot's LAND_ALT_LOW default: below it the final descent at LAND_SPEED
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
    LOITER_TIME = 19
    RETURN_TO_LAUNCH = 20
    LAND = 21
    TAKEOFF = 22
    CONDITION_YAW = 115
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178


NAVIGATION = frozenset(
    {
        NavCommand.WAYPOINT,
        NavCommand.SPLINE_WAYPOINT,
        NavCommand.DELAY,
        NavCommand.LOITER_UNLIM,
        NavCommand.LOITER_TIME,
        NavCommand.RETURN_TO_LAUNCH,
        NavCommand.LAND,
        NavCommand.TAKEOFF,
    }
)


@dataclass(frozen=True)
class MissionStep:
    """One mission item for the executor: its sequence number, command, position (seed frame [m], Z up from home; NaN
    per component: where the vehicle is) and the item's param1..param4 in MAVLink's units."""

    seq: int
    command: int
    position_m: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0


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


@dataclass(frozen=True)
class _Action:
    kind: _Kind
    point: np.ndarray | None = None  # GOTO: the destination (NaN: keep the current coordinate)
    speed_m_s: float = 0.0  # GOTO: 0 for WPNAV_SPEED
    duration_s: float = 0.0  # HOLD


def leg_speed(start_m: np.ndarray, end_m: np.ndarray, speed_m_s: float, settings: WaypointSettings) -> float:
    """The cruise speed [m/s] along a leg from ``start_m`` to ``end_m``: ``speed_m_s``, lowered so that its vertical
    part stays within WPNAV_SPEED_UP (climbing) or WPNAV_SPEED_DN (descending)."""
    delta = np.asarray(end_m, dtype=np.float64) - np.asarray(start_m, dtype=np.float64)
    length = float(np.linalg.norm(delta))
    if length == 0.0 or delta[2] == 0.0:
        return speed_m_s
    vertical_share = abs(float(delta[2])) / length
    limit = settings.speed_up_m_s if delta[2] > 0.0 else settings.speed_down_m_s
    return min(speed_m_s, limit / vertical_share)


def condition_yaw(yaw_rad: float, heading_deg: float, direction: float, relative: bool) -> float:
    """CONDITION_YAW's new seed yaw ψ [rad] from the current ``yaw_rad``: ``heading_deg`` is a NED heading, or with
    ``relative`` a turn by that much, counter-clockwise (seen from above) when ``direction`` < 0; seed ψ is −heading."""
    heading_rad = math.radians(heading_deg)
    if relative:
        return yaw_rad - heading_rad * (-1.0 if direction < 0.0 else 1.0)
    return -heading_rad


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
        self._index = 0
        self._actions: list[_Action] = []
        self._action_start_s = 0.0
        self._target = hold(np.zeros(3), 0.0, 0.0)
        self._yaw_rad = 0.0
        self._jumps: dict[int, int] = {}  # DO_JUMP index → jumps done
        self._roi_m: np.ndarray | None = None  # DO_SET_ROI_LOCATION's point (seed frame), aimed at by the yaw
        self._skipped: set[int] = set()  # items already reported as not acted on
        self._pending = MissionUpdate(self._target)

    # --- what the mode logic calls -------------------------------------------------------------------------------

    @property
    def current_seq(self) -> int:
        """The sequence number of the item being flown (MISSION_CURRENT); the last one's once finished."""
        if not self.steps:
            return 0
        return self.steps[min(self._index, len(self.steps) - 1)].seq

    def start(self, time_s: float, target: Target, seq: int | None = None) -> None:
        """Begin (or restart) at item ``seq`` (default: the first) from the target being flown."""
        self._index = 0 if seq is None else next((i for i, s in enumerate(self.steps) if s.seq == seq), 0)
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

    def update(self, time_s: float, position_m: np.ndarray, on_ground: bool) -> MissionUpdate:
        """Advance to ``time_s`` with the vehicle at ``position_m`` (seed frame); what to fly now and what happened
        since the last update."""
        for _ in range(len(self.steps) + MAX_DO_COMMANDS_PER_UPDATE):
            if self.finished or not self._actions or not self._action_done(time_s, position_m, on_ground):
                break
            action = self._actions.pop(0)
            if action.kind == _Kind.DESCEND:
                self._pending.touched_down = True
            if self._actions:
                self._begin(self._actions[0], time_s)
            else:
                if self.announce:  # the item is complete (ArduPilot's verify_command_callback)
                    self._pending.reached.append(self.steps[self._index].seq)
                    self._pending.events.append(Event(f"Reached command #{self.steps[self._index].seq}"))
                self._index += 1
                self._load(time_s)
        update, self._pending = self._pending, MissionUpdate(self._target)
        update.target = self._target
        update.landing = bool(self._actions) and self._actions[0].kind == _Kind.DESCEND
        return update

    # --- the steps -------------------------------------------------------------------------------------------------

    def _load(self, time_s: float) -> None:
        """Run DO commands up to the next navigation command and start it (or finish)."""
        for _ in range(MAX_DO_COMMANDS_PER_UPDATE):
            if self._index >= len(self.steps):
                if not self.finished:
                    self.finished = True
                    self._target = hold(self._target.sample(time_s)[SETPOINT_POSITION], self._yaw_rad, time_s)
                    if self.announce:
                        self._pending.events.append(Event("Mission complete"))
                return
            step = self.steps[self._index]
            if step.command in NAVIGATION:
                self._actions = self._plan(step, self._target.sample(time_s)[SETPOINT_POSITION])
                self._begin(self._actions[0], time_s)
                return
            self._run_do(step)
        self._pending.events.append(Event("Mission: too many DO commands in a row, holding"))
        self.finished = True

    def _run_do(self, step: MissionStep) -> None:
        if step.command == NavCommand.DO_CHANGE_SPEED:
            try:
                self.settings = change_speed(self.settings, int(step.param1), float(step.param2))
            except ValueError as error:
                self._pending.events.append(Event(str(error)))
            self._index += 1
        elif step.command == NavCommand.CONDITION_YAW:
            self._yaw_rad = condition_yaw(self._yaw_rad, step.param1, step.param3, step.param4 == 1.0)
            self._index += 1
        elif step.command in (NavCommand.DO_SET_ROI_LOCATION, NavCommand.DO_SET_ROI, NavCommand.DO_SET_ROI_NONE):
            point = np.array(step.position_m, dtype=np.float64)
            located = step.command != NavCommand.DO_SET_ROI_NONE and np.all(np.isfinite(point[:2]))
            self._roi_m = point if located else None
            self._index += 1
        elif step.command == NavCommand.DO_JUMP:
            done = self._jumps.get(self._index, 0)
            repeats = int(step.param2)
            if repeats < 0 or done < repeats:
                self._jumps[self._index] = done + 1
                self._index = next((i for i, s in enumerate(self.steps) if s.seq == int(step.param1)), len(self.steps))
            else:
                self._index += 1
        else:
            if step.seq not in self._skipped:
                self._skipped.add(step.seq)
                self._pending.events.append(Event(f"Mission: command {step.command} (item {step.seq}) not acted on"))
            self._index += 1

    def _plan(self, step: MissionStep, here_m: np.ndarray) -> list[_Action]:
        """The actions of a navigation step flown from ``here_m``."""
        s = self.settings
        point = np.array(step.position_m, dtype=np.float64)
        if step.command == NavCommand.TAKEOFF:
            return [_Action(_Kind.GOTO, np.array([math.nan, math.nan, point[2]]))]
        if step.command == NavCommand.DELAY:
            if step.param1 < 0.0:
                self._pending.events.append(Event("NAV_DELAY: the time-of-day form is not supported, not holding"))
            return [_Action(_Kind.HOLD, duration_s=max(0.0, step.param1))]
        if step.command in (NavCommand.WAYPOINT, NavCommand.SPLINE_WAYPOINT, NavCommand.LOITER_TIME):
            return [_Action(_Kind.GOTO, point), _Action(_Kind.HOLD, duration_s=max(0.0, step.param1))]
        if step.command == NavCommand.LOITER_UNLIM:
            return [_Action(_Kind.GOTO, point), _Action(_Kind.HOLD, duration_s=math.inf)]
        if step.command == NavCommand.LAND:
            return [_Action(_Kind.GOTO, np.array([point[0], point[1], math.nan])), *self._descent()]
        # RETURN_TO_LAUNCH
        altitude = max(float(here_m[2]), s.rtl_altitude_m)
        home = self.home_m
        return [
            _Action(_Kind.GOTO, np.array([math.nan, math.nan, altitude])),
            _Action(_Kind.GOTO, np.array([home[0], home[1], altitude]), s.rtl_speed_m_s),
            _Action(_Kind.HOLD, duration_s=s.rtl_loiter_s),
            *self._descent(),
        ]

    def _descent(self) -> list[_Action]:
        """Down to LAND_ALT_LOW_M at WPNAV_SPEED_DN (skipped when already below), then the final descent."""
        return [_Action(_Kind.GOTO, np.array([math.nan, math.nan, -math.inf])), _Action(_Kind.DESCEND)]

    # --- the actions ------------------------------------------------------------------------------------------------

    def _begin(self, action: _Action, time_s: float) -> None:
        self._action_start_s = time_s
        here = self._target.sample(time_s)[SETPOINT_POSITION]
        s = self.settings
        if self._roi_m is not None and math.hypot(*(self._roi_m[:2] - here[:2])) > 1e-6:
            self._yaw_rad = math.atan2(self._roi_m[1] - here[1], self._roi_m[0] - here[0])  # seed ψ: from X, CCW
        if action.kind == _Kind.GOTO:
            end = np.where(np.isnan(action.point), here, action.point)
            if end[2] == -math.inf:  # the descent's first part
                end[2] = min(here[2], LAND_ALT_LOW_M)
            end[2] = max(end[2], 0.0)
            speed = leg_speed(here, end, action.speed_m_s or self.settings.speed_m_s, s)
            self._target = leg(here, end, self._yaw_rad, time_s, speed, s.accel_m_s2)
        elif action.kind == _Kind.HOLD:
            self._target = hold(here, self._yaw_rad, time_s)
        else:
            self._target = moving(here, np.array([0.0, 0.0, -s.land_speed_m_s]), self._yaw_rad, time_s)

    def _action_done(self, time_s: float, position_m: np.ndarray, on_ground: bool) -> bool:
        action = self._actions[0]
        if action.kind == _Kind.GOTO:
            path = self._target.path
            over = path is None or time_s >= self._action_start_s + path.duration_s
            end = self._target.sample(time_s)[SETPOINT_POSITION]
            return over and float(np.linalg.norm(np.asarray(position_m) - end)) <= self.settings.radius_m
        if action.kind == _Kind.HOLD:
            return time_s - self._action_start_s >= action.duration_s
        return on_ground
