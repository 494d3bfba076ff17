"""Feedback linearization of (φ, θ, ψ, Z), relative degree 3 in U = ϖ̇ (seed eqs. 7–10 corrected, docs/model.md §4).

    y⃛ = A(x, α) U + b(x, α, α̇),   U = A⁻¹ (v − b),
    v = y⃛_d + k₂ (ÿ_d − ÿ) + k₁ (ẏ_d − ẏ) + k₀ (y_d − y) [+ k_I ∫(y_d − y) dt with disturbance rejection]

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
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from autopilot.airframe import (
    ROTOR_SPIN_SIGN,
    WRENCH_FORCE,
    WRENCH_FX,
    WRENCH_FY,
    WRENCH_FZ,
    WRENCH_TORQUE,
    WRENCH_TX,
    WRENCH_TY,
    WRENCH_TZ,
    body_wrench,
    force_matrix,
    gyroscopic_torque,
    thrust_signal,
    torque_matrix,
)
from autopilot.frames import euler_from_rotation_entries, wrap_angle
from autopilot.gains import GAIN_K0, GAIN_K1, GAIN_K2, ControlGains
from autopilot.kernel import inner_stage, stage
from autopilot.layout import Layout
from autopilot.linalg import solve4
from autopilot.navigation import (
    NAV_P,
    NAV_Q,
    NAV_R,
    NAV_R00,
    NAV_R10,
    NAV_R20,
    NAV_R21,
    NAV_R22,
    NAV_ROTOR_SPEED,
    NAV_VZ,
    NAV_Z,
    NavigationState,
)
from autopilot.vehicle_parameters import VehicleParameters


class Law(IntEnum):
    """The feedback-linearization law: the seed's as printed (``paper``) or the exact one (docs/model.md §6)."""

    PAPER = 0
    EXACT = 1


PAPER, EXACT = Law.PAPER, Law.EXACT

# The law's output channels y = (φ, θ, ψ, Z): the columns of its (4, 4) desired and output arrays, whose rows are the
# derivative orders (y, ẏ, ÿ, y⃛ or b), docs/control.md.
CHANNEL = Layout("output channel", roll=1, pitch=1, yaw=1, z=1)
CH_ROLL, CH_PITCH, CH_YAW, CH_Z = (b.start for b in CHANNEL.blocks)
CHANNEL_COUNT = CHANNEL.size
LAWS: dict[str, Law] = {law.name.lower(): law for law in Law}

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
    rotor: np.ndarray  # (3, 4): rows w = ϖ|ϖ|, 2|ϖ|, scratch (−sin α, then α̇ w)


def new_linearization_workspace() -> LinearizationWorkspace:
    """Fresh scratch space for :func:`linearizing_control`."""
    return LinearizationWorkspace(
        np.zeros((6, 4)),
        np.zeros((6, 4)),
        np.zeros((4, 4)),
        np.zeros((4, 4)),
        np.zeros((4, 4)),
        np.zeros((4, 5)),
        np.zeros((3, 4)),
    )


@inner_stage
def _body_wrench(
    nav: np.ndarray, force: np.ndarray, torque: np.ndarray, w: np.ndarray, gain: np.ndarray
) -> tuple[float, float, float, float, float, float]:
    """w = ϖ|ϖ| and 2|ϖ| into ``w``, ``gain``; returns the body force and torque (F, τ already filled)."""
    for i in range(4):
        speed = nav[NAV_ROTOR_SPEED + i]
        w[i] = thrust_signal(speed)
        gain[i] = 2.0 * abs(speed)
    return body_wrench(force, torque, w)


