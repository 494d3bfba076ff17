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

import numpy as np
from numba import njit

from autopilot.controller import (
    AUTOPILOT_OUTPUT_SIZE,
    COUNT_CLIPPED,
    COUNT_NON_FINITE,
    COUNT_REFUSED_SETPOINT,
    COUNT_SINGULAR,
    COUNT_TILT_LIMITED,
    AutopilotConfig,
    AutopilotMemory,
    AutopilotWorkspace,
    autopilot_config,
    autopilot_step,
    new_memory,
    new_workspace,
)
from autopilot.frames import euler_from_rotation
from autopilot.gaits import Gait, GaitTable, gait_tilt
from autopilot.metrics import TrackingMetrics, tracking_metrics
from autopilot.parameters import SEED, SEED_CONTROL, ControlSpec, VehicleParameters
from autopilot.references import Reference, reference_setpoint
from autopilot.setpoint import SETPOINT_SIZE
from autopilot.singularity import det_polynomial
from sitl.integrators import METHODS, STAGE_FRACTIONS, Workspace, integrate_step
from sitl.integrators import new_workspace as new_integrator_workspace
from sitl.physics import FLAG_REJECTED, FLAG_ROTOR_SATURATED, FREE_FLIGHT, STATE_SIZE, PhysicsOptions
from sitl.vehicle import VehicleState, validate_state

STARTS = ("seed", "ground")
#: With ``start="ground"`` the vehicle rests on the ground plane Z = 0 and the reference is raised by this much [m].
GROUND_START_ALTITUDE_M = 1.0


@njit(cache=True, error_model="numpy")
def run_closed_loop(
    method: int,
    state: np.ndarray,
    start_time_s: float,
    n_steps: int,
    step_s: float,
    reference: Reference,
    gait: GaitTable,
    stage_fractions: np.ndarray,
    config: AutopilotConfig,
    memory: AutopilotMemory,
    work: AutopilotWorkspace,
    options: PhysicsOptions,
    integrator: Workspace,
    log_every: int,
    log_state: np.ndarray,
    log_setpoint: np.ndarray,
    log_tilt: np.ndarray,
    log_output: np.ndarray,
    error_norm: np.ndarray,
) -> tuple[int, int, int]:
    """Fly ``n_steps`` ticks from ``start_time_s`` in place. Every ``log_every`` ticks (from tick 0) one row is logged: the state
    before the tick, its setpoint, tilt and autopilot output. ``error_norm`` (n_steps,) gets ‖P − P_ref‖ at every tick.

    Returns (ticks flown, OR of the physics flags, ticks with a rotor held at a speed limit).
    """
    setpoint = np.empty(SETPOINT_SIZE)
    tilt = np.empty((3, 4))
    tilt_rate = np.empty(4)
    tilt_accel = np.empty(4)
    stage_rate = np.empty(4)
    output = np.empty(AUTOPILOT_OUTPUT_SIZE)
    flags = 0
    saturated = 0
    row = 0
    for k in range(n_steps):
        t = start_time_s + k * step_s
        reference_setpoint(reference, t, setpoint)
        gait_tilt(gait, t, tilt[0], tilt_rate, tilt_accel)
        autopilot_step(config, memory, work, state, setpoint, t, tilt[0], tilt_rate, output)
        ex = state[0] - setpoint[0]
        ey = state[1] - setpoint[1]
        ez = state[2] - setpoint[2]
        error_norm[k] = math.sqrt(ex * ex + ey * ey + ez * ez)
        if k % log_every == 0 and row < log_state.shape[0]:
            log_state[row, :] = state
            log_setpoint[row, :] = setpoint
            log_tilt[row, :] = tilt[0]
            log_output[row, :] = output
            row += 1
        for s in range(1, 3):
            gait_tilt(gait, t + stage_fractions[s] * step_s, tilt[s], stage_rate, tilt_accel)
        step_flags = integrate_step(method, state, step_s, output[0:4], tilt, config.params, options, integrator)
        flags |= step_flags
        if step_flags & FLAG_ROTOR_SATURATED:
            saturated += 1
        if step_flags & FLAG_REJECTED:
            return k, flags, saturated
    return n_steps, flags, saturated


