"""The simulated sensors (sitl.sensors) one effect at a time against what each model says, and the filter's answer to
a GPS glitch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.estimator import (
    FUSE_GPS_POSITION,
    MEAS_GPS_VALID,
    MEAS_MAG_VALID,
    MEAS_SIZE,
    MEASUREMENT,
)
from autopilot.gaits import load_gait
from sitl.closed_loop import FlightConfig, fly
from sitl.physics import POSITION, ROTATION, ROTOR_SPEED
from sitl.plant import VehicleState
from sitl.sensors import (
    NOISE,
    SENSOR_NOISE_SIZE,
    encoder_reading,
    new_sensor_memory,
    sample_sensors,
    sensor_config,
)
from sitl.world.profile import IDEAL
from sitl.world.sim_parameters import sim_values, world_from_sim_values

QUIET = dict(
    gyro_noise=0.0,
    accel_noise=0.0,
    gyro_bias_walk=0.0,
    accel_bias_walk=0.0,
    gps_markov_sigma_m=0.0,
    gps_position_noise_m=0.0,
    gps_velocity_noise_m_s=0.0,
    baro_noise_m=0.0,
    baro_drift_m_sqrt_s=0.0,
    mag_noise_gauss=0.0,
    encoder_noise_rad=0.0,
    encoder_quantum_rad=0.0,
)


def _readings(config, state: np.ndarray, n: int, seed: int = 0, time_s=None) -> np.ndarray:
    """n measurement rows from a vehicle held in ``state`` (no turn-on bias)."""
    rng = np.random.default_rng(seed)
    memory = new_sensor_memory(rng, turn_on_bias=(0.0, 0.0))
    noise = rng.standard_normal((n, SENSOR_NOISE_SIZE))
    rows = np.zeros((n, MEAS_SIZE))
    for k in range(n):
        t = k * config.step_s if time_s is None else time_s[k]
        sample_sensors(config, memory, state, 9.8, t, noise[k], rows[k])
    return rows


def _hover_state(rotor_speed_rad_s: float) -> np.ndarray:
    state = VehicleState.level().to_array()
    state[ROTOR_SPEED] = rotor_speed_rad_s * np.array([1.0, -1.0, 1.0, -1.0])
    return state


def test_vibration_scales_with_throttle_as_ardupilots_uniform_amplitude() -> None:
    """SIM_ACC1_RND = 4 m/s² and SIM_GYR1_RND = 10 deg/s at half throttle (|ϖ| = 400 of 800 rad/s): σ = a·0.5/√3."""
    config = sensor_config(1e-3, None, 800.0, **QUIET, vibration_accel_m_s2=4.0, vibration_gyro_deg_s=10.0)
    rows = _readings(config, _hover_state(400.0), 40000)
    accel_sigma = rows[:, MEASUREMENT.accel.slice].std(axis=0)
    gyro_sigma = rows[:, MEASUREMENT.gyro.slice].std(axis=0)
    np.testing.assert_allclose(accel_sigma, 4.0 * 0.5 / math.sqrt(3.0), rtol=0.03)
    np.testing.assert_allclose(gyro_sigma, math.radians(10.0) * 0.5 / math.sqrt(3.0), rtol=0.03)
    still = _readings(config, _hover_state(0.0), 2000)
    assert np.all(still[:, MEASUREMENT.accel.slice].std(axis=0) < 1e-9)  # motors stopped: no vibration


def test_a_gps_glitch_offsets_the_fixes_in_its_window_only() -> None:
    """15 m north, 5 m east, 2 m up from 1.0 s to 2.0 s: world offset (15, −5, 2) (X north, Y west, Z up)."""
    config = sensor_config(
        1e-3,
        None,
        **QUIET,
        gps_lag_s=0.0,
        gps_glitch_start_s=1.0,
        gps_glitch_end_s=2.0,
        gps_glitch_north_m=15.0,
        gps_glitch_east_m=5.0,
        gps_glitch_up_m=2.0,
    )
    state = _hover_state(400.0)
    state[POSITION] = (1.0, 2.0, 3.0)
    rows = _readings(config, state, 3000)
    t = np.arange(1, 3001) * 1e-3  # the tick a row ends (the sensors' clock counts from 1)
    fixes = rows[:, MEAS_GPS_VALID] == 1.0
    inside = fixes & (t > 1.0) & (t <= 2.0)
    outside = fixes & ~((t > 1.0) & (t <= 2.0))
    np.testing.assert_allclose(rows[inside][:, MEASUREMENT.gps_position.slice], [[16.0, -3.0, 5.0]] * 10)
    np.testing.assert_allclose(rows[outside][:, MEASUREMENT.gps_position.slice], [[1.0, 2.0, 3.0]] * 20)


def test_the_hard_iron_offset_is_added_in_the_body_frame() -> None:
    """SIM_MAG1_OFS (FRD, mgauss) = (100, 50, −30) reads as (0.1, −0.05, 0.03) gauss FLU over Rᵀ m_earth."""
    config = sensor_config(
        1e-3, None, **QUIET, mag_offset_x_mgauss=100.0, mag_offset_y_mgauss=50.0, mag_offset_z_mgauss=-30.0
    )
    state = _hover_state(400.0)
    rows = _readings(config, state, 100)
    row = rows[rows[:, MEAS_MAG_VALID] == 1.0][0]
    expected = state[ROTATION].reshape(3, 3).T @ config.earth_field_gauss + [0.1, -0.05, 0.03]
    np.testing.assert_allclose(row[MEASUREMENT.mag.slice], expected, atol=1e-12)


def test_the_tilt_encoders_add_noise_and_quantise() -> None:
    q = 2.0 * math.pi / 4096
    quantised = sensor_config(1e-3, None, encoder_noise_rad=0.0, encoder_quantum_rad=q)
    tilt = np.array([0.1, -0.2, 0.3001, 0.0])
    encoder_reading(quantised, np.zeros(SENSOR_NOISE_SIZE), tilt)
    np.testing.assert_allclose(tilt, np.round(np.array([0.1, -0.2, 0.3001, 0.0]) / q) * q)
    noisy = sensor_config(1e-3, None, encoder_noise_rad=0.01, encoder_quantum_rad=0.0)
    rng = np.random.default_rng(1)
    readings = []
    for row in rng.standard_normal((20000, SENSOR_NOISE_SIZE)):
        reading = np.zeros(4)
        encoder_reading(noisy, row, reading)
        assert np.array_equal(reading, 0.01 * row[NOISE.encoder.slice])
        readings.append(reading)
    assert np.std(readings) == pytest.approx(0.01, rel=0.03)


def test_the_filter_rejects_a_three_second_gps_glitch() -> None:
    """A 15 m jump of every fix for 3 s while hovering: the innovation gate refuses the fixes, the estimate stays
    within 1 m of the truth (dead reckoning on the IMU, barometer and magnetometer), and the GPS is fused again
    after it."""
    sensors = sensor_config(
        gps_markov_sigma_m=0.0, gps_glitch_start_s=20.0, gps_glitch_end_s=23.0, gps_glitch_north_m=15.0
    )
    flight = fly(
        load_gait("walk").with_scale(3),
        "hover",
        FlightConfig(nav="ekf", duration_s=35.0, log_rate_hz=10.0, sensors=sensors, sensor_seed=2),
    )
    log = flight.log
    error = np.linalg.norm(log.position_m - log.nav_position_m, axis=1)
    assert np.max(error[log.time_s >= 10.0]) < 1.0, np.max(error[log.time_s >= 10.0])
    assert flight.estimator_rejected[FUSE_GPS_POSITION] >= 25  # 30 glitched fixes × 3 axes, most refused
    assert np.max(error[log.time_s >= 30.0]) < 0.5
    clean = fly(
        load_gait("walk").with_scale(3),
        "hover",
        FlightConfig(
            nav="ekf", duration_s=35.0, log_rate_hz=10.0, sensors=sensor_config(gps_markov_sigma_m=0.0), sensor_seed=2
        ),
    )
    assert clean.estimator_rejected[FUSE_GPS_POSITION] < 5


def test_sim_parameters_set_the_sensor_models() -> None:
    """SIM_GPS1_LAG_MS, SIM_GPS1_HZ, SIM_ACC1_RND, SIM_BARO_RND, SIM_MAG1_OFS_* and a glitch in degrees reach the
    profile (the glitch in metres at home's latitude); the profile's own values come back as the defaults."""
    values = sim_values(IDEAL)
    assert (values["SIM_GPS1_LAG_MS"], values["SIM_GPS1_HZ"], values["SIM_GPS1_ENABLE"]) == (200, 10, 1.0)
    values.update(
        SIM_GPS1_LAG_MS=100,
        SIM_GPS1_HZ=5,
        SIM_ACC1_RND=3.0,
        SIM_BARO_RND=0.8,
        SIM_MAG1_OFS_X=40.0,
        SIM_GPS1_GLTCH_X=1e-4,
        SIM_GPS1_GLTCH_Y=1e-4,
    )
    sensors = world_from_sim_values(IDEAL, values, latitude_deg=60.0).sensors
    assert (sensors.gps_lag_s, sensors.gps_rate_hz, sensors.vibration_accel_m_s2, sensors.baro_noise_m) == (
        0.1,
        5.0,
        3.0,
        0.8,
    )
    assert sensors.mag_offset_x_mgauss == 40.0 and sensors.gps_glitch_start_s == 0.0
    assert sensors.gps_glitch_north_m == pytest.approx(11.13, abs=0.01)
    assert sensors.gps_glitch_east_m == pytest.approx(11.13 * 0.5, abs=0.01)
    assert world_from_sim_values(IDEAL, sim_values(IDEAL)).sensors == IDEAL.sensors
