"""In-process closed loop: the autopilot and the model at 1 kHz, fed by a reference through the setpoint type.

Each tick: reference → setpoint (flat :mod:`autopilot.setpoint` layout, the same the MAVLink layer decodes into);
gait → α(t), α̇(t); :func:`autopilot.controller.autopilot_step` → U; one ode3 step of the physics with α at the stage
times. The whole loop is compiled; :func:`fly` is its front door and returns a :class:`Flight` with a
:class:`FlightLog` of arrays.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numba import typeof

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.controller import (
    AUTOPILOT_OUTPUT_SIZE,
    COUNT_CLIPPED,
    COUNT_NON_FINITE,
    COUNT_REFUSED_SETPOINT,
    COUNT_SINGULAR,
    COUNT_TILT_LIMITED,
    OUT_DESIRED_RPY,
    OUT_DET,
    OUT_INTEGRAL,
    OUT_ROTOR_ACCEL,
    OUT_U1,
    AutopilotConfig,
    AutopilotMemory,
    AutopilotWorkspace,
    ControlChoice,
    autopilot_config,
    autopilot_step,
    new_memory,
    new_workspace,
)
from autopilot.envelope import SHAPED_SIZE, shape_setpoint
from autopilot.estimator import (
    E_NAVIGATION_SIZE,
    ERROR,
    FUSE_GPS_POSITION,
    FUSE_KINDS,
    MEAS_SIZE,
    X_ACCEL_BIAS,
    X_GYRO_BIAS,
    EstimatorConfig,
    EstimatorMemory,
    estimator_config,
    estimator_step,
    new_estimator,
)
from autopilot.frames import euler_from_rotation, rotation_from_vector
from autopilot.gains import SEED_CONTROL, ControlSpec
from autopilot.gaits import Gait, GaitTable, gait_tilt
from autopilot.kernel import inner_stage, kernel, stage
from autopilot.metrics import TrackingMetrics, tracking_metrics
from autopilot.motor_lag import compensate_motor_lag
from autopilot.navigation import NAV, NAV_BODY_RATE, NAV_POSITION, NAV_ROTATION, NAV_ROTOR_SPEED, NAV_SIZE, NAV_VELOCITY
from autopilot.references import Reference, reference_setpoint
from autopilot.setpoint import SETPOINT_POSITION, SETPOINT_SIZE, SETPOINT_VELOCITY, SETPOINT_X, SETPOINT_Y, SETPOINT_Z
from autopilot.singularity import det_polynomial
from autopilot.vehicle_parameters import SEED, VehicleParameters
from sitl.estimation_consistency import inside_fraction, navigation_nees
from sitl.integrators import METHODS, STAGE_FRACTIONS, Workspace, integrate_step
from sitl.integrators import new_workspace as new_integrator_workspace
from sitl.physics import (
    BODY_RATE,
    FLAG_REJECTED,
    FLAG_ROTOR_SATURATED,
    FREE_FLIGHT,
    POSITION,
    ROTATION,
    ROTOR_SPEED,
    STATE_BODY_RATE,
    STATE_POSITION,
    STATE_ROTATION,
    STATE_ROTOR_COMMAND,
    STATE_ROTOR_SPEED,
    STATE_SIZE,
    STATE_VELOCITY,
    TILT,
    VELOCITY,
    PhysicsOptions,
    servo_feedback,
)
from sitl.plant import VehicleState, validate_state
from sitl.sensors import (
    BIAS_ACCEL,
    BIAS_GYRO,
    IMU_BIAS_SIZE,
    SENSOR_NOISE_SIZE,
    TURN_ON_BIAS_SIGMA,
    UNIFORM_TO_SIGMA,
    SensorConfig,
    SensorMemory,
    encoder_reading,
    new_sensor_memory,
    sample_sensors,
    sensor_config,
)
from sitl.world import IDEAL, World, WorldProfile
from sitl.world.runtime import WorldConfig, WorldMemory, world_tick

#: The filter configuration carried by flights on truth (never run; keeps the loop's argument types fixed).
PLACEHOLDER_ESTIMATOR = estimator_config()
PLACEHOLDER_SENSORS = sensor_config()

STARTS = ("seed", "ground")
#: With ``start="ground"`` the vehicle rests on the ground plane Z = 0 and the reference is raised by this much [m].
GROUND_START_ALTITUDE_M = 1.0


class LoopSetup(NamedTuple):
    """What is fixed for a closed-loop flight: integrator id (:data:`sitl.integrators.METHODS`) and step [s], the
    stage fractions of that integrator, the gait table, the autopilot's configuration, the physics options, the
    plant's parameters (the autopilot's may differ: model mismatch) and the world (wind, failures)."""

    method: int
    step_s: float
    stage_fractions: np.ndarray
    gait: GaitTable
    autopilot: AutopilotConfig
    options: PhysicsOptions
    plant: VehicleParameters
    world: WorldConfig
    nav_mode: int  # a NavSource
    sensors: SensorConfig
    estimator: EstimatorConfig


class NavSource(IntEnum):
    """What the autopilot flies on: the simulator's truth (the seed's reproduction) or its own EKF."""

    TRUTH = 0
    EKF = 1

    @classmethod
    def parse(cls, nav: str | NavSource) -> NavSource:
        """``"truth"`` or ``"ekf"`` (or a NavSource); ValueError naming the known ones."""
        if isinstance(nav, NavSource):
            return nav
        try:
            return cls[str(nav).upper()]
        except KeyError:
            raise ValueError(f"unknown navigation {nav!r}; known: {', '.join(NAV_SOURCES)}") from None


NAV_SOURCES = tuple(source.name.lower() for source in NavSource)  # the names on command lines and in specs


def flight_setup(
    gait: Gait,
    choice: ControlChoice,
    world: World,
    params: VehicleParameters,
    spec: ControlSpec,
    *,
    step_s: float,
    method: int,
    options: PhysicsOptions,
    nav: NavSource,
    sensors: SensorConfig,
    estimator: EstimatorConfig,
) -> LoopSetup:
    """The one assembly of a flight's fixed part, for the in-process flight (:func:`fly`) and the vehicle
    (:class:`sitl.simulated_vehicle.SimulatedVehicle`) alike: the autopilot flies ``choice`` with the gains of ``spec``
    on what ``world`` makes it believe (the plant's ``params`` with the profile's model errors, the profile's servo
    model for the ``servo`` feed-forward, its motor lag τ̂), at ``step_s`` [s] with integrator ``method``
    (:data:`sitl.integrators.METHODS`), on ``nav``."""
    autopilot = autopilot_config(
        gait,
        choice.law,
        choice.decoupler,
        world.autopilot_parameters(params),
        spec,
        step_s,
        feedforward=choice.feedforward,
        controller=choice.controller,
        servo=world.servo_model(),
        motor_time_constant_s=world.motor_time_constant_s(),
    )
    return LoopSetup(
        method=method,
        step_s=step_s,
        stage_fractions=np.array(STAGE_FRACTIONS[method]),
        gait=gait.table(),
        autopilot=autopilot,
        options=options,
        plant=params,
        world=world.config,
        nav_mode=int(nav),
        sensors=sensors,
        estimator=estimator,
    )


class LoopNoise(NamedTuple):
    """Unit normals for a run of ticks, one row per tick: the turbulence's (n, 3, 2) and the sensors' (n,
    SENSOR_NOISE_SIZE); empty blocks when the world has no turbulence or the autopilot flies on truth."""

    turbulence: np.ndarray
    sensors: np.ndarray


class LoopScratch(NamedTuple):
    """The loop's own per-tick arrays (allocated once: the compiled loop allocates nothing)."""

    setpoint: np.ndarray  # (SETPOINT_SIZE,)
    tilt: np.ndarray  # (3, 4): commanded α at the integrator's stage times
    tilt_rate: np.ndarray  # (4,): commanded α̇ now
    scratch: np.ndarray  # (2, 4): α̇ and α̈ of the stage samples, unused
    measured: np.ndarray  # (2, 4): the servos' α and α̇
    output: np.ndarray  # (AUTOPILOT_OUTPUT_SIZE,)
    meas: np.ndarray  # (MEAS_SIZE,): this tick's sensor readings
    esc_rate: np.ndarray  # (4,): the rate of the ESC's speed command sent this tick [rad/s²] (autopilot.motor_lag)


