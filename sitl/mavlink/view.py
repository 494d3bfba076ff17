"""What telemetry reports, in MAVLink frames and units, at one instant of the vehicle's clock: :class:`VehicleView`,
grouped into the sub-views each family of messages reads. Built once per telemetry round by the process; the derived
forms (Euler angles, quaternion, thrust) are computed on first use, since a round rarely needs them all. Frames: NED
world, FRD body (:mod:`autopilot.frames`); ``*_seed`` fields are in the seed's frames (Z up, FLU).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from autopilot import frames
from autopilot.modes import Mode
from autopilot.navigation_health import TRUTH, NavigationHealth
from sitl.mavlink.fields import wire_int

GPS_SATELLITES = 10  # what the simulated receiver reports while it has a fix


@dataclass(frozen=True)
class Home:
    """Home: latitude, longitude [deg], altitude AMSL [m]; the local origin (on the ground)."""

    lat_deg: float
    lon_deg: float
    alt_m: float

    def to_global(self, north_m: float, east_m: float) -> tuple[float, float]:
        """Flat-earth (latitude, longitude) [deg] of a local NED offset from home."""
        return frames.global_from_local(self.lat_deg, self.lon_deg, north_m, east_m)

    def to_local(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """Local (north, east) [m] of a position, flat earth about home."""
        return frames.local_from_global(self.lat_deg, self.lon_deg, lat_deg, lon_deg)


@dataclass(frozen=True)
class Pose:
    """Position [m] and velocity [m/s] (NED from the local origin), attitude ᵂR (body FLU → world Z up, 3×3) and body
    rates [rad/s, FLU]; the NED forms are derived from them."""

    position_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    rotation_seed: np.ndarray
    body_rate_flu_rad_s: np.ndarray

    @cached_property
    def rpy_ned_rad(self) -> np.ndarray:
        """roll, pitch, yaw (NED/FRD) [rad], yaw in (−π, π]."""
        return frames.euler_seed_to_ned(frames.euler_from_rotation(np.ascontiguousarray(self.rotation_seed)))

    @cached_property
    def quaternion_ned(self) -> np.ndarray:
        """(w, x, y, z), body FRD → NED."""
        return frames.quaternion_seed_to_ned(frames.quaternion_from_rotation(np.ascontiguousarray(self.rotation_seed)))

    @cached_property
    def rates_frd_rad_s(self) -> np.ndarray:
        return frames.body_vector_flu_to_frd(np.asarray(self.body_rate_flu_rad_s))


@dataclass(frozen=True)
class Rotors:
    """Signed rotor speeds ϖ₁..ϖ₄ [rad/s], their limit, and the tilts α₁..α₄ [rad]."""

    speed_rad_s: np.ndarray
    speed_max_rad_s: float
    tilt_rad: np.ndarray

    @cached_property
    def collective_thrust(self) -> float:
        """Σϖᵢ²/(4 ϖ_max²): 0 stopped, 1 every rotor at its limit."""
        w1, w2, w3, w4 = (float(x) for x in self.speed_rad_s)
        return (w1 * w1 + w2 * w2 + w3 * w3 + w4 * w4) / (4.0 * self.speed_max_rad_s**2)


@dataclass(frozen=True)
class TargetView:
    """The propagated target being flown: position [m], velocity [m/s], acceleration [m/s²] (NED), yaw [rad] and yaw
    rate [rad/s] (NED)."""

    position_ned_m: np.ndarray
    velocity_ned_m_s: np.ndarray
    accel_ned_m_s2: np.ndarray
    yaw_ned_rad: float = 0.0
    yaw_rate_ned_rad_s: float = 0.0


@dataclass(frozen=True)
class ControlView:
    """The autopilot's own figures: the decoupler's desired (φ_d, θ_d) and ψ_d (seed convention) [rad], the scaled
    determinant of A (1 at the nominal hover), the gait phase (0..1) and the target."""

    desired_rpy_seed_rad: np.ndarray
    decoupling_det: float
    gait_phase: float
    target: TargetView


@dataclass(frozen=True)
class StatusView:
    """Mode and arming, the pre-arm verdict, the system id, the achieved speedup (sim s per wall s) and whether the
    arming checks are on (ARMING_CHECK ≠ 0: the verdict is meaningful)."""

    mode: Mode
    armed: bool
    flying: bool
    prearm_ok: bool
    system_id: int
    achieved_speedup: float = 0.0
    arming_checks: bool = True


@dataclass(frozen=True)
class MissionView:
    """The current item (0: home), the items stored (home included), whether AUTO flies it or has finished it."""

    current: int = 0
    count: int = 1
    active: bool = False
    finished: bool = False


@dataclass(frozen=True)
class BatteryView:
    """The pack: terminal voltage [V], current [A], charge [mAh] and energy [J] used, remaining [%], failsafe level
    (:class:`autopilot.battery.BatteryLevel`)."""

    voltage_v: float = 12.6
    current_a: float = 0.0
    consumed_mah: float = 0.0
    consumed_j: float = 0.0
    remaining_pct: int = 100
    level: int = 0


@dataclass(frozen=True)
class FenceView:
    """FENCE_ENABLE, the fence types breached now (:class:`autopilot.fence.FenceType` bits), breaches so far and the
    time of the last [ms, vehicle clock]."""

    enabled: bool = False
    breached: int = 0
    breach_count: int = 0
    breach_time_ms: int = 0


@dataclass(frozen=True)
class NavigationView:
    """The navigation filter's health record (:mod:`autopilot.navigation_health`, the one every check and message
    reads) and its sensors: the last readings (``autopilot.estimator.MEASUREMENT`` layout; None on truth) and the
    GPS's satellites."""

    health: NavigationHealth = TRUTH
    measurement: np.ndarray | None = None
    gps_satellites: int = GPS_SATELLITES
    vibration_m_s2: float = 0.0  # the IMU's motor vibration now, 1σ per axis (SIM_ACC1_RND · throttle / √3)


@dataclass(frozen=True)
class VehicleView:
    """The vehicle at one instant: ``pose`` is what the autopilot knows (its filter's estimate on the EKF, the truth
    otherwise), ``truth`` the simulator's (SIMSTATE, SIM_STATE); ``home`` the local origin, ``home_ned_m`` where RTL
    returns to."""

    time_s: float  # sim time since boot [s]
    wall_unix_us: int  # wall clock [µs since 1970] (SYSTEM_TIME, HOME_POSITION)
    pose: Pose
    truth: Pose
    rotors: Rotors
    control: ControlView
    status: StatusView
    home: Home
    home_ned_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mission: MissionView = field(default_factory=MissionView)
    battery: BatteryView = field(default_factory=BatteryView)
    fence: FenceView = field(default_factory=FenceView)
    navigation: NavigationView = field(default_factory=NavigationView)
    rc_us: np.ndarray | None = None  # the RC channels the autopilot reads [µs] (RC_CHANNELS); None: no RC input

    @property
    def time_boot_ms(self) -> int:
        """The vehicle's clock on the wire [ms]."""
        return wire_int(self.time_s * 1000.0)
