"""The navigation filter: an error-state extended Kalman filter on the IMU, GPS, barometer and magnetometer.

Nominal state (flat, ``X_*``): position p, velocity v (world, Z up), attitude R (body FLU → world), gyro bias b_g,
accelerometer bias b_a, the GPS receiver's position error b_p (world) and the barometer's bias b_h. Error state (19,
``E_*``): δp, δv, δθ (body-frame attitude error, R_true = R Exp(δθ)), δb_g, δb_a, δb_p, δb_h. Frames and conventions
as everywhere in the autopilot (docs/model.md §2); equations in docs/estimation.md.

- **Prediction**, every tick with the IMU sample (delta-velocity form: the mean specific force over the tick, and
  the body rate): ω̂ = ω_m − b_g, f̂ = f_m − b_a, a = R f̂ + (0, 0, −g); p ← p + v h + ½ a h², v ← v + a h,
  R ← R Exp(ω̂ h). The covariance every ``covariance_every`` ticks over Δt: P ← Φ P Φᵀ + Q, Φ = I + A Δt with
  δṗ = δv, δv̇ = −R [f̂]× δθ − R δb_a, δθ̇ = −[ω̂]× δθ − δb_g, random-walk IMU and barometer biases, a first-order
  Gauss–Markov GPS error δḃ_p = −δb_p/τ + w (b_p decays by e^(−Δt/τ) at each covariance step too). Φ is sparse and
  applied block by block.
- **Corrections**, scalar and sequential, each gated (NIS = ν²/S ≤ ``gate_sigma[kind]``²): GPS position (p + b_p) and
  velocity, barometric height (p_z + b_h), magnetometer heading (the body field levelled by the estimate, against the
  known declination).
- **Delay compensation** (as a state buffer): a GPS sample measured ``age`` ticks ago is fused at its own time. The
  filter restores the snapshot taken then, fuses, and replays the buffered measurements up to now. With
  ``delay_compensation`` off it is fused as if it were current (for comparison).
- **Health**: covariance symmetrised, its diagonal bounded; NIS of the last correction of each kind kept; a
  non-finite result resets the filter to its last good snapshot.

Pure and compiled: no I/O, no clock; measurements arrive as a flat array of the ``MEAS_*`` layout this module owns.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from autopilot.frames import rotation_from_euler, rotation_vector_exp, wrap_angle
from autopilot.kernel import inner_stage, stage
from autopilot.layout import Layout
from autopilot.navigation import NAV_BODY_RATE, NAV_POSITION, NAV_ROTATION, NAV_ROTOR_SPEED, NAV_VELOCITY

# Measurement layout (one row per tick, written by the sensors, read here).
MEASUREMENT = Layout(
    "measurement",
    gyro=3,  # body rate [rad/s], FLU
    accel=3,  # mean specific force over the tick [m/s²], FLU
    gps_valid=1,  # 1.0 when a GPS sample is delivered on this tick
    gps_position=3,  # world position [m] (the local frame of home), Z up
    gps_velocity=3,  # world velocity [m/s]
    gps_age=1,  # ticks between the sample's time and its delivery (the receiver's latency)
    baro_valid=1,
    baro_height=1,  # barometric height above home [m]
    mag_valid=1,
    mag=3,  # magnetic field in the body frame [gauss]
    rotor_speed=4,  # ESC telemetry, signed rotor speeds [rad/s]
)
MEAS_GYRO, MEAS_ACCEL = MEASUREMENT.gyro.start, MEASUREMENT.accel.start
MEAS_GPS_VALID, MEAS_GPS_POSITION = MEASUREMENT.gps_valid.start, MEASUREMENT.gps_position.start
MEAS_GPS_VELOCITY, MEAS_GPS_AGE = MEASUREMENT.gps_velocity.start, MEASUREMENT.gps_age.start
MEAS_BARO_VALID, MEAS_BARO_HEIGHT = MEASUREMENT.baro_valid.start, MEASUREMENT.baro_height.start
MEAS_MAG_VALID, MEAS_MAG = MEASUREMENT.mag_valid.start, MEASUREMENT.mag.start
MEAS_ROTOR_SPEED = MEASUREMENT.rotor_speed.start
MEAS_SIZE = MEASUREMENT.size

# Nominal state layout.
NOMINAL = Layout(
    "nominal state", position=3, velocity=3, rotation=9, gyro_bias=3, accel_bias=3, gps_bias=3, baro_bias=1
)
X_POSITION, X_VELOCITY, X_ROTATION = NOMINAL.position.start, NOMINAL.velocity.start, NOMINAL.rotation.start
X_GYRO_BIAS, X_ACCEL_BIAS = NOMINAL.gyro_bias.start, NOMINAL.accel_bias.start
X_GPS_BIAS, X_BARO_BIAS = NOMINAL.gps_bias.start, NOMINAL.baro_bias.start
X_SIZE = NOMINAL.size
# Error state layout (the covariance's rows and columns).
ERROR = Layout("error state", position=3, velocity=3, attitude=3, gyro_bias=3, accel_bias=3, gps_bias=3, baro_bias=1)
E_POSITION, E_VELOCITY, E_ATTITUDE = ERROR.position.start, ERROR.velocity.start, ERROR.attitude.start
E_GYRO_BIAS, E_ACCEL_BIAS = ERROR.gyro_bias.start, ERROR.accel_bias.start
E_GPS_BIAS, E_BARO_BIAS = ERROR.gps_bias.start, ERROR.baro_bias.start
E_SIZE = ERROR.size
E_NAVIGATION_SIZE = ERROR.attitude.stop  # δp, δv, δθ: the navigation errors ahead of the biases


class Correction(NamedTuple):
    """One kind of correction the filter makes: what it corrects with, the parameter of its innovation gate
    (ArduPilot's EKF3 name, in percent of σ) and that gate's default [σ]."""

    what: str
    gate_parameter: str
    gate_sigma: float


#: The kinds of correction, in the order of EstimatorMemory.nis / fused / rejected and of ``gate_sigma`` (their
#: indices are the FUSE_* below); the gates are ArduPilot Copter's EKF3 defaults.
CORRECTIONS = (
    Correction(what="GPS position", gate_parameter="EK3_POS_I_GATE", gate_sigma=5.0),
    Correction(what="GPS velocity", gate_parameter="EK3_VEL_I_GATE", gate_sigma=5.0),
    Correction(what="barometer height", gate_parameter="EK3_HGT_I_GATE", gate_sigma=5.0),
    Correction(what="magnetometer heading", gate_parameter="EK3_MAG_I_GATE", gate_sigma=3.0),
)
# np.int64, not int: numba would compile the correction once per kind for a literal int argument.
FUSE_GPS_POSITION, FUSE_GPS_VELOCITY, FUSE_BARO, FUSE_MAG = (np.int64(k) for k in range(len(CORRECTIONS)))
FUSE_KINDS = len(CORRECTIONS)
#: The innovation gates [σ] of the corrections, in their order.
INNOVATION_GATES_SIGMA: tuple[float, float, float, float] = tuple(c.gate_sigma for c in CORRECTIONS)  # type: ignore[assignment]


class EstimatorConfig(NamedTuple):
    """What the filter assumes (noise densities and sigmas in SI units) and how it runs.

    ``gyro_noise`` [rad/s/√Hz], ``accel_noise`` [m/s²/√Hz]; ``gyro_bias_walk`` [rad/s²/√Hz], ``accel_bias_walk``
    [m/s³/√Hz]; ``gps_position_sigma_m``, ``gps_velocity_sigma_m_s``, ``baro_sigma_m``, ``heading_sigma_rad``: 1σ of one
    sample's white error; ``gps_bias_sigma_m`` and ``gps_bias_time_s``: the GPS position error's stationary 1σ and
    correlation time (first-order Gauss–Markov); ``baro_bias_walk`` [m/√s]: the barometer's drift; ``gate_sigma``
    (FUSE_KINDS,): the innovation gate of each kind of correction [σ]; ``step_s`` the tick; ``covariance_every``
    ticks per covariance prediction; ``buffer_ticks`` how far back a delayed GPS sample can be fused;
    ``declination_rad`` of the Earth field at home (east positive); ``delay_compensation``; ``gravity_m_s2``.
    """

    gyro_noise: float
    accel_noise: float
    gyro_bias_walk: float
    accel_bias_walk: float
    gps_position_sigma_m: float
    gps_velocity_sigma_m_s: float
    baro_sigma_m: float
    heading_sigma_rad: float
    gate_sigma: np.ndarray  # (FUSE_KINDS,) [σ]
    step_s: float
    covariance_every: int
    buffer_ticks: int
    earth_field: np.ndarray  # (3,)
    delay_compensation: bool
    gravity_m_s2: float
    initial_sigma: np.ndarray  # (E_SIZE,): 1σ of the initial error per error-state component
    gps_bias_sigma_m: float
    gps_bias_time_s: float
    baro_bias_walk: float


class EstimatorMemory(NamedTuple):
    """The filter's state: nominal ``x`` (X_SIZE,), covariance ``cov`` (E_SIZE, E_SIZE), the ring of measurement rows
    (buffer_ticks, MEAS_SIZE) and of snapshots at covariance steps (x and cov), the tick count, per kind of
    correction the last NIS, fused and rejected counts, the last GPS position innovations over their σ (per axis, for
    the whiteness test), and scratch."""

    x: np.ndarray
    cov: np.ndarray
    meas_ring: np.ndarray
    x_ring: np.ndarray
    cov_ring: np.ndarray
    tick: np.ndarray  # int64 (1,)
    nis: np.ndarray  # (FUSE_KINDS,): the last NIS of each kind (GPS position: horizontal, (ν_N² + ν_E²)/(S_N + S_E))
    fused: np.ndarray  # int64 (FUSE_KINDS,)
    rejected: np.ndarray  # int64 (FUSE_KINDS,)
    resets: np.ndarray  # int64 (1,)
    scratch: np.ndarray  # (3, E_SIZE, E_SIZE): Φ's blocks, (Φ P)ᵀ, and a row scratch
    imu_sum: np.ndarray  # (6,): ω̂ and f̂ summed since the last covariance step
    gps_innovation: np.ndarray  # (3,): ν/√S of the last GPS position correction per axis (refused ones too)


def estimator_config(
    step_s: float = 1e-3,
    gravity_m_s2: float = 9.8,
    gyro_noise: float = 3e-3,
    accel_noise: float = 3e-2,
    gyro_bias_walk: float = 1e-4,
    accel_bias_walk: float = 1e-3,
    gps_position_sigma_m: float = 0.5,
    gps_velocity_sigma_m_s: float = 0.1,
    baro_sigma_m: float = 0.3,
    heading_sigma_rad: float = 0.05,
    gate_sigma: float | tuple[float, float, float, float] = INNOVATION_GATES_SIGMA,
    covariance_every: int = 10,
    max_gps_lag_ticks: int = 400,
    earth_field: tuple[float, float, float] = (0.3, 0.0, -0.35),
    delay_compensation: bool = True,
    initial_sigma: tuple[float, ...] | None = None,
    gps_bias_sigma_m: float = 0.0,
    gps_bias_time_s: float = 60.0,
    baro_bias_walk: float = 0.0,
    baro_bias_initial_sigma_m: float = 0.02,
    imu_bias_initial_sigma: tuple[float, float] = (0.01, 0.2),
) -> EstimatorConfig:
    """A filter configuration (defaults: a hobby-grade IMU and GPS; see docs/estimation.md). Without
    ``initial_sigma`` (E_SIZE values) the filter starts 0.5 m, 0.2 m/s, 0.05 rad in roll and pitch and 0.1 rad in yaw,
    ``imu_bias_initial_sigma`` of gyro [rad/s] and accelerometer [m/s²] biases (the IMU's turn-on spread), the GPS
    error at its stationary σ and the barometer at
    ``baro_bias_initial_sigma_m`` (zeroed at boot, as ArduPilot's). With ``gps_bias_sigma_m`` and ``baro_bias_walk``
    0 the two bias states stay at zero and the filter is the one without them."""
    if covariance_every < 1 or max_gps_lag_ticks < covariance_every:
        raise ValueError("covariance_every must be >= 1 and max_gps_lag_ticks >= covariance_every")
    if not gps_bias_time_s > 0.0:
        raise ValueError(f"gps_bias_time_s must be > 0, got {gps_bias_time_s!r}")
    if initial_sigma is None:
        gyro, accel = imu_bias_initial_sigma
        initial_sigma = (0.5,) * 3 + (0.2,) * 3 + (0.05, 0.05, 0.1) + (gyro,) * 3 + (accel,) * 3
        initial_sigma += (gps_bias_sigma_m,) * 3 + (baro_bias_initial_sigma_m if baro_bias_walk > 0.0 else 0.0,)
    if len(initial_sigma) != E_SIZE:
        raise ValueError(f"initial_sigma needs {E_SIZE} values ({', '.join(ERROR.names())}), got {len(initial_sigma)}")
    buffer = (max_gps_lag_ticks // covariance_every + 2) * covariance_every
    return EstimatorConfig(
        gyro_noise=gyro_noise,
        accel_noise=accel_noise,
        gyro_bias_walk=gyro_bias_walk,
        accel_bias_walk=accel_bias_walk,
        gps_position_sigma_m=gps_position_sigma_m,
        gps_velocity_sigma_m_s=gps_velocity_sigma_m_s,
        baro_sigma_m=baro_sigma_m,
        heading_sigma_rad=heading_sigma_rad,
        gate_sigma=_gates(gate_sigma),
        step_s=step_s,
        covariance_every=int(covariance_every),
        buffer_ticks=int(buffer),
        earth_field=np.array(earth_field, dtype=np.float64),
        delay_compensation=delay_compensation,
        gravity_m_s2=gravity_m_s2,
        initial_sigma=np.array(initial_sigma, dtype=np.float64),
        gps_bias_sigma_m=float(gps_bias_sigma_m),
        gps_bias_time_s=float(gps_bias_time_s),
        baro_bias_walk=float(baro_bias_walk),
    )


def _gates(gate_sigma: float | tuple[float, ...]) -> np.ndarray:
    gates = np.broadcast_to(np.asarray(gate_sigma, dtype=np.float64), (FUSE_KINDS,)).copy()
    if not np.all(gates > 0.0):
        raise ValueError(f"innovation gates must be > 0 sigma, got {gate_sigma!r}")
    return gates


def new_estimator(
    config: EstimatorConfig, position_m: np.ndarray, velocity_m_s: np.ndarray, rotation: np.ndarray
) -> EstimatorMemory:
    """A filter started at the given estimate (world frame; R body → world) with the configured initial sigmas."""
    x = np.zeros(X_SIZE)
    x[NOMINAL.position.slice] = position_m
    x[NOMINAL.velocity.slice] = velocity_m_s
    x[NOMINAL.rotation.slice] = np.asarray(rotation, dtype=np.float64).reshape(9)
    cov = np.diag(np.asarray(config.initial_sigma) ** 2)
    slots = config.buffer_ticks // config.covariance_every
    return EstimatorMemory(
        x=x,
        cov=cov,
        meas_ring=np.zeros((config.buffer_ticks, MEAS_SIZE)),
        x_ring=np.zeros((slots, X_SIZE)),
        cov_ring=np.zeros((slots, E_SIZE, E_SIZE)),
        tick=np.zeros(1, dtype=np.int64),
        nis=np.zeros(FUSE_KINDS),
        fused=np.zeros(FUSE_KINDS, dtype=np.int64),
        rejected=np.zeros(FUSE_KINDS, dtype=np.int64),
        resets=np.zeros(1, dtype=np.int64),
        scratch=np.zeros((3, E_SIZE, E_SIZE)),
        imu_sum=np.zeros(6),
        gps_innovation=np.zeros(3),
    )


def level_attitude(specific_force_body: np.ndarray, field_body: np.ndarray, declination_rad: float) -> np.ndarray:
    """Alignment at rest: roll and pitch from the accelerometer (it reads +g up), heading from the magnetometer
    levelled by them; R (3, 3) body → world."""
    f = np.asarray(specific_force_body, dtype=np.float64)
    roll = math.atan2(f[1], f[2])
    pitch = math.atan2(-f[0], math.hypot(f[1], f[2]))
    level = rotation_from_euler(roll, pitch, 0.0) @ np.asarray(field_body, dtype=np.float64)  # Ry(θ) Rx(φ) m
    yaw = -declination_rad - math.atan2(level[1], level[0])  # the field points −declination from world X
    return rotation_from_euler(roll, pitch, yaw)


@inner_stage
def _rotate_by(x: np.ndarray, wx: float, wy: float, wz: float) -> None:
    """R ← R Exp([w]×) (Rodrigues), in place on the nominal state's R."""
    e00, e01, e02, e10, e11, e12, e20, e21, e22 = rotation_vector_exp(wx, wy, wz)
    R = X_ROTATION
    for row in range(3):
        r0, r1, r2 = x[R + 3 * row], x[R + 3 * row + 1], x[R + 3 * row + 2]
        x[R + 3 * row] = r0 * e00 + r1 * e10 + r2 * e20
        x[R + 3 * row + 1] = r0 * e01 + r1 * e11 + r2 * e21
        x[R + 3 * row + 2] = r0 * e02 + r1 * e12 + r2 * e22


@inner_stage
def _propagate_nominal(config: EstimatorConfig, x: np.ndarray, meas: np.ndarray, imu_sum: np.ndarray) -> None:
    h = config.step_s
    wx = meas[MEAS_GYRO] - x[X_GYRO_BIAS]
    wy = meas[MEAS_GYRO + 1] - x[X_GYRO_BIAS + 1]
    wz = meas[MEAS_GYRO + 2] - x[X_GYRO_BIAS + 2]
    fx = meas[MEAS_ACCEL] - x[X_ACCEL_BIAS]
    fy = meas[MEAS_ACCEL + 1] - x[X_ACCEL_BIAS + 1]
    fz = meas[MEAS_ACCEL + 2] - x[X_ACCEL_BIAS + 2]
    imu_sum[0] += wx
    imu_sum[1] += wy
    imu_sum[2] += wz
    imu_sum[3] += fx
    imu_sum[4] += fy
    imu_sum[5] += fz
    R = X_ROTATION
    for i in range(3):
        a = x[R + 3 * i] * fx + x[R + 3 * i + 1] * fy + x[R + 3 * i + 2] * fz
        if i == 2:
            a -= config.gravity_m_s2
        x[X_POSITION + i] += x[X_VELOCITY + i] * h + 0.5 * a * h * h
        x[X_VELOCITY + i] += a * h
    _rotate_by(x, wx * h, wy * h, wz * h)


@inner_stage
def _phi_times_transposed(
    blocks: np.ndarray, w: np.ndarray, dt: float, decay: float, src: np.ndarray, dst: np.ndarray
) -> None:
    """dst = (Φ src)ᵀ, Φ = I + A Δt applied by its blocks (≈ 50 products per column instead of 19):
    ``blocks[0:3, 0:3]`` = −R [f̂]× Δt, ``blocks[0:3, 3:6]`` = −R Δt, ``w`` = ω̂ Δt, ``decay`` = e^(−Δt/τ)."""
    for c in range(E_SIZE):
        for i in range(3):
            p, v, t = E_POSITION + i, E_VELOCITY + i, E_ATTITUDE + i
            dst[c, p] = src[p, c] + dt * src[v, c]
            total = src[v, c]
            for j in range(3):
                total += blocks[i, j] * src[E_ATTITUDE + j, c] + blocks[i, 3 + j] * src[E_ACCEL_BIAS + j, c]
            dst[c, v] = total
            dst[c, E_GYRO_BIAS + i] = src[E_GYRO_BIAS + i, c]
            dst[c, E_ACCEL_BIAS + i] = src[E_ACCEL_BIAS + i, c]
            dst[c, E_GPS_BIAS + i] = decay * src[E_GPS_BIAS + i, c]
            dst[c, t] = src[t, c] - dt * src[E_GYRO_BIAS + i, c]
        # −[ω̂]× δθ Δt
        t0, t1, t2 = src[E_ATTITUDE, c], src[E_ATTITUDE + 1, c], src[E_ATTITUDE + 2, c]
        dst[c, E_ATTITUDE] += w[2] * t1 - w[1] * t2
        dst[c, E_ATTITUDE + 1] += w[0] * t2 - w[2] * t0
        dst[c, E_ATTITUDE + 2] += w[1] * t0 - w[0] * t1
        dst[c, E_BARO_BIAS] = src[E_BARO_BIAS, c]


@inner_stage
def _propagate_covariance(
    config: EstimatorConfig, x: np.ndarray, cov: np.ndarray, imu_sum: np.ndarray, scratch: np.ndarray
) -> None:
    """P ← Φ P Φᵀ + Q over Δt = covariance_every · step_s with the mean ω̂, f̂ of the interval; the GPS error's mean
    decays with its correlation time."""
    n = config.covariance_every
    dt = n * config.step_s
    w = scratch[2, 0, :3]
    for i in range(3):
        w[i] = imu_sum[i] / n * dt
    fx, fy, fz = imu_sum[3] / n, imu_sum[4] / n, imu_sum[5] / n
    for i in range(6):
        imu_sum[i] = 0.0
    blocks = scratch[0]
    R = X_ROTATION
    for i in range(3):
        r0, r1, r2 = x[R + 3 * i], x[R + 3 * i + 1], x[R + 3 * i + 2]
        # −R [f̂]× Δt, row i, with [f]× = [[0, −fz, fy], [fz, 0, −fx], [−fy, fx, 0]]
        blocks[i, 0] = -(r1 * fz - r2 * fy) * dt
        blocks[i, 1] = -(-r0 * fz + r2 * fx) * dt
        blocks[i, 2] = -(r0 * fy - r1 * fx) * dt
        for j in range(3):
            blocks[i, 3 + j] = -x[R + 3 * i + j] * dt
    decay = math.exp(-dt / config.gps_bias_time_s)
    for i in range(3):
        x[X_GPS_BIAS + i] *= decay
    _phi_times_transposed(blocks, w, dt, decay, cov, scratch[1])
    _phi_times_transposed(blocks, w, dt, decay, scratch[1], cov)  # (Φ (Φ P)ᵀ)ᵀ = Φ P Φᵀ, P symmetric
    q_v = config.accel_noise**2 * dt
    q_t = config.gyro_noise**2 * dt
    q_bg = config.gyro_bias_walk**2 * dt
    q_ba = config.accel_bias_walk**2 * dt
    q_gps = config.gps_bias_sigma_m**2 * (1.0 - decay * decay)  # the discrete Gauss–Markov drive, exact
    for i in range(3):
        # white acceleration noise integrated twice: the position terms of the discretised Q too
        cov[E_POSITION + i, E_POSITION + i] += q_v * dt * dt / 3.0
        cov[E_POSITION + i, E_VELOCITY + i] += q_v * dt / 2.0
        cov[E_VELOCITY + i, E_POSITION + i] += q_v * dt / 2.0
        cov[E_VELOCITY + i, E_VELOCITY + i] += q_v
        cov[E_ATTITUDE + i, E_ATTITUDE + i] += q_t
        cov[E_GYRO_BIAS + i, E_GYRO_BIAS + i] += q_bg
        cov[E_ACCEL_BIAS + i, E_ACCEL_BIAS + i] += q_ba
        cov[E_GPS_BIAS + i, E_GPS_BIAS + i] += q_gps
    cov[E_BARO_BIAS, E_BARO_BIAS] += config.baro_bias_walk**2 * dt


@inner_stage
def _inject(x: np.ndarray, dx: np.ndarray) -> None:
    for i in range(3):
        x[X_POSITION + i] += dx[E_POSITION + i]
        x[X_VELOCITY + i] += dx[E_VELOCITY + i]
        x[X_GYRO_BIAS + i] += dx[E_GYRO_BIAS + i]
        x[X_ACCEL_BIAS + i] += dx[E_ACCEL_BIAS + i]
        x[X_GPS_BIAS + i] += dx[E_GPS_BIAS + i]
    x[X_BARO_BIAS] += dx[E_BARO_BIAS]
    _rotate_by(x, dx[E_ATTITUDE], dx[E_ATTITUDE + 1], dx[E_ATTITUDE + 2])


@inner_stage
def _scalar_update(
    config: EstimatorConfig, memory: EstimatorMemory, h: np.ndarray, innovation: float, variance: float, kind: int
) -> float:
    """One gated scalar correction with the measurement row ``h`` (E_SIZE,) and innovation ν; P ← P − K Kᵀ S.
    Returns the innovation variance S (refused or not)."""
    cov = memory.cov
    ph = memory.scratch[2, 0]
    s = variance
    for i in range(E_SIZE):
        total = 0.0
        for j in range(E_SIZE):
            if h[j] != 0.0:
                total += cov[i, j] * h[j]
        ph[i] = total
    for i in range(E_SIZE):
        s += h[i] * ph[i]
    nis = innovation * innovation / s
    memory.nis[kind] = nis
    gate = config.gate_sigma[kind]
    if not nis <= gate * gate:
        memory.rejected[kind] += 1
        return s
    memory.fused[kind] += 1
    dx = memory.scratch[2, 1]
    for i in range(E_SIZE):
        dx[i] = ph[i] / s * innovation
    for i in range(E_SIZE):
        for j in range(i, E_SIZE):
            value = cov[i, j] - ph[i] * ph[j] / s
            cov[i, j] = value
            cov[j, i] = value
    _inject(memory.x, dx)
    return s


@inner_stage
def _fuse_direct(
    config: EstimatorConfig,
    memory: EstimatorMemory,
    error_index: int,
    bias_index: int,
    innovation: float,
    variance: float,
    kind: int,
) -> float:
    """A measurement of one error state plus, when ``bias_index`` ≥ 0, its sensor's bias state (H = e_index +
    e_bias): GPS position (p + b_p) and velocity axes, the barometer (p_z + b_h). Returns S."""
    h = memory.scratch[2, 2]
    for i in range(E_SIZE):
        h[i] = 0.0
    h[error_index] = 1.0
    if bias_index >= 0:
        h[bias_index] = 1.0
    return _scalar_update(config, memory, h, innovation, variance, kind)


@inner_stage
def _fuse_gps(config: EstimatorConfig, memory: EstimatorMemory, meas: np.ndarray) -> None:
    x = memory.x
    squares, variances = 0.0, 0.0
    for axis in range(3):
        innovation = meas[MEAS_GPS_POSITION + axis] - x[X_POSITION + axis] - x[X_GPS_BIAS + axis]
        s = _fuse_direct(
            config,
            memory,
            E_POSITION + axis,
            E_GPS_BIAS + axis,
            innovation,
            config.gps_position_sigma_m**2,
            FUSE_GPS_POSITION,
        )
        memory.gps_innovation[axis] = innovation / math.sqrt(s)
        if axis < 2:
            squares += innovation * innovation
            variances += s
    # The position test is horizontal, as ArduPilot's: (ν_N² + ν_E²)/(S_N + S_E), 1 on average when consistent.
    memory.nis[FUSE_GPS_POSITION] = squares / variances
    for axis in range(3):
        innovation = meas[MEAS_GPS_VELOCITY + axis] - x[X_VELOCITY + axis]
        variance = config.gps_velocity_sigma_m_s**2
        _fuse_direct(config, memory, E_VELOCITY + axis, -1, innovation, variance, FUSE_GPS_VELOCITY)


@inner_stage
def _fuse_baro_and_mag(config: EstimatorConfig, memory: EstimatorMemory, meas: np.ndarray) -> None:
    h = memory.scratch[2, 2]
    x = memory.x
    if meas[MEAS_BARO_VALID] != 0.0:
        innovation = meas[MEAS_BARO_HEIGHT] - x[X_POSITION + 2] - x[X_BARO_BIAS]
        _fuse_direct(config, memory, E_POSITION + 2, E_BARO_BIAS, innovation, config.baro_sigma_m**2, FUSE_BARO)
    if meas[MEAS_MAG_VALID] != 0.0:
        # Heading: the measured field brought to the world frame by the estimate, l = R m_b, against the known
        # field m. With R_true = R Exp(δθ), l ≈ m + m × (R δθ), so the heading of l moves with the tilt error too
        # (through m_z): ∂β/∂u = (m_x m_z, m_y m_z, −m_h²)/m_h² for the world-frame error u = R δθ.
        R = X_ROTATION
        mx, my, mz = meas[MEAS_MAG], meas[MEAS_MAG + 1], meas[MEAS_MAG + 2]
        lx = x[R] * mx + x[R + 1] * my + x[R + 2] * mz
        ly = x[R + 3] * mx + x[R + 4] * my + x[R + 5] * mz
        field = config.earth_field
        horizontal = field[0] * field[0] + field[1] * field[1]
        if lx * lx + ly * ly > 1e-12 and horizontal > 1e-12:
            innovation = math.atan2(field[1], field[0]) - math.atan2(ly, lx)
            innovation = wrap_angle(innovation)
            c0 = field[0] * field[2] / horizontal
            c1 = field[1] * field[2] / horizontal
            for i in range(E_SIZE):
                h[i] = 0.0
            for j in range(3):
                h[E_ATTITUDE + j] = -(c0 * x[R + j] + c1 * x[R + 3 + j] - x[R + 6 + j])
            _scalar_update(config, memory, h, innovation, config.heading_sigma_rad**2, FUSE_MAG)


@inner_stage
def _bound_covariance(cov: np.ndarray) -> None:
    for i in range(E_SIZE):
        for j in range(i + 1, E_SIZE):
            mean = 0.5 * (cov[i, j] + cov[j, i])
            cov[i, j] = mean
            cov[j, i] = mean
        cov[i, i] = min(max(cov[i, i], 1e-12), 1e6)


@inner_stage
def _save_snapshot(memory: EstimatorMemory, slot: int) -> None:
    for i in range(X_SIZE):
        memory.x_ring[slot, i] = memory.x[i]
    for i in range(E_SIZE):
        for j in range(E_SIZE):
            memory.cov_ring[slot, i, j] = memory.cov[i, j]


@inner_stage
def _restore_snapshot(memory: EstimatorMemory, slot: int) -> None:
    for i in range(X_SIZE):
        memory.x[i] = memory.x_ring[slot, i]
    for i in range(E_SIZE):
        for j in range(E_SIZE):
            memory.cov[i, j] = memory.cov_ring[slot, i, j]


@inner_stage
def _filter_tick(config: EstimatorConfig, memory: EstimatorMemory, meas: np.ndarray, tick: int) -> None:
    """Predict with this tick's IMU sample, fuse its barometer and magnetometer, and at a covariance step predict
    the covariance and take a snapshot."""
    _propagate_nominal(config, memory.x, meas, memory.imu_sum)
    if tick % config.covariance_every == 0:
        _propagate_covariance(config, memory.x, memory.cov, memory.imu_sum, memory.scratch)
        _bound_covariance(memory.cov)
    _fuse_baro_and_mag(config, memory, meas)
    if tick % config.covariance_every == 0:
        _save_snapshot(memory, (tick // config.covariance_every) % memory.x_ring.shape[0])


@stage
def estimator_step(config: EstimatorConfig, memory: EstimatorMemory, meas: np.ndarray, nav: np.ndarray) -> None:
    """One tick: buffer the measurement row, predict and correct (a delayed GPS sample fused at its own time and the
    buffered ticks replayed), then write the estimate into ``nav`` (NAV_* layout; body rate = ω_m − b_g, rotor
    speeds from the ESC telemetry)."""
    tick = memory.tick[0] + 1
    memory.tick[0] = tick
    ring = memory.meas_ring
    size = ring.shape[0]
    row = tick % size
    for i in range(MEAS_SIZE):
        ring[row, i] = meas[i]
    _filter_tick(config, memory, meas, tick)
    if meas[MEAS_GPS_VALID] != 0.0:
        age = int(meas[MEAS_GPS_AGE])
        sample_tick = tick - age
        n = config.covariance_every
        base = sample_tick - sample_tick % n  # the last covariance step (a snapshot) at or before the sample
        if config.delay_compensation and age > 0 and tick - base < size - n and base > 0:
            # Back to the snapshot, forward to the sample's own tick, fuse it there, forward to now: exactly the
            # estimate of the sample fused on time, at any GPS rate and lag (the snapshot at ``base`` already holds
            # every earlier sample: two samples are at least 50 ticks apart at ≤ 20 Hz, a snapshot step is 10).
            slot = (base // n) % memory.x_ring.shape[0]
            _restore_snapshot(memory, slot)
            for i in range(6):
                memory.imu_sum[i] = 0.0
            for replay in range(base + 1, sample_tick + 1):
                _filter_tick(config, memory, ring[replay % size], replay)
            _fuse_gps(config, memory, meas)
            if sample_tick == base:
                _save_snapshot(memory, slot)  # later restores must see this fusion
            for replay in range(sample_tick + 1, tick + 1):
                _filter_tick(config, memory, ring[replay % size], replay)
        else:
            _fuse_gps(config, memory, meas)
            if tick % n == 0:  # this tick's snapshot was taken before the fusion: a later restore must see it
                _save_snapshot(memory, (tick // n) % memory.x_ring.shape[0])
    x = memory.x
    for i in range(X_SIZE):
        if not math.isfinite(x[i]):
            memory.resets[0] += 1
            slot = ((tick // config.covariance_every) - 1) % memory.x_ring.shape[0]
            for j in range(X_SIZE):
                x[j] = memory.x_ring[slot, j]
            break
    for i in range(3):
        nav[NAV_POSITION + i] = x[X_POSITION + i]
        nav[NAV_VELOCITY + i] = x[X_VELOCITY + i]
        nav[NAV_BODY_RATE + i] = meas[MEAS_GYRO + i] - x[X_GYRO_BIAS + i]
    for i in range(9):
        nav[NAV_ROTATION + i] = x[X_ROTATION + i]
    for i in range(4):
        nav[NAV_ROTOR_SPEED + i] = meas[MEAS_ROTOR_SPEED + i]