@inner_stage
def _altitude_channel(
    nav: np.ndarray,
    wrench: tuple,
    wrench_rate: tuple,
    force: np.ndarray,
    gain: np.ndarray,
    params: VehicleParameters,
    decoupling: np.ndarray,
    outputs: np.ndarray,
) -> None:
    """Z, Ż, Z̈ = (R f)_z/m − g and b_Z = (1/m) e₃ᵀ R (ω × f + Ḟ w) (Ḟ w = 0 for the paper law); A's Z row
    (1/m) e₃ᵀ R F · 2 diag|ϖ|."""
    fx, fy, fz = wrench[WRENCH_FX], wrench[WRENCH_FY], wrench[WRENCH_FZ]
    r20, r21, r22 = nav[NAV_R20], nav[NAV_R21], nav[NAV_R22]
    p, q, r = nav[NAV_P], nav[NAV_Q], nav[NAV_R]
    inv_m = 1.0 / params.mass_kg
    outputs[0, CH_Z] = nav[NAV_Z]
    outputs[1, CH_Z] = nav[NAV_VZ]
    outputs[2, CH_Z] = (r20 * fx + r21 * fy + r22 * fz) * inv_m - params.gravity_m_s2
    cx = q * fz - r * fy
    cy = r * fx - p * fz
    cz = p * fy - q * fx
    outputs[3, CH_Z] = (
        r20 * (cx + wrench_rate[WRENCH_FX]) + r21 * (cy + wrench_rate[WRENCH_FY]) + r22 * (cz + wrench_rate[WRENCH_FZ])
    ) * inv_m
    for j in range(4):
        decoupling[3, j] = (r20 * force[0, j] + r21 * force[1, j] + r22 * force[2, j]) * inv_m * gain[j]


@inner_stage
def _wrench_rate(
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    tilt_rate: np.ndarray,
    w: np.ndarray,
    params: VehicleParameters,
    force_rate: np.ndarray,
    torque_rate: np.ndarray,
    scratch: np.ndarray,
) -> tuple[float, float, float, float, float, float]:
    """Ḟ w and τ̇ w from the gait's α̇ (the parts of ḟ, ṫ not carried by ẇ): column j of ∂F/∂αⱼ is F's column at
    (cos αⱼ, −sin αⱼ) (see :mod:`autopilot.airframe`), so eqs. (3), (5) are evaluated there, then scaled by α̇ⱼ wⱼ."""
    for i in range(4):
        scratch[i] = -sin_tilt[i]
    force_matrix(cos_tilt, scratch, params, force_rate)
    torque_matrix(cos_tilt, scratch, params, torque_rate)
    for j in range(4):
        scratch[j] = tilt_rate[j] * w[j]
    return body_wrench(force_rate, torque_rate, scratch)


@inner_stage
def _paper_attitude(
    nav: np.ndarray,
    wrench: tuple,
    torque: np.ndarray,
    gain: np.ndarray,
    params: VehicleParameters,
    decoupling: np.ndarray,
    outputs: np.ndarray,
) -> None:
    """The paper law's attitude model: body rates taken as Euler rates, no gyroscopic term, α̇ = 0, W = I (no drift);
    A's attitude rows I⁻¹ τ · 2 diag|ϖ|."""
    ixx, iyy, izz = params.inertia_xx_kg_m2, params.inertia_yy_kg_m2, params.inertia_zz_kg_m2
    outputs[0, CH_ROLL], outputs[0, CH_PITCH], outputs[0, CH_YAW] = euler_from_rotation_entries(
        nav[NAV_R00], nav[NAV_R10], nav[NAV_R20], nav[NAV_R21], nav[NAV_R22]
    )
    outputs[1, CH_ROLL] = nav[NAV_P]
    outputs[1, CH_PITCH] = nav[NAV_Q]
    outputs[1, CH_YAW] = nav[NAV_R]
    outputs[2, CH_ROLL] = wrench[WRENCH_TX] / ixx
    outputs[2, CH_PITCH] = wrench[WRENCH_TY] / iyy
    outputs[2, CH_YAW] = wrench[WRENCH_TZ] / izz
    outputs[3, CH_ROLL] = 0.0
    outputs[3, CH_PITCH] = 0.0
    outputs[3, CH_YAW] = 0.0
    for j in range(4):
        decoupling[0, j] = torque[0, j] / ixx * gain[j]
        decoupling[1, j] = torque[1, j] / iyy * gain[j]
        decoupling[2, j] = torque[2, j] / izz * gain[j]


