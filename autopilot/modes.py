"""Flight modes, arming and failsafes: what the autopilot should do, given commands and the clock it is handed.

Pure logic, no I/O and no clock of its own: every call takes the simulation time (and, for the link-loss failsafe, the
wall-clock time of the last message from a ground station). Mode numbers are ArduPilot Copter's.

- disarmed: rotors turn at their minimum speed (the model's rotors never stop or reverse);
- armed on the ground: rotors at IDLE_SPEED, no control, until TAKEOFF (GUIDED only); DISARM_DELAY disarms;
- GUIDED: fly position / velocity / acceleration targets (SET_POSITION_TARGET_*), propagated between messages;
- LOITER, BRAKE: hold the position where the mode was entered;
- LAND: descend at LAND_SPEED from the current position; touchdown disarms;
- TAKEOFF (command 22, GUIDED, armed, on the ground): climb at 1 m/s to the requested altitude and hold;
- failsafes: no message from the ground station for FS_GCS_TIMEOUT wall-clock seconds while flying → LAND;
  a GUIDED target with velocity or acceleration not renewed for FS_TGT_TIMEOUT sim seconds → BRAKE.

Positions are in the seed frame (Z up, origin at home on the ground).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from autopilot.setpoint import SETPOINT_SIZE


class Mode(IntEnum):
    """ArduPilot Copter mode numbers of the modes this autopilot flies."""

    GUIDED = 4
    LOITER = 5
    LAND = 9
    BRAKE = 17


class Motors(IntEnum):
    """What the rotors do this tick."""

    DISARMED = 0  # held at the minimum speed
    IDLE = 1  # armed on the ground: held at IDLE_SPEED
    FLYING = 2  # the autopilot commands them


TAKEOFF_CLIMB_RATE_M_S = 1.0
#: Consecutive acceleration targets closer than this in time give a jerk estimate for the propagation [s].
JERK_ESTIMATE_WINDOW_S = 0.5
#: Largest estimated jerk used [m/s³]; a step in the acceleration target is not turned into a jerk spike.
JERK_ESTIMATE_MAX_M_S3 = 5.0


@dataclass
class Command:
    """The mode logic's output: the rotor regime and, when flying, the target (flat setpoint valid at
    ``target_time_s``, propagated with its own velocity, acceleration and ``target_jerk`` [m/s³])."""

    motors: Motors
    target: np.ndarray
    target_time_s: float
    target_jerk: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class ModeLogic:
    """The state machine. ``events`` collects human-readable messages (mode changes, failsafes) for STATUSTEXT."""

    land_speed_m_s: float = 0.5
    disarm_delay_s: float = 10.0
    gcs_failsafe: bool = True
    gcs_timeout_s: float = 5.0
    target_timeout_s: float = 3.0
    takeoff_alt_max_m: float = 100.0
    mode: Mode = Mode.LOITER
    armed: bool = False
    flying: bool = False
    events: list[str] = field(default_factory=list)
    _target: np.ndarray = field(default_factory=lambda: np.zeros(SETPOINT_SIZE))
    _target_time_s: float = 0.0
    _target_jerk: np.ndarray = field(default_factory=lambda: np.zeros(3))
    _target_dynamic: bool = False
    _climb_to_m: float = math.nan
    _landed_since_s: float = 0.0
    _failsafe_active: bool = False

    # --- commands ----------------------------------------------------------------------------------------------------

    def arm(self, time_s: float, prearm_failures: list[str], force: bool = False) -> str | None:
        """Arm; returns None on success or the reason it was refused."""
        if self.armed:
            return None
        if self.mode == Mode.LAND:
            return "Arm: not in LAND"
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
        self.mode = new
        self._failsafe_active = False
        if new in (Mode.LOITER, Mode.BRAKE, Mode.GUIDED):
            self._hold(time_s, position_m)
        elif new == Mode.LAND:
            self._start_descent(time_s, position_m)
        self.events.append(f"Mode {new.name}")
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
        self._target_jerk = np.zeros(3)
        self._target = np.zeros(SETPOINT_SIZE)
        self._target[0:3] = position_m
        self._target[5] = TAKEOFF_CLIMB_RATE_M_S
        self._target_time_s = time_s
        self._target_dynamic = False
        self._climb_to_m = altitude_m
        self.events.append(f"Takeoff to {altitude_m:g} m")
        return None

    def land(self, time_s: float, position_m: np.ndarray) -> str | None:
        """Switch to LAND."""
        return self.set_mode(Mode.LAND, time_s, position_m)

    def set_target(self, setpoint: np.ndarray, dynamic: bool, time_s: float) -> str | None:
        """A GUIDED target (flat setpoint, finite); ``dynamic``: it carries velocity or acceleration."""
        if self.mode != Mode.GUIDED:
            return "target ignored: not in GUIDED"
        if not self.flying:
            return "target ignored: not flying (take off first)"
        target = np.asarray(setpoint, dtype=np.float64).reshape(SETPOINT_SIZE)
        if not np.all(np.isfinite(target)):
            return "target refused: not finite"
        # Jerk from two consecutive acceleration targets, so that a streamed curve is propagated without lag.
        interval = time_s - self._target_time_s
        self._target_jerk = np.zeros(3)
        if dynamic and self._target_dynamic and 0.0 < interval <= JERK_ESTIMATE_WINDOW_S:
            jerk = (target[6:9] - self._target[6:9]) / interval
            if np.linalg.norm(jerk) <= JERK_ESTIMATE_MAX_M_S3:
                self._target_jerk = jerk
        self._target = target.copy()
        self._target_time_s = time_s
        self._target_dynamic = dynamic
        self._climb_to_m = math.nan
        return None

    # --- the tick ----------------------------------------------------------------------------------------------------

    def update(self, time_s: float, position_m: np.ndarray, on_ground: bool, gcs_silent_s: float) -> Command:
        """Advance the logic to ``time_s`` [sim s] and return what the rotors and the autopilot should do.
        ``gcs_silent_s``: wall-clock seconds since the last message from the ground station."""
        if not self.armed:
            return Command(Motors.DISARMED, self._target, self._target_time_s)
        if not self.flying:
            if self.disarm_delay_s > 0.0 and time_s - self._landed_since_s > self.disarm_delay_s:
                self._disarm("Disarming: no takeoff")
                return Command(Motors.DISARMED, self._target, self._target_time_s)
            return Command(Motors.IDLE, self._target, self._target_time_s)

        if self.gcs_failsafe and gcs_silent_s > self.gcs_timeout_s and not self._failsafe_active \
                and self.mode != Mode.LAND:
            self.set_mode(Mode.LAND, time_s, position_m)
            self._failsafe_active = True
            self.events.append(f"Failsafe: GCS link lost for {gcs_silent_s:.1f} s, LAND")
        if self.mode == Mode.GUIDED and self._target_dynamic and time_s - self._target_time_s > self.target_timeout_s:
            self.set_mode(Mode.BRAKE, time_s, position_m)
            self.events.append("Failsafe: velocity/acceleration target stale, BRAKE")
        if math.isfinite(self._climb_to_m):
            reached = self._target[2] + self._target[5] * (time_s - self._target_time_s) >= self._climb_to_m
            if reached:
                self._target_jerk = np.zeros(3)
                self._target = np.zeros(SETPOINT_SIZE)
                self._target[0:2] = position_m[0:2]
                self._target[2] = self._climb_to_m
                self._target_time_s = time_s
                self._climb_to_m = math.nan
                self.events.append("Takeoff complete")
        if self.mode == Mode.LAND:
            if on_ground:
                self._disarm("Land complete, disarming")
                return Command(Motors.DISARMED, self._target, self._target_time_s)
        return Command(Motors.FLYING, self._target, self._target_time_s, self._target_jerk)

    def hold_at(self, time_s: float, position_m: np.ndarray, yaw_rad: float = 0.0) -> None:
        """Make the current target a hold at ``position_m`` with yaw ψ = ``yaw_rad`` (start-up, seed frame)."""
        self._hold(time_s, position_m)
        self._target[9] = yaw_rad

    # --- helpers -----------------------------------------------------------------------------------------------------

    def _hold(self, time_s: float, position_m: np.ndarray) -> None:
        self._target_jerk = np.zeros(3)
        self._target = np.zeros(SETPOINT_SIZE)
        self._target[0:3] = position_m
        self._target_time_s = time_s
        self._target_dynamic = False
        self._climb_to_m = math.nan

    def _start_descent(self, time_s: float, position_m: np.ndarray) -> None:
        self._hold(time_s, position_m)
        self._target[5] = -self.land_speed_m_s

    def _disarm(self, message: str) -> None:
        self.armed = False
        self.flying = False
        self._failsafe_active = False
        self.events.append(message)

    @property
    def target(self) -> np.ndarray:
        """The current target (flat setpoint at its own time)."""
        return self._target

    @property
    def target_time_s(self) -> float:
        """When the current target was valid [sim s]."""
        return self._target_time_s
