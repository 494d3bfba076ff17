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
- the envelope: every GUIDED target carries the limits of :mod:`autopilot.envelope` (WPNAV_*, ANGLE_MAX) for its
  sub-mode, and the closed loop shapes it; a stop holds, shaped, at the stopping point of the setpoint flown last
  (:meth:`ModeLogic.track`);
- land detector: flying, in ground contact, descending under ``LANDED_SPEED_M_S`` with the flown setpoint at the
  ground, for ``LANDED_S`` → landed (EXTENDED_SYS_STATE ON_GROUND); in GUIDED the rotors then go to idle and
  DISARM_DELAY disarms ("Disarming: landed"); LAND, AUTO and RTL disarm at touchdown, as ArduPilot's;
- crash check (FS_CRASH_CHECK, ArduPilot's crash_check): an attitude error above 30° for 2 s while flying and not
  landed, or an impact (ground contact faster than ``IMPACT_SPEED_M_S`` down or leaning past ``IMPACT_LEAN_RAD``),
  disarms with "Crash: Disarming";
- failsafes: the navigation filter's variance ratio above FS_EKF_THRESH while flying (FS_EKF_ACTION): LAND, as
  ArduPilot's EKF failsafe; no heartbeat from SYSID_MYGCS for FS_GCS_TIMEOUT wall-clock seconds while flying, once
  one was heard: what FS_GCS_ENABLE says (:class:`GcsFailsafe`); a GUIDED velocity or acceleration target not renewed
  for GUID_TIMEOUT sim seconds stops from where it is (a position + velocity target keeps its position) and holds,
  staying in GUIDED (ArduPilot's ModeGuided timeout).

Positions are in the seed frame (Z up, origin at home on the ground). Targets: :mod:`autopilot.targets`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum

import numpy as np

from autopilot.battery import BatteryAction, BatteryLevel, BatteryMonitor, BatterySettings
from autopilot.envelope import (
    SHAPE_ACCELERATION,
    SHAPE_POSITION,
    SHAPE_VELOCITY,
    SHAPED_POSITION,
    SHAPED_SIZE,
    SHAPED_VELOCITY,
    envelope_limits,
    stopping_point,
)
from autopilot.events import Event, EventKind, Refusal, RefusalKind, Severity, invalid, not_now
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
from autopilot.setpoint import SETPOINT_POSITION, SETPOINT_SIZE, SETPOINT_VELOCITY, SETPOINT_YAW
from autopilot.targets import (
    TIMED_KINDS,
    Target,
    TargetKind,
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
    AUTO_RTL = 27  # AUTO flying the mission's landing sequence, from its DO_LAND_START


#: The modes that fly the stored mission.
MISSION_MODES = frozenset({Mode.AUTO, Mode.AUTO_RTL})


#: Modes the vehicle cannot be armed in (ArduPilot Copter with its default AUTO_OPTIONS).
NOT_ARMABLE = frozenset({Mode.AUTO, Mode.AUTO_RTL, Mode.RTL, Mode.LAND})


class Motors(IntEnum):
    """What the rotors do this tick."""

    DISARMED = 0  # held at the minimum speed
    IDLE = 1  # armed on the ground: held at IDLE_SPEED
    FLYING = 2  # the autopilot commands them


TAKEOFF_CLIMB_RATE_M_S = 1.0

#: How each GUIDED sub-mode is shaped by the envelope (:mod:`autopilot.envelope`).
SHAPING: dict[TargetKind, int] = {
    TargetKind.HOLD: SHAPE_POSITION,
    TargetKind.POSITION: SHAPE_POSITION,
    TargetKind.POS_VEL: SHAPE_POSITION,
    TargetKind.VEL: SHAPE_VELOCITY,
    TargetKind.ACCEL: SHAPE_ACCELERATION,
}


class GcsFailsafe(IntEnum):
    """FS_GCS_ENABLE, ArduPilot Copter's values; what this vehicle lacks falls back as ArduPilot does without it."""

    DISABLED = 0
    RTL = 1
    CONTINUE_MISSION = 2  # removed from ArduPilot 4.0 on: RTL
    SMARTRTL_OR_RTL = 3  # no SmartRTL here: RTL
    SMARTRTL_OR_LAND = 4  # no SmartRTL here: LAND
    LAND = 5
    AUTO_DO_LAND_START_OR_RTL = 6  # AUTO_RTL with a DO_LAND_START in the mission, else RTL
    BRAKE_OR_LAND = 7  # BRAKE (the vehicle always has a position)


#: The mode each FS_GCS_ENABLE value switches to.
GCS_FAILSAFE_MODE: dict[GcsFailsafe, Mode] = {
    GcsFailsafe.RTL: Mode.RTL,
    GcsFailsafe.CONTINUE_MISSION: Mode.RTL,
    GcsFailsafe.SMARTRTL_OR_RTL: Mode.RTL,
    GcsFailsafe.SMARTRTL_OR_LAND: Mode.LAND,
    GcsFailsafe.LAND: Mode.LAND,
    GcsFailsafe.AUTO_DO_LAND_START_OR_RTL: Mode.AUTO_RTL,  # RTL without a landing sequence
    GcsFailsafe.BRAKE_OR_LAND: Mode.BRAKE,
}

#: Crash check (ArduPilot's crash_check.cpp): an attitude error above this for ``CRASH_CHECK_S`` while flying (not
#: landed) disarms, unless the vehicle accelerates by more than ``CRASH_CHECK_ACCEL_M_S2`` (it is still flying).
CRASH_ANGLE_ERROR_RAD = math.radians(30.0)
CRASH_CHECK_S = 2.0
CRASH_CHECK_ACCEL_M_S2 = 3.0
#: An impact: ground contact while flying at a descent faster than this [m/s], or at a lean beyond
#: ``IMPACT_LEAN_RAD``, disarms at once ("Crash: Disarming").
IMPACT_SPEED_M_S = 3.0
IMPACT_LEAN_RAD = math.radians(60.0)
#: Land detector: in contact with the ground and descending no faster than this [m/s] for ``LANDED_S`` [s].
LANDED_SPEED_M_S = 1.0
LANDED_S = 1.0


@dataclass(frozen=True)
class FlightCheck:
    """What the land detector and the crash check read each batch: the angle between the desired and the flown
    attitude [rad], the lean from level [rad] and the descent speed (> 0 down) [m/s]."""

    attitude_error_rad: float
    lean_rad: float
    descent_speed_m_s: float


@dataclass
class Command:
    """The mode logic's output: the rotor regime and, when flying, the target to follow."""

    motors: Motors
    target: Target


@dataclass
class ModeLogic:
    """The state machine. ``events`` collects what the operator is told (mode changes, failsafes), typed
    (:mod:`autopilot.events`); the requests return None or a :class:`Refusal`."""

    disarm_delay_s: float = 10.0
    gcs_failsafe: GcsFailsafe = GcsFailsafe.DISABLED
    gcs_timeout_s: float = 5.0
    target_timeout_s: float = 3.0
    takeoff_alt_max_m: float = 100.0
    mode: Mode = Mode.LOITER
    armed: bool = False
    flying: bool = False
    events: list[Event] = field(default_factory=list)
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
    angle_max_rad: float = math.radians(30.0)  # ANGLE_MAX: the envelope's lean limit
    accel_z_m_s2: float = 1.0  # WPNAV_ACCEL_Z
    gravity_m_s2: float = 9.80665
    crash_check: bool = True  # FS_CRASH_CHECK
    landed: bool = True  # the land detector's verdict (EXTENDED_SYS_STATE's ON_GROUND)
    flown: np.ndarray = field(default_factory=lambda: np.zeros(SETPOINT_SIZE))  # the setpoint flown last (shaped)
    _runner: MissionRunner | None = None
    mission_restart: bool = False  # MIS_RESTART: 0 (False) resumes AUTO at the item it left, 1 restarts the mission
    _resume_seq: int | None = None  # the item AUTO left unfinished (None: start from the first)
    _crash_since_s: float = math.nan
    _contact_since_s: float = math.nan
    _touched_down: bool = False  # landed by the land detector since arming (DISARM_DELAY's message)

    # --- commands ----------------------------------------------------------------------------------------------------

    def arm(self, time_s: float, prearm_failures: list[str], force: bool = False) -> Refusal | None:
        """Arm; returns None on success or the reason it was refused."""
        if self.armed:
            return None
        if self.mode in NOT_ARMABLE:
            return not_now(f"Arm: mode {self.mode.name} not armable", Severity.CRITICAL)
        if prearm_failures and not force:
            return not_now("PreArm: " + prearm_failures[0], Severity.CRITICAL)
        self.armed = True
        self.flying = False
        self._touched_down = False
        self._crash_since_s = self._contact_since_s = math.nan
        self._landed_since_s = time_s
        self.events.append(Event("Arming motors", kind=EventKind.ARMED))
        return None

    def disarm(self, force: bool = False) -> Refusal | None:
        """Disarm; refused in flight unless forced."""
        if not self.armed:
            return None
        if self.flying and not force:
            return not_now("Disarm: vehicle is flying (use force)", Severity.CRITICAL)
        self._disarm("Disarming motors")
        return None

    def set_mode(self, mode: int, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Change mode; returns None or the reason it was refused."""
        try:
            new = Mode(int(mode))
        except ValueError:
            return Refusal(RefusalKind.UNSUPPORTED, f"Mode {mode} not supported")
        if new == self.mode:
            return None
        if new == Mode.AUTO:
            refused = self._auto_refusal()
            if refused:
                return refused
        landing_seq = None
        if new == Mode.AUTO_RTL:  # ArduPilot's jump_to_landing_sequence_auto_RTL
            landing_seq = MissionRunner(self.mission, self.waypoints).landing_sequence_seq(position_m)
            if landing_seq is None:
                return not_now("Mode change to AUTO RTL failed: No landing sequence found", Severity.WARNING)
            if not self.flying:
                return not_now("Mode change to AUTO RTL failed: not flying", Severity.WARNING)
        if self.mode in MISSION_MODES and self._runner is not None:  # leaving AUTO: where to resume (AP_Mission)
            self._resume_seq = None if self._runner.finished else self._runner.current_seq
        self.mode = new
        self._failsafe_active = False
        self._runner = None
        if new == Mode.GUIDED and self.flying:  # brake within the envelope from the setpoint being flown
            self._shaped_stop(time_s)
        elif new in (Mode.LOITER, Mode.BRAKE, Mode.GUIDED):
            self._hold(time_s, position_m)
        elif new == Mode.LAND:
            self._target = moving(
                position_m, np.array([0.0, 0.0, -self.waypoints.land_speed_m_s]), self._yaw(time_s), time_s
            )
            self._climb_to_m = math.nan
        elif new == Mode.AUTO:  # AP_Mission::start_or_resume: resume unless MIS_RESTART or nothing to resume
            self._start_mission(time_s, position_m, None if self.mission_restart else self._resume_seq)
        elif new == Mode.AUTO_RTL:
            self._start_mission(time_s, position_m, landing_seq)
            self.events.append(Event("Landing sequence start"))
        elif new == Mode.RTL and self.flying:
            self._hold(time_s, position_m)
            self._runner = MissionRunner(
                (MissionStep(0, NavCommand.RETURN_TO_LAUNCH),), self._rtl_settings(), self.home_m, announce=False
            )
            self._runner.start(time_s, self._target)
        self.events.append(Event(f"Mode {new.name}", kind=EventKind.MODE_CHANGED))
        return None

    def start_mission(self, time_s: float, position_m: np.ndarray, seq: int | None = None) -> Refusal | None:
        """MAV_CMD_MISSION_START: AUTO from item ``seq`` (default the first); None or the reason it was refused."""
        if not self.armed:
            return not_now("Mission start: not armed")
        if self.mode not in MISSION_MODES:
            refused = self.set_mode(Mode.AUTO, time_s, position_m)
            if refused:
                return refused
        return self._start_mission(time_s, position_m, seq)

    def set_mission_item(self, seq: int, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Fly item ``seq`` next (MISSION_SET_CURRENT): at once in AUTO; None or the reason it was refused."""
        if not any(step.seq == seq for step in self.mission):
            return invalid(f"Mission: no item {seq}")
        if self.mode in MISSION_MODES and self.flying:
            return self._start_mission(time_s, position_m, seq)
        self._resume_seq = seq  # where AUTO starts next
        return None

    def mission_changed(self, steps: tuple[MissionStep, ...]) -> None:
        """A new mission list, as AP_Mission takes one (it keeps its command index): while AUTO flies, the item being
        flown is completed and the new list goes on after its sequence number; outside AUTO, AUTO resumes at the same
        sequence number of the new list (from its first item when the list is shorter)."""
        self.mission = steps
        if self.mode in MISSION_MODES and self._runner is not None:
            self._runner.replace(steps)
        elif self._resume_seq is not None and not any(step.seq >= self._resume_seq for step in steps):
            self._resume_seq = None

    @property
    def mission_finished(self) -> bool:
        """AUTO has flown the mission's last item."""
        return self._runner is not None and self.mode in MISSION_MODES and self._runner.finished

    @property
    def mission_current(self) -> int:
        """The mission item AUTO flies (0 when not flying one)."""
        return self._runner.current_seq if self._runner is not None and self.mode in MISSION_MODES else 0

    def battery_reading(
        self, voltage_v: float, current_a: float, dt_s: float, time_s: float, position_m: np.ndarray
    ) -> None:
        """A battery reading held for ``dt_s`` ending at ``time_s``: a new LOW or CRITICAL level sends ArduPilot's
        message and, while flying, does what BATT_FS_LOW_ACT / BATT_FS_CRT_ACT say."""
        level = self.battery_monitor.update(self.battery_settings, voltage_v, current_a, dt_s, time_s)
        if level is None:
            return
        name = "low" if level == BatteryLevel.LOW else "critical"
        self.events.append(
            Event(
                f"Battery 1 is {name} {voltage_v:.2f}V used {self.battery_monitor.consumed_mah:.0f} mAh",
                kind=EventKind.BATTERY,
            )
        )
        action = (
            self.battery_settings.low_action if level == BatteryLevel.LOW else self.battery_settings.critical_action
        )
        if not self.flying or action == BatteryAction.NONE or self.mode == Mode.LAND:
            return
        if action in (BatteryAction.LAND, BatteryAction.TERMINATE):
            self.set_mode(Mode.LAND, time_s, position_m)
        elif action == BatteryAction.BRAKE_OR_LAND:
            self.set_mode(Mode.BRAKE, time_s, position_m)
        elif action == BatteryAction.AUTO_DO_LAND_START_OR_RTL:
            self._auto_rtl_or_rtl(time_s, position_m)
        elif self.mode != Mode.RTL:
            self.set_mode(Mode.RTL, time_s, position_m)
        self.events.append(Event(f"Battery failsafe: {Mode(self.mode).name}", Severity.WARNING, EventKind.FAILSAFE))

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

    def _auto_rtl_or_rtl(self, time_s: float, position_m: np.ndarray) -> None:
        """The failsafes' "Auto DO_LAND_START or RTL": the landing sequence when the mission has one, else RTL."""
        if self.mode not in (Mode.AUTO_RTL, Mode.RTL) and self.set_mode(Mode.AUTO_RTL, time_s, position_m) is not None:
            self.set_mode(Mode.RTL, time_s, position_m)

    def _auto_refusal(self) -> Refusal | None:
        navigation = [step for step in self.mission if step.command in NAVIGATION]
        if not navigation:
            return not_now("Mode AUTO: no mission")
        if self.armed and not self.flying and navigation[0].command != NavCommand.TAKEOFF:
            return not_now("Mode AUTO: on the ground the mission must start with NAV_TAKEOFF")
        return None

    def _start_mission(self, time_s: float, position_m: np.ndarray, seq: int | None) -> Refusal | None:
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

    def takeoff(self, altitude_m: float, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Climb to ``altitude_m`` above home (GUIDED, armed, on the ground)."""
        if not (math.isfinite(altitude_m) and 0.0 < altitude_m <= self.takeoff_alt_max_m):
            return invalid(f"Takeoff: altitude must be in (0, {self.takeoff_alt_max_m:g}] m")
        if self.mode != Mode.GUIDED:
            return not_now("Takeoff: not in GUIDED")
        if not self.armed:
            return not_now("Takeoff: not armed")
        if self.flying:
            return not_now("Takeoff: already flying")
        self.flying = True
        self._target = moving(position_m, np.array([0.0, 0.0, TAKEOFF_CLIMB_RATE_M_S]), self._yaw(time_s), time_s)
        self._climb_to_m = altitude_m
        self.events.append(Event(f"Takeoff to {altitude_m:g} m", kind=EventKind.TAKEOFF_STARTED))
        return None

    def land(self, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Switch to LAND."""
        return self.set_mode(Mode.LAND, time_s, position_m)

    def set_target(
        self, request: TargetRequest, time_s: float, position_m: np.ndarray, velocity_m_s: np.ndarray
    ) -> Refusal | None:
        """A GUIDED target valid at ``time_s`` [sim s]; ``position_m``, ``velocity_m_s``: the vehicle's (seed frame).
        Returns None or the reason it was ignored or refused (the current target is kept)."""
        if self.mode != Mode.GUIDED:
            return not_now("target ignored: not in GUIDED")
        if not self.flying:
            return not_now("target ignored: not flying (take off first)")
        if request.position_m is not None and self.outside_fence(request.position_m):
            return invalid("target refused: outside the fence")
        try:
            target = next_target(self._target, request, time_s, position_m, velocity_m_s, self.target_timeout_s)
        except ValueError as error:
            return invalid(f"{error}")
        if target.kind == TargetKind.HOLD:  # a request ArduPilot answers with "stop"
            self.stop(time_s)
            return None
        self._target = replace(target, envelope=self.envelope(SHAPING[target.kind]))
        self._climb_to_m = math.nan
        return None

    def envelope(self, shaping: int) -> np.ndarray:
        """The envelope's limits (:mod:`autopilot.envelope`) for ``shaping`` from WPNAV_* and ANGLE_MAX."""
        w = self.waypoints
        return envelope_limits(
            shaping,
            w.speed_m_s,
            w.speed_up_m_s,
            w.speed_down_m_s,
            w.accel_m_s2,
            self.accel_z_m_s2,
            self.angle_max_rad,
            self.gravity_m_s2,
        )

    def track(self, flown_setpoint: np.ndarray) -> None:
        """The setpoint the autopilot flew on the last tick (the shaped one when shaped): stops begin from it."""
        self.flown = np.array(flown_setpoint, dtype=np.float64)

    def outside_fence(self, position_m: np.ndarray) -> bool:
        """Whether ``position_m`` (seed frame) is outside an enabled fence (a target there is refused)."""
        return self.fence.enabled and bool(breaches(self.fence, self.fence_zones, np.asarray(position_m), self.home_m))

    def _stopping_point(self, limits: np.ndarray) -> np.ndarray:
        """Where the flown setpoint can stop within the envelope ``limits`` (seed frame) [m]."""
        shaped = np.zeros(SHAPED_SIZE)
        shaped[SHAPED_POSITION] = self.flown[SETPOINT_POSITION]
        shaped[SHAPED_VELOCITY] = self.flown[SETPOINT_VELOCITY]
        return stopping_point(shaped, limits)

    def _shaped_stop(self, time_s: float) -> None:
        """Hold, shaped, at the point where the flown setpoint can stop within the envelope."""
        limits = self.envelope(SHAPE_POSITION)
        self._target = replace(hold(self._stopping_point(limits), self._yaw(time_s), time_s), envelope=limits)
        self._climb_to_m = math.nan

    def goto(
        self, position_m: np.ndarray, time_s: float, speed_m_s: float | None = None, yaw_rad: float | None = None
    ) -> Refusal | None:
        """GUIDED: fly a straight leg to ``position_m`` (seed frame) at ``speed_m_s`` (default WPNAV_SPEED) and hold
        there (DO_REPOSITION, MAVProxy's ``guided``); None or the reason it was refused."""
        if self.mode != Mode.GUIDED:
            return not_now("goto ignored: not in GUIDED")
        if not self.flying:
            return not_now("goto ignored: not flying (take off first)")
        end = np.array(position_m, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(end)) or np.any(np.abs(end) > 1e6):
            return invalid("goto refused: position not finite or absurd")
        end[2] = max(end[2], 0.0)
        start = self._target.sample(time_s)
        if self._target.shaped:  # from where the shaped setpoint can stop, not where the raw target has got to
            start[SETPOINT_POSITION] = self._stopping_point(self._target.envelope)
        yaw = float(start[SETPOINT_YAW]) if yaw_rad is None else yaw_rad
        speed = leg_speed(start[0:3], end, speed_m_s or self.waypoints.speed_m_s, self.waypoints)
        self._target = leg(start[0:3], end, yaw, time_s, speed, self.waypoints.accel_m_s2)
        self._climb_to_m = math.nan
        return None

    def change_speed(self, speed_type: int, speed_m_s: float) -> Refusal | None:
        """DO_CHANGE_SPEED for what follows (GUIDED gotos, the mission, RTL); None or the reason it was refused."""
        try:
            self.waypoints = change_speed(self.waypoints, speed_type, speed_m_s)
            if self._runner is not None:
                self._runner.settings = change_speed(self._runner.settings, speed_type, speed_m_s)
        except ValueError as error:
            return invalid(str(error))
        return None

    def set_yaw(self, yaw_rad: float, time_s: float) -> Refusal | None:
        """CONDITION_YAW in GUIDED: turn the target to yaw ψ = ``yaw_rad`` [rad] (at once: no turn rate)."""
        if self.mode != Mode.GUIDED or not self.flying:
            return not_now("CONDITION_YAW ignored: not flying in GUIDED")
        self._target = with_yaw(self._target, yaw_rad)
        return None

    def stop(self, time_s: float) -> None:
        """Stop and hold (ArduPilot's GUIDED answer to a target it cannot use, and its GUID_TIMEOUT): a shaped target
        from where the flown setpoint can stop within the envelope; any other where its propagation is now."""
        if self._target.shaped:
            self._shaped_stop(time_s)
        else:
            self._target = stopped(self._target, time_s)
            self._climb_to_m = math.nan

    # --- the tick ----------------------------------------------------------------------------------------------------

    def update(
        self,
        time_s: float,
        position_m: np.ndarray,
        on_ground: bool,
        gcs_silent_s: float,
        navigation_ratio: float = 0.0,
        flight: FlightCheck | None = None,
    ) -> Command:
        """Advance the logic to ``time_s`` [sim s] and return what the rotors and the autopilot should do.
        ``gcs_silent_s``: wall-clock seconds since the last heartbeat of the ground station (SYSID_MYGCS; inf when
        none was ever heard: no failsafe then, as ArduPilot); ``navigation_ratio``: the navigation filter's worst 1σ
        over its limit (EKF_STATUS_REPORT's ratios; 0 on truth); ``flight``: what the land detector and the crash
        check read (None: neither runs)."""
        if not self.armed:
            self.landed = on_ground
            return Command(Motors.DISARMED, self._target)
        if not self.flying:
            self.landed = True
            if self.disarm_delay_s > 0.0 and time_s - self._landed_since_s > self.disarm_delay_s:
                self._disarm("Disarming: landed" if self._touched_down else "Disarming: no takeoff")
                return Command(Motors.DISARMED, self._target)
            return Command(Motors.IDLE, self._target)
        if flight is not None and self._check_crash_and_landing(time_s, on_ground, flight):
            return Command(Motors.DISARMED if not self.armed else Motors.IDLE, self._target)

        if (
            self.gcs_failsafe != GcsFailsafe.DISABLED
            and math.isfinite(gcs_silent_s)
            and gcs_silent_s > self.gcs_timeout_s
            and not self._failsafe_active
            and self.mode != Mode.LAND
        ):
            action = GCS_FAILSAFE_MODE[self.gcs_failsafe]
            if action == Mode.AUTO_RTL:
                self._auto_rtl_or_rtl(time_s, position_m)
                action = self.mode
            elif self.mode != action:
                self.set_mode(action, time_s, position_m)
            self._failsafe_active = True
            self.events.append(
                Event(
                    f"GCS Failsafe: link lost for {gcs_silent_s:.1f} s, {action.name}",
                    Severity.WARNING,
                    EventKind.FAILSAFE,
                )
            )
        if (
            self.ekf_failsafe
            and navigation_ratio > self.ekf_threshold
            and not self._failsafe_active
            and self.mode != Mode.LAND
        ):
            self.set_mode(Mode.LAND, time_s, position_m)
            self._failsafe_active = True
            self.events.append(
                Event(
                    f"EKF failsafe: variance {navigation_ratio:.2f} > {self.ekf_threshold:g}, LAND",
                    Severity.WARNING,
                    EventKind.FAILSAFE,
                )
            )
        breached = self.fence_monitor.update(self.fence, self.fence_zones, position_m, self.home_m, time_s)
        self.events.extend(self.fence_monitor.events)
        self.fence_monitor.events.clear()
        if breached and self.mode != Mode.LAND:
            self._fence_action(time_s, position_m)
        if self.mode == Mode.GUIDED and self._target.kind in TIMED_KINDS and self._target.timed_out(time_s):
            if self._target.kind == TargetKind.POS_VEL:  # ArduPilot zeroes velocity and acceleration, keeps position
                self._target = replace(stopped(self._target, time_s), envelope=self.envelope(SHAPE_POSITION))
            else:  # velocity or acceleration: it brakes from where it is
                self.stop(time_s)
            self.events.append(
                Event(
                    f"GUIDED: target not renewed for {self.target_timeout_s:g} s, holding",
                    Severity.WARNING,
                    EventKind.FAILSAFE,
                )
            )
        if math.isfinite(self._climb_to_m) and self._target.sample(time_s)[2] >= self._climb_to_m:
            self._target = hold(np.array([position_m[0], position_m[1], self._climb_to_m]), self._yaw(time_s), time_s)
            self._climb_to_m = math.nan
            self.events.append(Event("Takeoff complete", kind=EventKind.TAKEOFF_COMPLETE))
        if (self.mode in MISSION_MODES or self.mode == Mode.RTL) and self._runner is not None:
            update = self._runner.update(time_s, position_m, on_ground)
            self._target = update.target
            self.events.extend(update.events)
            self.reached.extend(update.reached)
            if update.touched_down:
                self._disarm("Land complete, disarming")
                return Command(Motors.DISARMED, self._target)
        if self.mode == Mode.LAND and on_ground:
            self._disarm("Land complete, disarming")
            return Command(Motors.DISARMED, self._target)
        return Command(Motors.FLYING, self._target)

    def _check_crash_and_landing(self, time_s: float, on_ground: bool, flight: FlightCheck) -> bool:
        """The crash check and the land detector while flying; True when they ended the flight (disarmed, or landed
        in GUIDED: the rotors spool down to idle and DISARM_DELAY counts from now)."""
        impact = on_ground and (flight.descent_speed_m_s > IMPACT_SPEED_M_S or flight.lean_rad > IMPACT_LEAN_RAD)
        if self.crash_check and flight.attitude_error_rad > CRASH_ANGLE_ERROR_RAD and not self.landed:
            if math.isnan(self._crash_since_s):
                self._crash_since_s = time_s
        else:
            self._crash_since_s = math.nan
        crashed = self.crash_check and (impact or time_s - self._crash_since_s >= CRASH_CHECK_S)
        if crashed:
            self._disarm(f"Crash: Disarming: AngErr={math.degrees(flight.attitude_error_rad):.0f}>30")
            self.landed = on_ground
            return True
        if on_ground and flight.descent_speed_m_s <= LANDED_SPEED_M_S and self.flown[SETPOINT_POSITION][2] <= 0.1:
            if math.isnan(self._contact_since_s):
                self._contact_since_s = time_s
        else:
            self._contact_since_s = math.nan
        self.landed = time_s - self._contact_since_s >= LANDED_S
        if self.landed and self.mode == Mode.GUIDED:
            self.flying = False
            self._touched_down = True
            self._landed_since_s = time_s
            self._hold(time_s, np.array([self.flown[0], self.flown[1], 0.0]))
            self.events.append(Event("Land complete", kind=EventKind.LANDED))
            return True
        return False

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
        self._resume_seq = None  # Copter resets the mission on disarming
        self._failsafe_active = False
        self.events.append(Event(message, kind=EventKind.DISARMED))

    @property
    def target(self) -> Target:
        """The target being flown."""
        return self._target
