"""The mode machine's vocabulary: ArduPilot Copter's mode numbers, the rotor regime, the tick's input and output, and
the settings (built once from the parameters by :func:`autopilot.parameter_table.configure_modes`, frozen, kept
apart from the machine's state)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum, IntFlag

import numpy as np

from autopilot.battery import BatterySettings
from autopilot.envelope import envelope_limits
from autopilot.fence import FenceSettings
from autopilot.mission import WaypointSettings
from autopilot.targets import Target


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


#: Modes the vehicle cannot be armed in (ArduPilot Copter with its default AUTO_OPTIONS; AUTO with its bit 0).
NOT_ARMABLE = frozenset({Mode.AUTO, Mode.AUTO_RTL, Mode.RTL, Mode.LAND})


class AutoOptions(IntFlag):
    """AUTO_OPTIONS' bits that this vehicle acts on (ArduPilot Copter's numbers); the others are stored only."""

    NONE = 0  # ArduPilot's default
    ALLOW_ARMING = 1  # arming is allowed in AUTO
    ALLOW_TAKEOFF_WITHOUT_THROTTLE = 2  # armed in AUTO, the mission starts at once (else at MISSION_START)


class FailsafeOptions(IntFlag):
    """FS_OPTIONS' bits (ArduPilot Copter's numbers): what a failsafe leaves alone. The RC bits and the gripper's are
    stored only (no receiver, no gripper here)."""

    NONE = 0
    RC_CONTINUE_IF_AUTO = 1
    GCS_CONTINUE_IF_AUTO = 2  # a GCS failsafe in AUTO lets the mission fly on
    RC_CONTINUE_IF_GUIDED = 4
    CONTINUE_IF_LANDING = 8  # a GCS or battery failsafe while landing lets the landing go on (as LAND)
    GCS_CONTINUE_IF_PILOT_CONTROL = 16  # ArduPilot's default: a GCS failsafe leaves a pilot's mode (LOITER, BRAKE)
    RELEASE_GRIPPER = 32


#: The modes that are not the autopilot's own (ArduPilot's is_autopilot() false): a pilot flies them.
PILOT_MODES = frozenset({Mode.LOITER, Mode.BRAKE})


class Motors(IntEnum):
    """What the rotors do this tick."""

    DISARMED = 0  # held at the minimum speed
    IDLE = 1  # armed on the ground: held at IDLE_SPEED
    FLYING = 2  # the autopilot commands them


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


@dataclass(frozen=True)
class ModeSettings:
    """What the parameters set for the mode machine, in SI units (the wire's cm, cdeg and ms converted by
    :func:`autopilot.parameter_table.configure_modes`). Applying new settings never touches the machine's state."""

    disarm_delay_s: float = 10.0  # DISARM_DELAY
    gcs_failsafe: GcsFailsafe = GcsFailsafe.DISABLED  # FS_GCS_ENABLE
    gcs_timeout_s: float = 5.0  # FS_GCS_TIMEOUT (wall-clock s)
    target_timeout_s: float = 3.0  # GUID_TIMEOUT (sim s)
    takeoff_alt_max_m: float = 100.0  # TKOFF_ALT_MAX
    ekf_failsafe: bool = True  # FS_EKF_ACTION ≠ 0
    ekf_threshold: float = 0.8  # FS_EKF_THRESH
    crash_check: bool = True  # FS_CRASH_CHECK
    mission_restart: bool = False  # MIS_RESTART: False resumes AUTO at the item it left, True restarts the mission
    auto_options: AutoOptions = AutoOptions.NONE  # AUTO_OPTIONS
    failsafe_options: FailsafeOptions = FailsafeOptions.GCS_CONTINUE_IF_PILOT_CONTROL  # FS_OPTIONS
    rally_include_home: bool = True  # RALLY_INCL_HOME: RTL may choose home when nearer than every rally point
    rally_limit_m: float = 300.0  # RALLY_LIMIT_KM (in m): a rally point farther than this loses to a nearer home
    waypoints: WaypointSettings = field(default_factory=WaypointSettings)  # WPNAV_*, RTL_*, LAND_*, CIRCLE_*
    fence: FenceSettings = field(default_factory=FenceSettings)  # FENCE_*
    battery: BatterySettings = field(default_factory=BatterySettings)  # BATT_*
    angle_max_rad: float = math.radians(30.0)  # ANGLE_MAX: the envelope's lean limit
    accel_z_m_s2: float = 1.0  # WPNAV_ACCEL_Z
    gravity_m_s2: float = 9.80665

    def envelope(self, shaping: int, waypoints: WaypointSettings) -> np.ndarray:
        """The envelope's limits (:mod:`autopilot.envelope`) for ``shaping`` from ``waypoints``' speeds (WPNAV_*, as
        DO_CHANGE_SPEED left them), WPNAV_ACCEL_Z and ANGLE_MAX."""
        w = waypoints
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


@dataclass(frozen=True)
class FlightCheck:
    """What the land detector and the crash check read each batch: the angle between the desired and the flown
    attitude [rad], the lean from level [rad] and the descent speed (> 0 down) [m/s]."""

    attitude_error_rad: float
    lean_rad: float
    descent_speed_m_s: float


@dataclass(frozen=True)
class Tick:
    """One batch's input to the machine: the simulation time [s], the vehicle's position (seed frame) [m], ground
    contact, wall-clock seconds since the ground station's last heartbeat (inf: never heard), the navigation filter's
    worst variance ratio (0 on truth) and what the land detector and crash check read (None: neither runs)."""

    time_s: float
    position_m: np.ndarray
    on_ground: bool
    gcs_silent_s: float
    navigation_ratio: float
    flight: FlightCheck | None


@dataclass
class Command:
    """The mode logic's output: the rotor regime and, when flying, the target to follow."""

    motors: Motors
    target: Target
