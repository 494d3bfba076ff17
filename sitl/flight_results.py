"""What an in-process flight returns: :class:`Flight` (the log, the metric, the guard counters, the filter's end
state), its named log :class:`FlightLog` and the scalar records :class:`FlightOutcome`, :class:`EstimationError`,
:class:`FlightEffort`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.controller import (
    OUT_DESIRED_RPY,
    OUT_DET,
    OUT_INTEGRAL,
    OUT_ROTOR_ACCEL,
)
from autopilot.frames import euler_from_rotation
from autopilot.metrics import TrackingMetrics
from autopilot.navigation import NAV
from autopilot.setpoint import SETPOINT_POSITION, SETPOINT_VELOCITY
from autopilot.singularity import det_polynomial
from autopilot.vehicle_parameters import VehicleParameters
from sitl.estimation_consistency import inside_fraction, navigation_nees
from sitl.loop_types import LoopLog
from sitl.physics import (
    BODY_RATE,
    POSITION,
    ROTATION,
    ROTOR_SPEED,
    VELOCITY,
)
from sitl.plant import VehicleState


@dataclass(frozen=True)
class FlightLog:
    """A flight sampled at ``log_rate_hz`` (seed frames: world Z up, body FLU; angles φ, θ, ψ of Rz·Ry·Rx).

    Per row: ``time_s``; ``position_m``, ``velocity_m_s`` (world); ``attitude_rpy_rad``; ``body_rate_rad_s``;
    ``rotor_speed_rad_s`` (signed); ``setpoint_position_m``, ``setpoint_velocity_m_s``; ``tilt_rad`` α;
    ``rotor_accel_rad_s2`` U; ``desired_rpy_rad`` (φ_d, θ_d, ψ_d); ``decoupling_det`` the signed determinant of the
    decoupling matrix with its rows scaled by their nominal-hover norms (1 at the nominal hover, 0: singular);
    ``det_polynomial`` P(α, φ, θ) of docs/model.md §5
    (4 at α = 0 and level); ``position_error_m`` ‖P − P_ref‖; ``rotation`` the true R (rows, 3, 3); ``nav_*`` the
    navigation state the autopilot flew on (the estimate with ``nav="ekf"``, the truth otherwise); ``nav_bias`` and
    ``true_bias`` the IMU biases, estimated and simulated.
    """

    time_s: np.ndarray
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    attitude_rpy_rad: np.ndarray
    body_rate_rad_s: np.ndarray
    rotor_speed_rad_s: np.ndarray
    setpoint_position_m: np.ndarray
    setpoint_velocity_m_s: np.ndarray
    tilt_rad: np.ndarray
    rotor_accel_rad_s2: np.ndarray
    desired_rpy_rad: np.ndarray
    decoupling_det: np.ndarray
    det_polynomial: np.ndarray
    position_error_m: np.ndarray
    rotation: np.ndarray
    nav_position_m: np.ndarray
    nav_velocity_m_s: np.ndarray
    nav_rotation: np.ndarray
    nav_bias: np.ndarray  # (rows, 6): the filter's gyro [rad/s] and accelerometer [m/s²] biases (zeros on truth)
    true_bias: np.ndarray  # (rows, 6): the sensors' own (zeros on truth)
    integral: np.ndarray  # (rows, 4): the controller's integrators (autopilot.controller OUTPUT.integral)
    gps_samples: np.ndarray  # (rows,): GPS position samples the filter had tested by then (zeros on truth)

    def to_csv(self, path: str) -> None:
        """Write the log as CSV with one header row naming each column with its unit."""
        columns: list[tuple[str, np.ndarray]] = [("time_s", self.time_s)]
        for name, axes in (
            ("position_m", "xyz"),
            ("velocity_m_s", "xyz"),
            ("attitude_rpy_rad", ("roll", "pitch", "yaw")),
            ("body_rate_rad_s", "pqr"),
            ("rotor_speed_rad_s", "1234"),
            ("setpoint_position_m", "xyz"),
            ("setpoint_velocity_m_s", "xyz"),
            ("tilt_rad", "1234"),
            ("rotor_accel_rad_s2", "1234"),
            ("desired_rpy_rad", ("roll", "pitch", "yaw")),
        ):
            values = getattr(self, name)
            for i, axis in enumerate(axes):
                columns.append((f"{name}[{axis}]", values[:, i]))
        columns += [
            ("decoupling_det", self.decoupling_det),
            ("det_polynomial", self.det_polynomial),
            ("position_error_m", self.position_error_m),
        ]
        data = np.column_stack([c for _, c in columns])
        np.savetxt(path, data, delimiter=",", header=",".join(n for n, _ in columns), comments="", fmt="%.9g")


@dataclass(frozen=True)
class Flight:
    """Result of :func:`fly`: the log, the tracking metric (docs: sup over the last half), the guard counters,
    physics saturation, the final state and the throughput of the loop."""

    log: FlightLog
    metrics: TrackingMetrics
    singular_events: int
    clipped_events: int
    non_finite_events: int
    refused_setpoints: int
    tilt_limited_events: int
    rotor_saturated_steps: int
    ticks: int
    final: VehicleState
    final_tilt_rad: np.ndarray
    steps_per_s: float
    error_time_s: np.ndarray
    error_norm_m: np.ndarray
    covariance: np.ndarray  # (rows, 9, 9): the filter's δp, δv, δθ covariance per log row (zeros on truth)
    nis: np.ndarray  # (rows, 4): last NIS of GPS position, GPS velocity, baro, heading per log row
    estimator_state: np.ndarray  # (X_SIZE,): the filter's final nominal state (autopilot.estimator X_* layout)
    estimator_rejected: np.ndarray  # (4,): gated-out corrections of each kind
    sensor_bias: np.ndarray  # (6,): the IMU's true gyro and accelerometer biases at the end
    output_integral: np.ndarray  # (4,): the output integrals ∫(y_d − y) dt of φ, θ, ψ [rad·s], Z [m·s] at the end
    gps_innovation: np.ndarray  # (samples, 3): each GPS position sample's innovations over their σ (N, W, U)
    sensor_gps_error_m: np.ndarray  # (3,): the receiver's true Gauss–Markov position error at the end (world)
    sensor_baro_drift_m: float  # the barometer's true drift at the end [m]

    def nees(self) -> np.ndarray:
        """The filter's NEES of (δp, δv, δθ) per log row (χ²(9) if it is consistent; NaN when flown on truth)."""
        log = self.log
        if not np.any(self.covariance):
            return np.full(len(log.time_s), math.nan)
        return navigation_nees(
            log.position_m,
            log.velocity_m_s,
            log.rotation,
            log.nav_position_m,
            log.nav_velocity_m_s,
            log.nav_rotation,
            self.covariance,
        )

    def estimation_error(self) -> EstimationError:
        """Estimate minus truth over the metric window: RMS position [m], velocity [m/s], attitude angle [rad]
        (zeros when flown on truth), and the filter's NEES there: its mean (9 if consistent) and the fraction of
        samples inside the per-sample 95 % bounds of χ²(9) (NaN on truth)."""
        log = self.log
        window = log.time_s >= self.metrics.window_start_s
        if not np.any(window):
            return EstimationError(math.nan, math.nan, math.nan, math.nan, math.nan)
        nees = self.nees()[window]
        dp = log.nav_position_m[window] - log.position_m[window]
        dv = log.nav_velocity_m_s[window] - log.velocity_m_s[window]
        angles = [_rotation_angle(t.T @ e) for t, e in zip(log.rotation[window], log.nav_rotation[window])]
        return EstimationError(
            float(np.sqrt(np.mean(np.sum(dp**2, axis=1)))),
            float(np.sqrt(np.mean(np.sum(dv**2, axis=1)))),
            float(np.sqrt(np.mean(np.square(angles)))),
            float(np.mean(nees)),
            inside_fraction(nees) if np.all(np.isfinite(nees)) else math.nan,
        )

    def outcome(self) -> FlightOutcome:
        """Every scalar result of the flight in one record: the one ``tiltrotor-sim fly --json`` prints and a
        campaign stores."""
        effort, nav = self.effort(), self.estimation_error()
        return FlightOutcome(
            sup_error_m=self.metrics.sup_error_m,
            rms_error_m=self.metrics.rms_error_m,
            saturation_fraction=effort.saturation_fraction,
            attitude_error_rms_rad=effort.attitude_error_rms_rad,
            rotor_effort_rms_rad_s2=effort.rotor_effort_rms_rad_s2,
            nav_position_rms_m=nav.position_rms_m,
            nav_velocity_rms_m_s=nav.velocity_rms_m_s,
            nav_attitude_rms_rad=nav.attitude_rms_rad,
            singular_events=self.singular_events,
            clipped_events=self.clipped_events,
            non_finite_events=self.non_finite_events,
            rotor_saturated_steps=self.rotor_saturated_steps,
            refused_setpoints=self.refused_setpoints,
            tilt_limited_events=self.tilt_limited_events,
            ticks=self.ticks,
            steps_per_s=self.steps_per_s,
        )

    def effort(self) -> FlightEffort:
        """Attitude error, rotor effort and saturation over the metric window (the logged rows in it)."""
        log = self.log
        window = log.time_s >= self.metrics.window_start_s
        if not np.any(window) or self.ticks == 0:
            return FlightEffort(math.nan, math.nan, 0.0)
        attitude_error = log.attitude_rpy_rad[window, :2] - log.desired_rpy_rad[window, :2]
        return FlightEffort(
            float(np.sqrt(np.mean(np.sum(attitude_error**2, axis=1)))),
            float(np.sqrt(np.mean(log.rotor_accel_rad_s2[window] ** 2))),
            self.rotor_saturated_steps / self.ticks,
        )


