"""Simulated sensors: IMU, GPS, barometer, magnetometer and ESC telemetry, sampled from the true state each tick.

Each writes its part of the estimator's measurement row (the ``MEAS_*`` layout of :mod:`autopilot.estimator`).
Models (docs/estimation.md; parameter names follow ArduPilot's SIM_* where it has them):

- **IMU** every tick: gyro ω + b_g + n_g and accelerometer f + b_a + n_a, with f the mean specific force over the
  tick (Rᵀ (Δv/h − g), delta-velocity form), per-axis scale factor, saturation; white noise of density ``*_noise``
  (per-sample σ = density/√h), a turn-on bias drawn once, and a bias random walk.
- **GPS** every ``gps_period_ticks``: position + first-order Gauss–Markov error (σ, τ) + white noise, velocity + white
  noise, delivered ``gps_lag_ticks`` later (the receiver's latency); none during an outage.
  A glitch adds a fixed offset to the positions sampled inside its window (as ArduPilot's SIM_GPS1_GLTCH).
- **Vibration** (ArduPilot's SIM_ACC1_RND, SIM_GYR1_RND): extra white noise on the accelerometer and gyro scaled by
  the throttle (mean |ϖᵢ| / ϖ_max), with the variance of ArduPilot's uniform ±amplitude.
- **Barometer**: height + white noise + a random-walk drift; **magnetometer**: Rᵀ m_earth + hard-iron offset + white
  noise; **ESC telemetry**: rotor speed + white noise, quantised; **tilt encoders**: the servo's angle + white noise,
  quantised.

Randomness comes in as a block of unit normals (one row of ``SENSOR_NOISE_SIZE`` per tick) from a seeded
``numpy.random.Generator``; nothing reads global state.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, NamedTuple

import numpy as np

from autopilot.estimator import (
    MEAS_ACCEL,
    MEAS_BARO_HEIGHT,
    MEAS_BARO_VALID,
    MEAS_GPS_AGE,
    MEAS_GPS_POSITION,
    MEAS_GPS_VALID,
    MEAS_GPS_VELOCITY,
    MEAS_GYRO,
    MEAS_MAG,
    MEAS_MAG_VALID,
    MEAS_ROTOR_SPEED,
)
from autopilot.kernel import inner_stage, stage
from autopilot.layout import Layout
from sitl.physics import STATE_BODY_RATE, STATE_POSITION, STATE_ROTATION, STATE_ROTOR_SPEED, STATE_VELOCITY
from sitl.world.profile import Sensors

# Columns of a tick's noise row.
NOISE = Layout(
    "sensor noise",
    gyro=3,
    accel=3,
    gyro_walk=3,
    accel_walk=3,
    gps_markov=3,
    gps_position=3,
    gps_velocity=3,
    baro=1,
    baro_walk=1,
    mag=3,
    esc=4,
    vibration_accel=3,
    vibration_gyro=3,
    encoder=4,
)
N_GYRO, N_ACCEL, N_GYRO_WALK, N_ACCEL_WALK = (
    NOISE.gyro.start,
    NOISE.accel.start,
    NOISE.gyro_walk.start,
    NOISE.accel_walk.start,
)
N_GPS_MARKOV, N_GPS_POSITION, N_GPS_VELOCITY = (
    NOISE.gps_markov.start,
    NOISE.gps_position.start,
    NOISE.gps_velocity.start,
)
N_BARO, N_BARO_WALK, N_MAG, N_ESC = NOISE.baro.start, NOISE.baro_walk.start, NOISE.mag.start, NOISE.esc.start
N_VIBRATION_ACCEL, N_VIBRATION_GYRO = NOISE.vibration_accel.start, NOISE.vibration_gyro.start
N_ENCODER = NOISE.encoder.start
SENSOR_NOISE_SIZE = NOISE.size
# The IMU biases the sensors carry (SensorMemory.bias), and the flight log's bias rows.
IMU_BIAS = Layout("IMU bias", gyro=3, accel=3)  # [rad/s], [m/s²], body FLU
BIAS_GYRO, BIAS_ACCEL = IMU_BIAS.gyro.start, IMU_BIAS.accel.start
IMU_BIAS_SIZE = IMU_BIAS.size
UNIFORM_TO_SIGMA = 1.0 / math.sqrt(3.0)  # σ of a uniform ±1
GPS_SLOTS = 16  # GPS samples in flight between measurement and delivery
# A GPS sample in flight (a row of SensorMemory.gps_pending): the tick it is delivered (< 0: a free slot), the
# position [m] and velocity [m/s] it carries, the tick it was taken.
GPS_SLOT = Layout("GPS slot", due_tick=1, position=3, velocity=3, sampled_tick=1)
SLOT_DUE_TICK, SLOT_POSITION = GPS_SLOT.due_tick.start, GPS_SLOT.position.start
SLOT_VELOCITY, SLOT_SAMPLED_TICK = GPS_SLOT.velocity.start, GPS_SLOT.sampled_tick.start


class SensorConfig(NamedTuple):
    """Sensor models (SI units; densities per √Hz; periods and lags in ticks of ``step_s``)."""

    step_s: float
    gyro_noise: float  # SIM_GYR1_RND as a density [rad/s/√Hz]
    accel_noise: float  # SIM_ACC1_RND as a density [m/s²/√Hz]
    gyro_bias_walk: float  # [rad/s²/√Hz]
    accel_bias_walk: float  # [m/s³/√Hz]
    gyro_scale: np.ndarray  # (3,): 1 + scale-factor error
    accel_scale: np.ndarray  # (3,)
    gyro_limit_rad_s: float
    accel_limit_m_s2: float
    gps_period_ticks: int
    gps_lag_ticks: int  # SIM_GPS1_LAG_MS / step
    gps_markov_sigma_m: float
    gps_markov_time_s: float
    gps_position_noise_m: float
    gps_velocity_noise_m_s: float
    gps_outage_start_s: float
    gps_outage_end_s: float
    baro_period_ticks: int
    baro_noise_m: float  # SIM_BARO_RND
    baro_drift_m_sqrt_s: float
    mag_period_ticks: int
    earth_field_gauss: np.ndarray  # (3,) world frame
    mag_offset_gauss: np.ndarray  # (3,) hard iron, body frame (SIM_MAG1_OFS)
    mag_noise_gauss: float  # SIM_MAG_RND
    esc_noise_rad_s: float
    esc_quantum_rad_s: float
    vibration_accel_m_s2: float  # SIM_ACC1_RND: uniform ±amplitude at full throttle
    vibration_gyro_rad_s: float  # SIM_GYR1_RND (in rad/s here)
    full_speed_rad_s: float  # ϖ at full throttle
    gps_glitch_start_s: float
    gps_glitch_end_s: float
    gps_glitch_m: np.ndarray  # (3,) world frame (X north, Y west, Z up)
    gps_satellites: int
    encoder_noise_rad: float
    encoder_quantum_rad: float


class SensorMemory(NamedTuple):
    """What the sensors carry: the IMU biases (6,), the GPS Gauss–Markov error (3,), the barometer drift (1,),
    GPS samples in flight (GPS_SLOTS rows of the GPS_SLOT layout; a due tick of −1 is an empty slot), the
    previous true velocity (3,) for the delta-velocity accelerometer, the tick count (1,) and the tick of the last GPS
    delivery (1,; −1: none yet)."""

    bias: np.ndarray
    gps_markov: np.ndarray
    baro_drift: np.ndarray
    gps_pending: np.ndarray
    previous_velocity: np.ndarray
    tick: np.ndarray
    last_fix_tick: np.ndarray


def earth_field(declination_deg: float, inclination_deg: float, strength_gauss: float) -> np.ndarray:
    """The Earth's field in the seed world frame (X north, Y west, Z up) for a declination (east +) and an
    inclination (down +)."""
    d, i = math.radians(declination_deg), math.radians(inclination_deg)
    return strength_gauss * np.array([math.cos(i) * math.cos(d), -math.cos(i) * math.sin(d), -math.sin(i)])


def sensor_config(
    step_s: float = 1e-3, sensors: Sensors | None = None, full_speed_rad_s: float = 800.0, **changes: Any
) -> SensorConfig:
    """The compiled sensor models for a loop stepped at ``step_s`` [s] from a world profile's ``[sensors]`` table
    (default: :class:`sitl.world.profile.Sensors`), with ``changes`` to its fields; ``full_speed_rad_s`` is the rotor
    speed at full throttle (the vibration's scale; the airframe's ϖ_max)."""
    model = replace(sensors or Sensors(), **changes)
    gps_rate_hz, gps_lag_s = model.gps_rate_hz, model.gps_lag_s
    period = int(round(1.0 / (gps_rate_hz * step_s)))
    lag = int(round(gps_lag_s / step_s))
    if lag // period + 2 > GPS_SLOTS:
        raise ValueError(f"GPS lag {gps_lag_s} s at {gps_rate_hz} Hz keeps more than {GPS_SLOTS - 2} samples in flight")
    m = model
    return SensorConfig(
        step_s=step_s,
        gyro_noise=m.gyro_noise,
        accel_noise=m.accel_noise,
        gyro_bias_walk=m.gyro_bias_walk,
        accel_bias_walk=m.accel_bias_walk,
        gyro_scale=np.ones(3),
        accel_scale=np.ones(3),
        gyro_limit_rad_s=math.radians(2000.0),
        accel_limit_m_s2=16 * 9.80665,
        gps_period_ticks=period,
        gps_lag_ticks=lag,
        gps_markov_sigma_m=m.gps_markov_sigma_m,
        gps_markov_time_s=m.gps_markov_time_s,
        gps_position_noise_m=m.gps_position_noise_m,
        gps_velocity_noise_m_s=m.gps_velocity_noise_m_s,
        gps_outage_start_s=m.gps_outage_start_s,
        gps_outage_end_s=m.gps_outage_end_s,
        baro_period_ticks=int(round(1.0 / (m.baro_rate_hz * step_s))),
        baro_noise_m=m.baro_noise_m,
        baro_drift_m_sqrt_s=m.baro_drift_m_sqrt_s,
        mag_period_ticks=int(round(1.0 / (m.mag_rate_hz * step_s))),
        earth_field_gauss=earth_field(m.declination_deg, m.inclination_deg, m.field_gauss),
        # SIM_MAG1_OFS is body FRD in mgauss; the readings are FLU in gauss
        mag_offset_gauss=1e-3 * np.array([m.mag_offset_x_mgauss, -m.mag_offset_y_mgauss, -m.mag_offset_z_mgauss]),
        mag_noise_gauss=m.mag_noise_gauss,
        esc_noise_rad_s=m.esc_noise_rad_s,
        esc_quantum_rad_s=m.esc_quantum_rad_s,
        vibration_accel_m_s2=m.vibration_accel_m_s2,
        vibration_gyro_rad_s=math.radians(m.vibration_gyro_deg_s),
        full_speed_rad_s=full_speed_rad_s,
        gps_glitch_start_s=m.gps_glitch_start_s,
        gps_glitch_end_s=m.gps_glitch_end_s,
        gps_glitch_m=np.array([m.gps_glitch_north_m, -m.gps_glitch_east_m, m.gps_glitch_up_m]),
        gps_satellites=int(m.gps_satellites),
        encoder_noise_rad=m.encoder_noise_rad,
        encoder_quantum_rad=m.encoder_quantum_rad,
    )


#: 1σ of the IMU's turn-on biases: gyro [rad/s], accelerometer [m/s²] (a hobby MEMS IMU's datasheet figures; the
#: filter's initial bias sigmas are these, as a filter tuned from the datasheet's are).
TURN_ON_BIAS_SIGMA = (0.005, 0.1)


def new_sensor_memory(
    rng: np.random.Generator,
    turn_on_bias: tuple[float, float] = TURN_ON_BIAS_SIGMA,
    velocity_m_s: np.ndarray | None = None,
    gps_error_sigma_m: float = 0.0,
) -> SensorMemory:
    """Fresh sensors: turn-on gyro [rad/s] and accelerometer [m/s²] biases drawn with the given 1σ, the GPS's
    Gauss–Markov error drawn from its stationary distribution (``gps_error_sigma_m``: a receiver is already wrong
    when it is turned on), the barometer zeroed, no GPS sample in flight."""
    bias = np.concatenate([rng.normal(0.0, turn_on_bias[0], 3), rng.normal(0.0, turn_on_bias[1], 3)])
    gps_error = rng.normal(0.0, gps_error_sigma_m, 3)
    pending = np.zeros((GPS_SLOTS, GPS_SLOT.size))
    pending[:, SLOT_DUE_TICK] = -1.0
    previous = np.zeros(3) if velocity_m_s is None else np.array(velocity_m_s, dtype=np.float64)
    return SensorMemory(
        bias, gps_error, np.zeros(1), pending, previous, np.zeros(1, dtype=np.int64), np.full(1, -1, dtype=np.int64)
    )


@inner_stage
def _imu(
    config: SensorConfig,
    memory: SensorMemory,
    state: np.ndarray,
    gravity_m_s2: float,
    noise: np.ndarray,
    meas: np.ndarray,
) -> None:
    """The gyro and accelerometer: the biases walk, vibration grows with the rotor speed, the specific force is the
    mean over the tick (world → body), each reading scaled, biased, noisy and clipped to its range."""
    h = config.step_s
    root_h = math.sqrt(h)
    bias = memory.bias
    for i in range(3):
        bias[BIAS_GYRO + i] += config.gyro_bias_walk * root_h * noise[N_GYRO_WALK + i]
        bias[BIAS_ACCEL + i] += config.accel_bias_walk * root_h * noise[N_ACCEL_WALK + i]
    R = STATE_ROTATION
    throttle = 0.0
    for i in range(4):
        throttle += abs(state[STATE_ROTOR_SPEED + i])
    throttle *= 0.25 / config.full_speed_rad_s
    vibration_accel = config.vibration_accel_m_s2 * throttle * UNIFORM_TO_SIGMA
    vibration_gyro = config.vibration_gyro_rad_s * throttle * UNIFORM_TO_SIGMA
    # mean specific force over the tick in the world frame, then in the body frame
    wx = (state[STATE_VELOCITY] - memory.previous_velocity[0]) / h
    wy = (state[STATE_VELOCITY + 1] - memory.previous_velocity[1]) / h
    wz = (state[STATE_VELOCITY + 2] - memory.previous_velocity[2]) / h + gravity_m_s2
    for i in range(3):
        memory.previous_velocity[i] = state[STATE_VELOCITY + i]
        specific = state[R + i] * wx + state[R + 3 + i] * wy + state[R + 6 + i] * wz
        accel = (
            config.accel_scale[i] * specific
            + bias[BIAS_ACCEL + i]
            + config.accel_noise / root_h * noise[N_ACCEL + i]
            + vibration_accel * noise[N_VIBRATION_ACCEL + i]
        )
        gyro = (
            config.gyro_scale[i] * state[STATE_BODY_RATE + i]
            + bias[BIAS_GYRO + i]
            + config.gyro_noise / root_h * noise[N_GYRO + i]
            + vibration_gyro * noise[N_VIBRATION_GYRO + i]
        )
        meas[MEAS_ACCEL + i] = min(config.accel_limit_m_s2, max(-config.accel_limit_m_s2, accel))
        meas[MEAS_GYRO + i] = min(config.gyro_limit_rad_s, max(-config.gyro_limit_rad_s, gyro))


@inner_stage
def _gps(
    config: SensorConfig,
    memory: SensorMemory,
    state: np.ndarray,
    tick: int,
    time_s: float,
    noise: np.ndarray,
    meas: np.ndarray,
) -> None:
    """The GPS: a Gauss–Markov error advanced every tick; a sample taken every period (none in an outage, offset in a
    glitch) waits in a free slot and is delivered ``gps_lag_ticks`` later."""
    decay = math.exp(-config.step_s / config.gps_markov_time_s)
    drive = config.gps_markov_sigma_m * math.sqrt(1.0 - decay * decay)
    for i in range(3):
        memory.gps_markov[i] = decay * memory.gps_markov[i] + drive * noise[N_GPS_MARKOV + i]
    pending = memory.gps_pending
    outage = config.gps_outage_start_s <= time_s < config.gps_outage_end_s
    glitch = 1.0 if config.gps_glitch_start_s <= time_s < config.gps_glitch_end_s else 0.0
    if tick % config.gps_period_ticks == 0 and not outage:
        for slot in range(pending.shape[0]):
            if pending[slot, SLOT_DUE_TICK] < 0.0:
                pending[slot, SLOT_DUE_TICK] = tick + config.gps_lag_ticks
                for i in range(3):
                    pending[slot, SLOT_POSITION + i] = (
                        state[STATE_POSITION + i]
                        + memory.gps_markov[i]
                        + config.gps_position_noise_m * noise[N_GPS_POSITION + i]
                        + glitch * config.gps_glitch_m[i]
                    )
                    pending[slot, SLOT_VELOCITY + i] = (
                        state[STATE_VELOCITY + i] + config.gps_velocity_noise_m_s * noise[N_GPS_VELOCITY + i]
                    )
                pending[slot, SLOT_SAMPLED_TICK] = tick
                break
    meas[MEAS_GPS_VALID] = 0.0
    for slot in range(pending.shape[0]):
        if 0.0 <= pending[slot, SLOT_DUE_TICK] <= tick:
            meas[MEAS_GPS_VALID] = 1.0
            for i in range(3):
                meas[MEAS_GPS_POSITION + i] = pending[slot, SLOT_POSITION + i]
                meas[MEAS_GPS_VELOCITY + i] = pending[slot, SLOT_VELOCITY + i]
            meas[MEAS_GPS_AGE] = tick - pending[slot, SLOT_SAMPLED_TICK]
            pending[slot, SLOT_DUE_TICK] = -1.0
            memory.last_fix_tick[0] = tick
            break


@inner_stage
def _baro_mag_esc(
    config: SensorConfig, memory: SensorMemory, state: np.ndarray, tick: int, noise: np.ndarray, meas: np.ndarray
) -> None:
    """The barometer (height, a drift walking every tick), the magnetometer (Rᵀ m + hard iron + noise) at their
    periods, and the ESC telemetry (noisy rotor speeds, quantised) every tick."""
    memory.baro_drift[0] += config.baro_drift_m_sqrt_s * math.sqrt(config.step_s) * noise[N_BARO_WALK]
    meas[MEAS_BARO_VALID] = 0.0
    if tick % config.baro_period_ticks == 0:
        meas[MEAS_BARO_VALID] = 1.0
        meas[MEAS_BARO_HEIGHT] = state[STATE_POSITION + 2] + memory.baro_drift[0] + config.baro_noise_m * noise[N_BARO]
    R = STATE_ROTATION
    meas[MEAS_MAG_VALID] = 0.0
    if tick % config.mag_period_ticks == 0:
        meas[MEAS_MAG_VALID] = 1.0
        m = config.earth_field_gauss
        for i in range(3):
            meas[MEAS_MAG + i] = (
                state[R + i] * m[0]
                + state[R + 3 + i] * m[1]
                + state[R + 6 + i] * m[2]
                + config.mag_offset_gauss[i]
                + config.mag_noise_gauss * noise[N_MAG + i]
            )
    q = config.esc_quantum_rad_s
    for i in range(4):
        value = state[STATE_ROTOR_SPEED + i] + config.esc_noise_rad_s * noise[N_ESC + i]
        meas[MEAS_ROTOR_SPEED + i] = q * math.floor(value / q + 0.5) if q > 0.0 else value


@stage
def sample_sensors(
    config: SensorConfig,
    memory: SensorMemory,
    state: np.ndarray,
    gravity_m_s2: float,
    time_s: float,
    noise: np.ndarray,
    meas: np.ndarray,
) -> None:
    """Write this tick's measurement row ``meas`` from the true ``state`` (the physics' layout) at ``time_s``;
    ``noise``: this tick's unit normals (SENSOR_NOISE_SIZE,)."""
    tick = memory.tick[0] + 1
    memory.tick[0] = tick
    _imu(config, memory, state, gravity_m_s2, noise, meas)
    _gps(config, memory, state, tick, time_s, noise, meas)
    _baro_mag_esc(config, memory, state, tick, noise, meas)


@stage
def encoder_reading(config: SensorConfig, noise: np.ndarray, tilt_rad: np.ndarray) -> None:
    """The tilt-servo encoders (4,) in place: the servo's angle [rad] + white noise, quantised; ``noise`` is this
    tick's row (its N_ENCODER columns)."""
    q = config.encoder_quantum_rad
    for i in range(4):
        value = tilt_rad[i] + config.encoder_noise_rad * noise[N_ENCODER + i]
        tilt_rad[i] = q * math.floor(value / q + 0.5) if q > 0.0 else value
