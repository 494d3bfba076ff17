"""Flight recordings for the Rerun viewer: one entity layout for in-process flights and SITL flights.

The scene is in the seed frame (world Z up, right-handed): ``world/vehicle`` (its transform), ``world/vehicle/arms``,
``world/vehicle/rotor_i`` (tilted by αᵢ about its arm, with a thrust arrow scaled by ϖᵢ²), ``world/path`` (flown),
``world/reference`` and ``world/setpoint``. Time series under ``plots/``: position and reference per axis, tracking
error, roll/pitch/yaw and their desired values, tilt angles, rotor speeds, decoupling determinant, gait phase, mode.
A flight on the navigation filter adds, under ``plots/estimation/``, the estimate beside the truth (position and
attitude per axis), the IMU biases estimated and simulated, the innovations' NIS (or EKF_STATUS_REPORT's ratios over
MAVLink) and the filter's 1σ, and ``world/truth_path`` beside ``world/path``.
Everything is logged in batches with ``send_columns`` on the ``sim_time`` timeline. ``close()`` writes the footer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from autopilot.estimator import ERROR
from autopilot.frames import euler_from_rotation, quaternion_from_euler
from autopilot.navigation_health import HEALTH_FLAGS, navigation_health
from autopilot.vehicle_parameters import SEED

TIMELINE = "sim_time"
ARM_ANGLES_RAD = (0.0, 0.5 * math.pi, math.pi, 1.5 * math.pi)
THRUST_ARROW_M_PER_N = 0.05


@dataclass(frozen=True)
class FlightSamples:
    """A batch of samples (seed frames): times [s], position/reference [m] (n, 3), attitude and desired attitude
    (φ, θ, ψ) [rad] (n, 3), tilt α [rad] and signed rotor speeds [rad/s] (n, 4), decoupling determinant (scaled, 1 at
    the nominal hover), gait phase (0..1) and the ArduPilot mode number (n,)."""

    time_s: np.ndarray
    position_m: np.ndarray
    reference_m: np.ndarray
    attitude_rpy_rad: np.ndarray
    desired_rpy_rad: np.ndarray
    tilt_rad: np.ndarray
    rotor_speed_rad_s: np.ndarray
    decoupling_det: np.ndarray
    gait_phase: np.ndarray
    mode: np.ndarray

    @property
    def error_m(self) -> np.ndarray:
        """‖P − P_ref‖ [m] per sample."""
        return np.linalg.norm(self.position_m - self.reference_m, axis=1)


@dataclass(frozen=True)
class EstimationSamples:
    """A batch of the navigation filter's samples beside the truth (seed frames): times [s]; true and estimated
    position [m] and attitude (φ, θ, ψ) [rad] (n, 3); estimated and true IMU biases (gyro [rad/s], accelerometer
    [m/s²]) (n, 6), or None where they are not known (over MAVLink); ``innovations`` (n, k) with their ``names``: the
    NIS of each kind of correction in process, EKF_STATUS_REPORT's ratios over MAVLink; the filter's 1σ of
    horizontal and vertical position [m] and attitude [rad] (n, 3); ``health`` (n, len(HEALTH_FLAGS)): the health
    record's flags, 1 or 0 (in process from the logged covariance, innovations and GPS samples; over MAVLink from
    EKF_STATUS_REPORT and SYS_STATUS), or None."""

    time_s: np.ndarray
    truth_position_m: np.ndarray
    estimate_position_m: np.ndarray
    truth_rpy_rad: np.ndarray
    estimate_rpy_rad: np.ndarray
    innovations: np.ndarray
    innovation_names: tuple[str, ...]
    sigma: np.ndarray
    estimate_bias: np.ndarray | None = None
    true_bias: np.ndarray | None = None
    health: np.ndarray | None = None


def default_blueprint(estimation: bool = False) -> rrb.Blueprint:
    """The scene above a close-up of the vehicle in its own frame (rotors, tilts, thrust arrows) on the left, the
    time series on the right (with ``estimation``, a second tab of the filter's estimate beside the truth); side
    panels collapsed so the views get the room."""
    flight = rrb.Vertical(
        rrb.TimeSeriesView(origin="plots/position", name="position vs reference"),
        rrb.TimeSeriesView(origin="plots/error", name="tracking error"),
        rrb.TimeSeriesView(origin="plots/attitude", name="attitude vs desired"),
        rrb.TimeSeriesView(origin="plots/tilt", name="tilt angles"),
        rrb.TimeSeriesView(origin="plots/rotor_speed", name="rotor speeds"),
        rrb.TimeSeriesView(origin="plots/decoupling", name="determinant, gait phase, mode"),
        name="flight",
    )
    series: rrb.Container = flight
    if estimation:
        series = rrb.Tabs(
            flight,
            rrb.Vertical(
                rrb.TimeSeriesView(origin="plots/estimation/position", name="position: estimate vs truth"),
                rrb.TimeSeriesView(origin="plots/estimation/attitude", name="attitude: estimate vs truth"),
                rrb.TimeSeriesView(origin="plots/estimation/bias", name="IMU biases: estimate vs truth"),
                rrb.TimeSeriesView(origin="plots/estimation/innovations", name="innovations"),
                rrb.TimeSeriesView(origin="plots/estimation/sigma", name="filter 1σ"),
                name="navigation",
            ),
        )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(origin="world", name="scene"),
                rrb.Spatial3DView(origin="world/vehicle", name="vehicle (body frame)"),
                row_shares=[3, 2],
            ),
            series,
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )


class _DecimatedPath:
    """A growing polyline kept under ``max_points`` by decimation (the viewer redraws it whole at every batch)."""

    def __init__(self, max_points: int = 5000, per_batch: int = 200) -> None:
        self.max_points, self.per_batch = max_points, per_batch
        self._points = np.zeros((0, 3))

    def extend(self, points_m: np.ndarray) -> np.ndarray:
        """Append a batch (decimated to ``per_batch`` points); the whole polyline so far."""
        self._points = np.concatenate([self._points, points_m[:: max(1, points_m.shape[0] // self.per_batch)]])
        if self._points.shape[0] > self.max_points:
            self._points = self._points[:: self._points.shape[0] // self.max_points + 1]
        return self._points


class FlightRecorder:
    """Write a flight to an ``.rrd`` file or stream it to a viewer (``connect_url``, e.g. rerun+http://…/proxy)."""

    def __init__(
        self,
        name: str,
        rrd_path: Path | str | None = None,
        connect_url: str | None = None,
        arm_length_m: float = SEED.arm_length_m,
        estimation: bool = False,
    ) -> None:
        self.stream = rr.RecordingStream("tiltrotor", recording_id=None)
        blueprint = default_blueprint(estimation)
        if rrd_path is not None:
            self.stream.save(str(rrd_path), default_blueprint=blueprint)
        elif connect_url is not None:
            self.stream.connect_grpc(connect_url, default_blueprint=blueprint)
        else:
            raise ValueError("give an .rrd path or a viewer URL")
        self.stream.send_recording_name(name)
        self.arm_length_m = arm_length_m
        self._flown = _DecimatedPath()
        self._truth = _DecimatedPath()
        self._reference: _DecimatedPath | None = _DecimatedPath()  # None once a static reference path is logged
        self._static_scene()

    def _static_scene(self) -> None:
        s = self.stream
        s.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        s.log(
            "world/ground",
            rr.Boxes3D(centers=[[0.0, 0.0, -0.005]], half_sizes=[[8.0, 8.0, 0.005]], colors=[[90, 120, 90, 80]]),
            static=True,
        )
        s.log(
            "world/axes",
            rr.Arrows3D(vectors=np.eye(3), colors=[[255, 0, 0], [0, 255, 0], [0, 0, 255]], labels=["X", "Y", "Z up"]),
            static=True,
        )
        ends = [[self.arm_length_m * math.cos(a), self.arm_length_m * math.sin(a), 0.0] for a in ARM_ANGLES_RAD]
        s.log("world/vehicle/arms", rr.LineStrips3D([[[0.0, 0.0, 0.0], e] for e in ends], radii=0.006), static=True)

    def log_reference_path(self, points_m: np.ndarray) -> None:
        """The whole reference path (static), when it is known in advance; otherwise the path is drawn from the
        samples' references as they come."""
        self._reference = None
        self.stream.log(
            "world/reference", rr.LineStrips3D([np.asarray(points_m)], colors=[[255, 200, 0]], radii=0.01), static=True
        )

    def log(self, samples: FlightSamples) -> None:
        """Log a batch of samples (any length ≥ 1)."""
        n = samples.time_s.size
        if n == 0:
            return
        s = self.stream
        index = [rr.TimeColumn(TIMELINE, duration=samples.time_s)]

        def series(path: str, values: np.ndarray) -> None:
            s.send_columns(
                path, indexes=index, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64))
            )

        for i, axis in enumerate("xyz"):
            series(f"plots/position/{axis}", samples.position_m[:, i])
            series(f"plots/position/{axis}_reference", samples.reference_m[:, i])
        series("plots/error/position_error_m", samples.error_m)
        for i, axis in enumerate(("roll", "pitch", "yaw")):
            series(f"plots/attitude/{axis}", samples.attitude_rpy_rad[:, i])
            series(f"plots/attitude/{axis}_desired", samples.desired_rpy_rad[:, i])
        for i in range(4):
            series(f"plots/tilt/alpha{i + 1}", samples.tilt_rad[:, i])
            series(f"plots/rotor_speed/rotor{i + 1}", samples.rotor_speed_rad_s[:, i])
        series("plots/decoupling/det", samples.decoupling_det)
        series("plots/decoupling/gait_phase", samples.gait_phase)
        series("plots/decoupling/mode", samples.mode)

        quaternions = np.roll(quaternion_from_euler(samples.attitude_rpy_rad), -1, axis=1)  # (w,x,y,z) → (x,y,z,w)
        s.send_columns(
            "world/vehicle",
            indexes=index,
            columns=rr.Transform3D.columns(translation=samples.position_m, quaternion=quaternions),
        )
        for i, arm in enumerate(ARM_ANGLES_RAD):
            # Rz(arm)·Rx(α) as a quaternion (x, y, z, w): (cos(arm/2), 0, 0, sin(arm/2)) ⊗ (cos(α/2), sin(α/2), 0, 0).
            half = 0.5 * samples.tilt_rad[:, i]
            cz, sz = math.cos(0.5 * arm), math.sin(0.5 * arm)
            rotor = np.column_stack([cz * np.sin(half), sz * np.sin(half), sz * np.cos(half), cz * np.cos(half)])
            translation = np.tile([self.arm_length_m * math.cos(arm), self.arm_length_m * math.sin(arm), 0.0], (n, 1))
            s.send_columns(
                f"world/vehicle/rotor{i + 1}",
                indexes=index,
                columns=rr.Transform3D.columns(translation=translation, quaternion=rotor),
            )
            thrust = SEED.thrust_coefficient_n_s2 * samples.rotor_speed_rad_s[:, i] ** 2 * THRUST_ARROW_M_PER_N
            vectors = np.column_stack([np.zeros(n), np.zeros(n), thrust])
            s.send_columns(
                f"world/vehicle/rotor{i + 1}/thrust", indexes=index, columns=rr.Arrows3D.columns(vectors=vectors)
            )
        s.send_columns("world/setpoint", indexes=index, columns=rr.Points3D.columns(positions=samples.reference_m))
        s.set_time(TIMELINE, duration=float(samples.time_s[-1]))
        s.log(
            "world/path",
            rr.LineStrips3D([self._flown.extend(samples.position_m)], colors=[[80, 160, 255]], radii=0.008),
        )
        if self._reference is not None:
            s.log(
                "world/reference",
                rr.LineStrips3D([self._reference.extend(samples.reference_m)], colors=[[255, 200, 0]], radii=0.01),
            )

    def log_estimation(self, samples: EstimationSamples) -> None:
        """Log a batch of the filter's samples beside the truth (any length ≥ 1)."""
        if samples.time_s.size == 0:
            return
        s = self.stream
        index = [rr.TimeColumn(TIMELINE, duration=samples.time_s)]

        def series(path: str, values: np.ndarray) -> None:
            s.send_columns(
                path, indexes=index, columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=np.float64))
            )

        base = "plots/estimation"
        for i, axis in enumerate("xyz"):
            series(f"{base}/position/{axis}_estimate", samples.estimate_position_m[:, i])
            series(f"{base}/position/{axis}_truth", samples.truth_position_m[:, i])
        for i, axis in enumerate(("roll", "pitch", "yaw")):
            series(f"{base}/attitude/{axis}_estimate", samples.estimate_rpy_rad[:, i])
            series(f"{base}/attitude/{axis}_truth", samples.truth_rpy_rad[:, i])
        if samples.estimate_bias is not None:
            for i, name in enumerate(("gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")):
                series(f"{base}/bias/{name}_estimate", samples.estimate_bias[:, i])
                if samples.true_bias is not None:
                    series(f"{base}/bias/{name}_truth", samples.true_bias[:, i])
        for i, name in enumerate(samples.innovation_names):
            series(f"{base}/innovations/{name}", samples.innovations[:, i])
        for i, name in enumerate(("horizontal_m", "vertical_m", "attitude_rad")):
            series(f"{base}/sigma/{name}", samples.sigma[:, i])
        if samples.health is not None:
            for i, name in enumerate(HEALTH_FLAGS):
                series(f"{base}/health/{name}", samples.health[:, i])
        s.set_time(TIMELINE, duration=float(samples.time_s[-1]))
        s.log(
            "world/truth_path",
            rr.LineStrips3D([self._truth.extend(samples.truth_position_m)], colors=[[255, 90, 90]], radii=0.006),
        )

    def close(self) -> None:
        """Flush and write the footer."""
        self.stream.disconnect()