class LoopMemory(NamedTuple):
    """What a closed loop carries and scribbles on: the autopilot's memory and workspace, the integrator's
    workspace, the navigation state handed to the autopilot, the world's memory and the loop's scratch."""

    autopilot: AutopilotMemory
    work: AutopilotWorkspace
    integrator: Workspace
    nav: np.ndarray  # (NAV_SIZE,)
    world: WorldMemory
    scratch: LoopScratch
    sensors: SensorMemory
    estimator: EstimatorMemory
    shaped: np.ndarray  # (SHAPED_SIZE,): the envelope's shaped setpoint state (autopilot.envelope)


class LoopLog(NamedTuple):
    """Where a closed loop logs: one row every ``every`` ticks, at the ticks k ≡ ``phase`` (mod ``every``): the
    state before the tick, its setpoint, tilt and autopilot output; ``error_norm`` (n_steps,) gets ‖P − P_ref‖ at every
    tick."""

    every: int
    phase: int
    state: np.ndarray  # (rows, STATE_SIZE)
    setpoint: np.ndarray  # (rows, SETPOINT_SIZE)
    tilt: np.ndarray  # (rows, 4)
    output: np.ndarray  # (rows, AUTOPILOT_OUTPUT_SIZE)
    error_norm: np.ndarray  # (n_steps,)
    nav: np.ndarray  # (rows, NAV_SIZE): what the autopilot flew on
    covariance: np.ndarray  # (rows, E_NAVIGATION_SIZE²): δp, δv, δθ covariance (zeros on truth)
    nis: np.ndarray  # (rows, FUSE_KINDS): the filter's last NIS of each kind of correction
    bias: np.ndarray  # (rows, 2, IMU_BIAS): the filter's, then the sensors' true ones
    gps_innovation: np.ndarray  # (rows, 3): the last GPS position innovations over their σ, per axis
    gps_samples: np.ndarray  # (rows,): GPS position samples the filter has tested so far (fused or refused)


