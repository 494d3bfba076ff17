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

from autopilot.events import Event, Refusal, Severity, not_now
from autopilot.fence import FenceType
from autopilot.mission import NAVIGATION, MissionRunner, MissionStep, NavCommand, WaypointSettings
from autopilot.modes.common import Mode, Motors, Tick
from autopilot.modes.flight_mode import FlightMode

if TYPE_CHECKING:
    from autopilot.modes.logic import ModeLogic


class _Runs(FlightMode):
    """A mode whose target is the machine's mission runner's."""

    def update(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        if logic.runner is None:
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
        if logic.runner is not None:  # where AUTO resumes (AP_Mission)
            logic.resume_seq = None if logic.runner.finished else logic.runner.current_seq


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
        # AP_Mission::start_or_resume: resume unless MIS_RESTART or nothing to resume
        start_mission_at(logic, time_s, position_m, None if logic.settings.mission_restart else logic.resume_seq)


class AutoRtl(_Runs):
    number = Mode.AUTO_RTL

    def refuse(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> Refusal | None:
        if _landing_sequence(logic, position_m) is None:  # ArduPilot's jump_to_landing_sequence_auto_RTL
            return not_now("Mode change to AUTO RTL failed: No landing sequence found", Severity.WARNING)
        if not logic.flying:
            return not_now("Mode change to AUTO RTL failed: not flying", Severity.WARNING)
        return None

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        start_mission_at(logic, time_s, position_m, _landing_sequence(logic, position_m))
        logic.events.append(Event("Landing sequence start"))


class Rtl(_Runs):
    number = Mode.RTL

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        if not logic.flying:
            return
        logic.hold(time_s, position_m)
        home = (MissionStep(0, NavCommand.RETURN_TO_LAUNCH),)
        logic.runner = MissionRunner(home, rtl_settings(logic), logic.home_m, announce=False)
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


def rtl_settings(logic: ModeLogic) -> WaypointSettings:
    """The waypoint settings flown, with RTL_ALT kept under an enabled maximum-altitude fence (less its margin)."""
    fence, waypoints = logic.settings.fence, logic.waypoints
    if fence.enabled and fence.types & FenceType.ALT_MAX:
        ceiling = fence.alt_max_m - fence.margin_m
        if waypoints.rtl_altitude_m > ceiling:
            return replace(waypoints, rtl_altitude_m=max(0.0, ceiling))
    return waypoints


def _landing_sequence(logic: ModeLogic, position_m: np.ndarray) -> int | None:
    return MissionRunner(logic.mission, logic.waypoints).landing_sequence_seq(position_m)
