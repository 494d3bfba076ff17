"""GUIDED (4): the ground station's targets, takeoff, gotos and yaw.

- TAKEOFF (command 22, armed, on the ground): climb straight up to the requested altitude above home at WPNAV_SPEED_UP
  (a leg with WPNAV_ACCEL, as AUTO's NAV_TAKEOFF flies it; Copter's auto-takeoff climbs at WPNAV_SPEED_UP) and hold;
- position / velocity / acceleration targets (SET_POSITION_TARGET_*), propagated between messages, each carrying the
  envelope's limits (:mod:`autopilot.envelope`, WPNAV_* and ANGLE_MAX) for its sub-mode (:data:`SHAPING`); a stop
  holds, shaped, at the stopping point of the setpoint flown last;
- a velocity or acceleration target not renewed for GUID_TIMEOUT sim seconds stops from where it is (a position +
  velocity target keeps its position) and holds, staying in GUIDED (ArduPilot's ModeGuided timeout);
- touching down (the land detector) idles the rotors; DISARM_DELAY then disarms ("Disarming: landed").
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from autopilot.envelope import (
    SHAPE_ACCELERATION,
    SHAPE_POSITION,
    SHAPE_VELOCITY,
    SHAPED_POSITION,
    SHAPED_SIZE,
    SHAPED_VELOCITY,
    stopping_point,
)
from autopilot.events import Event, EventKind, Refusal, Severity, invalid, not_now
from autopilot.mission import facing_heading, leg_speed
from autopilot.modes.common import Mode, Motors, Tick
from autopilot.modes.flight_mode import FlightMode
from autopilot.setpoint import SETPOINT_POSITION, SETPOINT_VELOCITY, SETPOINT_YAW, SETPOINT_YAW_RATE
from autopilot.targets import (
    TARGET_MAX_ALTITUDE_M,
    TARGET_MAX_DISTANCE_M,
    TIMED_KINDS,
    TargetKind,
    TargetRequest,
    hold,
    leg,
    next_target,
    stopped,
    with_yaw,
)

if TYPE_CHECKING:
    from autopilot.modes.logic import ModeLogic

#: How each GUIDED sub-mode is shaped by the envelope (:mod:`autopilot.envelope`).
SHAPING: dict[TargetKind, int] = {
    TargetKind.HOLD: SHAPE_POSITION,
    TargetKind.POSITION: SHAPE_POSITION,
    TargetKind.POS_VEL: SHAPE_POSITION,
    TargetKind.VEL: SHAPE_VELOCITY,
    TargetKind.ACCEL: SHAPE_ACCELERATION,
}


class Guided(FlightMode):
    """GUIDED; its own state is the takeoff's altitude (NaN: not taking off) and a pause's: ``paused``, and where a
    resume flies to (``resume_to_m``, seed frame; None: holds where it stopped)."""

    number = Mode.GUIDED

    def __init__(self) -> None:
        self.climb_to_m = math.nan
        self.paused = False
        self.resume_to_m: np.ndarray | None = None

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        self._new_target()
        if logic.flying:  # brake within the envelope from the setpoint being flown
            self._shaped_stop(logic, time_s)
        else:
            logic.hold(time_s, position_m)

    def exit(self, logic: ModeLogic) -> None:
        self._new_target()

    def _new_target(self) -> None:
        """A new target (or none): no takeoff under way, nothing paused."""
        self.climb_to_m = math.nan
        self.paused = False
        self.resume_to_m = None

    def pause(self, logic: ModeLogic, time_s: float) -> Refusal | None:
        """Brake to a hold within the envelope (ModeGuided::pause); a resume flies on to the destination of the leg
        or the position target being flown (a velocity or acceleration target is not resumed: it holds)."""
        if not logic.flying:
            return not_now("Pause: not flying")
        if self.paused:
            return None
        target = logic.target
        goal = None
        if target.path is not None:  # a leg (a goto, a takeoff's climb): its end
            goal = target.sample(target.time_s + target.path.duration_s)[SETPOINT_POSITION]
        elif target.kind in (TargetKind.POSITION, TargetKind.POS_VEL):
            goal = target.setpoint[SETPOINT_POSITION].copy()
        self._shaped_stop(logic, time_s)
        self.paused, self.resume_to_m = True, goal
        return None

    def resume(self, logic: ModeLogic, time_s: float) -> Refusal | None:
        if not self.paused:
            return None
        goal = self.resume_to_m
        self._new_target()
        return None if goal is None else self.goto(logic, goal, time_s)

    def update(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        time_s, target = tick.time_s, logic.target
        if target.kind in TIMED_KINDS and target.timed_out(time_s):
            if target.kind == TargetKind.POS_VEL:  # ArduPilot zeroes velocity and acceleration, keeps position
                logic.target = replace(stopped(target, time_s), envelope=logic.envelope(SHAPE_POSITION))
            else:  # velocity or acceleration: it brakes from where it is
                self.stop(logic, time_s)
            timeout = logic.settings.target_timeout_s
            logic.events.append(
                Event(f"GUIDED: target not renewed for {timeout:g} s, holding", Severity.WARNING, EventKind.FAILSAFE)
            )
        if math.isfinite(self.climb_to_m) and logic.target.sample(time_s)[2] >= self.climb_to_m - 1e-9:
            position = np.array([tick.position_m[0], tick.position_m[1], self.climb_to_m])
            logic.target = hold(position, logic.yaw_rad(time_s), time_s)
            self.climb_to_m = math.nan
            logic.events.append(Event("Takeoff complete", kind=EventKind.TAKEOFF_COMPLETE))
        return None

    def landed(self, logic: ModeLogic, time_s: float) -> Motors | None:
        logic.flying = False
        logic.touched_down = True
        logic.landed_since_s = time_s
        self.climb_to_m = math.nan
        logic.hold(time_s, np.array([logic.flown[0], logic.flown[1], 0.0]))
        logic.events.append(Event("Land complete", kind=EventKind.LANDED))
        return Motors.IDLE

    # --- the mode's commands -----------------------------------------------------------------------------------------

    def takeoff(self, logic: ModeLogic, altitude_m: float, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Climb to ``altitude_m`` above home (armed, on the ground; home may lie above or below the ground after a
        DO_SET_HOME: the climb ends at home's height plus ``altitude_m``, and never below where the vehicle is)."""
        ceiling = logic.settings.takeoff_alt_max_m
        if not (math.isfinite(altitude_m) and 0.0 < altitude_m <= ceiling):
            return invalid(f"Takeoff: altitude must be in (0, {ceiling:g}] m")
        if logic.mode != Mode.GUIDED:
            return not_now("Takeoff: not in GUIDED")
        if not logic.armed:
            return not_now("Takeoff: not armed")
        if logic.flying:
            return not_now("Takeoff: already flying")
        logic.flying = True
        start = np.array(position_m, dtype=np.float64)
        end = np.array([start[0], start[1], max(logic.home_m[2] + altitude_m, start[2])])
        waypoints = logic.waypoints
        speed = leg_speed(start, end, waypoints.speed_up_m_s, waypoints)
        logic.target = leg(start, end, logic.yaw_rad(time_s), time_s, speed, waypoints.accel_m_s2)
        self.climb_to_m = float(end[2])
        logic.events.append(Event(f"Takeoff to {altitude_m:g} m", kind=EventKind.TAKEOFF_STARTED))
        return None

    def set_target(
        self, logic: ModeLogic, request: TargetRequest, time_s: float, position_m: np.ndarray, velocity_m_s: np.ndarray
    ) -> Refusal | None:
        """A target valid at ``time_s`` [sim s]; ``position_m``, ``velocity_m_s``: the vehicle's (seed frame). None or
        the reason it was ignored or refused (the current target is kept)."""
        if logic.mode != Mode.GUIDED:
            return not_now("target ignored: not in GUIDED")
        if not logic.flying:
            return not_now("target ignored: not flying (take off first)")
        if request.position_m is not None and logic.outside_fence(request.position_m):
            return invalid("target refused: outside the fence")
        timeout = logic.settings.target_timeout_s
        try:
            target = next_target(logic.target, request, time_s, position_m, velocity_m_s, timeout)
        except ValueError as error:
            return invalid(f"{error}")
        if target.kind == TargetKind.HOLD:  # a request ArduPilot answers with "stop"
            self.stop(logic, time_s)
            return None
        logic.target = replace(target, envelope=logic.envelope(SHAPING[target.kind]))
        self._new_target()
        return None

    def goto(
        self,
        logic: ModeLogic,
        position_m: np.ndarray,
        time_s: float,
        speed_m_s: float | None = None,
        yaw_rad: float | None = None,
    ) -> Refusal | None:
        """A straight leg to ``position_m`` (seed frame) at ``speed_m_s`` (default WPNAV_SPEED), holding there
        (DO_REPOSITION, MAVProxy's ``guided``); None or the reason it was refused."""
        if logic.mode != Mode.GUIDED:
            return not_now("goto ignored: not in GUIDED")
        if not logic.flying:
            return not_now("goto ignored: not flying (take off first)")
        end = np.array(position_m, dtype=np.float64).reshape(3)
        far = math.hypot(end[0], end[1]) > TARGET_MAX_DISTANCE_M or abs(end[2]) > TARGET_MAX_ALTITUDE_M
        if not np.all(np.isfinite(end)) or far:
            return invalid("goto refused: position not finite or off the Earth")
        end[2] = max(end[2], 0.0)
        start = logic.target.sample(time_s)
        if logic.target.shaped:  # from where the shaped setpoint can stop, not where the raw target has got to
            start[SETPOINT_POSITION] = _stopping_point(logic, logic.target.envelope)
        waypoints = logic.waypoints
        facing = facing_heading(waypoints.yaw_behavior, start[0:3], end, returning=False)  # WP_YAW_BEHAVIOR's default
        yaw = yaw_rad if yaw_rad is not None else float(start[SETPOINT_YAW]) if facing is None else facing
        speed = leg_speed(start[0:3], end, speed_m_s or waypoints.speed_m_s, waypoints)
        logic.target = leg(start[0:3], end, yaw, time_s, speed, waypoints.accel_m_s2)
        self._new_target()
        return None

    def set_yaw(self, logic: ModeLogic, yaw_rad: float, rate_rad_s: float, time_s: float) -> Refusal | None:
        """CONDITION_YAW: turn the target to yaw ψ = ``yaw_rad`` [rad] at ``rate_rad_s`` (> 0) from its yaw now, as
        ArduPilot's auto-yaw slews a fixed yaw; a hold or position target turns at that rate and holds the new yaw,
        a leg or a velocity target (whose timing is its own) turns at once."""
        if logic.mode != Mode.GUIDED or not logic.flying:
            return not_now("CONDITION_YAW ignored: not flying in GUIDED")
        target = logic.target
        if target.path is not None or target.kind not in (TargetKind.HOLD, TargetKind.POSITION):
            logic.target = with_yaw(target, yaw_rad)
            return None
        now = target.sample(time_s)
        turn = yaw_rad - float(now[SETPOINT_YAW])
        setpoint = target.setpoint.copy()
        setpoint[SETPOINT_YAW], setpoint[SETPOINT_YAW_RATE] = now[SETPOINT_YAW], math.copysign(rate_rad_s, turn)
        logic.target = replace(target, setpoint=setpoint, time_s=time_s, timeout_s=abs(turn) / rate_rad_s)
        return None

    def speed_changed(self, logic: ModeLogic, time_s: float) -> None:
        """DO_CHANGE_SPEED while flying: the goto being flown (a leg) becomes a position target at its end, shaped by
        the envelope at the new speeds from where the flown setpoint is; a shaped target takes the new limits (as
        ArduPilot's position controller takes a new speed on the leg it flies)."""
        target = logic.target
        if target.path is not None and logic.flying and not math.isfinite(self.climb_to_m):  # a takeoff climbs on
            end = target.sample(target.time_s + target.path.duration_s)
            limits = logic.envelope(SHAPE_POSITION)
            logic.target = replace(hold(end[SETPOINT_POSITION], float(end[SETPOINT_YAW]), time_s), envelope=limits)
        elif target.shaped:
            logic.target = replace(target, envelope=logic.envelope(SHAPING[target.kind]))

    def stop(self, logic: ModeLogic, time_s: float) -> None:
        """Stop and hold (ArduPilot's answer to a target it cannot use, and its GUID_TIMEOUT): a shaped target from
        where the flown setpoint can stop within the envelope; any other where its propagation is now."""
        if logic.target.shaped:
            self._shaped_stop(logic, time_s)
        else:
            logic.target = stopped(logic.target, time_s)
            self._new_target()

    def _shaped_stop(self, logic: ModeLogic, time_s: float) -> None:
        """Hold, shaped, at the point where the flown setpoint can stop within the envelope."""
        braking_hold(logic, time_s)
        self._new_target()


def braking_hold(logic: ModeLogic, time_s: float) -> None:
    """Make the target a hold, shaped by the envelope, where the flown setpoint can stop (a pause, a stop)."""
    limits = logic.envelope(SHAPE_POSITION)
    logic.target = replace(hold(_stopping_point(logic, limits), logic.yaw_rad(time_s), time_s), envelope=limits)


def _stopping_point(logic: ModeLogic, limits: np.ndarray) -> np.ndarray:
    """Where the flown setpoint can stop within the envelope ``limits`` (seed frame) [m]."""
    shaped = np.zeros(SHAPED_SIZE)
    shaped[SHAPED_POSITION] = logic.flown[SETPOINT_POSITION]
    shaped[SHAPED_VELOCITY] = logic.flown[SETPOINT_VELOCITY]
    return stopping_point(shaped, limits)