@inner_stage
def _exact_attitude(
    nav: np.ndarray,
    wrench: tuple,
    wrench_rate: tuple,
    torque: np.ndarray,
    gain: np.ndarray,
    params: VehicleParameters,
    decoupling: np.ndarray,
    outputs: np.ndarray,
) -> None:
    """The exact law's attitude model: η̇ = W(η) ω and two further derivatives with ω̇ = I⁻¹ (τ w − ω × Iω) and the
    drift of ω̈ = I⁻¹ (τ̇ w − ω̇ × Iω − ω × Iω̇) (the τ ẇ part is A's); A's attitude rows W I⁻¹ τ · 2 diag|ϖ|."""
    r20, r21, r22 = nav[NAV_R20], nav[NAV_R21], nav[NAV_R22]
    p, q, r = nav[NAV_P], nav[NAV_Q], nav[NAV_R]
    ixx, iyy, izz = params.inertia_xx_kg_m2, params.inertia_yy_kg_m2, params.inertia_zz_kg_m2
    dtx, dty, dtz = wrench_rate[WRENCH_TX], wrench_rate[WRENCH_TY], wrench_rate[WRENCH_TZ]
    gx, gy, gz = gyroscopic_torque(p, q, r, ixx, iyy, izz)
    pd = (wrench[WRENCH_TX] - gx) / ixx
    qd = (wrench[WRENCH_TY] - gy) / iyy
    rd = (wrench[WRENCH_TZ] - gz) / izz
    # d/dt (ω × Iω) = ω̇ × Iω + ω × Iω̇: the same cross product twice, with one factor differentiated.
    ax_, ay_, az_ = _cross(pd, qd, rd, ixx * p, iyy * q, izz * r)
    bx_, by_, bz_ = _cross(p, q, r, ixx * pd, iyy * qd, izz * rd)
    pdd = (dtx - ax_ - bx_) / ixx
    qdd = (dty - ay_ - by_) / iyy
    rdd = (dtz - az_ - bz_) / izz

    # sin, cos of φ and θ straight from R (third row = (−sθ, sφ cθ, cφ cθ)), no further trigonometry. Euler-angle
    # kinematics η̇ = W ω written with a = sφ q + cφ r, b = cφ q − sφ r, and two time derivatives.
    cth = math.sqrt(r21 * r21 + r22 * r22)
    sth = -r20
    sphi = r21 / cth
    cphi = r22 / cth
    sec = 1.0 / cth
    tth = sth * sec
    a = sphi * q + cphi * r
    b = cphi * q - sphi * r
    phid = p + tth * a
    thd = b
    ad = b * phid + sphi * qd + cphi * rd
    bd = -a * phid + cphi * qd - sphi * rd
    phidd = pd + sec * sec * thd * a + tth * ad
    thdd = bd
    add = phidd * b + 2.0 * phid * bd + phid * phid * a + sphi * qdd + cphi * rdd
    bdd = -phidd * a - 2.0 * phid * ad + phid * phid * b + cphi * qdd - sphi * rdd
    outputs[0, CH_ROLL], outputs[0, CH_PITCH], outputs[0, CH_YAW] = euler_from_rotation_entries(
        nav[NAV_R00], nav[NAV_R10], r20, r21, r22
    )
    outputs[1, CH_ROLL] = phid
    outputs[1, CH_PITCH] = thd
    outputs[1, CH_YAW] = a * sec
    outputs[2, CH_ROLL] = phidd
    outputs[2, CH_PITCH] = thdd
    outputs[2, CH_YAW] = ad * sec + a * sec * tth * thd
    outputs[3, CH_ROLL] = (
        pdd + 2.0 * sec * sec * tth * thd * thd * a + sec * sec * thdd * a + 2.0 * sec * sec * thd * ad + tth * add
    )
    outputs[3, CH_PITCH] = bdd
    outputs[3, CH_YAW] = (
        add * sec
        + 2.0 * ad * sec * tth * thd
        + a * (sec * tth * tth + sec * sec * sec) * thd * thd
        + a * sec * tth * thdd
    )
    for j in range(4):
        ux = torque[0, j] / ixx * gain[j]
        uy = torque[1, j] / iyy * gain[j]
        uz = torque[2, j] / izz * gain[j]
        decoupling[0, j] = ux + sphi * tth * uy + cphi * tth * uz
        decoupling[1, j] = cphi * uy - sphi * uz
        decoupling[2, j] = (sphi * uy + cphi * uz) * sec