@dataclass(frozen=True)
class FlightOutcome:
    """The scalar results of a flight (see :meth:`Flight.outcome`): tracking errors [m] over the metric window, effort
    (:class:`FlightEffort`), navigation error (:class:`EstimationError`; zeros on truth), then counts of autopilot
    ticks (guard: damped inverse, clipped commands, non-finite states refused; rotor at a speed limit; setpoints
    refused; tilt commands limited), all ticks, and the loop's throughput [steps/s]."""

    sup_error_m: float
    rms_error_m: float
    saturation_fraction: float
    attitude_error_rms_rad: float
    rotor_effort_rms_rad_s2: float
    nav_position_rms_m: float
    nav_velocity_rms_m_s: float
    nav_attitude_rms_rad: float
    singular_events: int
    clipped_events: int
    non_finite_events: int
    rotor_saturated_steps: int
    refused_setpoints: int
    tilt_limited_events: int
    ticks: int
    steps_per_s: float


@dataclass(frozen=True)
class EstimationError:
    """RMS of the navigation estimate minus the truth over the metric window (see :meth:`Flight.estimation_error`)."""

    position_rms_m: float
    velocity_rms_m_s: float
    attitude_rms_rad: float
    nees_mean: float
    nees_inside_95: float


def _rotation_angle(rotation: np.ndarray) -> float:
    return math.acos(min(1.0, max(-1.0, (np.trace(rotation) - 1.0) / 2.0)))


