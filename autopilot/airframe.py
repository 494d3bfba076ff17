"""Force and torque effectiveness of the tilt-rotor airframe: seed eqs. (3), (5) and the trim of eq. (14).

Frames: body frame x toward rotor 1, y toward rotor 2, z up ("+" layout, docs/model.md §2). Rotor i sits at
Rz((i-1)·π/2)·(L, 0, 0) and is tilted by αᵢ about its arm. With wᵢ = ϖᵢ|ϖᵢ| (rad²/s²):

    body force  f = F(α) w     [N]       (F already contains K_f)
    body torque t = τ(α) w     [N·m]     (column i = rᵢ × Fᵢ ± (K_m/K_f) Fᵢ, + for rotors 1, 3)

These functions are the single definition used by the physics (``sitl``), the control law and the analysis. They are
numba-compiled, write into caller-owned arrays (no allocation in the hot loop) and take sin αᵢ, cos αᵢ so that a caller
evaluating several matrices at one tilt computes the trigonometry once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from autopilot.kernel import inner_stage, stage
from autopilot.layout import Layout
from autopilot.linalg import solve4
from autopilot.vehicle_parameters import VehicleParameters

#: The body wrench (f; t): the entries of :func:`body_wrench`'s tuple and the rows of the stacked effectiveness
#: matrix [F(α); τ(α)] (6×4).
WRENCH = Layout("body wrench", force=3, torque=3)
WRENCH_FORCE, WRENCH_TORQUE = WRENCH.force.slice, WRENCH.torque.slice
WRENCH_FX, WRENCH_FY, WRENCH_FZ = (WRENCH.force.at(i) for i in range(3))
WRENCH_TX, WRENCH_TY, WRENCH_TZ = (WRENCH.torque.at(i) for i in range(3))

#: Where rotor i sits: Rz(i·π/2)·(L, 0, 0), unit directions of the arms (x toward rotor 1, y toward rotor 2).
ROTOR_ARM_X = np.array([1.0, 0.0, -1.0, 0.0])
ROTOR_ARM_Y = np.array([0.0, 1.0, 0.0, -1.0])

#: Signs of the rotor speeds: ϖ₁,₃ < 0, ϖ₂,₄ > 0 (seed Section 2).
ROTOR_SPIN_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])


@inner_stage
def tilt_trig(tilt_rad: np.ndarray, sin_out: np.ndarray, cos_out: np.ndarray) -> None:
    """sin αᵢ and cos αᵢ of the four tilts [rad] (the form every matrix here takes)."""
    for i in range(4):
        sin_out[i] = math.sin(tilt_rad[i])
        cos_out[i] = math.cos(tilt_rad[i])


@stage
def force_matrix(sin_tilt: np.ndarray, cos_tilt: np.ndarray, params: VehicleParameters, out: np.ndarray) -> None:
    """F(α), seed eq. (3): body force [N] per unit wᵢ [rad²/s²]; written into ``out`` (3×4)."""
    kf = params.thrust_coefficient_n_s2
    s1, s2, s3, s4 = sin_tilt[0], sin_tilt[1], sin_tilt[2], sin_tilt[3]
    c1, c2, c3, c4 = cos_tilt[0], cos_tilt[1], cos_tilt[2], cos_tilt[3]
    out[0, 0] = 0.0
    out[0, 1] = kf * s2
    out[0, 2] = 0.0
    out[0, 3] = -kf * s4
    out[1, 0] = kf * s1
    out[1, 1] = 0.0
    out[1, 2] = -kf * s3
    out[1, 3] = 0.0
    out[2, 0] = -kf * c1
    out[2, 1] = kf * c2
    out[2, 2] = -kf * c3
    out[2, 3] = kf * c4


@stage
def torque_matrix(sin_tilt: np.ndarray, cos_tilt: np.ndarray, params: VehicleParameters, out: np.ndarray) -> None:
    """τ(α), seed eq. (5): body torque [N·m] per unit wᵢ [rad²/s²]; written into ``out`` (3×4)."""
    lkf = params.arm_length_m * params.thrust_coefficient_n_s2
    km = params.drag_coefficient_nm_s2
    s1, s2, s3, s4 = sin_tilt[0], sin_tilt[1], sin_tilt[2], sin_tilt[3]
    c1, c2, c3, c4 = cos_tilt[0], cos_tilt[1], cos_tilt[2], cos_tilt[3]
    out[0, 0] = 0.0
    out[0, 1] = lkf * c2 - km * s2
    out[0, 2] = 0.0
    out[0, 3] = -lkf * c4 + km * s4
    out[1, 0] = lkf * c1 + km * s1
    out[1, 1] = 0.0
    out[1, 2] = -lkf * c3 - km * s3
    out[1, 3] = 0.0
    out[2, 0] = lkf * s1 - km * c1
    out[2, 1] = -lkf * s2 - km * c2
    out[2, 2] = lkf * s3 - km * c3
    out[2, 3] = -lkf * s4 - km * c4


@inner_stage
def thrust_signal(rotor_speed_rad_s: float) -> float:
    """wᵢ = ϖᵢ|ϖᵢ| [rad²/s²]: what F(α) and τ(α) multiply (thrust along the rotor axis whatever the spin sign)."""
    return rotor_speed_rad_s * abs(rotor_speed_rad_s)


@inner_stage
def body_wrench(
    force: np.ndarray, torque: np.ndarray, w: np.ndarray
) -> tuple[float, float, float, float, float, float]:
    """Body force f = F w [N] and torque t = τ w [N·m] (eqs. 1, 4) from F, τ (3×4) and w (4,): (fx, fy, fz, tx, ty,
    tz), body frame."""
    w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
    return (
        force[0, 0] * w0 + force[0, 1] * w1 + force[0, 2] * w2 + force[0, 3] * w3,
        force[1, 0] * w0 + force[1, 1] * w1 + force[1, 2] * w2 + force[1, 3] * w3,
        force[2, 0] * w0 + force[2, 1] * w1 + force[2, 2] * w2 + force[2, 3] * w3,
        torque[0, 0] * w0 + torque[0, 1] * w1 + torque[0, 2] * w2 + torque[0, 3] * w3,
        torque[1, 0] * w0 + torque[1, 1] * w1 + torque[1, 2] * w2 + torque[1, 3] * w3,
        torque[2, 0] * w0 + torque[2, 1] * w1 + torque[2, 2] * w2 + torque[2, 3] * w3,
    )


@inner_stage
def gyroscopic_torque(p: float, q: float, r: float, ixx: float, iyy: float, izz: float) -> tuple[float, float, float]:
    """ω × I_B ω [N·m] for ω = (p, q, r) [rad/s] and the diagonal inertia I_B [kg·m²] (body frame; eq. 4's missing
    term, docs/model.md §3)."""
    return q * izz * r - r * iyy * q, r * ixx * p - p * izz * r, p * iyy * q - q * ixx * p


# Time derivatives. Each column j of F and τ is linear in (sin αⱼ, cos αⱼ), so ∂F/∂αⱼ is column j of F evaluated at
# (cos αⱼ, −sin αⱼ): d/dt F(α) = force_matrix(cos α, −sin α) · diag(α̇), and likewise for τ. The control law uses
# this instead of a second copy of eqs. (3) and (5).


def effectiveness(tilt_rad: np.ndarray, params: VehicleParameters) -> tuple[np.ndarray, np.ndarray]:
    """(F(α), τ(α)) as new 3×4 arrays for tilt angles α [rad]; convenience wrapper for non-hot code."""
    tilt = np.asarray(tilt_rad, dtype=np.float64)
    force = np.empty((3, 4))
    torque = np.empty((3, 4))
    force_matrix(np.sin(tilt), np.cos(tilt), params, force)
    torque_matrix(np.sin(tilt), np.cos(tilt), params, torque)
    return force, torque


def rotor_speed_from_thrust_vector(w: np.ndarray) -> np.ndarray:
    """Signed rotor speeds ϖ [rad/s] with ϖᵢ|ϖᵢ| = wᵢ [rad²/s²]."""
    w = np.asarray(w, dtype=np.float64)
    return np.sign(w) * np.sqrt(np.abs(w))


@dataclass(frozen=True)
class Trim:
    """Rotor solution of seed eq. (14) at a fixed tilt, level attitude: zero body torque, vertical force = weight.

    ``w_rad2_s2``: the solved wᵢ = ϖᵢ|ϖᵢ|; ``rotor_speed_rad_s``: the signed speeds ϖᵢ;
    ``lateral_force_n``: (F_X, F_Y), rows 1–2 of F(α) w, body frame [N];
    ``reverses_rotor``: True when some wᵢ has the wrong sign for its rotor (the trim needs a rotor to reverse,
    which the vehicle cannot do).
    """

    w_rad2_s2: np.ndarray
    rotor_speed_rad_s: np.ndarray
    lateral_force_n: np.ndarray
    reverses_rotor: bool


@inner_stage
def trim_thrust(
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    params: VehicleParameters,
    effectiveness_scratch: np.ndarray,
    system: np.ndarray,
    work: np.ndarray,
    w_out: np.ndarray,
) -> float:
    """Seed eq. (14), made consistent: solve [τ(α); (1/m) e₃ᵀ F(α)] w = (0, 0, 0, g) for w [rad²/s²].

    Returns the determinant normalised by the product of the row norms (0: singular, 1: orthogonal rows); ``w_out``
    is NaN when it is exactly singular. Scratch: ``effectiveness_scratch`` (6, 4), ``system`` (5, 4: the matrix and
    the right-hand side), ``work`` (4, 5).
    The lateral body force of the trim is then rows 0–1 of ``effectiveness_scratch`` (F) times ``w_out``.
    """
    force_matrix(sin_tilt, cos_tilt, params, effectiveness_scratch[0:3])
    torque_matrix(sin_tilt, cos_tilt, params, effectiveness_scratch[3:6])
    row_norms = 1.0
    for r in range(4):
        norm = 0.0
        for j in range(4):
            value = effectiveness_scratch[3 + r, j] if r < 3 else effectiveness_scratch[2, j] / params.mass_kg
            system[r, j] = value
            norm += value * value
        row_norms *= math.sqrt(norm)
    system[4, 0] = 0.0
    system[4, 1] = 0.0
    system[4, 2] = 0.0
    system[4, 3] = params.gravity_m_s2
    return solve4(system[0:4], system[4], work, w_out) / row_norms


@njit(cache=True, error_model="numpy")
def trim_series(tilts_rad: np.ndarray, params: VehicleParameters, w_out: np.ndarray) -> None:
    """:func:`trim_thrust` for each tilt row (n, 4) [rad], into ``w_out`` (n, 4); a row is NaN where the normalised
    determinant is below 1e-12 (singular)."""
    effect = np.empty((6, 4))
    system = np.empty((5, 4))
    work = np.empty((4, 5))
    sin_t = np.empty(4)
    cos_t = np.empty(4)
    for k in range(tilts_rad.shape[0]):
        tilt_trig(tilts_rad[k], sin_t, cos_t)
        if abs(trim_thrust(sin_t, cos_t, params, effect, system, work, w_out[k])) <= 1e-12:
            w_out[k, :] = np.nan


@njit(cache=True, error_model="numpy")
def lateral_force_series(tilts_rad: np.ndarray, w: np.ndarray, params: VehicleParameters, out: np.ndarray) -> None:
    """(F_X, F_Y) = rows 0–1 of F(α) w [N], body frame, for each tilt row (n, 4) [rad] and thrust signal row w (n, 4),
    into ``out`` (n, 2)."""
    force = np.empty((3, 4))
    sin_t = np.empty(4)
    cos_t = np.empty(4)
    for k in range(tilts_rad.shape[0]):
        tilt_trig(tilts_rad[k], sin_t, cos_t)
        force_matrix(sin_t, cos_t, params, force)
        for axis in range(2):
            out[k, axis] = (
                force[axis, 0] * w[k, 0]
                + force[axis, 1] * w[k, 1]
                + force[axis, 2] * w[k, 2]
                + force[axis, 3] * w[k, 3]
            )


def trim(tilt_rad: np.ndarray, params: VehicleParameters) -> Trim:
    """Seed eq. (14) at one tilt α [rad] (see :func:`trim_series`); raises ``ValueError`` where it is singular."""
    tilt = np.asarray(tilt_rad, dtype=np.float64).reshape(1, 4)
    w_rows = np.empty((1, 4))
    trim_series(tilt, params, w_rows)
    w = w_rows[0]
    if not np.all(np.isfinite(w)):
        raise ValueError(f"eq. (14) is singular at tilt {tilt[0].tolist()} rad: no trim exists")
    force, _ = effectiveness(tilt[0], params)
    return Trim(
        w_rad2_s2=w,
        rotor_speed_rad_s=rotor_speed_from_thrust_vector(w),
        lateral_force_n=force[:2] @ w,
        reverses_rotor=bool(np.any(np.sign(w) != ROTOR_SPIN_SIGN)),
    )
