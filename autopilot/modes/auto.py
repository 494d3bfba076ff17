"""The modes that fly a :class:`autopilot.mission.MissionRunner`: AUTO (3) and AUTO_RTL (27) fly the stored mission,
RTL (6) a one-item mission of its own.

- AUTO: entered armed on the ground it takes off when the mission's first navigation command is NAV_TAKEOFF
  (ArduPilot waits for throttle or MISSION_START there; so do we for the latter); leaving it remembers the item to
  resume (AP_Mission's start_or_resume: MIS_RESTART restarts instead);
- AUTO_RTL: the mission from its landing sequence (DO_LAND_START), only while flying;
- RTL: climb to RTL_ALT (kept under an enabled maximum-altitude fence), fly home, land, disarm.
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from autopilot.envelope import SHAPE_POSITION
from autopilot.events import Event, Refusal, Severity, not_now
from autopilot.fence import FenceType
from autopilot.mission import (
    NAVIGATION,
    MissionRunner,
    MissionStep,
    NavCommand,
    WaypointSettings,
    landing_sequence_seq,
    return_path_seq,
    with_speeds,
)
from autopilot.modes.common import Mode, Motors, Tick
from autopilot.modes.flight_mode import FlightMode
from autopilot.modes.guided import braking_hold

if TYPE_CHECKING:
    from autopilot.modes.logic import ModeLogic


class _Runs(FlightMode):
    """A mode whose target is the machine's mission runner's; ``paused`` while DO_PAUSE_CONTINUE holds it."""

    def __init__(self) -> None:
        self.paused = False

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        self.paused = False

    def update(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        if logic.runner is None or self.paused:  # paused: the braking hold stays the target
            return None
        update = logic.runner.update(tick.time_s, tick.position_m, tick.on_ground)
        logic.target = update.target
        logic.events.extend(update.events)
        logic.reached.extend(update.reached)
        if not update.touched_down:
            return None
        logic.disarm_now("Land complete, disarming")
        return Motors.DISARMED

    def exit(self, logic: ModeLogic) -> None:
        self.paused = False
        if logic.runner is not None:  # where AUTO resumes (AP_Mission)
            logic.resume_seq = None if logic.runner.finished else logic.runner.current_seq

    def speed_changed(self, logic: ModeLogic, time_s: float) -> None:
        """The leg being flown at the new speeds, shaped from the flown setpoint (:meth:`MissionRunner.reshape`)."""
        runner = logic.runner
        if runner is not None:
            runner.settings = with_speeds(runner.settings, logic.waypoints)
            if not self.paused:
                logic.target = runner.reshape(time_s, logic.settings.envelope(SHAPE_POSITION, runner.settings))

    def pause(self, logic: ModeLogic, time_s: float) -> Refusal | None:
        """Brake to a hold on a waypoint leg (ModeAuto::pause pauses waypoint navigation only)."""
        if self.paused:
            return None
        if logic.runner is None or not logic.flying or not logic.runner.on_leg:
            return not_now(f"Pause: {logic.mode.name} is not flying a leg")
        braking_hold(logic, time_s)
        self.paused = True
        return None

    def resume(self, logic: ModeLogic, time_s: float) -> Refusal | None:
        """The leg again, from where the pause stopped."""
        if self.paused and logic.runner is not None:
            logic.target = logic.runner.resume(time_s, logic.target)
        self.paused = False
        return None


class Auto(_Runs):
    number = Mode.AUTO

    def refuse(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> Refusal | None:
        navigation = [step for step in logic.mission if step.command in NAVIGATION]
        if not navigation:
            return not_now("Mode AUTO: no mission")
        if logic.armed and not logic.flying and navigation[0].command != NavCommand.TAKEOFF:
            return not_now("Mode AUTO: on the ground the mission must start with NAV_TAKEOFF")
        return None

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        super().enter(logic, time_s, position_m)
        # AP_Mission::start_or_resume: resume unless MIS_RESTART or nothing to resume
        start_mission_at(logic, time_s, position_m, None if logic.settings.mission_restart else logic.resume_seq)


class AutoRtl(_Runs):
    """AUTO_RTL from the landing sequence, or (``return_path``) from the return path a DO_RETURN_PATH_START marks."""

    number = Mode.AUTO_RTL

    def __init__(self) -> None:
        super().__init__()
        self.return_path = False  # set by return_path_start for the one entry it asks for

    def _start_seq(self, logic: ModeLogic, position_m: np.ndarray) -> int | None:
        if self.return_path:
            return return_path_seq(logic.mission, position_m)
        return _landing_sequence(logic, position_m)

    def refuse(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> Refusal | None:
        if self._start_seq(logic, position_m) is None:  # ArduPilot's jump_to_landing_sequence_auto_RTL
            found = "return path" if self.return_path else "landing sequence"
            return not_now(f"Mode change to AUTO RTL failed: No {found} found", Severity.WARNING)
        if not logic.flying:
            return not_now("Mode change to AUTO RTL failed: not flying", Severity.WARNING)
        return None

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        super().enter(logic, time_s, position_m)
        start_mission_at(logic, time_s, position_m, self._start_seq(logic, position_m))
        logic.events.append(Event("Return path start" if self.return_path else "Landing sequence start"))

    def return_path_start(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """MAV_CMD_DO_RETURN_PATH_START: AUTO_RTL rejoining the mission's return path at its item nearest the vehicle
        (ArduPilot's return_path_start_auto_RTL); again from AUTO_RTL too."""
        self.return_path = True
        try:
            refused = self.refuse(logic, time_s, position_m)
            if refused is not None or logic.mode != Mode.AUTO_RTL:
                return refused or logic.set_mode(Mode.AUTO_RTL, time_s, position_m)
            self.enter(logic, time_s, position_m)
            return None
        finally:
            self.return_path = False


class Rtl(_Runs):
    number = Mode.RTL

    def pause(self, logic: ModeLogic, time_s: float) -> Refusal | None:
        return FlightMode.pause(self, logic, time_s)  # Copter's RTL has no pause

    def resume(self, logic: ModeLogic, time_s: float) -> Refusal | None:
        return FlightMode.resume(self, logic, time_s)

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        super().enter(logic, time_s, position_m)
        if not logic.flying:
            return
        logic.hold(time_s, position_m)
        home = (MissionStep(0, NavCommand.RETURN_TO_LAUNCH),)
        destination = rtl_destination(logic, position_m)
        logic.runner = MissionRunner(home, rtl_settings(logic), destination, announce=False)
        logic.runner.start(time_s, logic.target)

    def exit(self, logic: ModeLogic) -> None:
        pass  # RTL's runner is not the mission's: nothing to resume


def start_mission_at(logic: ModeLogic, time_s: float, position_m: np.ndarray, seq: int | None) -> None:
    """Fly the mission from item ``seq`` (None: the first), taking off when on the ground; nothing while disarmed
    (AUTO selected on the ground, disarmed: nothing to fly yet, and arming is refused in AUTO)."""
    if not logic.armed:
        return
    if not logic.flying:
        logic.flying = True  # the first navigation command is a takeoff (checked on entry)
        logic.landed_since_s = time_s
    logic.hold(time_s, position_m)
    logic.runner = MissionRunner(logic.mission, rtl_settings(logic), logic.home_m)
    logic.runner.start(time_s, logic.target, seq)


def rtl_destination(logic: ModeLogic, position_m: np.ndarray) -> np.ndarray:
    """Where RTL returns from ``position_m`` (seed frame) [m], as ArduPilot's AP_Rally chooses: the nearest rally point
    (horizontally), unless there is none, home is nearer and RALLY_INCL_HOME counts it, or the point is beyond
    RALLY_LIMIT_KM and home is nearer; else home. RTL lands there."""
    home = np.array(logic.home_m, dtype=np.float64)
    if not logic.rally_points_m:
        return home

    def distance(point: np.ndarray) -> float:
        return float(np.hypot(point[0] - position_m[0], point[1] - position_m[1]))

    nearest = min((np.array(p, dtype=np.float64) for p in logic.rally_points_m), key=distance)
    s = logic.settings
    home_nearer = distance(home) < distance(nearest)
    if home_nearer and (s.rally_include_home or (s.rally_limit_m > 0.0 and distance(nearest) > s.rally_limit_m)):
        return home
    return np.array([nearest[0], nearest[1], home[2]])


def rtl_settings(logic: ModeLogic) -> WaypointSettings:
    """The waypoint settings flown, with RTL_ALT kept under an enabled maximum-altitude fence (less its margin)."""
    fence, waypoints = logic.settings.fence, logic.waypoints
    if fence.enabled and fence.types & FenceType.ALT_MAX:
        ceiling = fence.alt_max_m - fence.margin_m
        if waypoints.rtl_altitude_m > ceiling:
            return replace(waypoints, rtl_altitude_m=max(0.0, ceiling))
    return waypoints


def _landing_sequence(logic: ModeLogic, position_m: np.ndarray) -> int | None:
    return landing_sequence_seq(logic.mission, position_m)