def new_loop_memory(
    initial_setpoint: np.ndarray,
    world: World | None = None,
    sensors: SensorMemory | None = None,
    estimator: EstimatorMemory | None = None,
) -> LoopMemory:
    """Fresh memory for a flight that starts on ``initial_setpoint`` (flat, finite) in ``world`` (default ideal);
    ``sensors`` and ``estimator`` for a flight on the EKF (placeholders otherwise)."""
    scratch = LoopScratch(
        setpoint=np.zeros(SETPOINT_SIZE),
        tilt=np.zeros((3, 4)),
        tilt_rate=np.zeros(4),
        scratch=np.zeros((2, 4)),
        measured=np.zeros((2, 4)),
        output=np.zeros(AUTOPILOT_OUTPUT_SIZE),
        meas=np.zeros(MEAS_SIZE),
        esc_rate=np.zeros(4),
    )
    if sensors is None:
        sensors = new_sensor_memory(np.random.default_rng(0))
    if estimator is None:
        estimator = new_estimator(PLACEHOLDER_ESTIMATOR, np.zeros(3), np.zeros(3), np.eye(3))
    return LoopMemory(
        autopilot=new_memory(initial_setpoint),
        work=new_workspace(),
        integrator=new_integrator_workspace(),
        nav=np.zeros(NAV_SIZE),
        world=(world or World()).new_memory(),
        scratch=scratch,
        sensors=sensors,
        estimator=estimator,
        shaped=np.zeros(SHAPED_SIZE),
    )


def new_loop_log(n_rows: int, n_steps: int, every: int, phase: int = 0) -> LoopLog:
    """Log buffers for ``n_rows`` rows and ``n_steps`` error samples."""
    return LoopLog(
        every=every,
        phase=phase,
        state=np.zeros((n_rows, STATE_SIZE)),
        setpoint=np.zeros((n_rows, SETPOINT_SIZE)),
        tilt=np.zeros((n_rows, 4)),
        output=np.zeros((n_rows, AUTOPILOT_OUTPUT_SIZE)),
        error_norm=np.zeros(max(1, n_steps)),
        nav=np.zeros((n_rows, NAV_SIZE)),
        covariance=np.zeros((n_rows, E_NAVIGATION_SIZE, E_NAVIGATION_SIZE)),
        nis=np.zeros((n_rows, FUSE_KINDS)),
        bias=np.zeros((n_rows, 2, IMU_BIAS_SIZE)),
        gps_innovation=np.zeros((n_rows, 3)),
        gps_samples=np.zeros(n_rows),
    )


