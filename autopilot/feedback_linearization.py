"""Feedback linearization of (φ, θ, ψ, Z), relative degree 3 in U = ϖ̇ (seed eqs. 7–10 corrected, MODEL.md §4).

    y⃛ = A(x, α) U + b(x, α, α̇),   U = A⁻¹ (v − b),
    v = y⃛_d + k₂ (ÿ_d − ÿ) + k₁ (ẏ_d − ẏ) + k₀ (y_d − y)

Two laws:

- ``exact``: η̇ = W(η) ω, the gyroscopic term in ω̇, and the gait's known α̇ in the drift:
  b_Z = (1/m) e₃ᵀ R (ω × f + Ḟ w),  b_η = η⃛ evaluated with ω̈ = I⁻¹ (τ̇ w − ω̇ × Iω − ω × Iω̇) (i.e. Ẅω + 2Ẇω̇ + W ω̈);
- ``paper``: the seed's law made consistent (one K_f, jerk-level v): body rates taken as Euler rates (W = I),
  no gyroscopic term, α̇ = 0 in the drift: b_η = 0, b_Z = (1/m) e₃ᵀ R (ω × f).

Here f = F(α) w, τ w are the body force and torque, Ḟ = ∂F/∂α·α̇ (see :mod:`autopilot.airframe`). Frames: seed world
(Z up), body FLU, η = (φ, θ, ψ) of ᵂR = Rz(ψ)·Ry(θ)·Rx(φ).

Guard: A is row-scaled by the row norms of A at the nominal hover (α = 0, level, |ϖ| = 361.4 rad/s; see
:func:`nominal_row_scale`), so that the rows are comparable and the nominal scaled matrix has |det| = 1. When |det| of
the scaled matrix falls below ``singular_threshold`` the inverse is replaced by damped least squares,
(ÃᵀÃ + λ² I) U = Ãᵀ r̃ with λ² = λ₀² (1 − (|det|/threshold)²), and the event is counted. U is then clipped to
±``max_rotor_accel_rad_s2``; a non-finite U is replaced by 0 (also counted).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from autopilot.airframe import force_matrix, torque_matrix
from autopilot.gains import ControlGains
from autopilot.linalg import solve4
from autopilot.parameters import VehicleParameters

PAPER = 0
EXACT = 1
LAWS: dict[str, int] = {"paper": PAPER, "exact": EXACT}

# Flags returned by :func:`linearizing_control`.
GUARD_DAMPED = 1  # the damped least-squares inverse was used
GUARD_CLIPPED = 2  # some |Uᵢ| was clipped to the limit
GUARD_NON_FINITE = 4  # the solution was not finite and was replaced by 0


class LinearizationWorkspace(NamedTuple):
    """Scratch arrays of the law, allocated once."""

    effectiveness: np.ndarray  # (6, 4): F, τ
    effectiveness_rate: np.ndarray  # (6, 4): Ḟ, τ̇ (columns already scaled by α̇)
    decoupling: np.ndarray  # (4, 4): A, then row-normalised
    normal: np.ndarray  # (4, 4): ÃᵀÃ + λ² I
    vectors: np.ndarray  # (4, 4): rows: v − b, Ãᵀ r̃, solution, spare
    solve: np.ndarray  # (4, 5)
    rotor: np.ndarray  # (3, 4): rows w = ϖ|ϖ|, 2|ϖ|, −sin α


def new_linearization_workspace() -> LinearizationWorkspace:
    """Fresh scratch space for :func:`linearizing_control`."""
    return LinearizationWorkspace(np.zeros((6, 4)), np.zeros((6, 4)), np.zeros((4, 4)), np.zeros((4, 4)),
                                  np.zeros((4, 4)), np.zeros((4, 5)), np.zeros((3, 4)))


@njit(cache=True, error_model="numpy", inline="always")
def _wrap(angle: float) -> float:
    return angle - 2.0 * math.pi * math.floor((angle + math.pi) / (2.0 * math.pi))


@njit(cache=True, error_model="numpy", inline="always")
def output_dynamics(
    law: int,
    state: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    tilt_rate: np.ndarray,
    params: VehicleParameters,
    work: LinearizationWorkspace,
    outputs: np.ndarray,
) -> None:
    """Outputs and their model: ``outputs`` (4, 4) gets rows y, ẏ, ÿ, b (columns φ, θ, ψ, Z); A goes into
    ``work.decoupling``. ``state``: the flat physics state; ``tilt_rate``: α̇ [rad/s] (ignored by the paper law)."""
    force = work.effectiveness[0:3]
    torque = work.effectiveness[3:6]
    force_matrix(sin_tilt, cos_tilt, params, force)
    torque_matrix(sin_tilt, cos_tilt, params, torque)

    r20, r21, r22 = state[12], state[13], state[14]
    roll = math.atan2(r21, r22)
    pitch = -math.asin(min(1.0, max(-1.0, r20)))
    yaw = math.atan2(state[9], state[6])
    # sin, cos of φ and θ straight from R (third row = (−sθ, sφ cθ, cφ cθ)), no further trigonometry.
    cth = math.sqrt(r21 * r21 + r22 * r22)
    sth = -r20
    sphi = r21 / cth
    cphi = r22 / cth
    p, q, r = state[15], state[16], state[17]
    ixx, iyy, izz = params.inertia_xx_kg_m2, params.inertia_yy_kg_m2, params.inertia_zz_kg_m2
    inv_m = 1.0 / params.mass_kg

    w = work.rotor[0]
    gain = work.rotor[1]
    for i in range(4):
        w[i] = state[18 + i] * abs(state[18 + i])
        gain[i] = 2.0 * abs(state[18 + i])
    fx = force[0, 0] * w[0] + force[0, 1] * w[1] + force[0, 2] * w[2] + force[0, 3] * w[3]
    fy = force[1, 0] * w[0] + force[1, 1] * w[1] + force[1, 2] * w[2] + force[1, 3] * w[3]
    fz = force[2, 0] * w[0] + force[2, 1] * w[1] + force[2, 2] * w[2] + force[2, 3] * w[3]
    tx = torque[0, 0] * w[0] + torque[0, 1] * w[1] + torque[0, 2] * w[2] + torque[0, 3] * w[3]
    ty = torque[1, 0] * w[0] + torque[1, 1] * w[1] + torque[1, 2] * w[2] + torque[1, 3] * w[3]
    tz = torque[2, 0] * w[0] + torque[2, 1] * w[1] + torque[2, 2] * w[2] + torque[2, 3] * w[3]

    # Z channel (both laws): Ż = V_z, Z̈ = (R f)_z/m − g, b_Z = (1/m) e₃ᵀ R (ω × f [+ Ḟ w]).
    outputs[0, 3] = state[2]
    outputs[1, 3] = state[5]
    outputs[2, 3] = (r20 * fx + r21 * fy + r22 * fz) * inv_m - params.gravity_m_s2
    cx = q * fz - r * fy
    cy = r * fx - p * fz
    cz = p * fy - q * fx
    for j in range(4):
        work.decoupling[3, j] = (r20 * force[0, j] + r21 * force[1, j] + r22 * force[2, j]) * inv_m * gain[j]

    if law == PAPER:
        outputs[3, 3] = (r20 * cx + r21 * cy + r22 * cz) * inv_m
        outputs[0, 0] = roll
        outputs[0, 1] = pitch
        outputs[0, 2] = yaw
        outputs[1, 0] = p  # body rates taken as Euler rates
        outputs[1, 1] = q
        outputs[1, 2] = r
        outputs[2, 0] = tx / ixx  # no gyroscopic term
        outputs[2, 1] = ty / iyy
        outputs[2, 2] = tz / izz
        outputs[3, 0] = 0.0  # α̇ = 0, W = I: no drift
        outputs[3, 1] = 0.0
        outputs[3, 2] = 0.0
        for j in range(4):
            work.decoupling[0, j] = torque[0, j] / ixx * gain[j]
            work.decoupling[1, j] = torque[1, j] / iyy * gain[j]
            work.decoupling[2, j] = torque[2, j] / izz * gain[j]
        return

    # Exact law. Ḟ w and τ̇ w: column j of ∂F/∂αⱼ is F's column at (cos αⱼ, −sin αⱼ) (see autopilot.airframe).
    force_rate = work.effectiveness_rate[0:3]
    torque_rate = work.effectiveness_rate[3:6]
    neg_sin = work.rotor[2]
    for i in range(4):
        neg_sin[i] = -sin_tilt[i]
    force_matrix(cos_tilt, neg_sin, params, force_rate)
    torque_matrix(cos_tilt, neg_sin, params, torque_rate)
    dfx = dfy = dfz = dtx = dty = dtz = 0.0
    for j in range(4):
        k = tilt_rate[j] * w[j]
        dfx += force_rate[0, j] * k
        dfy += force_rate[1, j] * k
        dfz += force_rate[2, j] * k
        dtx += torque_rate[0, j] * k
        dty += torque_rate[1, j] * k
        dtz += torque_rate[2, j] * k
    outputs[3, 3] = (r20 * (cx + dfx) + r21 * (cy + dfy) + r22 * (cz + dfz)) * inv_m

    # ω̇ = I⁻¹ (τ w − ω × Iω) and the drift of ω̈ = I⁻¹ (τ̇ w − ω̇ × Iω − ω × Iω̇) (the τ ẇ part is A's).
    pd = (tx - (q * izz * r - r * iyy * q)) / ixx
    qd = (ty - (r * ixx * p - p * izz * r)) / iyy
    rd = (tz - (p * iyy * q - q * ixx * p)) / izz
    hx, hy, hz = ixx * p, iyy * q, izz * r
    hdx, hdy, hdz = ixx * pd, iyy * qd, izz * rd
    pdd = (dtx - (qd * hz - rd * hy) - (q * hdz - r * hdy)) / ixx
    qdd = (dty - (rd * hx - pd * hz) - (r * hdx - p * hdz)) / iyy
    rdd = (dtz - (pd * hy - qd * hx) - (p * hdy - q * hdx)) / izz

    # Euler-angle kinematics η̇ = W ω written with a = sφ q + cφ r, b = cφ q − sφ r, and two time derivatives.
    sec = 1.0 / cth
    tth = sth * sec
    a = sphi * q + cphi * r
    b = cphi * q - sphi * r
    phid = p + tth * a
    thd = b
    psid = a * sec
    ad = b * phid + sphi * qd + cphi * rd
    bd = -a * phid + cphi * qd - sphi * rd
    phidd = pd + sec * sec * thd * a + tth * ad
    thdd = bd
    psidd = ad * sec + a * sec * tth * thd
    add = phidd * b + 2.0 * phid * bd + phid * phid * a + sphi * qdd + cphi * rdd
    bdd = -phidd * a - 2.0 * phid * ad + phid * phid * b + cphi * qdd - sphi * rdd
    outputs[0, 0] = roll
    outputs[0, 1] = pitch
    outputs[0, 2] = yaw
    outputs[1, 0] = phid
    outputs[1, 1] = thd
    outputs[1, 2] = psid
    outputs[2, 0] = phidd
    outputs[2, 1] = thdd
    outputs[2, 2] = psidd
    outputs[3, 0] = pdd + 2.0 * sec * sec * tth * thd * thd * a + sec * sec * thdd * a + 2.0 * sec * sec * thd * ad + tth * add
    outputs[3, 1] = bdd
    outputs[3, 2] = (add * sec + 2.0 * ad * sec * tth * thd + a * (sec * tth * tth + sec * sec * sec) * thd * thd
                     + a * sec * tth * thdd)
    # A's attitude rows: W I⁻¹ τ · 2 diag|ϖ|.
    for j in range(4):
        ux = torque[0, j] / ixx * gain[j]
        uy = torque[1, j] / iyy * gain[j]
        uz = torque[2, j] / izz * gain[j]
        work.decoupling[0, j] = ux + sphi * tth * uy + cphi * tth * uz
        work.decoupling[1, j] = cphi * uy - sphi * uz
        work.decoupling[2, j] = (sphi * uy + cphi * uz) * sec


@njit(cache=True, error_model="numpy", inline="always")
def linearizing_control(
    law: int,
    state: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    tilt_rate: np.ndarray,
    desired: np.ndarray,
    gains: ControlGains,
    params: VehicleParameters,
    row_scale: np.ndarray,
    work: LinearizationWorkspace,
    outputs: np.ndarray,
    rotor_accel: np.ndarray,
) -> tuple[int, float]:
    """U [rad/s²] into ``rotor_accel`` (4,) for the desired outputs ``desired`` (4, 4): rows y_d, ẏ_d, ÿ_d, y⃛_d,
    columns φ, θ, ψ, Z. ``row_scale``: :func:`nominal_row_scale`. Returns (guard flags, signed det of the scaled A:
    1 at the nominal hover, 0 when singular). ``outputs`` (4, 4) receives y, ẏ, ÿ, b."""
    output_dynamics(law, state, sin_tilt, cos_tilt, tilt_rate, params, work, outputs)
    residual = work.vectors[0]
    attitude_gain = gains.attitude
    altitude_gain = gains.altitude
    for c in range(4):
        if c == 3:
            k0, k1, k2 = altitude_gain[0], altitude_gain[1], altitude_gain[2]
        else:
            k0, k1, k2 = attitude_gain[0], attitude_gain[1], attitude_gain[2]
        error = desired[0, c] - outputs[0, c]
        if c == 2:
            error = _wrap(error)
        v = desired[3, c] + k2 * (desired[2, c] - outputs[2, c]) + k1 * (desired[1, c] - outputs[1, c]) + k0 * error
        residual[c] = v - outputs[3, c]
    # Scale A's rows and the residual by the nominal row norms: the determinant and the damping become unit-free,
    # and a row that vanishes (e.g. the yaw row at α = ±atan(K_m/(L K_f))) stays small instead of being blown up.
    matrix = work.decoupling
    for rrow in range(4):
        inverse = 1.0 / row_scale[rrow]
        for j in range(4):
            matrix[rrow, j] *= inverse
        residual[rrow] *= inverse
    solution = work.vectors[2]
    det = solve4(matrix, residual, work.solve, solution)
    flags = 0
    if not (abs(det) >= gains.singular_threshold):
        ratio = abs(det) / gains.singular_threshold
        damping = gains.singular_damping * gains.singular_damping * (1.0 - ratio * ratio)
        rhs = work.vectors[1]
        for i in range(4):
            value = 0.0
            for j in range(4):
                value += matrix[j, i] * residual[j]
                total = 0.0
                for k in range(4):
                    total += matrix[k, i] * matrix[k, j]
                work.normal[i, j] = total
            work.normal[i, i] += damping
            rhs[i] = value
        solve4(work.normal, rhs, work.solve, solution)
        flags |= GUARD_DAMPED
    limit = gains.max_rotor_accel_rad_s2
    for i in range(4):
        u = solution[i]
        if not math.isfinite(u):
            rotor_accel[i] = 0.0
            flags |= GUARD_NON_FINITE
        elif u > limit:
            rotor_accel[i] = limit
            flags |= GUARD_CLIPPED
        elif u < -limit:
            rotor_accel[i] = -limit
            flags |= GUARD_CLIPPED
        else:
            rotor_accel[i] = u
    return flags, det


def nominal_row_scale(law: int, params: VehicleParameters) -> np.ndarray:
    """Row norms of A at the nominal hover: α = 0, level, at rest, |ϖᵢ| = sqrt(m g / 4 K_f)."""
    state = np.zeros(22)
    state[6] = state[10] = state[14] = 1.0
    speed = params.hover_rotor_speed_rad_s()
    state[18:22] = np.array([-speed, speed, -speed, speed])
    work = new_linearization_workspace()
    outputs = np.empty((4, 4))
    output_dynamics(law, state, np.zeros(4), np.ones(4), np.zeros(4), params, work, outputs)
    return np.sqrt(np.sum(work.decoupling**2, axis=1))
