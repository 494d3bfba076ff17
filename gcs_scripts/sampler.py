"""The vehicle's telemetry as recording samples: one row per LOCAL_POSITION_NED, every other stream held at its
latest value (sample and hold), converted to the seed's frames a batch at a time.

Used by ``gcs-fly`` and ``gcs-rerun`` alike, so a recording of either has the same content. Per message only floats
are stored (the hot path at 20,000 messages/s); frames are converted with numpy when a batch is taken.

What each column comes from (see docs/sitl.md, Telemetry):

- position: LOCAL_POSITION_NED; reference: the latest POSITION_TARGET_LOCAL_NED (or the caller's own reference);
- attitude: ATTITUDE; desired attitude: ATTITUDE_TARGET's quaternion;
- rotor speeds and tilts: ACTUATOR_OUTPUT_STATUS.actuator in the layout of `sitl.mavlink.conventions`;
- decoupling determinant and gait phase: NAMED_VALUE_FLOAT ``DET_A`` and ``GAIT_PHASE``; mode: HEARTBEAT.custom_mode.

Beside them, once HOME_POSITION and SIM_STATE have come, the navigation rows (:meth:`TelemetrySampler.take_estimation`):
LOCAL_POSITION_NED and ATTITUDE (what the autopilot knows: its EKF's estimate) against SIM_STATE (the simulator's
truth, made local with home), EKF_STATUS_REPORT's variance ratios, and the health flags EKF_STATUS_REPORT and
SYS_STATUS carry.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from autopilot import frames
from sitl.mavlink.conventions import ACTUATOR, NAMED_DET, NAMED_GAIT_PHASE
from sitl.mavlink.telemetry import health_flags_from_wire
from sitl.recording import EstimationSamples, FlightSamples

EKF_RATIO_NAMES = ("velocity_ratio", "pos_horiz_ratio", "pos_vert_ratio", "compass_ratio")

_ZERO3 = (0.0, 0.0, 0.0)
_LEVEL = (1.0, 0.0, 0.0, 0.0)
_ZERO4 = (0.0, 0.0, 0.0, 0.0)

Vector3 = tuple[float, float, float]
Vector4 = tuple[float, float, float, float]


class _FlightRow(NamedTuple):
    """One row as it comes off the wire (MAVLink frames); a batch of them is decoded column by column by name."""

    time_s: float
    position_ned_m: Vector3
    reference_ned_m: Vector3
    attitude_ned_rad: Vector3
    desired_quaternion_ned: Vector4
    tilt_rad: Vector4
    rotor_speed_rad_s: Vector4
    det: float
    gait_phase: float
    mode: float


class _EstimationRow(NamedTuple):
    """One navigation row: the estimate (LOCAL_POSITION_NED, ATTITUDE) beside the truth (SIM_STATE), MAVLink frames."""

    time_s: float
    estimate_ned_m: Vector3
    truth_ned_m: Vector3
    estimate_attitude_ned_rad: Vector3
    truth_attitude_ned_rad: Vector3
    ekf_ratios: Vector4
    ekf_status_flags: int
    sensors_health: int


def _floats(values: tuple) -> np.ndarray:
    return np.array(values, dtype=np.float64)


class TelemetrySampler:
    """Accumulates rows from the messages of one vehicle (system ``vehicle_system``, component 1).

    ``time_origin_ms``: vehicle time (time_boot_ms) that is t = 0 of the rows [ms]."""

    def __init__(self, time_origin_ms: int = 0, vehicle_system: int | None = None) -> None:
        self.time_origin_ms = time_origin_ms
        self.vehicle_system = vehicle_system
        self.target_ned = _ZERO3
        self.attitude_ned = _ZERO3
        self.desired_quaternion_ned = _LEVEL
        self.rotor_speed = _ZERO4
        self.tilt = _ZERO4
        self.det = 1.0
        self.gait_phase = 0.0
        self.mode = 0.0
        self.last_time_boot_ms = -1
        self._rows: list[_FlightRow] = []
        self.home: tuple[float, float, float] | None = None  # lat, lon [deg], alt [m AMSL]
        self.truth_ned: tuple[float, float, float] | None = None
        self.truth_attitude_ned = _ZERO3
        self.ekf_ratios = _ZERO4
        self.ekf_status_flags = 0  # EKF_STATUS_REPORT.flags
        self.sensors_health = 0  # SYS_STATUS.onboard_control_sensors_health
        self._estimation_rows: list[_EstimationRow] = []

    def __len__(self) -> int:
        return len(self._rows)

    def add(self, message, reference_ned: tuple[float, float, float] | None = None) -> bool:
        """Take one message; a LOCAL_POSITION_NED appends a row (True) with ``reference_ned`` [m, NED] as its
        reference, or the latest target when None."""
        if self.vehicle_system is not None and message.get_srcSystem() != self.vehicle_system:
            return False
        kind = message.get_type()
        if kind == "LOCAL_POSITION_NED":
            self.last_time_boot_ms = message.time_boot_ms
            time_s = (message.time_boot_ms - self.time_origin_ms) * 1e-3
            position = (message.x, message.y, message.z)
            if self.truth_ned is not None:
                self._estimation_rows.append(
                    _EstimationRow(
                        time_s=time_s,
                        estimate_ned_m=position,
                        truth_ned_m=self.truth_ned,
                        estimate_attitude_ned_rad=self.attitude_ned,
                        truth_attitude_ned_rad=self.truth_attitude_ned,
                        ekf_ratios=self.ekf_ratios,
                        ekf_status_flags=self.ekf_status_flags,
                        sensors_health=self.sensors_health,
                    )
                )
            self._rows.append(
                _FlightRow(
                    time_s=time_s,
                    position_ned_m=position,
                    reference_ned_m=self.target_ned if reference_ned is None else reference_ned,
                    attitude_ned_rad=self.attitude_ned,
                    desired_quaternion_ned=self.desired_quaternion_ned,
                    tilt_rad=self.tilt,
                    rotor_speed_rad_s=self.rotor_speed,
                    det=self.det,
                    gait_phase=self.gait_phase,
                    mode=self.mode,
                )
            )
            return True
        if kind == "ATTITUDE":
            self.attitude_ned = (message.roll, message.pitch, message.yaw)
        elif kind == "ATTITUDE_TARGET":
            q = tuple(message.q)
            if 0.5 < q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] < 2.0:  # a unit quaternion (NaN: False)
                self.desired_quaternion_ned = q
        elif kind == "POSITION_TARGET_LOCAL_NED":
            self.target_ned = (message.x, message.y, message.z)
        elif kind == "ACTUATOR_OUTPUT_STATUS":
            actuator = message.actuator
            self.rotor_speed = tuple(actuator[ACTUATOR.rotor_speed.slice])
            self.tilt = tuple(actuator[ACTUATOR.tilt.slice])
        elif kind == "NAMED_VALUE_FLOAT":
            if message.name == NAMED_DET:
                self.det = message.value
            elif message.name == NAMED_GAIT_PHASE:
                self.gait_phase = message.value
        elif kind == "HEARTBEAT" and message.get_srcComponent() == 1:
            self.mode = float(message.custom_mode)
        elif kind == "HOME_POSITION":
            self.home = (message.latitude * 1e-7, message.longitude * 1e-7, message.altitude * 1e-3)
        elif kind == "SIM_STATE" and self.home is not None:
            # lat_int / lon_int (degE7, ~1 cm) where the sender fills them: the float degrees are ~0.4 m coarse
            lat, lon = (
                (message.lat_int * 1e-7, message.lon_int * 1e-7)
                if message.lat_int or message.lon_int
                else (message.lat, message.lon)
            )
            north, east = frames.local_from_global(self.home[0], self.home[1], lat, lon)
            self.truth_ned = (north, east, self.home[2] - message.alt)
            self.truth_attitude_ned = (message.roll, message.pitch, message.yaw)
        elif kind == "EKF_STATUS_REPORT":
            self.ekf_ratios = (
                message.velocity_variance,
                message.pos_horiz_variance,
                message.pos_vert_variance,
                message.compass_variance,
            )
            self.ekf_status_flags = message.flags
        elif kind == "SYS_STATUS":
            self.sensors_health = message.onboard_control_sensors_health
        return False

    def flush(self, recorder) -> None:
        """Log the rows so far to ``recorder`` (flight samples, then the navigation rows) and clear them."""
        samples = self.take()
        if samples is not None:
            recorder.log(samples)
        estimation = self.take_estimation()
        if estimation is not None:
            recorder.log_estimation(estimation)

    def take_estimation(self) -> EstimationSamples | None:
        """The navigation rows so far (estimate beside truth, seed frames; None if there are none); cleared. The
        filter's 1σ is not on the wire: NaN."""
        if not self._estimation_rows:
            return None
        rows, self._estimation_rows = self._estimation_rows, []
        c = _EstimationRow._make(zip(*rows))
        return EstimationSamples(
            time_s=_floats(c.time_s),
            truth_position_m=frames.vector_ned_to_seed(_floats(c.truth_ned_m)),
            estimate_position_m=frames.vector_ned_to_seed(_floats(c.estimate_ned_m)),
            truth_rpy_rad=frames.euler_ned_to_seed(_floats(c.truth_attitude_ned_rad)),
            estimate_rpy_rad=frames.euler_ned_to_seed(_floats(c.estimate_attitude_ned_rad)),
            innovations=_floats(c.ekf_ratios),
            innovation_names=EKF_RATIO_NAMES,
            sigma=np.full((len(rows), 3), np.nan),
            health=_floats(
                [health_flags_from_wire(f, h) for f, h in zip(c.ekf_status_flags, c.sensors_health, strict=True)]
            ),
        )

    def take(self) -> FlightSamples | None:
        """The rows so far as seed-frame samples (None if there are none); the rows are cleared."""
        if not self._rows:
            return None
        rows, self._rows = self._rows, []
        c = _FlightRow._make(zip(*rows))
        desired_q = frames.quaternion_ned_to_seed(_floats(c.desired_quaternion_ned))
        return FlightSamples(
            time_s=_floats(c.time_s),
            position_m=frames.vector_ned_to_seed(_floats(c.position_ned_m)),
            reference_m=frames.vector_ned_to_seed(_floats(c.reference_ned_m)),
            attitude_rpy_rad=frames.euler_ned_to_seed(_floats(c.attitude_ned_rad)),
            desired_rpy_rad=frames.euler_from_quaternion(desired_q),
            tilt_rad=_floats(c.tilt_rad),
            rotor_speed_rad_s=_floats(c.rotor_speed_rad_s),
            decoupling_det=_floats(c.det),
            gait_phase=_floats(c.gait_phase),
            mode=_floats(c.mode),
        )
