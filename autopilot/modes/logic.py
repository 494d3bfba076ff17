"""The mode machine: arming, mode changes and the tick, over mode objects (:mod:`autopilot.modes.registry`) and the
monitors (:mod:`autopilot.modes.monitors`), with the settings (:class:`ModeSettings`) apart from the state.

Pure logic, no I/O and no clock of its own: every call takes the simulation time (and, for the link-loss failsafe,
the wall-clock time of the last message from a ground station).

- disarmed: rotors turn at their minimum speed (the model's rotors never stop or reverse);
- armed on the ground: rotors at IDLE_SPEED, no control, until TAKEOFF (GUIDED only) or AUTO; DISARM_DELAY disarms;
  arming is refused in AUTO, AUTO_RTL, RTL and LAND, as ArduPilot's default AUTO_OPTIONS does, and outside an
  enabled fence (:meth:`ModeLogic.fence_failures`);
- the tick (:meth:`ModeLogic.update`) while flying: the monitors in their order, then the mode's own update.

Positions are in the seed frame (Z up, origin at home on the ground). Targets: :mod:`autopilot.targets`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast

import numpy as np

from autopilot.battery import BatteryMonitor
from autopilot.events import Event, EventKind, Refusal, RefusalKind, Severity, invalid, not_now
from autopilot.fence import FenceMonitor, FenceZones, breaches
from autopilot.mission import MissionRunner, MissionStep, WaypointSettings, change_speed, tag_seq
from autopilot.modes.auto import AutoRtl, start_mission_at
from autopilot.modes.common import (
    MISSION_MODES,
    NOT_ARMABLE,
    AutoOptions,
    Command,
    FlightCheck,
    Mode,
    ModeSettings,
    Motors,
    Tick,
)
from autopilot.modes.flight_mode import FlightMode
from autopilot.modes.guided import Guided
from autopilot.modes.monitors import Monitor, battery_failsafe, monitors
from autopilot.modes.registry import flight_modes
from autopilot.setpoint import SETPOINT_SIZE, SETPOINT_YAW
from autopilot.targets import Target, TargetRequest, hold


@dataclass
class ModeLogic:
    """The state machine. ``events`` collects what the operator is told (mode changes, failsafes), typed
    (:mod:`autopilot.events`); the requests return None or a :class:`Refusal`."""

    settings: ModeSettings = field(default_factory=ModeSettings)
    mission: tuple[MissionStep, ...] = ()  # what AUTO flies (seed frame)
    mode: Mode = Mode.LOITER
    armed: bool = False
    flying: bool = False
    landed: bool = True  # the land detector's verdict (EXTENDED_SYS_STATE's ON_GROUND)
    events: list[Event] = field(default_factory=list)
    target: Target = field(default_factory=lambda: hold(np.zeros(3), 0.0, 0.0))  # the target being flown
    flown: np.ndarray = field(default_factory=lambda: np.zeros(SETPOINT_SIZE))  # the setpoint flown last (shaped)
    reached: list[int] = field(default_factory=list)  # mission items reached since last read (MISSION_ITEM_REACHED)
    home_m: np.ndarray = field(default_factory=lambda: np.zeros(3))  # where RTL returns to (seed frame)
    fence_zones: FenceZones = field(default_factory=FenceZones)
    rally_points_m: tuple[tuple[float, float, float], ...] = ()  # where RTL may return instead of home (seed frame)
    fence_monitor: FenceMonitor = field(default_factory=FenceMonitor)
    battery_monitor: BatteryMonitor = field(default_factory=BatteryMonitor)
    runner: MissionRunner | None = None  # what AUTO, AUTO_RTL and RTL fly
    resume_seq: int | None = None  # the item AUTO left unfinished (None: start from the first)
    failsafe_active: bool = False  # a GCS or EKF failsafe acted since the last mode change
    landed_since_s: float = 0.0  # when the rotors last went to idle on the ground (DISARM_DELAY counts from it)
    touched_down: bool = False  # landed by the land detector since arming (DISARM_DELAY's message)
    waypoints: WaypointSettings = field(init=False)  # the settings' speeds, as DO_CHANGE_SPEED left them

    def __post_init__(self) -> None:
        self.waypoints = self.settings.waypoints
        self._modes = flight_modes()
        self._monitors: tuple[Monitor, ...] = monitors()

    def configure(self, settings: ModeSettings, time_s: float | None = None) -> None:
        """New settings (a parameter changed), the state kept; at ``time_s`` [sim s] new WPNAV_* speeds act on the leg
        being flown too, as ArduPilot's AC_WPNav takes WPNAV_SPEED mid-leg."""
        changed = settings.waypoints != self.waypoints
        self.settings, self.waypoints = settings, settings.waypoints
        if changed and time_s is not None and self.flying:
            self.flight_mode.speed_changed(self, time_s)

    @property
    def flight_mode(self) -> FlightMode:
        """The current mode's object."""
        return self._modes[self.mode]

    @property
    def guided(self) -> Guided:
        return cast(Guided, self._modes[Mode.GUIDED])

    # --- arming and modes --------------------------------------------------------------------------------------------

    def arm(
        self, time_s: float, prearm_failures: list[str], force: bool = False, position_m: np.ndarray | None = None
    ) -> Refusal | None:
        """Arm at ``position_m`` (seed frame; needed to start AUTO's mission at once); None on success or the reason it
        was refused. In AUTO only with AUTO_OPTIONS' bit 0; with bit 1 too the mission starts (its first navigation
        command a NAV_TAKEOFF), else it waits for MISSION_START (ArduPilot waits for the throttle or MISSION_START)."""
        if self.armed:
            return None
        options = self.settings.auto_options
        if self.mode in NOT_ARMABLE and not (self.mode == Mode.AUTO and options & AutoOptions.ALLOW_ARMING):
            return not_now(f"Arm: mode {self.mode.name} not armable", Severity.CRITICAL)
        if prearm_failures and not force:
            return not_now("PreArm: " + prearm_failures[0], Severity.CRITICAL)
        self.armed = True
        self.flying = False
        self.touched_down = False
        for monitor in self._monitors:
            monitor.reset()
        self.landed_since_s = time_s
        self.events.append(Event("Arming motors", kind=EventKind.ARMED))
        start_now = self.mode == Mode.AUTO and options & AutoOptions.ALLOW_TAKEOFF_WITHOUT_THROTTLE
        if start_now and position_m is not None and self.flight_mode.refuse(self, time_s, position_m) is None:
            start_mission_at(self, time_s, position_m, None)
        return None

    def disarm(self, force: bool = False) -> Refusal | None:
        """Disarm; refused in flight unless forced."""
        if not self.armed:
            return None
        if self.flying and not force:
            return not_now("Disarm: vehicle is flying (use force)", Severity.CRITICAL)
        self.disarm_now("Disarming motors")
        return None

    def disarm_now(self, message: str) -> None:
        """Disarm, telling the operator ``message`` (a landing, a crash, a command)."""
        self.armed = False
        self.flying = False
        self.resume_seq = None  # Copter resets the mission on disarming
        self.failsafe_active = False
        self.events.append(Event(message, kind=EventKind.DISARMED))

    def set_mode(self, mode: int, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Change mode; returns None or the reason it was refused (nothing changes then)."""
        try:
            new = Mode(int(mode))
        except ValueError:
            return Refusal(RefusalKind.UNSUPPORTED, f"Mode {mode} not supported")
        if new == self.mode:
            return None
        entering = self._modes[new]
        refused = entering.refuse(self, time_s, position_m)
        if refused:
            return refused
        self.flight_mode.exit(self)
        self.mode = new
        self.failsafe_active = False
        self.runner = None
        entering.enter(self, time_s, position_m)
        self.events.append(Event(f"Mode {new.name}", kind=EventKind.MODE_CHANGED))
        return None

    # --- the mission -------------------------------------------------------------------------------------------------

    def start_mission(self, time_s: float, position_m: np.ndarray, seq: int | None = None) -> Refusal | None:
        """MAV_CMD_MISSION_START: AUTO from item ``seq`` (default the first); None or the reason it was refused."""
        if not self.armed:
            return not_now("Mission start: not armed")
        if self.mode not in MISSION_MODES:
            refused = self.set_mode(Mode.AUTO, time_s, position_m)
            if refused:
                return refused
        start_mission_at(self, time_s, position_m, seq)
        return None

    def set_mission_item(self, seq: int, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Fly item ``seq`` next (MISSION_SET_CURRENT): at once in AUTO; None or the reason it was refused."""
        if not any(step.seq == seq for step in self.mission):
            return invalid(f"Mission: no item {seq}")
        if self.mode in MISSION_MODES and self.flying:
            start_mission_at(self, time_s, position_m, seq)
            return None
        self.resume_seq = seq  # where AUTO starts next
        return None

    def mission_changed(self, steps: tuple[MissionStep, ...]) -> None:
        """A new mission list, as AP_Mission takes one (it keeps its command index): while AUTO flies, the item being
        flown is completed and the new list goes on after its sequence number; outside AUTO, AUTO resumes at the same
        sequence number of the new list (from its first item when the list is shorter)."""
        self.mission = steps
        if self.mode in MISSION_MODES and self.runner is not None:
            self.runner.replace(steps)
        elif self.resume_seq is not None and not any(step.seq >= self.resume_seq for step in steps):
            self.resume_seq = None

    @property
    def mission_finished(self) -> bool:
        """AUTO has flown the mission's last item."""
        return self.runner is not None and self.mode in MISSION_MODES and self.runner.finished

    @property
    def mission_current(self) -> int:
        """The mission item AUTO flies (0 when not flying one)."""
        return self.runner.current_seq if self.runner is not None and self.mode in MISSION_MODES else 0

    # --- GUIDED's commands (:mod:`autopilot.modes.guided`) -----------------------------------------------------------

    def takeoff(self, altitude_m: float, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Climb to ``altitude_m`` above home (GUIDED, armed, on the ground)."""
        return self.guided.takeoff(self, altitude_m, time_s, position_m)

    def set_target(
        self, request: TargetRequest, time_s: float, position_m: np.ndarray, velocity_m_s: np.ndarray
    ) -> Refusal | None:
        """A GUIDED target valid at ``time_s`` [sim s] (:meth:`Guided.set_target`)."""
        return self.guided.set_target(self, request, time_s, position_m, velocity_m_s)

    def goto(
        self, position_m: np.ndarray, time_s: float, speed_m_s: float | None = None, yaw_rad: float | None = None
    ) -> Refusal | None:
        """GUIDED: a straight leg to ``position_m`` (seed frame) and a hold there (:meth:`Guided.goto`)."""
        return self.guided.goto(self, position_m, time_s, speed_m_s, yaw_rad)

    def set_yaw(self, yaw_rad: float, time_s: float, rate_rad_s: float) -> Refusal | None:
        """CONDITION_YAW in GUIDED: turn the target to yaw ψ = ``yaw_rad`` [rad] at ``rate_rad_s`` (> 0)."""
        return self.guided.set_yaw(self, yaw_rad, rate_rad_s, time_s)

    def stop(self, time_s: float) -> None:
        """GUIDED: stop and hold (:meth:`Guided.stop`)."""
        self.guided.stop(self, time_s)

    def pause(self, resume: bool, time_s: float) -> Refusal | None:
        """DO_PAUSE_CONTINUE: brake to a hold (``resume`` False) or fly on, where the mode can; None or why not."""
        return self.flight_mode.resume(self, time_s) if resume else self.flight_mode.pause(self, time_s)

    def jump_to_tag(self, tag: int, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """DO_JUMP_TAG: fly on from the first JUMP_TAG ``tag`` (AP_Mission's jump_to_tag: :meth:`set_mission_item`)."""
        seq = tag_seq(self.mission, tag)
        return invalid(f"Mission: no JUMP_TAG {tag}") if seq is None else self.set_mission_item(seq, time_s, position_m)

    def return_path_start(self, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """MAV_CMD_DO_RETURN_PATH_START (:meth:`AutoRtl.return_path_start`)."""
        return cast(AutoRtl, self._modes[Mode.AUTO_RTL]).return_path_start(self, time_s, position_m)

    def land(self, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Switch to LAND."""
        return self.set_mode(Mode.LAND, time_s, position_m)

    def change_speed(self, speed_type: int, speed_m_s: float, time_s: float) -> Refusal | None:
        """DO_CHANGE_SPEED for what follows and the leg being flown (ArduPilot's); None or why it was refused."""
        try:
            self.waypoints = change_speed(self.waypoints, speed_type, speed_m_s)
        except ValueError as error:
            return invalid(str(error))
        self.flight_mode.speed_changed(self, time_s)
        return None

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
            return Command(Motors.DISARMED, self.target)
        if not self.flying:
            self.landed = True
            delay = self.settings.disarm_delay_s
            if delay > 0.0 and time_s - self.landed_since_s > delay:
                self.disarm_now("Disarming: landed" if self.touched_down else "Disarming: no takeoff")
                return Command(Motors.DISARMED, self.target)
            return Command(Motors.IDLE, self.target)
        tick = Tick(time_s, np.asarray(position_m), on_ground, gcs_silent_s, navigation_ratio, flight)
        for monitor in self._monitors:
            ended = monitor.step(self, tick)
            if ended is not None:
                return Command(ended, self.target)
        ended = self.flight_mode.update(self, tick)
        return Command(Motors.FLYING if ended is None else ended, self.target)

    def battery_reading(
        self, voltage_v: float, current_a: float, dt_s: float, time_s: float, position_m: np.ndarray
    ) -> None:
        """A battery reading held for ``dt_s`` ending at ``time_s``: a new LOW or CRITICAL level sends ArduPilot's
        message and, while flying, does what BATT_FS_LOW_ACT / BATT_FS_CRT_ACT say."""
        level = self.battery_monitor.update(self.settings.battery, voltage_v, current_a, dt_s, time_s)
        if level is not None:
            battery_failsafe(self, level, voltage_v, time_s, position_m)

    def take_events(self) -> list[Event]:
        """The events since the last call, in order (the operator is told each once)."""
        events, self.events = self.events, []
        return events

    def take_reached(self) -> list[int]:
        """The mission items reached since the last call (MISSION_ITEM_REACHED)."""
        reached, self.reached = self.reached, []
        return reached

    # --- what the rest reads and sets --------------------------------------------------------------------------------

    def envelope(self, shaping: int) -> np.ndarray:
        """The envelope's limits for ``shaping`` from the speeds flown now (:meth:`ModeSettings.envelope`)."""
        return self.settings.envelope(shaping, self.waypoints)

    def track(self, flown_setpoint: np.ndarray) -> None:
        """The setpoint the autopilot flew on the last tick (the shaped one when shaped): stops begin from it."""
        self.flown = np.array(flown_setpoint, dtype=np.float64)

    def outside_fence(self, position_m: np.ndarray) -> bool:
        """Whether ``position_m`` (seed frame) is outside an enabled fence (a target there is refused)."""
        fence = self.settings.fence
        return fence.enabled and bool(breaches(fence, self.fence_zones, np.asarray(position_m), self.home_m))

    def fence_failures(self, position_m: np.ndarray) -> list[str]:
        """The pre-arm check of an enabled fence: empty, or why arming is refused at ``position_m`` (seed frame)."""
        return ["Fence: vehicle outside fence"] if self.outside_fence(position_m) else []

    def hold_at(self, time_s: float, position_m: np.ndarray, yaw_rad: float = 0.0) -> None:
        """Make the current target a hold at ``position_m`` with yaw ψ = ``yaw_rad`` (start-up, seed frame)."""
        self.target = hold(position_m, yaw_rad, time_s)

    def hold(self, time_s: float, position_m: np.ndarray) -> None:
        """Hold at ``position_m``, keeping the target's yaw."""
        self.hold_at(time_s, position_m, self.yaw_rad(time_s))

    def yaw_rad(self, time_s: float) -> float:
        """The current target's yaw ψ at ``time_s`` [rad] (kept across mode changes)."""
        return float(self.target.sample(time_s)[SETPOINT_YAW])
