"""The compiled closed loop: each tick reference → setpoint (:mod:`autopilot.setpoint`), gait → α(t), α̇(t),
:func:`autopilot.controller.autopilot_step` → U, one integrator step of the physics with α at the stage times; the
navigation state from the truth or from the filter fed by the sensors. Two entry points
(:func:`closed_loop_kernel`), so that a process compiles only the one it flies. Types: :mod:`sitl.loop_types`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import typeof

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.controller import (
    AUTOPILOT_OUTPUT_SIZE,
    OUT_U1,
    autopilot_step,
)
from autopilot.envelope import shape_setpoint
from autopilot.estimator import (
    E_NAVIGATION_SIZE,
    FUSE_GPS_POSITION,
    FUSE_KINDS,
    X_ACCEL_BIAS,
    X_GYRO_BIAS,
    estimator_step,
)
from autopilot.gaits import GaitTable, gait_tilt
from autopilot.kernel import inner_stage, kernel, stage
from autopilot.motor_lag import compensate_motor_lag
from autopilot.navigation import NAV_BODY_RATE, NAV_POSITION, NAV_ROTATION, NAV_ROTOR_SPEED, NAV_SIZE, NAV_VELOCITY
from autopilot.references import Reference, reference_setpoint
from autopilot.setpoint import SETPOINT_SIZE, SETPOINT_X, SETPOINT_Y, SETPOINT_Z
from sitl.integrators import integrate_step
from sitl.loop_types import LoopLog, LoopMemory, LoopNoise, LoopSetup, NavSource
from sitl.physics import (
    FLAG_REJECTED,
    FLAG_ROTOR_SATURATED,
    STATE_BODY_RATE,
    STATE_POSITION,
    STATE_ROTATION,
    STATE_ROTOR_COMMAND,
    STATE_ROTOR_SPEED,
    STATE_SIZE,
    STATE_VELOCITY,
    servo_feedback,
)
from sitl.sensors import (
    BIAS_ACCEL,
    BIAS_GYRO,
    IMU_BIAS_SIZE,
    encoder_reading,
    sample_sensors,
)
from sitl.world.runtime import world_tick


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