@stage
def navigation_from_truth(state: np.ndarray, nav: np.ndarray) -> None:
    """The autopilot's navigation state from the true state (the seed's reproduction flies on truth): each field
    copied from the physics' layout into the autopilot's."""
    for i in range(3):
        nav[NAV_POSITION + i] = state[STATE_POSITION + i]
        nav[NAV_VELOCITY + i] = state[STATE_VELOCITY + i]
        nav[NAV_BODY_RATE + i] = state[STATE_BODY_RATE + i]
    for i in range(9):
        nav[NAV_ROTATION + i] = state[STATE_ROTATION + i]
    for i in range(4):
        nav[NAV_ROTOR_SPEED + i] = state[STATE_ROTOR_SPEED + i]


class DirectCall:
    """A compiled function called without numba's dispatch: the machine-code entry point for the argument types of
    the first call is looked up once and reused (the dispatcher's type resolution of nested NamedTuples costs ~20 µs
    a call, four times a batch's own overhead at high speedup). Arguments must keep their types from call to call."""

    def __init__(self, dispatcher) -> None:
        self._dispatcher = dispatcher
        self._entry = None

    def __call__(self, *args):
        if not hasattr(self._dispatcher, "overloads"):  # NUMBA_DISABLE_JIT: a plain function
            return self._dispatcher(*args)
        if self._entry is None:
            result = self._dispatcher(*args)  # compiles or loads the specialisation
            signature = tuple(typeof(a) for a in args)
            compiled = self._dispatcher.overloads.get(signature)
            self._entry = compiled.entry_point if compiled is not None else self._dispatcher
            return result
        return self._entry(*args)


#: ``spool_speed_rad_s`` of a batch the autopilot flies (any value < 0); ≥ 0 spools the rotors instead.
FLY = -1.0
SPOOL_RATE_PER_S = 8.0  # when spooling, each rotor's speed error decays at this rate [1/s]


@inner_stage
def tilt_at_stages(
    gait: GaitTable, t: float, step_s: float, fractions: np.ndarray, tilt: np.ndarray, scratch: np.ndarray
) -> None:
    """The gait's α_cmd [rad] at the integrator's later stage times t + c_s·h (s = 1, 2) into ``tilt`` (3, 4); row 0,
    the tick's own time, is the sample the autopilot already took. ``scratch`` (≥ 2, 4)."""
    for s in range(1, tilt.shape[0]):
        gait_tilt(gait, t + fractions[s] * step_s, tilt[s], scratch[0], scratch[1])


@inner_stage
def _tick_inputs(
    setup: LoopSetup, memory: LoopMemory, state: np.ndarray, reference: Reference, noise: LoopNoise, k: int, t: float
) -> None:
    """The first half of tick ``k`` at time ``t`` [s]: reference → setpoint, shaped by the reference's envelope; the
    world (wind, failures; the
    turbulence's noise row ``k``); gait → commanded α, α̇ (``scratch.tilt[0]``, ``scratch.tilt_rate``); the servos →
    measured α, α̇ (``scratch.measured``)."""
    scratch = memory.scratch
    reference_setpoint(reference, t, scratch.setpoint)
    shape_setpoint(reference.envelope, memory.shaped, scratch.setpoint, memory.nav, setup.step_s)
    world_tick(setup.world, memory.world, noise.turbulence, k, t, state)
    gait_tilt(setup.gait, t, scratch.tilt[0], scratch.tilt_rate, scratch.scratch[1])
    servo_feedback(
        state,
        scratch.tilt[0],
        scratch.tilt_rate,
        setup.options,
        memory.world.environment,
        scratch.measured[0],
        scratch.measured[1],
    )


