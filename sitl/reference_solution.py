"""A high-accuracy reference for the fixed-step integrators: the same state derivative under scipy's DOP853.

Used by the integrator tests and ``benchmarks/step.py`` to report the error of ode3 at a given step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.tilt import HarmonicTilt, harmonic_tilt
from autopilot.vehicle_parameters import VehicleParameters
from sitl.open_loop import OpenLoopFlight, fly_open_loop
from sitl.physics import STATE_SIZE, PhysicsOptions, ideal_environment, state_derivative
from sitl.plant import VehicleState


@dataclass(frozen=True)
class OpenLoopManoeuvre:
    """An open-loop flight: start state, rotor accelerations U [rad/s²] held, harmonic tilt, duration [s]."""

    initial_state: VehicleState
    rotor_accel_rad_s2: np.ndarray
    tilt: HarmonicTilt
    duration_s: float


#: The integrator check of docs/model.md: 10 s, all four tilts oscillating at 1.25 Hz with different phases, rotors
#: drifting by up to 80 rad/s, initial body rates; it falls and tumbles over ~350 m, away from every limit.
CHECK_MANOEUVRE = OpenLoopManoeuvre(
    initial_state=VehicleState(
        np.zeros(3), np.zeros(3), np.eye(3), np.array([0.3, -0.2, 0.5]), 361.0 * ROTOR_SPIN_SIGN
    ),
    rotor_accel_rad_s2=np.array([-8.0, 5.0, -3.0, 6.0]),
    tilt=HarmonicTilt.create([0.0] * 4, [0.25, 0.15, 0.2, 0.3], [0.0, 1.0, 2.0, 3.0], 0.8),
    duration_s=10.0,
)


def solve_reference(
    manoeuvre: OpenLoopManoeuvre,
    params: VehicleParameters,
    options: PhysicsOptions,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> np.ndarray:
    """Final flat state (STATE_SIZE,) at the end of the manoeuvre, by DOP853 at the given tolerances.

    The attitude is integrated as the raw 9-component ODE Ṙ = R ω̂ (no re-orthonormalisation); keep the flight clear
    of the ground and of the rotor speed limits so that the right-hand side is smooth.
    """
    rotor_accel = np.asarray(manoeuvre.rotor_accel_rad_s2, dtype=np.float64)
    tilt = manoeuvre.tilt
    tilt_now = np.empty(4)
    scratch = np.empty((6, 4))
    environment = ideal_environment()

    def rhs(time_s: float, state: np.ndarray) -> np.ndarray:
        harmonic_tilt(tilt, time_s, tilt_now)
        out = np.empty(STATE_SIZE)
        state_derivative(
            state, rotor_accel, np.sin(tilt_now), np.cos(tilt_now), tilt_now, params, options, environment, scratch, out
        )
        return out

    solution = solve_ivp(
        rhs, (0.0, manoeuvre.duration_s), manoeuvre.initial_state.to_array(), method="DOP853", rtol=rtol, atol=atol
    )
    if not solution.success:
        raise RuntimeError(f"reference integration failed: {solution.message}")
    return solution.y[:, -1]


def fly_manoeuvre(
    manoeuvre: OpenLoopManoeuvre, params: VehicleParameters, options: PhysicsOptions, method: str, step_s: float
) -> OpenLoopFlight:
    """The manoeuvre flown by the fixed-step integrator ``method`` at ``step_s`` [s]."""
    return fly_open_loop(
        manoeuvre.initial_state,
        manoeuvre.rotor_accel_rad_s2,
        manoeuvre.tilt,
        manoeuvre.duration_s,
        params,
        options,
        method,
        step_s,
    )
