"""Fixed-step integrators for the tilt-rotor state: Bogacki–Shampine ode3 (Simulink's ode3) and classical RK4.

The rotor accelerations U are held over the step (the autopilot runs at the physics rate); the tilt α(t) is a known
function of time, so each stage gets α at its own time. The caller evaluates the tilt schedule at
``t + STAGE_FRACTIONS[method] · h`` and passes the rows as ``tilt_stages`` (3, 4) [rad].

A step is atomic: it integrates into scratch space, applies the constraints of :func:`sitl.physics.apply_constraints`,
and copies the result into the state only when every input and every result is finite. Otherwise the state is left
unchanged and ``FLAG_REJECTED`` is returned.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from autopilot.kernel import inner_stage, stage
from autopilot.vehicle_parameters import VehicleParameters
from sitl.physics import (
    FLAG_REJECTED,
    STATE_SIZE,
    PhysicsOptions,
    actual_tilt,
    apply_constraints,
    state_derivative,
)

ODE3 = 0
RK4 = 1
METHODS: dict[str, int] = {"ode3": ODE3, "rk4": RK4}

#: Stage times as fractions of the step: ode3 samples the tilt at t, t + h/2, t + 3h/4; RK4 at t, t + h/2, t + h.
STAGE_FRACTIONS: dict[int, tuple[float, float, float]] = {ODE3: (0.0, 0.5, 0.75), RK4: (0.0, 0.5, 1.0)}


class Workspace(NamedTuple):
    """Scratch arrays of one integrator, allocated once so that a step allocates nothing."""

    stages: np.ndarray  # (4, STATE_SIZE) stage derivatives k1..k4
    trial: np.ndarray  # (22,) stage state, then the candidate next state
    effectiveness: np.ndarray  # (6, 4) F(α) and τ(α)
    trig: np.ndarray  # (2, 4) sin α, cos α
    tilt: np.ndarray  # (2, 4) the actual α of a stage, and of the step's start


def new_workspace() -> Workspace:
    """Fresh scratch space for :func:`integrate_step`."""
    return Workspace(
        np.zeros((4, STATE_SIZE)), np.zeros(STATE_SIZE), np.zeros((6, 4)), np.zeros((2, 4)), np.zeros((2, 4))
    )


@inner_stage
def _stage(
    state: np.ndarray,
    rotor_accel: np.ndarray,
    tilt_command: np.ndarray,
    params: VehicleParameters,
    options: PhysicsOptions,
    environment: np.ndarray,
    work: Workspace,
    out: np.ndarray,
) -> None:
    tilt = work.tilt[0]
    actual_tilt(state, tilt_command, options, environment, tilt)
    for i in range(4):
        work.trig[0, i] = math.sin(tilt[i])
        work.trig[1, i] = math.cos(tilt[i])
    state_derivative(
        state,
        rotor_accel,
        work.trig[0],
        work.trig[1],
        tilt_command,
        params,
        options,
        environment,
        work.effectiveness,
        out,
    )


@inner_stage
def _all_finite(values: np.ndarray) -> bool:
    for i in range(values.shape[0]):  # noqa: SIM110 (numba compiles no generator into all())
        if not math.isfinite(values[i]):
            return False
    return True


@inner_stage
def _all_finite_rows(values: np.ndarray) -> bool:
    for i in range(values.shape[0]):
        for j in range(values.shape[1]):
            if not math.isfinite(values[i, j]):
                return False
    return True


@stage
def integrate_step(
    method: int,
    state: np.ndarray,
    step_s: float,
    rotor_accel: np.ndarray,
    tilt_stages: np.ndarray,
    params: VehicleParameters,
    options: PhysicsOptions,
    environment: np.ndarray,
    work: Workspace,
) -> int:
    """Advance ``state`` (STATE_SIZE,) by ``step_s`` [s] in place with ``method`` (ODE3 or RK4); return the flags.

    ``rotor_accel``: U [rad/s²] (4,), held over the step; ``tilt_stages``: the gait's commanded α [rad] at the
    method's stage times (3, 4); ``environment``: wind, rotor efficiency, stuck servos, payload (the ENV_* layout of
    :mod:`sitl.physics`), held over the step.
    """
    if not (
        _all_finite(rotor_accel)
        and _all_finite_rows(tilt_stages)
        and _all_finite(environment)
        and math.isfinite(step_s)
    ):
        return FLAG_REJECTED
    k = work.stages
    trial = work.trial
    h = step_s
    n = state.shape[0]
    _stage(state, rotor_accel, tilt_stages[0], params, options, environment, work, k[0])
    start_tilt = work.tilt[1]
    for i in range(4):
        start_tilt[i] = work.tilt[0, i]
    for j in range(n):
        trial[j] = state[j] + 0.5 * h * k[0, j]
    _stage(trial, rotor_accel, tilt_stages[1], params, options, environment, work, k[1])
    if method == ODE3:
        # Bogacki–Shampine, third order: c = (0, 1/2, 3/4), b = (2/9, 1/3, 4/9).
        for j in range(n):
            trial[j] = state[j] + 0.75 * h * k[1, j]
        _stage(trial, rotor_accel, tilt_stages[2], params, options, environment, work, k[2])
        for j in range(n):
            trial[j] = state[j] + h * (2.0 / 9.0 * k[0, j] + 1.0 / 3.0 * k[1, j] + 4.0 / 9.0 * k[2, j])
    else:
        # Classical RK4: c = (0, 1/2, 1/2, 1), b = (1/6, 1/3, 1/3, 1/6).
        for j in range(n):
            trial[j] = state[j] + 0.5 * h * k[1, j]
        _stage(trial, rotor_accel, tilt_stages[1], params, options, environment, work, k[2])
        for j in range(n):
            trial[j] = state[j] + h * k[2, j]
        _stage(trial, rotor_accel, tilt_stages[2], params, options, environment, work, k[3])
        for j in range(n):
            trial[j] = state[j] + h / 6.0 * (k[0, j] + 2.0 * k[1, j] + 2.0 * k[2, j] + k[3, j])
    flags = apply_constraints(trial, rotor_accel, params, options, environment, start_tilt)
    if not _all_finite(trial):
        return FLAG_REJECTED
    for j in range(n):
        state[j] = trial[j]
    return flags
