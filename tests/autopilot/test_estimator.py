"""The navigation filter: against a plain-numpy reference, its delayed fusion against fusing on time, alignment, and
its consistency over seeded flights (NEES, NIS), bias convergence, delay compensation and a GPS outage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from autopilot.estimator import (
    E_SIZE,
    ERROR,
    MEAS_BARO_HEIGHT,
    MEAS_BARO_VALID,
    MEAS_GPS_AGE,
    MEAS_GPS_POSITION,
    MEAS_GPS_VALID,
    MEAS_GPS_VELOCITY,
    MEAS_MAG_VALID,
    MEAS_SIZE,
    MEASUREMENT,
    NOMINAL,
    X_ACCEL_BIAS,
    X_POSITION,
    estimator_config,
    estimator_step,
    level_attitude,
    new_estimator,
)
from autopilot.frames import rotation_from_euler
from autopilot.gaits import load_gait
from autopilot.navigation import NAV_SIZE
from sitl.closed_loop import fly, matched_estimator
from sitl.sensors import BIAS_ACCEL, IMU_BIAS, earth_field, sensor_config

FIELD = earth_field(-7.5, 49.5, 0.46)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _exp(v: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(v)
    if angle < 1e-12:
        return np.eye(3) + _skew(v)
    k = _skew(v / angle)
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _reference(config, p, v, rot, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The filter of docs/estimation.md written plainly in numpy (GPS fused on delivery, age 0)."""
    rot, bg, ba = rot.copy(), np.zeros(3), np.zeros(3)
    cov = np.diag(config.initial_sigma**2)
    h, n, g = config.step_s, config.covariance_every, np.array([0.0, 0.0, -config.gravity_m_s2])
    sums = np.zeros(6)

    def update(row: np.ndarray, innovation: float, variance: float) -> None:
        nonlocal p, v, rot, bg, ba, cov
        s = row @ cov @ row + variance
        if innovation**2 / s > config.gate_sigma**2:
            return
        k = cov @ row / s
        dx = k * innovation
        cov = cov - np.outer(k, k) * s
        p, v, bg, ba = (
            p + dx[ERROR.position.slice],
            v + dx[ERROR.velocity.slice],
            bg + dx[ERROR.gyro_bias.slice],
            ba + dx[ERROR.accel_bias.slice],
        )
        rot = rot @ _exp(dx[ERROR.attitude.slice])

    for tick, meas in enumerate(rows, start=1):
        w = meas[MEASUREMENT.gyro.slice] - bg
        f = meas[MEASUREMENT.accel.slice] - ba
        sums += np.concatenate([w, f])
        a = rot @ f + g
        p, v, rot = p + v * h + 0.5 * a * h * h, v + a * h, rot @ _exp(w * h)
        if tick % n == 0:
            dt = n * h
            wm, fm = sums[:3] / n, sums[3:] / n
            sums[:] = 0.0
            big_a = np.zeros((E_SIZE, E_SIZE))
            big_a[0:3, 3:6] = np.eye(3)
            big_a[3:6, 6:9] = -rot @ _skew(fm)
            big_a[3:6, 12:15] = -rot
            big_a[6:9, 6:9] = -_skew(wm)
            big_a[6:9, 9:12] = -np.eye(3)
            phi = np.eye(E_SIZE) + big_a * dt
            qa = config.accel_noise**2 * dt
            q = np.diag(
                [qa * dt * dt / 3.0] * 3
                + [qa] * 3
                + [config.gyro_noise**2 * dt] * 3
                + [config.gyro_bias_walk**2 * dt] * 3
                + [config.accel_bias_walk**2 * dt] * 3
            )
            q[0:3, 3:6] = q[3:6, 0:3] = np.eye(3) * qa * dt / 2.0
            cov = phi @ cov @ phi.T + q
            np.fill_diagonal(cov, np.clip(np.diag(cov), 1e-12, 1e6))
        if meas[MEAS_BARO_VALID]:
            update(np.eye(E_SIZE)[2], meas[MEAS_BARO_HEIGHT] - p[2], config.baro_sigma_m**2)
        if meas[MEAS_MAG_VALID]:
            level = rot @ meas[MEASUREMENT.mag.slice]
            m = config.earth_field
            innovation = math.atan2(m[1], m[0]) - math.atan2(level[1], level[0])
            innovation = (innovation + math.pi) % (2 * math.pi) - math.pi
            c = np.array([m[0] * m[2], m[1] * m[2], -(m[0] ** 2 + m[1] ** 2)]) / (m[0] ** 2 + m[1] ** 2)
            row = np.zeros(E_SIZE)
            row[ERROR.attitude.slice] = -(c @ rot)
            update(row, innovation, config.heading_sigma_rad**2)
        if meas[MEAS_GPS_VALID]:
            for axis in range(3):
                update(np.eye(E_SIZE)[axis], meas[MEAS_GPS_POSITION + axis] - p[axis], config.gps_position_sigma_m**2)
            for axis in range(3):
                update(
                    np.eye(E_SIZE)[3 + axis], meas[MEAS_GPS_VELOCITY + axis] - v[axis], config.gps_velocity_sigma_m_s**2
                )
    return np.concatenate([p, v, rot.reshape(9), bg, ba]), cov


