"""Flight modes, arming and failsafes: what the autopilot should do, given commands and the clock it is handed.

Pure logic, no I/O and no clock of its own: every call takes the simulation time (and, for the link-loss failsafe, the
wall-clock time of the last message from a ground station). Mode numbers are ArduPilot Copter's.

- disarmed: rotors turn at their minimum speed (the model's rotors never stop or reverse);
- armed on the ground: rotors at IDLE_SPEED, no control, until TAKEOFF (GUIDED only); DISARM_DELAY disarms;
- GUIDED: fly position / velocity / acceleration targets (SET_POSITION_TARGET_*), propagated between messages;
- LOITER, BRAKE: hold the position where the mode was entered;
- LAND: descend at LAND_SPEED from the current position; touchdown disarms;
- TAKEOFF (command 22, GUIDED, armed, on the ground): climb at 1 m/s to the requested altitude and hold;
- AUTO: fly the mission (:mod:`autopilot.mission`); entered armed on the ground it takes off when the mission's first
  navigation command is NAV_TAKEOFF (ArduPilot waits for throttle or MISSION_START there; so do we for the latter);
- RTL: climb to RTL_ALT, fly home, land, disarm (:mod:`autopilot.mission`); arming is refused in AUTO and RTL, as
  ArduPilot's default AUTO_OPTIONS does;
- geofence (:mod:`autopilot.fence`, FENCE_*): a new breach while flying acts as FENCE_ACTION says (RTL, LAND or
  BRAKE; report only), with a STATUSTEXT; arming is refused outside an enabled fence;
- battery (:mod:`autopilot.battery`, BATT_*): a LOW or CRITICAL level reached while flying acts as BATT_FS_LOW_ACT
  or BATT_FS_CRT_ACT say (LAND, RTL; none), with ArduPilot's STATUSTEXT;
- failsafes: the navigation filter's variance ratio above FS_EKF_THRESH while flying (FS_EKF_ACTION): LAND, as
  ArduPilot's EKF failsafe; no message from the ground station for FS_GCS_TIMEOUT wall-clock seconds while flying (FS_GCS_ENABLE)
  → LAND; a GUIDED velocity or acceleration target not renewed for GUID_TIMEOUT sim seconds stops where it got to
  and holds, staying in GUIDED (ArduPilot's ModeGuided timeout).

Positions are in the seed frame (Z up, origin at home on the ground). Targets: :mod:`autopilot.targets`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

from autopilot.battery import BatteryAction, BatteryLevel, BatteryMonitor, BatterySettings
from autopilot.fence import FenceAction, FenceMonitor, FenceSettings, FenceType, FenceZones, breaches
from autopilot.mission import (
    NAVIGATION,
    MissionRunner,
    MissionStep,
    NavCommand,
    WaypointSettings,
    change_speed,
    leg_speed,
)
from autopilot.setpoint import SETPOINT_YAW
from autopilot.targets import (
    TIMED_KINDS,
    Target,
    TargetRequest,
    hold,
    leg,
    moving,
    next_target,
    stopped,
    with_yaw,
)


class Mode(IntEnum):
    """ArduPilot Copter mode numbers of the modes this autopilot flies."""

    AUTO = 3
    GUIDED = 4
    LOITER = 5
    RTL = 6
    LAND = 9
    BRAKE = 17


#: Modes the vehicle cannot be armed in (ArduPilot Copter with its default AUTO_OPTIONS).
NOT_ARMABLE = frozenset({Mode.AUTO, Mode.RTL, Mode.LAND})


class Motors(IntEnum):
    """What the rotors do this tick."""

    DISARMED = 0  # held at the minimum speed
    IDLE = 1  # armed on the ground: held at IDLE_SPEED
    FLYING = 2  # the autopilot commands them


TAKEOFF_CLIMB_RATE_M_S = 1.0


@dataclass
class Command:
    """The mode logic's output: the rotor regime and, when flying, the target to follow."""

    motors: Motors
    target: Target