@inner_stage
def _cross(ax: float, ay: float, az: float, bx: float, by: float, bz: float) -> tuple[float, float, float]:
    return ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx


@stage
def output_dynamics(
    law: int,
    nav: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    tilt_rate: np.ndarray,
    params: VehicleParameters,
    work: LinearizationWorkspace,
    outputs: np.ndarray,
) -> None:
    """Outputs and their model: ``outputs`` (4, 4) gets rows y, ẏ, ÿ, b (columns φ, θ, ψ, Z); A goes into
    ``work.decoupling``. ``nav``: the navigation state (:mod:`autopilot.navigation`); ``tilt_rate``: α̇ [rad/s]
    (ignored by the paper law). Stages: F, τ and the body wrench → (exact: Ḟ w, τ̇ w) → altitude channel → attitude
    channels."""
    force = work.effectiveness[WRENCH_FORCE]
    torque = work.effectiveness[WRENCH_TORQUE]
    w = work.rotor[0]
    gain = work.rotor[1]
    force_matrix(sin_tilt, cos_tilt, params, force)
    torque_matrix(sin_tilt, cos_tilt, params, torque)
    wrench = _body_wrench(nav, force, torque, w, gain)
    if law == PAPER:
        _altitude_channel(nav, wrench, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), force, gain, params, work.decoupling, outputs)
        _paper_attitude(nav, wrench, torque, gain, params, work.decoupling, outputs)
        return
    wrench_rate = _wrench_rate(
        sin_tilt,
        cos_tilt,
        tilt_rate,
        w,
        params,
        work.effectiveness_rate[WRENCH_FORCE],
        work.effectiveness_rate[WRENCH_TORQUE],
        work.rotor[2],
    )
    _altitude_channel(nav, wrench, wrench_rate, force, gain, params, work.decoupling, outputs)
    _exact_attitude(nav, wrench, wrench_rate, torque, gain, params, work.decoupling, outputs)


@inner_stage
def output_error(desired: np.ndarray, outputs: np.ndarray, channel: int) -> float:
    """y_d − y of ``channel`` (the yaw error wrapped to (−π, π]) [rad or m]."""
    error = desired[0, channel] - outputs[0, channel]
    return wrap_angle(error) if channel == CH_YAW else error


@inner_stage
def linearizing_control(
    law: int,
    nav: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    tilt_rate: np.ndarray,
    desired: np.ndarray,
    gains: ControlGains,
    params: VehicleParameters,
    row_scale: np.ndarray,
    work: LinearizationWorkspace,
    outputs: np.ndarray,
    integral: np.ndarray,
    rotor_accel: np.ndarray,
) -> tuple[int, float]:
    """U [rad/s²] into ``rotor_accel`` (4,) for the desired outputs ``desired`` (4, 4): rows y_d, ẏ_d, ÿ_d, y⃛_d,
    columns φ, θ, ψ, Z. ``row_scale``: :func:`nominal_row_scale`. ``integral`` (4,): ∫(y_d − y) dt per channel
    [rad·s, m·s], weighted by ``gains.output_integral`` (not read when that is off). Returns (guard flags, signed det
    of the scaled A: 1 at the nominal hover, 0 when singular). ``outputs`` (4, 4) receives y, ẏ, ÿ, b."""
    output_dynamics(law, nav, sin_tilt, cos_tilt, tilt_rate, params, work, outputs)
    residual = work.vectors[0]
    attitude_gain = gains.attitude
    altitude_gain = gains.altitude
    for c in range(CHANNEL_COUNT):
        gain = altitude_gain if c == CH_Z else attitude_gain
        k0, k1, k2 = gain[GAIN_K0], gain[GAIN_K1], gain[GAIN_K2]
        v = (
            desired[3, c]
            + k2 * (desired[2, c] - outputs[2, c])
            + k1 * (desired[1, c] - outputs[1, c])
            + k0 * output_error(desired, outputs, c)
        )
        if gains.output_integral_on:  # a branch, not + 0·0: with rejection off the sum stays the seed's bit for bit
            v += gains.output_integral[c] * integral[c]
        residual[c] = v - outputs[3, c]
    # Scale A's rows and the residual by the nominal row norms: the determinant and the damping become unit-free,
    # and a row that vanishes (e.g. the yaw row at α = ±atan(K_m/(L K_f))) stays small instead of being blown up.
    matrix = work.decoupling
    for rrow in range(4):
        inverse = 1.0 / row_scale[rrow]
        for j in range(4):
            matrix[rrow, j] *= inverse
        residual[rrow] *= inverse
    flags, det = guarded_solve(matrix, residual, gains, work)
    return flags | clipped_rotor_accel(work.vectors[2], gains.max_rotor_accel_rad_s2, rotor_accel), det