def _synthetic_rows(rng: np.random.Generator, n: int, gps_age: int = 0, gps_every: int = 100) -> np.ndarray:
    """Measurement rows of a gently manoeuvring vehicle (noisy but self-consistent enough for the filter to run):
    IMU every tick, baro and mag every 20 ticks, GPS every ``gps_every`` (delivered ``gps_age`` ticks late)."""
    rows = np.zeros((n, MEAS_SIZE))
    for k in range(n):
        t = (k + 1) * 1e-3
        rows[k, MEASUREMENT.gyro.slice] = [0.2 * math.sin(t), 0.1 * math.cos(2 * t), 0.05] + rng.normal(0, 0.01, 3)
        rows[k, MEASUREMENT.accel.slice] = [0.3 * math.cos(t), 0.1, 9.8] + rng.normal(0, 0.05, 3)
        if (k + 1) % 20 == 0:
            rows[k, MEAS_BARO_VALID] = 1.0
            rows[k, MEAS_BARO_HEIGHT] = 0.05 * t + rng.normal(0, 0.3)
            rows[k, MEAS_MAG_VALID] = 1.0
            rows[k, MEASUREMENT.mag.slice] = rotation_from_euler(0.01, -0.02, 0.05 * t).T @ FIELD + rng.normal(
                0, 0.005, 3
            )
        if (k + 1) % gps_every == 0 and k + gps_age < n:
            target = k + gps_age
            rows[target, MEAS_GPS_VALID] = 1.0
            rows[target, MEASUREMENT.gps_position.slice] = [0.1 * t, 0.02 * t, 0.05 * t] + rng.normal(0, 0.3, 3)
            rows[target, MEASUREMENT.gps_velocity.slice] = [0.1, 0.02, 0.05] + rng.normal(0, 0.1, 3)
            rows[target, MEAS_GPS_AGE] = gps_age
    return rows