@dataclass
class ModeLogic:
    """The state machine. ``events`` collects human-readable messages (mode changes, failsafes) for STATUSTEXT."""

    disarm_delay_s: float = 10.0
    gcs_failsafe: bool = True
    gcs_timeout_s: float = 5.0
    target_timeout_s: float = 3.0
    takeoff_alt_max_m: float = 100.0
    mode: Mode = Mode.LOITER
    armed: bool = False
    flying: bool = False
    events: list[str] = field(default_factory=list)
    _target: Target = field(default_factory=lambda: hold(np.zeros(3), 0.0, 0.0))
    _climb_to_m: float = math.nan
    _landed_since_s: float = 0.0
    _failsafe_active: bool = False
    ekf_failsafe: bool = True  # FS_EKF_ACTION ≠ 0
    ekf_threshold: float = 0.8  # FS_EKF_THRESH
    mission: tuple[MissionStep, ...] = ()  # what AUTO flies (seed frame)
    waypoints: WaypointSettings = field(default_factory=WaypointSettings)
    reached: list[int] = field(default_factory=list)  # mission items reached since last read (MISSION_ITEM_REACHED)
    home_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # where RTL returns to (seed frame)
    fence: FenceSettings = field(default_factory=FenceSettings)
    fence_zones: FenceZones = field(default_factory=FenceZones)
    fence_monitor: FenceMonitor = field(default_factory=FenceMonitor)
    battery_settings: BatterySettings = field(default_factory=BatterySettings)
    battery_monitor: BatteryMonitor = field(default_factory=BatteryMonitor)
    _runner: MissionRunner | None = None

    # --- commands ----------------------------------------------------------------------------------------------------

    def arm(self, time_s: float, prearm_failures: list[str], force: bool = False) -> str | None:
        """Arm; returns None on success or the reason it was refused."""
        if self.armed:
            return None
        if self.mode in NOT_ARMABLE:
            return f"Arm: mode {self.mode.name} not armable"
        if prearm_failures and not force:
            return "PreArm: " + prearm_failures[0]
        self.armed = True
        self.flying = False
        self._landed_since_s = time_s
        self.events.append("Arming motors")
        return None

    def disarm(self, force: bool = False) -> str | None:
        """Disarm; refused in flight unless forced."""
        if not self.armed:
            return None
        if self.flying and not force:
            return "Disarm: vehicle is flying (use force)"
        self._disarm("Disarming motors")
        return None

    def set_mode(self, mode: int, time_s: float, position_m: np.ndarray) -> str | None:
        """Change mode; returns None or the reason it was refused."""
        try:
            new = Mode(int(mode))
        except ValueError:
            return f"Mode {mode} not supported"
        if new == self.mode:
            return None
        if new == Mode.AUTO:
            refused = self._auto_refusal()
            if refused:
                return refused
        self.mode = new
        self._failsafe_active = False
        self._runner = None
        if new in (Mode.LOITER, Mode.BRAKE, Mode.GUIDED):
            self._hold(time_s, position_m)
        elif new == Mode.LAND:
            self._target = moving(position_m, np.array([0.0, 0.0, -self.waypoints.land_speed_m_s]), self._yaw(time_s), time_s)
            self._climb_to_m = math.nan
        elif new == Mode.AUTO:
            self._start_mission(time_s, position_m, None)
        elif new == Mode.RTL and self.flying:
            self._hold(time_s, position_m)
            self._runner = MissionRunner((MissionStep(0, NavCommand.RETURN_TO_LAUNCH),), self._rtl_settings(),
                                         self.home_m)
            self._runner.start(time_s, self._target)
        self.events.append(f"Mode {new.name}")
        return None

    def start_mission(self, time_s: float, position_m: np.ndarray, seq: int | None = None) -> str | None:
        """MAV_CMD_MISSION_START: AUTO from item ``seq`` (default the first); None or the reason it was refused."""
        if not self.armed:
            return "Mission start: not armed"
        if self.mode != Mode.AUTO:
            refused = self.set_mode(Mode.AUTO, time_s, position_m)
            if refused:
                return refused
        return self._start_mission(time_s, position_m, seq)

    def set_mission_item(self, seq: int, time_s: float, position_m: np.ndarray) -> str | None:
        """Fly item ``seq`` next (MISSION_SET_CURRENT): at once in AUTO; None or the reason it was refused."""
        if not any(step.seq == seq for step in self.mission):
            return f"Mission: no item {seq}"
        if self.mode == Mode.AUTO and self.flying:
            return self._start_mission(time_s, position_m, seq)
        return None

    @property
    def mission_finished(self) -> bool:
        """AUTO has flown the mission's last item."""
        return self._runner is not None and self.mode == Mode.AUTO and self._runner.finished

    @property
    def mission_current(self) -> int:
        """The mission item AUTO flies (0 when not flying one)."""
        return self._runner.current_seq if self._runner is not None and self.mode == Mode.AUTO else 0

    def battery_reading(self, voltage_v: float, current_a: float, dt_s: float, time_s: float,
                        position_m: np.ndarray) -> None:
        """A battery reading held for ``dt_s`` ending at ``time_s``: a new LOW or CRITICAL level sends ArduPilot's
        message and, while flying, does what BATT_FS_LOW_ACT / BATT_FS_CRT_ACT say."""
        level = self.battery_monitor.update(self.battery_settings, voltage_v, current_a, dt_s, time_s)
        if level is None:
            return
        name = "low" if level == BatteryLevel.LOW else "critical"
        self.events.append(f"Battery 1 is {name} {voltage_v:.2f}V used {self.battery_monitor.consumed_mah:.0f} mAh")
        action = (self.battery_settings.low_action if level == BatteryLevel.LOW
                  else self.battery_settings.critical_action)
        if not self.flying or action == BatteryAction.NONE or self.mode == Mode.LAND:
            return
        if action in (BatteryAction.LAND, BatteryAction.TERMINATE):
            self.set_mode(Mode.LAND, time_s, position_m)
        elif self.mode != Mode.RTL:
            self.set_mode(Mode.RTL, time_s, position_m)
        self.events.append(f"Battery failsafe: {Mode(self.mode).name}")

    def fence_failures(self, position_m: np.ndarray) -> list[str]:
        """The pre-arm check of an enabled fence: empty, or why arming is refused at ``position_m`` (seed frame)."""
        if self.fence.enabled and breaches(self.fence, self.fence_zones, position_m, self.home_m):
            return ["Fence: vehicle outside fence"]
        return []

    def _rtl_settings(self) -> WaypointSettings:
        """The waypoint settings with RTL_ALT kept under an enabled maximum-altitude fence (less its margin)."""
        if self.fence.enabled and self.fence.types & FenceType.ALT_MAX:
            ceiling = self.fence.alt_max_m - self.fence.margin_m
            if self.waypoints.rtl_altitude_m > ceiling:
                return replace(self.waypoints, rtl_altitude_m=max(0.0, ceiling))
        return self.waypoints

    def _fence_action(self, time_s: float, position_m: np.ndarray) -> None:
        action = self.fence.action
        if action == FenceAction.REPORT_ONLY:
            return
        if action == FenceAction.LAND:
            self.set_mode(Mode.LAND, time_s, position_m)
        elif action == FenceAction.BRAKE_OR_LAND:
            self.set_mode(Mode.BRAKE, time_s, position_m)
        elif self.mode != Mode.RTL:
            self.set_mode(Mode.RTL, time_s, position_m)

    def _auto_refusal(self) -> str | None:
        navigation = [step for step in self.mission if step.command in NAVIGATION]
        if not navigation:
            return "Mode AUTO: no mission"
        if self.armed and not self.flying and navigation[0].command != NavCommand.TAKEOFF:
            return "Mode AUTO: on the ground the mission must start with NAV_TAKEOFF"
        return None

    def _start_mission(self, time_s: float, position_m: np.ndarray, seq: int | None) -> str | None:
        if not self.armed:
            return None  # AUTO selected on the ground, disarmed: nothing to fly yet (and arming is refused in AUTO)
        if not self.flying:
            self.flying = True  # the first navigation command is a takeoff (checked on entry)
            self._landed_since_s = time_s
        self._hold(time_s, position_m)
        self._climb_to_m = math.nan
        self._runner = MissionRunner(self.mission, self._rtl_settings(), self.home_m)
        self._runner.start(time_s, self._target, seq)
        return None

    def takeoff(self, altitude_m: float, time_s: float, position_m: np.ndarray) -> str | None:
        """Climb to ``altitude_m`` above home (GUIDED, armed, on the ground)."""
        if not (math.isfinite(altitude_m) and 0.0 < altitude_m <= self.takeoff_alt_max_m):
            return f"Takeoff: altitude must be in (0, {self.takeoff_alt_max_m:g}] m"
        if self.mode != Mode.GUIDED:
            return "Takeoff: not in GUIDED"
        if not self.armed:
            return "Takeoff: not armed"
        if self.flying:
            return "Takeoff: already flying"
        self.flying = True
        self._target = moving(position_m, np.array([0.0, 0.0, TAKEOFF_CLIMB_RATE_M_S]), self._yaw(time_s), time_s)
        self._climb_to_m = altitude_m
        self.events.append(f"Takeoff to {altitude_m:g} m")
        return None

    def land(self, time_s: float, position_m: np.ndarray) -> str | None:
        """Switch to LAND."""
        return self.set_mode(Mode.LAND, time_s, position_m)

    def set_target(self, request: TargetRequest, time_s: float, position_m: np.ndarray,
                   velocity_m_s: np.ndarray) -> str | None:
        """A GUIDED target valid at ``time_s`` [sim s]; ``position_m``, ``velocity_m_s``: the vehicle's (seed frame).
        Returns None or the reason it was ignored or refused (the current target is kept)."""
        if self.mode != Mode.GUIDED:
            return "target ignored: not in GUIDED"
        if not self.flying:
            return "target ignored: not flying (take off first)"
        try:
            target = next_target(self._target, request, time_s, position_m, velocity_m_s, self.target_timeout_s)
        except ValueError as error:
            return f"{error}"
        self._target = target
        self._climb_to_m = math.nan
        return None

    def goto(self, position_m: np.ndarray, time_s: float, speed_m_s: float | None = None,
             yaw_rad: float | None = None) -> str | None:
        """GUIDED: fly a straight leg to ``position_m`` (seed frame) at ``speed_m_s`` (default WPNAV_SPEED) and hold
        there (DO_REPOSITION, MAVProxy's ``guided``); None or the reason it was refused."""
        if self.mode != Mode.GUIDED:
            return "goto ignored: not in GUIDED"
        if not self.flying:
            return "goto ignored: not flying (take off first)"
        end = np.array(position_m, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(end)) or np.any(np.abs(end) > 1e6):
            return "goto refused: position not finite or absurd"
        end[2] = max(end[2], 0.0)
        start = self._target.sample(time_s)
        yaw = float(start[SETPOINT_YAW]) if yaw_rad is None else yaw_rad
        speed = leg_speed(start[0:3], end, speed_m_s or self.waypoints.speed_m_s, self.waypoints)
        self._target = leg(start[0:3], end, yaw, time_s, speed, self.waypoints.accel_m_s2)
        self._climb_to_m = math.nan
        return None

    def change_speed(self, speed_type: int, speed_m_s: float) -> str | None:
        """DO_CHANGE_SPEED for what follows (GUIDED gotos, the mission, RTL); None or the reason it was refused."""
        try:
            self.waypoints = change_speed(self.waypoints, speed_type, speed_m_s)
            if self._runner is not None:
                self._runner.settings = change_speed(self._runner.settings, speed_type, speed_m_s)
        except ValueError as error:
            return str(error)
        return None

    def set_yaw(self, yaw_rad: float, time_s: float) -> str | None:
        """CONDITION_YAW in GUIDED: turn the target to yaw ψ = ``yaw_rad`` [rad] (at once: no turn rate)."""
        if self.mode != Mode.GUIDED or not self.flying:
            return "CONDITION_YAW ignored: not flying in GUIDED"
        self._target = with_yaw(self._target, yaw_rad)
        return None

    def stop(self, time_s: float) -> None:
        """Stop the target where its propagation is now and hold there (ArduPilot's GUIDED answer to a target it
        cannot use)."""
        self._target = stopped(self._target, time_s)
        self._climb_to_m = math.nan

    # --- the tick ----------------------------------------------------------------------------------------------------

    def update(self, time_s: float, position_m: np.ndarray, on_ground: bool, gcs_silent_s: float,
               navigation_ratio: float = 0.0) -> Command:
        """Advance the logic to ``time_s`` [sim s] and return what the rotors and the autopilot should do.
        ``gcs_silent_s``: wall-clock seconds since the last message from the ground station; ``navigation_ratio``:
        the navigation filter's worst 1σ over its limit (EKF_STATUS_REPORT's ratios; 0 on truth)."""
        if not self.armed:
            return Command(Motors.DISARMED, self._target)
        if not self.flying:
            if self.disarm_delay_s > 0.0 and time_s - self._landed_since_s > self.disarm_delay_s:
                self._disarm("Disarming: no takeoff")
                return Command(Motors.DISARMED, self._target)
            return Command(Motors.IDLE, self._target)

        if self.gcs_failsafe and gcs_silent_s > self.gcs_timeout_s and not self._failsafe_active \
                and self.mode != Mode.LAND:
            self.set_mode(Mode.LAND, time_s, position_m)
            self._failsafe_active = True
            self.events.append(f"Failsafe: GCS link lost for {gcs_silent_s:.1f} s, LAND")
        if self.ekf_failsafe and navigation_ratio > self.ekf_threshold and not self._failsafe_active \
                and self.mode != Mode.LAND:
            self.set_mode(Mode.LAND, time_s, position_m)
            self._failsafe_active = True
            self.events.append(f"EKF failsafe: variance {navigation_ratio:.2f} > {self.ekf_threshold:g}, LAND")
        breached = self.fence_monitor.update(self.fence, self.fence_zones, position_m, self.home_m, time_s)
        self.events.extend(self.fence_monitor.events)
        self.fence_monitor.events.clear()
        if breached and self.mode != Mode.LAND:
            self._fence_action(time_s, position_m)
        if self.mode == Mode.GUIDED and self._target.kind in TIMED_KINDS and self._target.timed_out(time_s):
            self._target = stopped(self._target, time_s)
            self.events.append(f"GUIDED: target not renewed for {self.target_timeout_s:g} s, holding")
        if math.isfinite(self._climb_to_m):
            if self._target.sample(time_s)[2] >= self._climb_to_m:
                self._target = hold(np.array([position_m[0], position_m[1], self._climb_to_m]), self._yaw(time_s),
                                    time_s)
                self._climb_to_m = math.nan
                self.events.append("Takeoff complete")
        if self.mode in (Mode.AUTO, Mode.RTL) and self._runner is not None:
            update = self._runner.update(time_s, position_m, on_ground)
            self._target = update.target
            self.events.extend(update.events)
            self.reached.extend(update.reached)
            if update.touched_down:
                self._disarm("Land complete, disarming")
                return Command(Motors.DISARMED, self._target)
        if self.mode == Mode.LAND:
            if on_ground:
                self._disarm("Land complete, disarming")
                return Command(Motors.DISARMED, self._target)
        return Command(Motors.FLYING, self._target)

    def hold_at(self, time_s: float, position_m: np.ndarray, yaw_rad: float = 0.0) -> None:
        """Make the current target a hold at ``position_m`` with yaw ψ = ``yaw_rad`` (start-up, seed frame)."""
        self._target = hold(position_m, yaw_rad, time_s)
        self._climb_to_m = math.nan

    # --- helpers -----------------------------------------------------------------------------------------------------

    def _yaw(self, time_s: float) -> float:
        """The current target's yaw ψ at ``time_s`` [rad] (kept across mode changes)."""
        return float(self._target.sample(time_s)[SETPOINT_YAW])

    def _hold(self, time_s: float, position_m: np.ndarray) -> None:
        self.hold_at(time_s, position_m, self._yaw(time_s))

    def _disarm(self, message: str) -> None:
        self.armed = False
        self.flying = False
        self._failsafe_active = False
        self.events.append(message)

    @property
    def target(self) -> Target:
        """The target being flown."""
        return self._target