NIS_NAMES = ("gps_position_nis", "gps_velocity_nis", "baro_nis", "heading_nis")  # autopilot.estimator FUSE_* order


def record_in_process_flight(
    flight, gait_period_s: float, rrd_path: Path | str, name: str, on_ekf: bool = False, batch: int = 20_000
) -> None:
    """Write a :class:`sitl.flight_results.Flight` to ``rrd_path`` with the SITL layout (mode shown as GUIDED, 4); with
    ``on_ekf`` the filter's estimate beside the truth too. The flown path is the truth."""
    log = flight.log
    recorder = FlightRecorder(name, rrd_path=rrd_path, estimation=on_ekf)
    try:
        recorder.log_reference_path(log.setpoint_position_m[:: max(1, log.time_s.size // 5000)])
        for start in range(0, log.time_s.size, batch):
            part = slice(start, start + batch)
            times = log.time_s[part]
            recorder.log(
                FlightSamples(
                    time_s=times,
                    position_m=log.position_m[part],
                    reference_m=log.setpoint_position_m[part],
                    attitude_rpy_rad=log.attitude_rpy_rad[part],
                    desired_rpy_rad=log.desired_rpy_rad[part],
                    tilt_rad=log.tilt_rad[part],
                    rotor_speed_rad_s=log.rotor_speed_rad_s[part],
                    decoupling_det=log.decoupling_det[part],
                    gait_phase=(times / gait_period_s) % 1.0,
                    mode=np.full(times.size, 4.0),
                )
            )
            if on_ekf:
                recorder.log_estimation(_in_process_estimation(flight, part))
    finally:
        recorder.close()


def _in_process_estimation(flight, part: slice) -> EstimationSamples:
    """The filter's rows ``part`` of an in-process flight as :class:`EstimationSamples`."""
    log = flight.log
    variance = np.diagonal(flight.covariance[part], axis1=1, axis2=2)  # the filter's ERROR layout
    position, attitude = variance[:, ERROR.position.slice], variance[:, ERROR.attitude.slice]
    sigma = np.sqrt(np.column_stack([np.maximum(position[:, 0], position[:, 1]), position[:, 2], attitude.max(axis=1)]))
    return EstimationSamples(
        time_s=log.time_s[part],
        truth_position_m=log.position_m[part],
        estimate_position_m=log.nav_position_m[part],
        truth_rpy_rad=log.attitude_rpy_rad[part],
        estimate_rpy_rad=np.array(
            [euler_from_rotation(np.ascontiguousarray(r)) for r in log.nav_rotation[part]]
        ).reshape(-1, 3),
        innovations=flight.nis[part],
        innovation_names=NIS_NAMES,
        sigma=sigma,
        estimate_bias=log.nav_bias[part],
        true_bias=log.true_bias[part],
        health=_in_process_health(flight, part),
    )


def _in_process_health(flight, part: slice) -> np.ndarray:
    """The health record's flags at the log rows ``part`` of an in-process flight (rows, len(HEALTH_FLAGS)), from the
    logged covariance and innovations, the GPS samples counted so far (as the fusions) and the time since the last one
    arrived (at the log's resolution), with the default gates and the receiver's interval as the log shows it."""
    log = flight.log
    arrived = np.flatnonzero(np.diff(np.concatenate([[0.0], log.gps_samples])) > 0.0)
    arrival_times = log.time_s[arrived]
    interval = float(np.median(np.diff(arrival_times))) if arrival_times.size > 1 else 0.1
    rows = np.arange(log.time_s.size)[part]
    flags = np.zeros((rows.size, len(HEALTH_FLAGS)))
    for out, k in enumerate(rows):
        last = np.searchsorted(arrived, k, side="right") - 1
        age = log.time_s[k] - arrival_times[last] if last >= 0 else math.inf
        finite = bool(np.all(np.isfinite(log.nav_position_m[k])) and np.all(np.isfinite(log.nav_rotation[k])))
        health = navigation_health(
            flight.covariance[k], flight.nis[k], int(log.gps_samples[k]), age, finite, gps_interval_s=interval
        )
        flags[out] = health.flags()
    return flags