def _run_compiled(config, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    memory = new_estimator(config, np.zeros(3), np.zeros(3), np.eye(3))
    nav = np.zeros(NAV_SIZE)
    for row in rows:
        estimator_step(config, memory, np.ascontiguousarray(row), nav)
    return memory.x, memory.cov


def test_the_compiled_filter_matches_a_plain_numpy_reference(rng: np.random.Generator) -> None:
    config = estimator_config(earth_field=tuple(FIELD), heading_sigma_rad=0.02)
    rows = _synthetic_rows(rng, 3000)
    x, cov = _run_compiled(config, rows)
    x_ref, cov_ref = _reference(config, np.zeros(3), np.zeros(3), np.eye(3), rows)
    np.testing.assert_allclose(x, x_ref, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(cov, cov_ref, rtol=1e-7, atol=1e-13)
    assert abs(x[X_POSITION]) > 0.1  # the GPS pulled the estimate: the comparison is not of two idle filters


@pytest.mark.parametrize(
    ("gps_every", "lag"),
    [(100, 200), (125, 137), (125, 200), (100, 137), (50, 499), (77, 333), (1000, 1), (200, 10)],
    ids=lambda v: str(v),
)
def test_a_delayed_gps_sample_fused_at_its_time_equals_one_delivered_on_time(gps_every: int, lag: int) -> None:
    """The state-buffer replay: samples delivered ``lag`` ticks late give, ``lag`` ticks on, exactly the estimate of
    the same samples delivered at their own time, at any rate (every 50 to 1000 ticks: SIM_GPS1_HZ 20 to 1, 8 Hz is
    125) and any lag up to the buffer (1 to 499 ms), whether or not a sample's tick is a covariance step."""
    config = estimator_config(earth_field=tuple(FIELD), heading_sigma_rad=0.02, max_gps_lag_ticks=500)
    n = 2400 + lag
    on_time = _synthetic_rows(np.random.default_rng(5), n, gps_age=0, gps_every=gps_every)
    late = on_time.copy()
    gps = slice(MEAS_GPS_VALID, MEAS_GPS_AGE + 1)
    late[:, gps] = 0.0
    late[lag:, gps] = on_time[:-lag, gps]  # the same samples, each delivered ``lag`` ticks after it was taken
    late[late[:, MEAS_GPS_VALID] != 0.0, MEAS_GPS_AGE] = float(lag)
    on_time[n - lag :, MEAS_GPS_VALID] = 0.0  # the late run has not received these yet
    assert np.count_nonzero(late[:, MEAS_GPS_VALID]) >= 2
    x_on, cov_on = _run_compiled(config, on_time)
    x_late, cov_late = _run_compiled(config, late)
    np.testing.assert_allclose(x_late, x_on, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(cov_late, cov_on, rtol=1e-9, atol=1e-15)


def test_alignment_levels_from_the_accelerometer_and_heads_from_the_magnetometer() -> None:
    truth = rotation_from_euler(0.05, -0.03, 1.2)
    aligned = level_attitude(truth.T @ np.array([0.0, 0.0, 9.8]), truth.T @ FIELD, math.radians(-7.5))
    np.testing.assert_allclose(aligned, truth, atol=1e-12)


def _nees(flight) -> tuple[np.ndarray, np.ndarray]:
    """NEES of (δp, δv, δθ) per log row and the GPS-position NIS per row."""
    log = flight.log
    values = []
    for k in range(len(log.time_s)):
        rel = log.nav_rotation[k].T @ log.rotation[k]
        angle = math.acos(min(1.0, max(-1.0, (np.trace(rel) - 1.0) / 2.0)))
        vee = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
        theta = vee * (0.5 if angle < 1e-9 else angle / (2.0 * math.sin(angle)))
        error = np.concatenate(
            [log.position_m[k] - log.nav_position_m[k], log.velocity_m_s[k] - log.nav_velocity_m_s[k], theta]
        )
        values.append(error @ np.linalg.solve(flight.covariance[k], error))
    return np.array(values), flight.nis[:, 0]


def test_the_filter_is_consistent_over_fifty_seeded_flights() -> None:
    """With sensors whose noise is what the filter assumes (white GPS error, no barometer drift: the filter has no
    state for either): NEES (9 dof) and the GPS position NIS (1 dof) inside their 95 % chi-square bounds at ≥ 90 %
    of samples, over 25 hovers and 25 of the seed's circles."""
    sensors = sensor_config(gps_markov_sigma_m=0.0, baro_drift_m_sqrt_s=0.0)
    nees, nis = [], []
    for seed in range(50):
        reference = "hover" if seed % 2 == 0 else "circle"
        flight = fly(
            load_gait("walk").with_scale(3),
            reference,
            duration_s=30.0,
            nav="ekf",
            sensors=sensors,
            sensor_seed=seed,
            log_rate_hz=10.0,
        )
        a, b = _nees(flight)
        nees.append(a[50:])  # after 5 s
        nis.append(b[50:])
    nees, nis = np.concatenate(nees), np.concatenate(nis)
    inside_nees = np.mean((nees > chi2.ppf(0.025, 9)) & (nees < chi2.ppf(0.975, 9)))
    inside_nis = np.mean((nis > chi2.ppf(0.025, 1)) & (nis < chi2.ppf(0.975, 1)))
    assert inside_nees >= 0.90, inside_nees
    assert inside_nis >= 0.90, inside_nis
    assert 0.8 * 9 < np.mean(nees) < 1.25 * 9  # not just inside: centred on its dof


def test_gyro_bias_converges_and_the_vertical_accelerometer_bias_too() -> None:
    flight = fly(
        load_gait("walk").with_scale(3),
        "hover",
        duration_s=60.0,
        nav="ekf",
        sensors=sensor_config(gps_markov_sigma_m=0.0),
        sensor_seed=3,
    )
    true_bias, estimate = flight.sensor_bias, flight.estimator_state
    assert (
        np.max(np.abs(estimate[NOMINAL.gyro_bias.slice] - true_bias[IMU_BIAS.gyro.slice])) < 1e-3
    )  # of biases ~1e-2 rad/s
    assert abs(estimate[X_ACCEL_BIAS + 2] - true_bias[BIAS_ACCEL + 2]) < 0.02
    assert np.max(np.abs(true_bias[IMU_BIAS.gyro.slice])) > 5e-3  # there was a bias to find


def test_delay_compensation_more_than_halves_the_position_error() -> None:
    sensors = sensor_config(gps_markov_sigma_m=0.0)
    errors = {}
    for compensate in (True, False):
        estimator = matched_estimator(sensors)._replace(delay_compensation=compensate)
        errors[compensate] = np.mean(
            [
                fly(
                    load_gait("walk").with_scale(3),
                    "circle",
                    duration_s=30.0,
                    nav="ekf",
                    sensors=sensors,
                    estimator=estimator,
                    sensor_seed=seed,
                )
                .estimation_error()
                .position_rms_m
                for seed in range(3)
            ]
        )
    assert errors[True] < 0.5 * errors[False], errors


def test_a_ten_second_gps_outage_drifts_within_three_sigma_and_recovers() -> None:
    sensors = sensor_config(gps_markov_sigma_m=0.0, gps_outage_start_s=20.0, gps_outage_end_s=30.0)
    flight = fly(
        load_gait("walk").with_scale(3),
        "hover",
        duration_s=45.0,
        nav="ekf",
        sensors=sensors,
        sensor_seed=4,
        log_rate_hz=10.0,
    )
    log = flight.log
    error = log.position_m - log.nav_position_m
    sigma = np.sqrt(np.stack([np.diag(c)[:3] for c in flight.covariance]))
    outage = (log.time_s >= 20.0) & (log.time_s < 30.0)
    assert np.mean(np.abs(error[outage]) <= 3.0 * sigma[outage]) >= 0.99
    assert sigma[outage][-1, 0] > 2.0 * sigma[outage][0, 0]  # the covariance grew: dead reckoning was honest
    after = log.time_s >= 40.0
    assert np.max(np.linalg.norm(error[after], axis=1)) < 0.5 and sigma[after][-1, 0] < 0.1
