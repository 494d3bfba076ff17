"""Open-loop flights: the model integrated with fixed rotor accelerations and a harmonic tilt, entirely compiled.

Used by the open-loop demo (``tiltrotor-sim openloop``), the integrator checks and ``benchmarks/step.py``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from autopilot.tilt import HarmonicTilt, harmonic_tilt
from autopilot.vehicle_parameters import VehicleParameters
from sitl.integrators import (
    METHODS,
    STAGE_FRACTIONS,
    Workspace,
    integrate_step,
    new_workspace,
)
from sitl.physics import FLAG_REJECTED, PhysicsOptions, ideal_environment
from sitl.plant import VehicleState, validate_state


@njit(cache=True, error_model="numpy")
def integrate_harmonic(
    method: int,
    state: np.ndarray,
    start_time_s: float,
    step_s: float,
    n_steps: int,
    rotor_accel: np.ndarray,
    tilt: HarmonicTilt,
    stage_fractions: np.ndarray,
    params: VehicleParameters,
    options: PhysicsOptions,
    work: Workspace,
    record_every: int,
    record: np.ndarray,
) -> int:
    """Integrate ``n_steps`` in place; every ``record_every`` steps copy the state into the next row of ``record``.

    Returns the OR of the step flags; stops early (state at the last good step) on ``FLAG_REJECTED``.
    """
    tilt_stages = np.empty((3, 4))
    environment = ideal_environment()
    flags = 0
    row = 0
    for k in range(n_steps):
        t = start_time_s + k * step_s
        for s in range(3):
            harmonic_tilt(tilt, t + stage_fractions[s] * step_s, tilt_stages[s])
        step_flags = integrate_step(method, state, step_s, rotor_accel, tilt_stages, params, options, environment, work)
        flags |= step_flags
        if step_flags & FLAG_REJECTED:
            return flags
        if record_every > 0 and (k + 1) % record_every == 0 and row < record.shape[0]:
            record[row, :] = state
            row += 1
    return flags


@dataclass(frozen=True)
class OpenLoopFlight:
    """Result of :func:`fly_open_loop`: sample times [s], the flat states at those times (n, 22), the final state,
    and the OR of the step flags (see :mod:`sitl.physics`)."""

    time_s: np.ndarray
    states: np.ndarray
    final: VehicleState
    flags: int


def fly_open_loop(
    initial_state: VehicleState,
    rotor_accel_rad_s2: np.ndarray,
    tilt: HarmonicTilt,
    duration_s: float,
    params: VehicleParameters,
    options: PhysicsOptions,
    method: str = "ode3",
    step_s: float = 1e-3,
    record_every: int = 0,
) -> OpenLoopFlight:
    """Fly open loop from ``initial_state`` for ``duration_s`` [s] with U held and α(t) harmonic.

    ``record_every`` > 0 records every that many steps (0: only the final state).
    """
    validate_state(initial_state, params)
    rotor_accel = np.asarray(rotor_accel_rad_s2, dtype=np.float64).reshape(4)
    if not np.all(np.isfinite(rotor_accel)):
        raise ValueError(f"rotor_accel_rad_s2 must be finite, got {rotor_accel.tolist()}")
    if method not in METHODS:
        raise ValueError(f"unknown integrator {method!r}; known: {', '.join(METHODS)}")
    n_steps = int(round(duration_s / step_s))
    n_records = n_steps // record_every if record_every > 0 else 0
    record = np.empty((n_records, initial_state.to_array().size))
    state = initial_state.to_array()
    method_id = METHODS[method]
    flags = integrate_harmonic(
        method_id,
        state,
        0.0,
        step_s,
        n_steps,
        rotor_accel,
        tilt,
        np.array(STAGE_FRACTIONS[method_id]),
        params,
        options,
        new_workspace(),
        record_every,
        record,
    )
    times = step_s * record_every * np.arange(1, n_records + 1)
    return OpenLoopFlight(times, record, VehicleState.from_array(state), flags)