@dataclass(frozen=True)
class FlightLog:
    """A flight sampled at ``log_rate_hz`` (seed frames: world Z up, body FLU; angles φ, θ, ψ of Rz·Ry·Rx).

    Per row: ``time_s``; ``position_m``, ``velocity_m_s`` (world); ``attitude_rpy_rad``; ``body_rate_rad_s``;
    ``rotor_speed_rad_s`` (signed); ``setpoint_position_m``, ``setpoint_velocity_m_s``; ``tilt_rad`` α;
    ``rotor_accel_rad_s2`` U; ``desired_rpy_rad`` (φ_d, θ_d, ψ_d); ``decoupling_det`` the signed determinant of the
    decoupling matrix with its rows scaled by their nominal-hover norms (1 at the nominal hover, 0: singular); ``det_polynomial`` P(α, φ, θ) of MODEL.md §5
    (4 at α = 0 and level); ``position_error_m`` ‖P − P_ref‖.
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

    def to_csv(self, path: str) -> None:
        """Write the log as CSV with one header row naming each column with its unit."""
        columns: list[tuple[str, np.ndarray]] = [("time_s", self.time_s)]
        for name, axes in (("position_m", "xyz"), ("velocity_m_s", "xyz"), ("attitude_rpy_rad", ("roll", "pitch", "yaw")),
                           ("body_rate_rad_s", "pqr"), ("rotor_speed_rad_s", "1234"), ("setpoint_position_m", "xyz"),
                           ("setpoint_velocity_m_s", "xyz"), ("tilt_rad", "1234"), ("rotor_accel_rad_s2", "1234"),
                           ("desired_rpy_rad", ("roll", "pitch", "yaw"))):
            values = getattr(self, name)
            for i, axis in enumerate(axes):
                columns.append((f"{name}[{axis}]", values[:, i]))
        columns += [("decoupling_det", self.decoupling_det), ("det_polynomial", self.det_polynomial),
                    ("position_error_m", self.position_error_m)]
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
) -> Flight:
    """Fly ``gait`` along ``reference`` (hover, rectilinear, circle) for ``duration_s`` [s] in process.

    ``start``: ``"seed"`` (the seed's airborne start at the origin, free flight) or ``"ground"`` (at rest on the
    ground plane Z = 0 at the origin, rotors at 300 rad/s, the reference raised by ``GROUND_START_ALTITUDE_M``).
    """
    if start not in STARTS:
        raise ValueError(f"unknown start {start!r}; known: {', '.join(STARTS)}")
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s must be finite and > 0, got {duration_s!r}")
    if not (math.isfinite(log_rate_hz) and log_rate_hz > 0.0):
        raise ValueError(f"log_rate_hz must be finite and > 0, got {log_rate_hz!r}")
    if method not in METHODS:
        raise ValueError(f"unknown integrator {method!r}; known: {', '.join(METHODS)}")
    if start == "seed":
        initial = VehicleState.seed_airborne()
        options = PhysicsOptions(gyroscopic=gyroscopic, ground_height_m=FREE_FLIGHT.ground_height_m)
        origin = np.zeros(3)
    else:
        initial = VehicleState.level()
        options = PhysicsOptions(gyroscopic=gyroscopic, ground_height_m=0.0)
        origin = np.array([0.0, 0.0, GROUND_START_ALTITUDE_M])
    validate_state(initial, params)
    ref = Reference.named(reference, origin)
    config = autopilot_config(gait, law, decoupler, params, spec, step_s)
    memory = new_memory(ref.sample(0.0))
    n_steps = int(round(duration_s / step_s))
    log_every = max(1, int(round(1.0 / (log_rate_hz * step_s))))
    n_rows = (n_steps + log_every - 1) // log_every
    log_state = np.zeros((n_rows, STATE_SIZE))
    log_setpoint = np.zeros((n_rows, SETPOINT_SIZE))
    log_tilt = np.zeros((n_rows, 4))
    log_output = np.zeros((n_rows, AUTOPILOT_OUTPUT_SIZE))
    error_norm = np.zeros(n_steps)
    state = initial.to_array()
    method_id = METHODS[method]
    arguments = (ref, gait.table(), np.array(STAGE_FRACTIONS[method_id]), config, memory, new_workspace(), options,
                 new_integrator_workspace(), log_every, log_state, log_setpoint, log_tilt, log_output, error_norm)
    run_closed_loop(method_id, state, 0.0, 0, step_s, *arguments)  # compile or load outside the timed run
    wall = time.perf_counter()
    ticks, _, saturated = run_closed_loop(method_id, state, 0.0, n_steps, step_s, *arguments)
    wall = time.perf_counter() - wall
    rows = (ticks + log_every - 1) // log_every if ticks < n_steps else n_rows
    log_state, log_setpoint, log_tilt, log_output = log_state[:rows], log_setpoint[:rows], log_tilt[:rows], log_output[:rows]
    attitude = np.array([euler_from_rotation(np.ascontiguousarray(row[6:15].reshape(3, 3))) for row in log_state])
    attitude = attitude.reshape(rows, 3)
    log = FlightLog(
        time_s=np.arange(rows) * log_every * step_s,
        position_m=log_state[:, 0:3],
        velocity_m_s=log_state[:, 3:6],
        attitude_rpy_rad=attitude,
        body_rate_rad_s=log_state[:, 15:18],
        rotor_speed_rad_s=log_state[:, 18:22],
        setpoint_position_m=log_setpoint[:, 0:3],
        setpoint_velocity_m_s=log_setpoint[:, 3:6],
        tilt_rad=log_tilt,
        rotor_accel_rad_s2=log_output[:, 0:4],
        desired_rpy_rad=log_output[:, 4:7],
        decoupling_det=log_output[:, 7],
        det_polynomial=det_polynomial(log_tilt, attitude[:, 0], attitude[:, 1], params) if rows else np.zeros(0),
        position_error_m=np.linalg.norm(log_state[:, 0:3] - log_setpoint[:, 0:3], axis=1),
    )
    error_time = np.arange(ticks) * step_s
    final_tilt = gait.sample(ticks * step_s).tilt_rad
    counters = memory.counters
    return Flight(
        log=log,
        metrics=tracking_metrics(error_time, error_norm[:ticks], ticks * step_s) if ticks else TrackingMetrics(math.nan, math.nan, 0, 0),
        singular_events=int(counters[COUNT_SINGULAR]),
        clipped_events=int(counters[COUNT_CLIPPED]),
        non_finite_events=int(counters[COUNT_NON_FINITE]),
        refused_setpoints=int(counters[COUNT_REFUSED_SETPOINT]),
        tilt_limited_events=int(counters[COUNT_TILT_LIMITED]),
        rotor_saturated_steps=saturated,
        ticks=ticks,
        final=VehicleState.from_array(state),
        final_tilt_rad=final_tilt,
        steps_per_s=ticks / wall if wall > 0 else math.inf,
        error_time_s=error_time,
        error_norm_m=error_norm[:ticks],
    )
