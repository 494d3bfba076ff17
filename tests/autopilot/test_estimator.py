"""The navigation filter: against a plain-numpy reference, its delayed fusion against fusing on time, alignment, and
its consistency over seeded flights (NEES, NIS), bias convergence, delay compensation and a GPS outage."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.estimator import (
    E_SIZE,
    ERROR,
    FUSE_BARO,
    FUSE_GPS_POSITION,
    FUSE_GPS_VELOCITY,
    FUSE_MAG,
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
    X_BARO_BIAS,
    X_GPS_BIAS,
    X_POSITION,
    estimator_config,
    estimator_step,
    level_attitude,
    new_estimator,
)
from autopilot.frames import rotation_from_euler
from autopilot.gaits import load_gait
from autopilot.navigation import NAV_SIZE
from sitl.closed_loop import FlightConfig, fly
from sitl.estimation_consistency import inside_fraction, pooled_whiteness, run_averaged_bounds
from sitl.flight_assembly import matched_estimator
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
    rot, bg, ba, bp, bh = rot.copy(), np.zeros(3), np.zeros(3), np.zeros(3), 0.0
    cov = np.diag(config.initial_sigma**2)
    h, n, g = config.step_s, config.covariance_every, np.array([0.0, 0.0, -config.gravity_m_s2])
    sums = np.zeros(6)

    def update(row: np.ndarray, innovation: float, variance: float, kind: int) -> None:
        nonlocal p, v, rot, bg, ba, bp, bh, cov
        s = row @ cov @ row + variance
        if innovation**2 / s > config.gate_sigma[kind] ** 2:
            return
        k = cov @ row / s
        dx = k * innovation
        cov = cov - np.outer(k, k) * s
        p, v, bg, ba, bp, bh = (
            p + dx[ERROR.position.slice],
            v + dx[ERROR.velocity.slice],
            bg + dx[ERROR.gyro_bias.slice],
            ba + dx[ERROR.accel_bias.slice],
            bp + dx[ERROR.gps_bias.slice],
            bh + dx[ERROR.baro_bias.start],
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
            decay = math.exp(-dt / config.gps_bias_time_s)
            phi[15:18, 15:18] = np.eye(3) * decay  # the Gauss–Markov GPS error, discretised exactly
            bp = bp * decay
            qa = config.accel_noise**2 * dt
            q = np.diag(
                [qa * dt * dt / 3.0] * 3
                + [qa] * 3
                + [config.gyro_noise**2 * dt] * 3
                + [config.gyro_bias_walk**2 * dt] * 3
                + [config.accel_bias_walk**2 * dt] * 3
                + [config.gps_bias_sigma_m**2 * (1.0 - decay**2)] * 3
                + [config.baro_bias_walk**2 * dt]
            )
            q[0:3, 3:6] = q[3:6, 0:3] = np.eye(3) * qa * dt / 2.0
            cov = phi @ cov @ phi.T + q
            np.fill_diagonal(cov, np.clip(np.diag(cov), 1e-12, 1e6))
        if meas[MEAS_BARO_VALID]:
            update(
                np.eye(E_SIZE)[2] + np.eye(E_SIZE)[18],
                meas[MEAS_BARO_HEIGHT] - p[2] - bh,
                config.baro_sigma_m**2,
                FUSE_BARO,
            )
        if meas[MEAS_MAG_VALID]:
            level = rot @ meas[MEASUREMENT.mag.slice]
            m = config.earth_field
            innovation = math.atan2(m[1], m[0]) - math.atan2(level[1], level[0])
            innovation = (innovation + math.pi) % (2 * math.pi) - math.pi
            c = np.array([m[0] * m[2], m[1] * m[2], -(m[0] ** 2 + m[1] ** 2)]) / (m[0] ** 2 + m[1] ** 2)
            row = np.zeros(E_SIZE)
            row[ERROR.attitude.slice] = -(c @ rot)
            update(row, innovation, config.heading_sigma_rad**2, FUSE_MAG)
        if meas[MEAS_GPS_VALID]:
            for axis in range(3):
                update(
                    np.eye(E_SIZE)[axis] + np.eye(E_SIZE)[15 + axis],
                    meas[MEAS_GPS_POSITION + axis] - p[axis] - bp[axis],
                    config.gps_position_sigma_m**2,
                    FUSE_GPS_POSITION,
                )
            for axis in range(3):
                update(
                    np.eye(E_SIZE)[3 + axis],
                    meas[MEAS_GPS_VELOCITY + axis] - v[axis],
                    config.gps_velocity_sigma_m_s**2,
                    FUSE_GPS_VELOCITY,
                )
    return np.concatenate([p, v, rot.reshape(9), bg, ba, bp, [bh]]), cov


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


@pytest.mark.parametrize("bias_states", [False, True], ids=["without-bias-states", "with-bias-states"])
def test_the_compiled_filter_matches_a_plain_numpy_reference(rng: np.random.Generator, bias_states: bool) -> None:
    config = estimator_config(earth_field=tuple(FIELD), heading_sigma_rad=0.02)
    if bias_states:  # a GPS error (σ 0.4 m, τ 20 s) and a barometer drift (0.05 m/√s) to estimate
        config = estimator_config(
            earth_field=tuple(FIELD),
            heading_sigma_rad=0.02,
            gps_bias_sigma_m=0.4,
            gps_bias_time_s=20.0,
            baro_bias_walk=0.05,
        )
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


#: Two sensor sets: the default (a Gauss–Markov GPS error and a barometer drift, which the filter carries as states)
#: and white (neither), each over the same 50 seeded flights.
SENSOR_SETS = {"default": {}, "white": {"gps_markov_sigma_m": 0.0, "baro_drift_m_sqrt_s": 0.0}}

#: What the 50 flights measure (docs/estimation.md, "Consistency"): NEES mean, fraction inside the per-sample bounds,
#: fraction of instants with the run-averaged NEES inside its bounds, horizontal GPS position NIS mean.
PINNED = {"default": (9.179, 0.923, 0.984, 1.009), "white": (9.654, 0.943, 0.876, 1.011)}
#: Per axis (N, W, U) of the default sensors' GPS innovations: the lags outside the 95 % band, the Ljung–Box p.
WHITENESS = {0: ((12, 14), 0.205), 1: ((), 0.911), 2: ((3,), 0.321)}


@pytest.mark.long
@pytest.mark.parametrize("sensor_set", list(SENSOR_SETS))
def test_the_filter_is_consistent_over_fifty_seeded_flights(sensor_set: str) -> None:
    """Over 25 hovers and 25 of the seed's circles (30 s each, from 5 s on): the mean NEES of (δp, δv, δθ) inside the
    two-sided 95 % interval of the run-averaged statistic χ²(9·50)/50, ≥ 90 % of samples inside the per-sample 95 %
    bounds of χ²(9), the run-averaged NEES inside its bounds at ≥ 95 % of instants (white sensors: 86 %), the GPS
    position NIS centred on 1
    and, with the default sensors, the GPS innovations white: each axis's pooled autocorrelation inside its 95 % band
    at lags 1–20 but for what chance leaves outside (≤ 2 of 20), and the Ljung–Box test over the 20 lags not
    rejecting at 5 %."""
    sensors = sensor_config(**SENSOR_SETS[sensor_set])
    runs = 50
    nees, nis, innovations = [], [], []
    for seed in range(runs):
        reference = "hover" if seed % 2 == 0 else "circle"
        flight = fly(
            load_gait("walk").with_scale(3),
            reference,
            FlightConfig(nav="ekf", duration_s=30.0, log_rate_hz=10.0, sensors=sensors, sensor_seed=seed),
        )
        nees.append(flight.nees()[50:])  # after 5 s
        nis.append(flight.nis[50:, 0])
        innovations.append(flight.gps_innovation[50:])
    nees = np.array(nees)
    averaged = nees.mean(axis=0)
    low, high = run_averaged_bounds(runs)
    measured = (
        float(np.mean(nees)),
        inside_fraction(nees.ravel()),
        float(np.mean((averaged > low) & (averaged < high))),
        float(np.mean(np.concatenate(nis))),
    )
    assert low < measured[0] < high, measured
    assert measured[1] >= 0.90, measured
    assert measured[2] >= (0.95 if sensor_set == "default" else 0.85), measured  # white: briefly overconfident
    assert 0.9 < measured[3] < 1.1, measured
    np.testing.assert_allclose(measured, PINNED[sensor_set], atol=0.0015)
    if sensor_set == "default":
        for axis in range(3):
            white = pooled_whiteness([sequence[:, axis] for sequence in innovations], max_lag=20)
            assert len(white.lags_outside) <= 2 and white.ljung_box_p > 0.05, (axis, white)
            assert white.lags_outside == WHITENESS[axis][0], (axis, white)
            assert white.ljung_box_p == pytest.approx(WHITENESS[axis][1], abs=0.005), (axis, white)


def test_gyro_bias_converges_and_the_vertical_accelerometer_bias_too() -> None:
    flight = fly(
        load_gait("walk").with_scale(3),
        "hover",
        FlightConfig(nav="ekf", duration_s=60.0, sensors=sensor_config(gps_markov_sigma_m=0.0), sensor_seed=3),
    )
    true_bias, estimate = flight.sensor_bias, flight.estimator_state
    gyro_error = estimate[NOMINAL.gyro_bias.slice] - true_bias[IMU_BIAS.gyro.slice]
    assert np.linalg.norm(gyro_error) < 0.15 * np.linalg.norm(true_bias[IMU_BIAS.gyro.slice])  # 85 % of it found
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
                    FlightConfig(nav="ekf", duration_s=30.0, sensors=sensors, estimator=estimator, sensor_seed=seed),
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
        FlightConfig(nav="ekf", duration_s=45.0, log_rate_hz=10.0, sensors=sensors, sensor_seed=4),
    )
    log = flight.log
    error = log.position_m - log.nav_position_m
    sigma = np.sqrt(np.stack([np.diag(c)[:3] for c in flight.covariance]))
    outage = (log.time_s >= 20.0) & (log.time_s < 30.0)
    assert np.mean(np.abs(error[outage]) <= 3.0 * sigma[outage]) >= 0.99
    assert sigma[outage][-1, 0] > 2.0 * sigma[outage][0, 0]  # the covariance grew: dead reckoning was honest
    after = log.time_s >= 40.0
    assert np.max(np.linalg.norm(error[after], axis=1)) < 0.5 and sigma[after][-1, 0] < 0.1


def test_the_gps_error_state_converges_to_a_constant_vertical_offset() -> None:
    """A GPS that reads 1 m high from the start (white noise otherwise), flown with the default filter: the barometer,
    zeroed at boot, pins the height, so the GPS error state converges to the offset and the height estimate stays on
    the truth (the filter without the state splits the offset between the two sensors, by their weights)."""
    sensors = sensor_config(
        gps_markov_sigma_m=0.0, baro_drift_m_sqrt_s=0.0, gps_glitch_start_s=0.0, gps_glitch_up_m=1.0
    )
    results = {}
    for name, estimator in (("with", matched_estimator(sensor_config())), ("without", matched_estimator(sensors))):
        flight = fly(
            load_gait("walk").with_scale(3),
            "hover",
            FlightConfig(nav="ekf", duration_s=40.0, sensors=sensors, estimator=estimator),
        )
        results[name] = (
            flight.estimator_state[X_GPS_BIAS + 2],
            flight.estimator_state[X_POSITION + 2] - flight.final.position_m[2],
        )
    bias, height_error = results["with"]
    assert bias == pytest.approx(1.0, abs=0.1), results
    assert abs(height_error) < 0.1, results
    assert results["without"][1] > 0.15, results  # a sixth of the offset: the barometer weighs 5 times the GPS


def test_a_step_in_the_gps_error_goes_mostly_into_its_state() -> None:
    """A GPS whose error steps by 1.5 m north at 20 s and stays: 10 s later the default filter holds most of the step
    in its GPS error state and its position moves by less than half of it, because the IMU and the GPS velocity say
    the vehicle did not move; the filter without the state moves its position by nearly all of it. (Not all of it: a
    1.5 m step in 10 s is a 6σ event for the Gauss–Markov model, which lets the error wander 0.23 m in that time.)"""
    sensors = sensor_config(gps_markov_sigma_m=0.0, gps_glitch_start_s=20.0, gps_glitch_north_m=1.5)
    moved = {}
    for name, estimator in (("with", matched_estimator(sensor_config())), ("without", matched_estimator(sensors))):
        flight = fly(
            load_gait("walk").with_scale(3),
            "hover",
            FlightConfig(nav="ekf", duration_s=30.0, sensors=sensors, estimator=estimator, sensor_seed=2),
        )
        moved[name] = (
            flight.estimator_state[X_POSITION] - flight.final.position_m[0],
            flight.estimator_state[X_GPS_BIAS],
        )
    assert moved["with"][1] > 0.75 and abs(moved["with"][0]) < 0.75, moved
    assert moved["without"][0] > 1.2, moved


def test_the_barometer_bias_state_follows_its_drift() -> None:
    """A barometer drifting at 0.1 m/√s (ten times the default) with a white GPS: over a 60 s hover the filter's
    barometer bias state follows the true drift."""
    sensors = sensor_config(gps_markov_sigma_m=0.0, baro_drift_m_sqrt_s=0.1)
    flight = fly(
        load_gait("walk").with_scale(3),
        "hover",
        FlightConfig(nav="ekf", duration_s=60.0, sensors=sensors, sensor_seed=1),
    )
    drift = flight.sensor_baro_drift_m
    assert abs(drift) > 0.3  # a drift worth finding
    assert flight.estimator_state[X_BARO_BIAS] == pytest.approx(drift, abs=0.1)
    assert abs(flight.estimator_state[X_POSITION + 2] - flight.final.position_m[2]) < 0.15
