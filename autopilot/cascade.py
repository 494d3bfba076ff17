"""The baseline: a cascaded multirotor controller as ArduPilot and PX4 fly one, on the same vehicle and allocation.

Position P → velocity PI → thrust vector and attitude (geometric, Lee, Leok & McClamroch 2010's attitude error) →
attitude P → rate PI → allocation of (collective thrust, body torque) through the tilt-dependent F(α), τ(α) at the
measured tilt → rotor-speed loop (the ESC) → U. It knows nothing of the gait beyond the measured α: the lateral body
force of tilted rotors is, to it, a disturbance, which is what a multirotor autopilot makes of it (docs/control.md,
"The baseline controller"). Frames: seed world (Z up), body FLU; R body → world.

Gains come from the same :class:`autopilot.gains.ControlSpec` as the feedback-linearization law
(:func:`cascade_gains`): at the hover, linearised, the attitude cascade (rotor-speed loop k_m, rate P k_r, attitude P
k_a) has the characteristic polynomial s³ + k_m s² + k_m k_r s + k_m k_r k_a, set equal to the FL law's
(s − p₁)(s − p₂)(s − p₃); the horizontal P → velocity P likewise matches the PD position loop's two poles. With
disturbance rejection the rate, climb and velocity loops become PI (zeros below).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from autopilot.airframe import (
    ROTOR_SPIN_SIGN,
    WRENCH_FORCE,
    WRENCH_TORQUE,
    force_matrix,
    gyroscopic_torque,
    torque_matrix,
)
from autopilot.feedback_linearization import (
    GUARD_CLIPPED,
    GUARD_DAMPED,
    GUARD_NON_FINITE,
    LinearizationWorkspace,
    clipped_rotor_accel,
    guarded_solve,
    rotor_speed_limited,
)
from autopilot.frames import euler_from_rotation_entries
from autopilot.gains import ControlGains, ControlSpec
from autopilot.kernel import inner_stage
from autopilot.layout import Layout
from autopilot.navigation import (
    NAV_BODY_RATE,
    NAV_POSITION,
    NAV_ROTATION,
    NAV_ROTOR_SPEED,
    NAV_VELOCITY,
)
from autopilot.setpoint import SETPOINT_AX, SETPOINT_VX, SETPOINT_X, SETPOINT_YAW, SETPOINT_YAW_RATE
from autopilot.vehicle_parameters import VehicleParameters

#: The cascade's PI zeros with disturbance rejection on [rad/s], k_i = k_p · zero: the fastest (on a 0.05 rad/s grid)
#: with which every complex pole pair of the linearised loop keeps a damping ratio of at least 0.6 (tested; docs/
#: control.md, "The baseline controller").
RATE_PI_ZERO_RAD_S = 2.8
CLIMB_PI_ZERO_RAD_S = 0.65
VELOCITY_PI_ZERO_RAD_S = 1.25
PI_DAMPING_FLOOR = 0.6

#: The cascade's integrators (``AutopilotMemory.cascade_integral``): ∫ velocity error (world, [m]) and ∫ rate error
#: (body, [rad]).
CASCADE_INTEGRAL = Layout("cascade integrals", velocity=3, rate=3)
CI_VELOCITY, CI_RATE = CASCADE_INTEGRAL.velocity.start, CASCADE_INTEGRAL.rate.start


class CascadeGains(NamedTuple):
    """Gains of the cascade [1/s unless said]: horizontal ``position_p`` → ``velocity_p`` (+ ``velocity_i`` [1/s²]),
    vertical ``altitude_p`` → ``climb_p`` (+ ``climb_i`` [1/s²]), ``attitude_p`` → ``rate_p`` (+ ``rate_i``
    [1/s²]) on every body axis, ``motor_p`` of the rotor-speed loop; ``velocity_integral_limit_m_s`` and
    ``rate_integral_limit_rad`` bound the integrals (anti-windup)."""

    position_p: float
    velocity_p: float
    velocity_i: float
    altitude_p: float
    climb_p: float
    climb_i: float
    attitude_p: float
    rate_p: float
    rate_i: float
    motor_p: float
    velocity_integral_limit_m_s: float
    rate_integral_limit_rad: float


def _coefficients(poles: tuple[float, ...]) -> np.ndarray:
    """Monic polynomial coefficients (highest first) with roots ``poles``."""
    return np.real(np.poly(np.asarray(poles, dtype=complex)))


def cascade_gains(spec: ControlSpec) -> CascadeGains:
    """The cascade tuned to ``spec``'s bandwidths (see the module docstring): the three fastest attitude poles give
    k_m, k_r, k_a; the altitude chain's two lower coefficients give climb_p, altitude_p behind the same k_m; the two
    fastest position poles give velocity_p, position_p. A fourth attitude (altitude) pole, or a third position pole
    (disturbance rejection), adds the rate (climb, velocity) integral with its PI zero at RATE_PI_ZERO_RAD_S
    (CLIMB_PI_ZERO_RAD_S, VELOCITY_PI_ZERO_RAD_S)."""
    attitude = sorted(spec.attitude_poles_rad_s, key=lambda p: p.real)  # fastest first
    altitude = sorted(spec.altitude_poles_rad_s, key=lambda p: p.real)
    position = sorted(spec.position_poles_rad_s, key=lambda p: p.real)
    _, c2, c1, c0 = _coefficients(tuple(attitude[:3]))
    motor_p, rate_p, attitude_p = c2, c1 / c2, c0 / c1
    _, _, z1, z0 = _coefficients(tuple(altitude[:3]))
    climb_p, altitude_p = z1 / motor_p, z0 / z1
    _, h1, h0 = _coefficients(tuple(position[:2]))
    velocity_p, position_p = h1, h0 / h1
    rate_i = rate_p * RATE_PI_ZERO_RAD_S if len(attitude) == 4 else 0.0
    climb_i = climb_p * CLIMB_PI_ZERO_RAD_S if len(altitude) == 4 else 0.0
    velocity_i = velocity_p * VELOCITY_PI_ZERO_RAD_S if len(position) == 3 else 0.0
    # The integrals may cancel what the FL law's may: the same angular and vertical accelerations.
    rate_limit = spec.max_integral_angular_accel_rad_s2 / rate_i if rate_i > 0.0 else 0.0
    velocity_limit = spec.max_integral_vertical_accel_m_s2 / climb_i if climb_i > 0.0 else 0.0
    if velocity_i > 0.0:
        velocity_limit = max(velocity_limit, spec.max_horizontal_accel_m_s2 / velocity_i)
    return CascadeGains(
        position_p=float(position_p),
        velocity_p=float(velocity_p),
        velocity_i=float(velocity_i),
        altitude_p=float(altitude_p),
        climb_p=float(climb_p),
        climb_i=float(climb_i),
        attitude_p=float(attitude_p),
        rate_p=float(rate_p),
        rate_i=float(rate_i),
        motor_p=float(motor_p),
        velocity_integral_limit_m_s=float(velocity_limit),
        rate_integral_limit_rad=float(rate_limit),
    )


class CascadePolynomials(NamedTuple):
    """Closed-loop characteristic polynomials (highest power first) of the linearised loops at the hover."""

    attitude: np.ndarray
    vertical: np.ndarray
    horizontal: np.ndarray


def cascade_polynomials(gains: CascadeGains) -> CascadePolynomials:
    """The linearised closed-loop characteristic polynomials at the hover (highest power first) of the attitude,
    vertical and horizontal loops: a PI loop (k_p, k_i) behind an outer P (k_o) behind the ESC k_m gives
    s⁴ + k_m s³ + k_m k_p s² + k_m (k_p k_o + k_i) s + k_m k_i k_o (without k_i: the cubic); the horizontal loop sees
    the attitude as instantaneous: s³ + k_v s² + (k_v k_P + k_vi) s + k_vi k_P."""
    km = gains.motor_p

    def inner(kp: float, ki: float, outer: float) -> np.ndarray:
        if ki == 0.0:
            return np.array([1.0, km, km * kp, km * kp * outer])
        return np.array([1.0, km, km * kp, km * (kp * outer + ki), km * ki * outer])

    kv, kvi, kpos = gains.velocity_p, gains.velocity_i, gains.position_p
    horizontal = np.array([1.0, kv, kv * kpos]) if kvi == 0.0 else np.array([1.0, kv, kv * kpos + kvi, kvi * kpos])
    return CascadePolynomials(
        inner(gains.rate_p, gains.rate_i, gains.attitude_p),
        inner(gains.climb_p, gains.climb_i, gains.altitude_p),
        horizontal,
    )


@inner_stage
def _velocity_command(
    gains: CascadeGains,
    limits: ControlGains,
    nav: np.ndarray,
    setpoint: np.ndarray,
    integral: np.ndarray,
    frozen: bool,
    step_s: float,
    accel: np.ndarray,
) -> None:
    """Position P → velocity PI → desired world acceleration [m/s²] into ``accel`` (3,), the horizontal part limited
    to ``max_horizontal_accel_m_s2`` (its integrals frozen while limited, all of them while ``frozen``: a rotor at a
    speed limit); the integrals bounded."""
    ex = ey = ez = 0.0
    for axis in range(3):
        vertical = axis == 2
        kp = gains.altitude_p if vertical else gains.position_p
        kv = gains.climb_p if vertical else gains.velocity_p
        ki = gains.climb_i if vertical else gains.velocity_i
        velocity = setpoint[SETPOINT_VX + axis] + kp * (setpoint[SETPOINT_X + axis] - nav[NAV_POSITION + axis])
        error = velocity - nav[NAV_VELOCITY + axis]
        accel[axis] = setpoint[SETPOINT_AX + axis] + kv * error + ki * integral[CI_VELOCITY + axis]
        if axis == 0:
            ex = error
        elif axis == 1:
            ey = error
        else:
            ez = error
    norm = math.sqrt(accel[0] * accel[0] + accel[1] * accel[1])
    limit = limits.max_horizontal_accel_m_s2
    horizontal_free = norm <= limit
    if not horizontal_free:
        accel[0] *= limit / norm
        accel[1] *= limit / norm
    bound = gains.velocity_integral_limit_m_s
    if frozen:
        return
    if gains.velocity_i > 0.0 and horizontal_free:
        integral[CI_VELOCITY] = min(bound, max(-bound, integral[CI_VELOCITY] + ex * step_s))
        integral[CI_VELOCITY + 1] = min(bound, max(-bound, integral[CI_VELOCITY + 1] + ey * step_s))
    if gains.climb_i > 0.0:
        integral[CI_VELOCITY + 2] = min(bound, max(-bound, integral[CI_VELOCITY + 2] + ez * step_s))


@inner_stage
def _desired_rotation(
    accel: np.ndarray, yaw_rad: float, max_tilt_rad: float, gravity_m_s2: float, rotation: np.ndarray
) -> bool:
    """The desired attitude R_d (3, 3) into ``rotation``: body z along the thrust vector a + g e₃ (tilted at most
    ``max_tilt_rad`` from vertical, at least a tenth of g up), body x toward ``yaw_rad``. Overwrites ``accel`` with
    the thrust vector per unit mass [m/s²]. Returns whether the tilt was limited."""
    fz = max(accel[2] + gravity_m_s2, 0.1 * gravity_m_s2)
    fx, fy = accel[0], accel[1]
    horizontal = math.sqrt(fx * fx + fy * fy)
    largest = fz * math.tan(max_tilt_rad)
    limited = horizontal > largest
    if limited:
        fx *= largest / horizontal
        fy *= largest / horizontal
    accel[0], accel[1], accel[2] = fx, fy, fz
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    b3x, b3y, b3z = fx / norm, fy / norm, fz / norm
    cx, cy = math.cos(yaw_rad), math.sin(yaw_rad)
    # b2 = b3 × (cos ψ, sin ψ, 0), normalised; b1 = b2 × b3.
    b2x, b2y, b2z = -b3z * cy, b3z * cx, b3x * cy - b3y * cx
    n2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
    b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
    b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
    rotation[0, 0], rotation[1, 0], rotation[2, 0] = b1x, b1y, b1z
    rotation[0, 1], rotation[1, 1], rotation[2, 1] = b2x, b2y, b2z
    rotation[0, 2], rotation[1, 2], rotation[2, 2] = b3x, b3y, b3z
    return limited


@inner_stage
def _rate_command(
    gains: CascadeGains, nav: np.ndarray, desired: np.ndarray, yaw_rate_rad_s: float, rates: np.ndarray
) -> None:
    """Attitude P: ω_d = −k_a e_R + Rᵀ e₃ ψ̇_d [rad/s] into ``rates`` (3,), body frame, with the geometric attitude
    error e_R = ½ (R_dᵀ R − Rᵀ R_d)^∨ of R (``nav``) against R_d (``desired`` (3, 3))."""
    # E = R_dᵀ R: E[i, j] = Σ_k R_d[k, i] R[k, j] (R row-major in ``nav``); only its off-diagonal entries count.
    m01 = m02 = m10 = m12 = m20 = m21 = 0.0
    for k in range(3):
        r0, r1, r2 = nav[NAV_ROTATION + 3 * k], nav[NAV_ROTATION + 3 * k + 1], nav[NAV_ROTATION + 3 * k + 2]
        d0, d1, d2 = desired[k, 0], desired[k, 1], desired[k, 2]
        m01 += d0 * r1
        m02 += d0 * r2
        m10 += d1 * r0
        m12 += d1 * r2
        m20 += d2 * r0
        m21 += d2 * r1
    ex = 0.5 * (m21 - m12)
    ey = 0.5 * (m02 - m20)
    ez = 0.5 * (m10 - m01)
    # Rᵀ e₃ is R's third row.
    rates[0] = -gains.attitude_p * ex + nav[NAV_ROTATION + 6] * yaw_rate_rad_s
    rates[1] = -gains.attitude_p * ey + nav[NAV_ROTATION + 7] * yaw_rate_rad_s
    rates[2] = -gains.attitude_p * ez + nav[NAV_ROTATION + 8] * yaw_rate_rad_s


class CascadeWorkspace(NamedTuple):
    """Scratch arrays of a cascade tick."""

    rotation: np.ndarray  # (3, 3): R_d
    accel: np.ndarray  # (3,): desired acceleration, then thrust per unit mass [m/s²]
    rates: np.ndarray  # (3,): ω_d [rad/s]
    desired_rpy: np.ndarray  # (3,): R_d as (φ, θ, ψ) [rad]


def new_cascade_workspace() -> CascadeWorkspace:
    """Fresh scratch space for :func:`cascade_control`."""
    return CascadeWorkspace(np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros(3))


def allocation_row_scale(params: VehicleParameters) -> np.ndarray:
    """Row norms of the allocation matrix [F_z(α); τ(α)] at α = 0 (its rows are then orthogonal: |det| = 1 scaled)."""
    force, torque = np.empty((3, 4)), np.empty((3, 4))
    force_matrix(np.zeros(4), np.ones(4), params, force)
    torque_matrix(np.zeros(4), np.ones(4), params, torque)
    return np.sqrt(np.sum(np.vstack([force[2:3], torque]) ** 2, axis=1))


@inner_stage
def _allocate(
    limits: ControlGains,
    params: VehicleParameters,
    row_scale: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    thrust_n: float,
    tx: float,
    ty: float,
    tz: float,
    work: LinearizationWorkspace,
) -> tuple[int, float]:
    """Solve [F_z(α); τ(α)] w = (T, τ) for w = ϖ|ϖ| [rad²/s²] at the measured tilt (row-scaled, with the law's
    singularity guard) into ``work.vectors[2]``; returns (flags, scaled det)."""
    force = work.effectiveness[WRENCH_FORCE]
    torque = work.effectiveness[WRENCH_TORQUE]
    force_matrix(sin_tilt, cos_tilt, params, force)
    torque_matrix(sin_tilt, cos_tilt, params, torque)
    matrix = work.decoupling
    rhs = work.vectors[0]
    for j in range(4):
        matrix[0, j] = force[2, j] / row_scale[0]
        for axis in range(3):
            matrix[1 + axis, j] = torque[axis, j] / row_scale[1 + axis]
    rhs[0] = thrust_n / row_scale[0]
    rhs[1] = tx / row_scale[1]
    rhs[2] = ty / row_scale[2]
    rhs[3] = tz / row_scale[3]
    return guarded_solve(matrix, rhs, limits, work)


@inner_stage
def cascade_control(
    gains: CascadeGains,
    limits: ControlGains,
    params: VehicleParameters,
    row_scale: np.ndarray,
    nav: np.ndarray,
    setpoint: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    integral: np.ndarray,
    step_s: float,
    work: LinearizationWorkspace,
    scratch: CascadeWorkspace,
    rotor_accel: np.ndarray,
) -> tuple[int, float, bool]:
    """One tick of the cascade: U [rad/s²] into ``rotor_accel`` (4,), R_d's (φ, θ, ψ) [rad] into
    ``scratch.desired_rpy``. ``integral``: :data:`CASCADE_INTEGRAL`; ``row_scale``: :func:`allocation_row_scale`;
    ``limits``: the FL law's limits and guard settings (tilt, horizontal acceleration, U, singularity). Returns
    (guard flags, scaled det of the allocation, whether the tilt was limited)."""
    accel = scratch.accel
    rates = scratch.rates
    rotation = scratch.rotation
    desired_rpy = scratch.desired_rpy
    rotor_limited = rotor_speed_limited(nav, params)
    _velocity_command(gains, limits, nav, setpoint, integral, rotor_limited, step_s, accel)
    tilt_limited = _desired_rotation(accel, setpoint[SETPOINT_YAW], limits.max_tilt_rad, params.gravity_m_s2, rotation)
    desired_rpy[0], desired_rpy[1], desired_rpy[2] = euler_from_rotation_entries(
        rotation[0, 0], rotation[1, 0], rotation[2, 0], rotation[2, 1], rotation[2, 2]
    )
    # Collective thrust: the thrust vector's projection on the current body z (R's third column).
    thrust_n = params.mass_kg * (
        accel[0] * nav[NAV_ROTATION + 2] + accel[1] * nav[NAV_ROTATION + 5] + accel[2] * nav[NAV_ROTATION + 8]
    )
    _rate_command(gains, nav, rotation, setpoint[SETPOINT_YAW_RATE], rates)
    p, q, r = nav[NAV_BODY_RATE], nav[NAV_BODY_RATE + 1], nav[NAV_BODY_RATE + 2]
    inertia = (params.inertia_xx_kg_m2, params.inertia_yy_kg_m2, params.inertia_zz_kg_m2)
    gyro = gyroscopic_torque(p, q, r, inertia[0], inertia[1], inertia[2])
    errors = (rates[0] - p, rates[1] - q, rates[2] - r)
    tx = inertia[0] * (gains.rate_p * errors[0] + gains.rate_i * integral[CI_RATE]) + gyro[0]
    ty = inertia[1] * (gains.rate_p * errors[1] + gains.rate_i * integral[CI_RATE + 1]) + gyro[1]
    tz = inertia[2] * (gains.rate_p * errors[2] + gains.rate_i * integral[CI_RATE + 2]) + gyro[2]
    flags, det = _allocate(limits, params, row_scale, sin_tilt, cos_tilt, thrust_n, tx, ty, tz, work)
    # The ESC: each rotor toward the speed whose ϖ|ϖ| the allocation asked for, with its spin sign (a rotor that
    # would have to reverse is held at its minimum).
    w = work.vectors[2]
    command = work.vectors[3]
    for i in range(4):
        sign = ROTOR_SPIN_SIGN[i]
        magnitude = math.sqrt(w[i] * sign) if w[i] * sign > 0.0 else 0.0
        magnitude = min(params.rotor_speed_max_rad_s, max(params.rotor_speed_min_rad_s, magnitude))
        target = sign * magnitude if math.isfinite(w[i]) else nav[NAV_ROTOR_SPEED + i]
        command[i] = gains.motor_p * (target - nav[NAV_ROTOR_SPEED + i])
        if not math.isfinite(w[i]):
            flags |= GUARD_NON_FINITE
    flags |= clipped_rotor_accel(command, limits.max_rotor_accel_rad_s2, rotor_accel)
    frozen = rotor_limited or flags & (GUARD_CLIPPED | GUARD_DAMPED | GUARD_NON_FINITE)
    if gains.rate_i > 0.0 and not frozen:
        bound = gains.rate_integral_limit_rad
        for axis in range(3):
            value = integral[CI_RATE + axis] + errors[axis] * step_s
            integral[CI_RATE + axis] = min(bound, max(-bound, value))
    return flags, det, tilt_limited