@inner_stage
def _tick_control_and_step(
    setup: LoopSetup, memory: LoopMemory, log: LoopLog, state: np.ndarray, k: int, t: float, spool_speed_rad_s: float
) -> int:
    """The second half of tick ``k``, once ``memory.nav`` holds the navigation state: the autopilot → U (or, with
    ``spool_speed_rad_s`` ≥ 0, every rotor driven toward that speed with its sign and no control); the error and the
    log row; one integrator step with the commanded α at the stage times. Returns the step's physics flags."""
    scratch = memory.scratch
    setpoint, output = scratch.setpoint, scratch.output
    rotor_accel = output[OUT_U1 : OUT_U1 + 4]
    if spool_speed_rad_s < 0.0:
        autopilot_step(
            setup.autopilot,
            memory.autopilot,
            memory.work,
            memory.nav,
            setpoint,
            t,
            scratch.measured[0],
            scratch.measured[1],
            output,
        )
    else:
        limit = setup.autopilot.gains.max_rotor_accel_rad_s2
        for j in range(AUTOPILOT_OUTPUT_SIZE):
            output[j] = 0.0
        for i in range(4):
            u = SPOOL_RATE_PER_S * (ROTOR_SPIN_SIGN[i] * spool_speed_rad_s - state[STATE_ROTOR_SPEED + i])
            rotor_accel[i] = min(limit, max(-limit, u))
    ex = state[STATE_POSITION] - setpoint[SETPOINT_X]
    ey = state[STATE_POSITION + 1] - setpoint[SETPOINT_Y]
    ez = state[STATE_POSITION + 2] - setpoint[SETPOINT_Z]
    log.error_norm[k] = math.sqrt(ex * ex + ey * ey + ez * ez)
    row = k // log.every
    if k % log.every == log.phase and row < log.state.shape[0]:
        for j in range(STATE_SIZE):
            log.state[row, j] = state[j]
        for j in range(SETPOINT_SIZE):
            log.setpoint[row, j] = setpoint[j]
        for j in range(4):
            log.tilt[row, j] = scratch.measured[0, j]
        for j in range(AUTOPILOT_OUTPUT_SIZE):
            log.output[row, j] = output[j]
        for j in range(NAV_SIZE):
            log.nav[row, j] = memory.nav[j]
    step_s = setup.step_s
    esc_rate = scratch.esc_rate
    for i in range(4):
        esc_rate[i] = rotor_accel[i]
    compensate_motor_lag(
        setup.autopilot.motor_time_constant_s,
        step_s,
        memory.nav[NAV_ROTOR_SPEED : NAV_ROTOR_SPEED + 4],
        state[STATE_ROTOR_COMMAND : STATE_ROTOR_COMMAND + 4],
        setup.autopilot.params,
        esc_rate,
    )
    tilt_at_stages(setup.gait, t, step_s, setup.stage_fractions, scratch.tilt, scratch.scratch)
    return integrate_step(
        setup.method,
        state,
        step_s,
        esc_rate,
        scratch.tilt,
        setup.plant,
        setup.options,
        memory.world.environment,
        memory.integrator,
    )


@inner_stage
def _log_estimator(memory: LoopMemory, log: LoopLog, k: int) -> None:
    """The filter's covariance (δp, δv, δθ), last NIS and biases, and the sensors' true biases into log row ``k``'s
    (a row every ``log.every`` ticks, as :func:`_tick_control_and_step` logs)."""
    row = k // log.every
    if k % log.every != log.phase or row >= log.state.shape[0]:
        return
    estimator_memory = memory.estimator
    for i in range(E_NAVIGATION_SIZE):
        for j in range(E_NAVIGATION_SIZE):
            log.covariance[row, i, j] = estimator_memory.cov[i, j]
    for i in range(FUSE_KINDS):
        log.nis[row, i] = estimator_memory.nis[i]
    for i in range(3):
        log.bias[row, 0, BIAS_GYRO + i] = estimator_memory.x[X_GYRO_BIAS + i]
        log.bias[row, 0, BIAS_ACCEL + i] = estimator_memory.x[X_ACCEL_BIAS + i]
    for i in range(IMU_BIAS_SIZE):
        log.bias[row, 1, i] = memory.sensors.bias[i]
    for i in range(3):
        log.gps_innovation[row, i] = estimator_memory.gps_innovation[i]
    tested = estimator_memory.fused[FUSE_GPS_POSITION] + estimator_memory.rejected[FUSE_GPS_POSITION]
    log.gps_samples[row] = tested // 3