#: A rotor whose speed is this close to a limit [relative] counts as held there (the integrals then freeze).
ROTOR_LIMIT_MARGIN = 1e-3


@inner_stage
def rotor_speed_limited(nav: np.ndarray, params: VehicleParameters) -> bool:
    """Whether a rotor's measured speed (ESC telemetry in ``nav``) sits at its lower or upper limit: U then does not
    act as the law assumes, so integrating the error it leaves would only wind up."""
    high = params.rotor_speed_max_rad_s * (1.0 - ROTOR_LIMIT_MARGIN)
    low = params.rotor_speed_min_rad_s * (1.0 + ROTOR_LIMIT_MARGIN)
    for i in range(4):
        speed = abs(nav[NAV_ROTOR_SPEED + i])
        if speed >= high or speed <= low:
            return True
    return False


@inner_stage
def guarded_solve(
    matrix: np.ndarray, rhs: np.ndarray, gains: ControlGains, work: LinearizationWorkspace
) -> tuple[int, float]:
    """The guard of every rotor allocation: solve the row-scaled ``matrix`` (4, 4) · x = ``rhs`` (4,) into
    ``work.vectors[2]``, with damped least squares below ``gains.singular_threshold`` of |det|. Returns (GUARD_DAMPED
    or 0, det of ``matrix``). Scratch: ``work.normal``, ``work.vectors[1]``, ``work.solve``."""
    solution = work.vectors[2]
    det = solve4(matrix, rhs, work.solve, solution)
    if abs(det) >= gains.singular_threshold:
        return 0, det
    ratio = abs(det) / gains.singular_threshold
    damping = gains.singular_damping * gains.singular_damping * (1.0 - ratio * ratio)
    normal_rhs = work.vectors[1]
    for i in range(4):
        value = 0.0
        for j in range(4):
            value += matrix[j, i] * rhs[j]
            total = 0.0
            for k in range(4):
                total += matrix[k, i] * matrix[k, j]
            work.normal[i, j] = total
        work.normal[i, i] += damping
        normal_rhs[i] = value
    solve4(work.normal, normal_rhs, work.solve, solution)
    return GUARD_DAMPED, det


@inner_stage
def clipped_rotor_accel(solution: np.ndarray, limit: float, rotor_accel: np.ndarray) -> int:
    """U = ``solution`` (4,) clipped to ±``limit`` [rad/s²] into ``rotor_accel``; a non-finite entry becomes 0.
    Returns GUARD_CLIPPED | GUARD_NON_FINITE as they happened."""
    flags = 0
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
    return flags


def decoupling_matrix(law: int, nav: np.ndarray, tilt_rad: np.ndarray, params: VehicleParameters) -> np.ndarray:
    """A (4×4) of eq. (9) corrected for the navigation state ``nav`` at tilt α [rad] (a new array; the one
    definition is :func:`output_dynamics`)."""
    work = new_linearization_workspace()
    tilt = np.asarray(tilt_rad, dtype=np.float64)
    output_dynamics(
        law,
        np.ascontiguousarray(nav, dtype=np.float64),
        np.sin(tilt),
        np.cos(tilt),
        np.zeros(4),
        params,
        work,
        np.empty((4, 4)),
    )
    return work.decoupling.copy()


def nominal_row_scale(law: int, params: VehicleParameters) -> np.ndarray:
    """Row norms of A at the nominal hover: α = 0, level, at rest, |ϖᵢ| = sqrt(m g / 4 K_f)."""
    hover = NavigationState(
        np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), params.hover_rotor_speed_rad_s() * ROTOR_SPIN_SIGN
    )
    return np.sqrt(np.sum(decoupling_matrix(law, hover.to_array(), np.zeros(4), params) ** 2, axis=1))