@dataclass(frozen=True)
class FlightEffort:
    """``attitude_error_rms_rad``: RMS of ‖(φ, θ) − (φ_d, θ_d)‖ over the metric window; ``rotor_effort_rms_rad_s2``:
    RMS of the commanded U over it; ``saturation_fraction``: share of all ticks with a rotor held at a speed limit."""

    attitude_error_rms_rad: float
    rotor_effort_rms_rad_s2: float
    saturation_fraction: float


def one_sample_rows(values: np.ndarray, count: np.ndarray) -> np.ndarray:
    """The logged rows (rows, k) at which exactly one new sample had arrived since the row before (a log at the
    sample rate keeps each once; a row after two samples holds only the second, and is dropped)."""
    new = np.diff(np.concatenate([[0.0], count])) == 1.0
    return values[new]


def named_flight_log(log: LoopLog, rows: int, step_s: float, params: VehicleParameters) -> FlightLog:
    """The first ``rows`` rows of a loop log, named (attitude from R, P(α, φ, θ) of docs/model.md §5)."""
    state, setpoint, tilt, output = log.state[:rows], log.setpoint[:rows], log.tilt[:rows], log.output[:rows]
    attitude = np.array([euler_from_rotation(np.ascontiguousarray(row[ROTATION].reshape(3, 3))) for row in state])
    attitude = attitude.reshape(rows, 3)
    return FlightLog(
        time_s=np.arange(rows) * log.every * step_s,
        position_m=state[:, POSITION],
        velocity_m_s=state[:, VELOCITY],
        attitude_rpy_rad=attitude,
        body_rate_rad_s=state[:, BODY_RATE],
        rotor_speed_rad_s=state[:, ROTOR_SPEED],
        setpoint_position_m=setpoint[:, SETPOINT_POSITION],
        setpoint_velocity_m_s=setpoint[:, SETPOINT_VELOCITY],
        tilt_rad=tilt,
        rotor_accel_rad_s2=output[:, OUT_ROTOR_ACCEL],
        desired_rpy_rad=output[:, OUT_DESIRED_RPY],
        decoupling_det=output[:, OUT_DET],
        det_polynomial=det_polynomial(tilt, attitude[:, 0], attitude[:, 1], params) if rows else np.zeros(0),
        position_error_m=np.linalg.norm(state[:, POSITION] - setpoint[:, SETPOINT_POSITION], axis=1),
        rotation=state[:, ROTATION].reshape(rows, 3, 3),
        nav_position_m=log.nav[:rows, NAV.position.slice],
        nav_velocity_m_s=log.nav[:rows, NAV.velocity.slice],
        nav_rotation=log.nav[:rows, NAV.rotation.slice].reshape(rows, 3, 3),
        nav_bias=log.bias[:rows, 0].copy(),
        true_bias=log.bias[:rows, 1].copy(),
        integral=output[:, OUT_INTEGRAL],
        gps_samples=log.gps_samples[:rows].copy(),
    )