@kernel
def run_closed_loop_truth(
    setup: LoopSetup,
    memory: LoopMemory,
    log: LoopLog,
    state: np.ndarray,
    reference: Reference,
    start_time_s: float,
    n_steps: int,
    noise: LoopNoise,
    spool_speed_rad_s: float,
) -> tuple[int, int, int]:
    """Fly ``n_steps`` ticks from ``start_time_s`` [s] in place (``state``: the physics' flat state) with the autopilot
    on the true state. Each tick: :func:`_tick_inputs`; navigation state from the truth; :func:`_tick_control_and_step`
    (``spool_speed_rad_s``: :data:`FLY`, or a speed to spool the rotors to). Logs into ``log`` (see
    :class:`LoopLog`).

    Returns (ticks flown, OR of the physics flags, ticks with a rotor held at a speed limit).
    """
    flags = 0
    saturated = 0
    for k in range(n_steps):
        t = start_time_s + k * setup.step_s
        _tick_inputs(setup, memory, state, reference, noise, k, t)
        navigation_from_truth(state, memory.nav)
        step_flags = _tick_control_and_step(setup, memory, log, state, k, t, spool_speed_rad_s)
        flags |= step_flags
        if step_flags & FLAG_ROTOR_SATURATED:
            saturated += 1
        if step_flags & FLAG_REJECTED:
            return k, flags, saturated
    return n_steps, flags, saturated


@kernel
def run_closed_loop_ekf(
    setup: LoopSetup,
    memory: LoopMemory,
    log: LoopLog,
    state: np.ndarray,
    reference: Reference,
    start_time_s: float,
    n_steps: int,
    noise: LoopNoise,
    spool_speed_rad_s: float,
) -> tuple[int, int, int]:
    """As :func:`run_closed_loop_truth`, with the autopilot on the EKF: between the two halves of a tick the tilt
    encoders, the sensors (``noise.sensors`` row k) and one filter step make the navigation state; the filter's
    covariance, NIS and biases are logged too."""
    flags = 0
    saturated = 0
    sensors, sensor_memory, meas = setup.sensors, memory.sensors, memory.scratch.meas
    for k in range(n_steps):
        t = start_time_s + k * setup.step_s
        _tick_inputs(setup, memory, state, reference, noise, k, t)
        encoder_reading(sensors, noise.sensors[k], memory.scratch.measured[0])
        sample_sensors(sensors, sensor_memory, state, setup.plant.gravity_m_s2, t, noise.sensors[k], meas)
        estimator_step(setup.estimator, memory.estimator, meas, memory.nav)
        _log_estimator(memory, log, k)
        step_flags = _tick_control_and_step(setup, memory, log, state, k, t, spool_speed_rad_s)
        flags |= step_flags
        if step_flags & FLAG_ROTOR_SATURATED:
            saturated += 1
        if step_flags & FLAG_REJECTED:
            return k, flags, saturated
    return n_steps, flags, saturated


def closed_loop_kernel(setup: LoopSetup):
    """The compiled loop for ``setup``'s navigation source: :func:`run_closed_loop_truth` or
    :func:`run_closed_loop_ekf` (two entry points, so that a process compiles only the one it flies)."""
    return run_closed_loop_ekf if setup.nav_mode == NavSource.EKF else run_closed_loop_truth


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


