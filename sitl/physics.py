"""Rigid-body physics of the tilt-rotor: the state derivative of docs/model.md §3 (seed eqs. 1, 4, 6, corrected).

    Ṗ = V
    V̇ = −g e₃ + (1/m) R F(α) w                 (eq. 1)
    Ṙ = R ω̂                                    (eq. 6)
    ω̇ = I_B⁻¹ ( τ(α) w − ω × I_B ω )            (eq. 4 plus the gyroscopic term; ``gyroscopic=False`` gives eq. 4)
    ϖ̇ = U                                      (rotor angular accelerations, the control input)

with wᵢ = ϖᵢ|ϖᵢ|. Frames: world X, Y horizontal, Z up; body FLU (x toward rotor 1); R maps body to world.

The state is a flat float64 array (layout below) so that compiled loops carry it without Python objects;
:class:`sitl.plant.VehicleState` is the named view of it. Two effects sit outside the smooth ODE and are applied
here too: rotor speed limits (|ϖᵢ| in [min, max], signs fixed) and a rigid ground plane.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from autopilot.airframe import (
    ROTOR_SPIN_SIGN,
    body_wrench,
    force_matrix,
    gyroscopic_torque,
    thrust_signal,
    torque_matrix,
)
from autopilot.vehicle_parameters import VehicleParameters

# State layout (indices into the flat state array).
POSITION = slice(0, 3)  # world position [m], Z up
VELOCITY = slice(3, 6)  # world velocity [m/s]
ROTATION = slice(6, 15)  # body → world rotation matrix, row-major
BODY_RATE = slice(15, 18)  # body angular velocity ω [rad/s], FLU
ROTOR_SPEED = slice(18, 22)  # signed rotor speeds ϖ [rad/s]
STATE_SIZE = 22
# First index of each block, and single entries by name (compile-time constants inside numba).
STATE_POSITION, STATE_VELOCITY, STATE_ROTATION, STATE_BODY_RATE, STATE_ROTOR_SPEED = 0, 3, 6, 15, 18
STATE_Z, STATE_VZ = 2, 5

# Flags returned by a step (bit field).
FLAG_ROTOR_SATURATED = 0b1111  # bit i: rotor i+1 was held at a speed limit during the step
FLAG_ON_GROUND = 1 << 4  # the vehicle is in contact with the ground after the step
FLAG_REJECTED = 1 << 5  # non-finite input or result: the state was left unchanged


class PhysicsOptions(NamedTuple):
    """Switches of the physics model.

    ``gyroscopic``: include −ω × I_B ω in ω̇ (True by default; False reproduces the seed's eq. 4).
    ``ground_height_m``: world Z of the ground plane [m]; ``-inf`` removes the ground (free flight, as in the seed's
    Simulink runs).
    """

    gyroscopic: bool = True
    ground_height_m: float = 0.0


FREE_FLIGHT = PhysicsOptions(gyroscopic=True, ground_height_m=-math.inf)


@njit(cache=True, error_model="numpy", inline="always")
def _rotor_speed_rate(rotor_speed: float, rotor_accel: float, spin_sign: float, params: VehicleParameters) -> float:
    """ϖ̇ᵢ = Uᵢ, except that a rotor held at a speed limit does not accelerate past it."""
    magnitude = rotor_speed * spin_sign
    outward = rotor_accel * spin_sign
    if magnitude >= params.rotor_speed_max_rad_s and outward > 0.0:
        return 0.0
    if magnitude <= params.rotor_speed_min_rad_s and outward < 0.0:
        return 0.0
    return rotor_accel


@njit(cache=True, error_model="numpy", inline="always")
def state_derivative(
    state: np.ndarray,
    rotor_accel: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    params: VehicleParameters,
    options: PhysicsOptions,
    effectiveness: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write dstate/dt into ``out`` (22,).

    ``rotor_accel``: U [rad/s²] (4,); ``sin_tilt``, ``cos_tilt``: sin αᵢ, cos αᵢ (4,);
    ``effectiveness``: caller-owned scratch (6, 4) that receives F(α) (rows 0–2) and τ(α) (rows 3–5).
    """
    force = effectiveness[0:3]
    torque = effectiveness[3:6]
    force_matrix(sin_tilt, cos_tilt, params, force)
    torque_matrix(sin_tilt, cos_tilt, params, torque)

    w = out[STATE_ROTOR_SPEED:STATE_ROTOR_SPEED + 4]  # scratch for wᵢ = ϖᵢ|ϖᵢ|; overwritten with ϖ̇ below
    for i in range(4):
        w[i] = thrust_signal(state[STATE_ROTOR_SPEED + i])
    fx, fy, fz, tx, ty, tz = body_wrench(force, torque, w)

    R = STATE_ROTATION
    r00, r01, r02 = state[R], state[R + 1], state[R + 2]
    r10, r11, r12 = state[R + 3], state[R + 4], state[R + 5]
    r20, r21, r22 = state[R + 6], state[R + 7], state[R + 8]
    p, q, r = state[STATE_BODY_RATE], state[STATE_BODY_RATE + 1], state[STATE_BODY_RATE + 2]

    # Eq. (1): world acceleration.
    inv_m = 1.0 / params.mass_kg
    ax = (r00 * fx + r01 * fy + r02 * fz) * inv_m
    ay = (r10 * fx + r11 * fy + r12 * fz) * inv_m
    az = (r20 * fx + r21 * fy + r22 * fz) * inv_m - params.gravity_m_s2

    # Eq. (4) with the gyroscopic term ω × I_B ω.
    ixx, iyy, izz = params.inertia_xx_kg_m2, params.inertia_yy_kg_m2, params.inertia_zz_kg_m2
    if options.gyroscopic:
        gx, gy, gz = gyroscopic_torque(p, q, r, ixx, iyy, izz)
        tx -= gx
        ty -= gy
        tz -= gz
    dp = tx / ixx
    dq = ty / iyy
    dr = tz / izz

    # Rigid ground: while in contact and pressed into it, the ground cancels the linear and angular acceleration
    # (no sinking, no sliding, no tipping); a net upward force lifts the vehicle off.
    if state[STATE_Z] <= options.ground_height_m and state[STATE_VZ] <= 0.0 and az <= 0.0:
        ax = 0.0
        ay = 0.0
        az = 0.0
        dp = 0.0
        dq = 0.0
        dr = 0.0

    for i in range(3):
        out[STATE_POSITION + i] = state[STATE_VELOCITY + i]
    out[STATE_VELOCITY] = ax
    out[STATE_VELOCITY + 1] = ay
    out[STATE_VELOCITY + 2] = az
    # Eq. (6): Ṙ = R ω̂, ω̂ = [[0, −r, q], [r, 0, −p], [−q, p, 0]].
    out[R + 0] = r01 * r - r02 * q
    out[R + 1] = -r00 * r + r02 * p
    out[R + 2] = r00 * q - r01 * p
    out[R + 3] = r11 * r - r12 * q
    out[R + 4] = -r10 * r + r12 * p
    out[R + 5] = r10 * q - r11 * p
    out[R + 6] = r21 * r - r22 * q
    out[R + 7] = -r20 * r + r22 * p
    out[R + 8] = r20 * q - r21 * p
    out[STATE_BODY_RATE] = dp
    out[STATE_BODY_RATE + 1] = dq
    out[STATE_BODY_RATE + 2] = dr
    for i in range(4):
        out[STATE_ROTOR_SPEED + i] = _rotor_speed_rate(state[STATE_ROTOR_SPEED + i], rotor_accel[i],
                                                       ROTOR_SPIN_SIGN[i], params)


@njit(cache=True, error_model="numpy", inline="always")
def apply_constraints(
    state: np.ndarray, rotor_accel: np.ndarray, params: VehicleParameters, options: PhysicsOptions
) -> int:
    """Project an integrated state back onto the admissible set, in place; return the step flags.

    - rotor speeds: |ϖᵢ| clamped to [min, max] with the sign of rotor i; bit i set if rotor i is at a limit that
      Uᵢ pushes against;
    - attitude: Newton steps of the polar decomposition, R ← R (3I − RᵀR)/2, until RᵀR = I to rounding;
    - ground: below the plane the vehicle is put back on it, and a downward velocity is removed with the body rates
      (a touchdown neither bounces nor slides).
    """
    R = STATE_ROTATION
    flags = 0
    for i in range(4):
        sign = ROTOR_SPIN_SIGN[i]
        magnitude = state[STATE_ROTOR_SPEED + i] * sign
        outward = rotor_accel[i] * sign
        if magnitude >= params.rotor_speed_max_rad_s:
            state[STATE_ROTOR_SPEED + i] = sign * params.rotor_speed_max_rad_s
            if outward > 0.0:
                flags |= 1 << i
        elif magnitude <= params.rotor_speed_min_rad_s:
            state[STATE_ROTOR_SPEED + i] = sign * params.rotor_speed_min_rad_s
            if outward < 0.0:
                flags |= 1 << i

    # Newton iterations of the polar decomposition on the row-major R in state[6:15]; one suffices at ordinary body
    # rates, more are taken only when a fast spin (|ω| h ~ 1) left R far from orthonormal.
    for _ in range(6):
        g00 = state[R] * state[R] + state[R + 3] * state[R + 3] + state[R + 6] * state[R + 6]
        g01 = state[R] * state[R + 1] + state[R + 3] * state[R + 4] + state[R + 6] * state[R + 7]
        g02 = state[R] * state[R + 2] + state[R + 3] * state[R + 5] + state[R + 6] * state[R + 8]
        g11 = state[R + 1] * state[R + 1] + state[R + 4] * state[R + 4] + state[R + 7] * state[R + 7]
        g12 = state[R + 1] * state[R + 2] + state[R + 4] * state[R + 5] + state[R + 7] * state[R + 8]
        g22 = state[R + 2] * state[R + 2] + state[R + 5] * state[R + 5] + state[R + 8] * state[R + 8]
        error = max(abs(g00 - 1.0), abs(g11 - 1.0), abs(g22 - 1.0), abs(g01), abs(g02), abs(g12))
        if error < 1e-15:
            break
        for row in range(3):
            a = state[R + 3 * row]
            b = state[R + 1 + 3 * row]
            c = state[R + 2 + 3 * row]
            state[R + 3 * row] = 0.5 * (a * (3.0 - g00) - b * g01 - c * g02)
            state[R + 1 + 3 * row] = 0.5 * (-a * g01 + b * (3.0 - g11) - c * g12)
            state[R + 2 + 3 * row] = 0.5 * (-a * g02 - b * g12 + c * (3.0 - g22))

    if state[STATE_Z] <= options.ground_height_m:
        state[STATE_Z] = options.ground_height_m
        if state[STATE_VZ] < 0.0:
            for i in range(3):
                state[STATE_VELOCITY + i] = 0.0
                state[STATE_BODY_RATE + i] = 0.0
        flags |= FLAG_ON_GROUND
    return flags
