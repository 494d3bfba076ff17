"""The decoupling matrix of the feedback linearization, seed eq. (9) corrected (MODEL.md §4).

Outputs y = (φ, θ, ψ, Z) have relative degree 3 in U = ϖ̇, and

    y⃛ = A(x, α) U + b,   A = [ W(η) I_B⁻¹ τ(α) ;  (1/m) e₃ᵀ R F(α) ] · 2·diag(|ϖ₁|, …, |ϖ₄|)

with η̇ = W(η) ω. Frames: seed world (Z up), body FLU. The control law inverts A; the singularity analysis checks its
closed-form determinant against :func:`decoupling_matrix`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from autopilot.airframe import force_matrix, torque_matrix
from autopilot.parameters import VehicleParameters


@njit(cache=True, error_model="numpy")
def euler_rate_matrix(roll_rad: float, pitch_rad: float, out: np.ndarray) -> None:
    """W(η) with η̇ = W ω (ω in the body frame), for the Rz·Ry·Rx convention; written into ``out`` (3×3)."""
    sphi, cphi = math.sin(roll_rad), math.cos(roll_rad)
    tth = math.tan(pitch_rad)
    inv_cth = 1.0 / math.cos(pitch_rad)
    out[0, 0] = 1.0
    out[0, 1] = sphi * tth
    out[0, 2] = cphi * tth
    out[1, 0] = 0.0
    out[1, 1] = cphi
    out[1, 2] = -sphi
    out[2, 0] = 0.0
    out[2, 1] = sphi * inv_cth
    out[2, 2] = cphi * inv_cth


@njit(cache=True, error_model="numpy")
def decoupling_matrix(
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    rotation: np.ndarray,
    roll_rad: float,
    pitch_rad: float,
    rotor_speed_rad_s: np.ndarray,
    params: VehicleParameters,
    scratch: np.ndarray,
    out: np.ndarray,
) -> None:
    """A (4×4) of eq. (9) corrected, into ``out``. ``rotation``: ᵂR (3×3); ``scratch``: (9, 4) caller-owned."""
    force = scratch[0:3]
    torque = scratch[3:6]
    euler_rate = scratch[6:9, 0:3]
    force_matrix(sin_tilt, cos_tilt, params, force)
    torque_matrix(sin_tilt, cos_tilt, params, torque)
    euler_rate_matrix(roll_rad, pitch_rad, euler_rate)
    inertia = (params.inertia_xx_kg_m2, params.inertia_yy_kg_m2, params.inertia_zz_kg_m2)
    for j in range(4):
        gain = 2.0 * abs(rotor_speed_rad_s[j])
        for r in range(3):
            value = 0.0
            for c in range(3):
                value += euler_rate[r, c] * torque[c, j] / inertia[c]
            out[r, j] = value * gain
        vertical = rotation[2, 0] * force[0, j] + rotation[2, 1] * force[1, j] + rotation[2, 2] * force[2, j]
        out[3, j] = vertical / params.mass_kg * gain