def fly(
    gait: Gait,
    reference: str = "hover",
    law: str = "exact",
    decoupler: str = "modified",
    duration_s: float = 120.0,
    start: str = "seed",
    params: VehicleParameters = SEED,
    spec: ControlSpec = SEED_CONTROL,
    step_s: float = 1e-3,
    log_rate_hz: float = 100.0,
    gyroscopic: bool = True,
    method: str = "ode3",
    world: WorldProfile = IDEAL,
    feedforward: str = "preview",
    nav: str | NavSource = "truth",
    sensors: SensorConfig | None = None,
    estimator: EstimatorConfig | None = None,
    sensor_seed: int = 0,
    controller: str = "fl",
) -> Flight:
    """Fly ``gait`` along ``reference`` (hover, rectilinear, circle) for ``duration_s`` [s] in process.

    ``start``: ``"seed"`` (the seed's airborne start at the origin, free flight) or ``"ground"`` (at rest on the
    ground plane Z = 0 at the origin, rotors at 300 rad/s, the reference raised by ``GROUND_START_ALTITUDE_M``).
    ``params``: the plant's parameters; ``world``: what surrounds it (servos, motors, air, wind, the autopilot's model
    errors, failures; docs/world.md); ``gyroscopic``: the plant's ω × I_B ω term (the seed's plant has none);
    ``feedforward``: ``preview``, ``causal`` or ``servo`` (the preview through the world's servo model; see
    :mod:`autopilot.decoupler`). ``nav``: ``truth`` (the seed's
    reproduction) or ``ekf`` (the autopilot flies on :mod:`autopilot.estimator` fed by :mod:`sitl.sensors`, models
    ``sensors`` (default: the world's ``[sensors]``) and ``estimator`` (default: matched to them); ``sensor_seed``
    seeds their noise, the turn-on biases and the
    filter's initial error, drawn from its initial covariance). ``controller``: ``fl`` (the feedback linearization,
    the seed's) or ``cascade`` (the baseline, :mod:`autopilot.cascade`); ``spec`` carries disturbance rejection
    (:func:`autopilot.gains.control_spec`).
    """
    _check_flight_arguments(start, duration_s, log_rate_hz, method)
    source = NavSource.parse(nav)
    ready = World(world, step_s)
    initial, options, origin = _start(start, gyroscopic, ready)
    validate_state(initial, params)
    ref = Reference.named(reference, origin)
    method_id = METHODS[method]
    sensors = sensors or sensor_config(step_s, world.sensors, params.rotor_speed_max_rad_s)
    estimator = estimator or matched_estimator(sensors, params.gravity_m_s2)
    setup = flight_setup(
        gait,
        ControlChoice(controller, law, decoupler, feedforward),
        ready,
        params,
        spec,
        step_s=step_s,
        method=method_id,
        options=options,
        nav=source,
        sensors=sensors,
        estimator=estimator,
    )
    rng = np.random.default_rng(sensor_seed)
    sensor_memory = new_sensor_memory(
        rng, velocity_m_s=initial.velocity_m_s, gps_error_sigma_m=sensors.gps_markov_sigma_m
    )
    # The filter starts off by a draw of its own covariance.
    error = rng.normal(0.0, estimator.initial_sigma[:E_NAVIGATION_SIZE])
    filter_memory = new_estimator(
        estimator,
        initial.position_m + error[ERROR.position.slice],
        initial.velocity_m_s + error[ERROR.velocity.slice],
        initial.rotation @ rotation_from_vector(error[ERROR.attitude.slice]),
    )
    memory = new_loop_memory(ref.sample(0.0), ready, sensor_memory, filter_memory)
    n_steps = int(round(duration_s / step_s))
    log_every = max(1, int(round(1.0 / (log_rate_hz * step_s))))
    log = new_loop_log((n_steps + log_every - 1) // log_every, n_steps, log_every)
    state = initial.to_array()
    state[TILT] = gait.sample(0.0).tilt_rad  # the servos start where the gait does
    noise = LoopNoise(
        ready.noise(n_steps),
        rng.standard_normal((n_steps, SENSOR_NOISE_SIZE))
        if source is NavSource.EKF
        else np.zeros((0, SENSOR_NOISE_SIZE)),
    )
    run = closed_loop_kernel(setup)
    run(setup, memory, log, state, ref, 0.0, 0, noise, FLY)  # compile or load outside the timed run
    wall = time.perf_counter()
    ticks, _, saturated = run(setup, memory, log, state, ref, 0.0, n_steps, noise, FLY)
    wall = time.perf_counter() - wall
    rows = (ticks + log_every - 1) // log_every if ticks < n_steps else log.state.shape[0]
    error_time = np.arange(ticks) * step_s
    counters = memory.autopilot.counters
    return Flight(
        log=_flight_log(log, rows, step_s, params),
        metrics=tracking_metrics(error_time, log.error_norm[:ticks], ticks * step_s)
        if ticks
        else TrackingMetrics(math.nan, math.nan, 0, 0),
        singular_events=int(counters[COUNT_SINGULAR]),
        clipped_events=int(counters[COUNT_CLIPPED]),
        non_finite_events=int(counters[COUNT_NON_FINITE]),
        refused_setpoints=int(counters[COUNT_REFUSED_SETPOINT]),
        tilt_limited_events=int(counters[COUNT_TILT_LIMITED]),
        rotor_saturated_steps=saturated,
        ticks=ticks,
        final=VehicleState.from_array(state),
        final_tilt_rad=state[TILT].copy(),
        steps_per_s=ticks / wall if wall > 0 else math.inf,
        error_time_s=error_time,
        error_norm_m=log.error_norm[:ticks],
        covariance=log.covariance[:rows],
        nis=log.nis[:rows],
        estimator_state=memory.estimator.x.copy(),
        estimator_rejected=memory.estimator.rejected.copy(),
        sensor_bias=memory.sensors.bias.copy(),
        output_integral=memory.autopilot.output_integral.copy(),
        gps_innovation=_new_samples(log.gps_innovation[:rows], log.gps_samples[:rows]),
        sensor_gps_error_m=memory.sensors.gps_markov.copy(),
        sensor_baro_drift_m=float(memory.sensors.baro_drift[0]),
    )


def _new_samples(values: np.ndarray, count: np.ndarray) -> np.ndarray:
    """The logged rows (rows, k) at which exactly one new sample had arrived since the row before (a log at the
    sample rate keeps each once; a row after two samples holds only the second, and is dropped)."""
    new = np.diff(np.concatenate([[0.0], count])) == 1.0
    return values[new]


def matched_estimator(sensors: SensorConfig, gravity_m_s2: float = 9.8, max_lag_s: float = 0.0) -> EstimatorConfig:
    """The filter configured from the sensors' own noise figures (its assumptions match the models: the GPS's white
    and Gauss–Markov errors, the barometer's drift; the vibration taken as at full throttle: docs/estimation.md); its
    buffer holds GPS samples as late as the sensors' lag or ``max_lag_s`` [s], whichever is longer."""
    field = sensors.earth_field_gauss
    horizontal = math.hypot(field[0], field[1])
    root_h = math.sqrt(sensors.step_s)  # a per-sample σ as a density: σ·√h
    gyro = math.hypot(sensors.gyro_noise, sensors.vibration_gyro_rad_s * UNIFORM_TO_SIGMA * root_h)
    accel = math.hypot(sensors.accel_noise, sensors.vibration_accel_m_s2 * UNIFORM_TO_SIGMA * root_h)
    return estimator_config(
        sensors.step_s,
        gravity_m_s2,
        gyro,
        accel,
        sensors.gyro_bias_walk,
        sensors.accel_bias_walk,
        sensors.gps_position_noise_m,
        sensors.gps_velocity_noise_m_s,
        sensors.baro_noise_m,
        sensors.mag_noise_gauss / horizontal,
        max_gps_lag_ticks=max(sensors.gps_lag_ticks + 20, int(round(max_lag_s / sensors.step_s)) + 20, 40),
        earth_field=tuple(field),
        gps_bias_sigma_m=sensors.gps_markov_sigma_m,
        gps_bias_time_s=sensors.gps_markov_time_s,
        baro_bias_walk=sensors.baro_drift_m_sqrt_s,
        imu_bias_initial_sigma=TURN_ON_BIAS_SIGMA,
    )


def _check_flight_arguments(start: str, duration_s: float, log_rate_hz: float, method: str) -> None:
    if start not in STARTS:
        raise ValueError(f"unknown start {start!r}; known: {', '.join(STARTS)}")
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s must be finite and > 0, got {duration_s!r}")
    if not (math.isfinite(log_rate_hz) and log_rate_hz > 0.0):
        raise ValueError(f"log_rate_hz must be finite and > 0, got {log_rate_hz!r}")
    if method not in METHODS:
        raise ValueError(f"unknown integrator {method!r}; known: {', '.join(METHODS)}")


def _start(start: str, gyroscopic: bool, world: World) -> tuple[VehicleState, PhysicsOptions, np.ndarray]:
    """Initial state, physics options and reference origin [m] of a start (see :func:`fly`)."""
    if start == "seed":
        return (
            VehicleState.seed_airborne(),
            world.physics_options(gyroscopic, FREE_FLIGHT.ground_height_m),
            np.zeros(3),
        )
    return (VehicleState.level(), world.physics_options(gyroscopic, 0.0), np.array([0.0, 0.0, GROUND_START_ALTITUDE_M]))


def _flight_log(log: LoopLog, rows: int, step_s: float, params: VehicleParameters) -> FlightLog:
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
