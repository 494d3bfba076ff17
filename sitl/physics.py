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
    ROTOR_ARM_X,
    ROTOR_ARM_Y,
    ROTOR_SPIN_SIGN,
    WRENCH_FORCE,
    WRENCH_TORQUE,
    body_wrench,
    force_matrix,
    gyroscopic_torque,
    thrust_signal,
    torque_matrix,
)
from autopilot.kernel import inner_stage, stage
from autopilot.layout import Layout
from autopilot.vehicle_parameters import VehicleParameters

# State layout (the flat state array), declared once; slices and offsets derive from it.
STATE = Layout(
    "state",
    position=3,  # world position [m], Z up
    velocity=3,  # world velocity [m/s]
    rotation=9,  # body → world rotation matrix, row-major
    body_rate=3,  # body angular velocity ω [rad/s], FLU
    rotor_speed=4,  # signed rotor speeds ϖ [rad/s]
    tilt=4,  # actual tilt angles α [rad] (a state only with servo dynamics; else the last command)
    rotor_command=4,  # the ESC's commanded speeds ∫U [rad/s] (a state only with motor lag; else = ϖ)
)
POSITION, VELOCITY, ROTATION = STATE.position.slice, STATE.velocity.slice, STATE.rotation.slice
BODY_RATE, ROTOR_SPEED = STATE.body_rate.slice, STATE.rotor_speed.slice
TILT, ROTOR_COMMAND = STATE.tilt.slice, STATE.rotor_command.slice
STATE_SIZE = STATE.size
RIGID_BODY_SIZE = STATE.rotor_speed.stop  # the seed's state: position .. rotor speed
# First index of each block, and single entries by name (compile-time constants inside numba).
STATE_POSITION, STATE_VELOCITY, STATE_ROTATION = STATE.position.start, STATE.velocity.start, STATE.rotation.start
STATE_BODY_RATE, STATE_ROTOR_SPEED = STATE.body_rate.start, STATE.rotor_speed.start
STATE_TILT, STATE_ROTOR_COMMAND = STATE.tilt.start, STATE.rotor_command.start
STATE_X, STATE_Y, STATE_Z = (STATE.position.at(i) for i in range(3))
STATE_VX, STATE_VY, STATE_VZ = (STATE.velocity.at(i) for i in range(3))
STATE_P, STATE_Q, STATE_R = (STATE.body_rate.at(i) for i in range(3))

# The environment of a step (a flat array the caller fills each tick; held over the step), docs/model.md §11.
ENVIRONMENT = Layout(
    "environment",
    wind=3,  # world velocity of the air [m/s], Z up
    efficiency=4,  # thrust and drag-torque factor of each rotor (1: healthy)
    servo_stuck=4,  # 1.0 where the rotor's tilt servo is stuck
    stuck_angle=4,  # the angle a stuck servo holds [rad]
    payload_kg=1,  # added mass at the centre of gravity [kg]
)
ENV_WIND, ENV_EFFICIENCY = ENVIRONMENT.wind.start, ENVIRONMENT.efficiency.start
ENV_SERVO_STUCK, ENV_STUCK_ANGLE = ENVIRONMENT.servo_stuck.start, ENVIRONMENT.stuck_angle.start
ENV_PAYLOAD_KG = ENVIRONMENT.payload_kg.start
ENV_SIZE = ENVIRONMENT.size

# Flags returned by a step (bit field).
FLAG_ROTOR_SATURATED = 0b1111  # bit i: rotor i+1 was held at a speed limit during the step
FLAG_ON_GROUND = 1 << 4  # the vehicle is in contact with the ground after the step
FLAG_REJECTED = 1 << 5  # non-finite input or result: the state was left unchanged


class PhysicsOptions(NamedTuple):
    """Switches of the physics model.

    ``gyroscopic``: include −ω × I_B ω in ω̇ (True by default; False reproduces the seed's eq. 4).
    ``ground_height_m``: world Z of the ground plane [m]; ``-inf`` removes the ground (free flight, as in the seed's
    Simulink runs).

    The world around the rigid body (docs/model.md §11; every default is the ideal world of the seed):

    - ``servo_time_constant_s`` τ_s: 0 makes the tilt follow the gait's command exactly; > 0 makes it a state with
      α̇ = clamp((α_cmd − α)/τ_s, ±``servo_rate_limit_rad_s``); ``servo_min_rad``, ``servo_max_rad`` bound α either way;
    - ``motor_time_constant_s`` τ_m, ``motor_max_accel_rad_s2``: with τ_m = 0 the rotor speed integrates U (bounded by
      the acceleration limit); with τ_m > 0 U integrates to the ESC's commanded speed and the rotor follows it with
      ϖ̇ = clamp((ϖ_cmd − ϖ)/τ_m, ±limit);
    - ``rotor_drag_coefficient`` k_d [N/((rad/s)(m/s))]: in-plane drag −k_d |ϖᵢ| v⊥ of each rotor from the body-frame
      air-relative velocity; ``body_drag_area_m2`` C_D·A [m²]: −½ ρ C_D A |v_a| v_a with ``air_density_kg_m3`` ρ;
    - ``cog_offset_*_m``: the plant's centre of gravity in the body frame, away from the rotor plane's centre;
    - ``rotor_inertia_kg_m2`` I_r: each rotor's moment of inertia about its spin axis zᵢ (docs/model.md §11). Its
      angular momentum I_r ϖᵢ zᵢ turns with the body and with the tilt and changes with the spin, which puts
      τ_r = −I_r Σᵢ (ϖ̇ᵢ zᵢ + ϖᵢ α̇ᵢ (aᵢ × zᵢ) + ω × ϖᵢ zᵢ) on the body (the spin-up reaction, the tilt-rate torque and
      the gyroscopic torque; aᵢ the arm rotor i tilts about). 0: the seed's massless rotors.
    """

    gyroscopic: bool = True
    ground_height_m: float = 0.0
    servo_time_constant_s: float = 0.0
    servo_rate_limit_rad_s: float = math.inf
    servo_min_rad: float = -math.inf
    servo_max_rad: float = math.inf
    motor_time_constant_s: float = 0.0
    motor_max_accel_rad_s2: float = math.inf
    rotor_drag_coefficient: float = 0.0
    body_drag_area_m2: float = 0.0
    air_density_kg_m3: float = 1.225
    cog_offset_x_m: float = 0.0
    cog_offset_y_m: float = 0.0
    cog_offset_z_m: float = 0.0
    rotor_inertia_kg_m2: float = 0.0


FREE_FLIGHT = PhysicsOptions(gyroscopic=True, ground_height_m=-math.inf)


@njit(cache=True)
def ideal_environment() -> np.ndarray:
    """The environment of the seed's world (ENV_SIZE,): still air, healthy rotors and servos, no payload."""
    environment = np.zeros(ENV_SIZE)
    for i in range(4):
        environment[ENV_EFFICIENCY + i] = 1.0
    return environment


@inner_stage
def _clamp(value: float, low: float, high: float) -> float:
    return min(high, max(low, value))


@inner_stage
def _rotor_speed_rate(rotor_speed: float, rotor_accel: float, spin_sign: float, params: VehicleParameters) -> float:
    """ϖ̇ᵢ = Uᵢ, except that a rotor held at a speed limit does not accelerate past it."""
    magnitude = rotor_speed * spin_sign
    outward = rotor_accel * spin_sign
    if magnitude >= params.rotor_speed_max_rad_s and outward > 0.0:
        return 0.0
    if magnitude <= params.rotor_speed_min_rad_s and outward < 0.0:
        return 0.0
    return rotor_accel


@inner_stage
def actual_tilt(
    state: np.ndarray, command_rad: np.ndarray, options: PhysicsOptions, environment: np.ndarray, out: np.ndarray
) -> None:
    """α [rad] the rotors have (4,), docs/model.md §11: a stuck servo's angle; with servo dynamics the state's α;
    else the gait's command within the servo's travel."""
    for i in range(4):
        if environment[ENV_SERVO_STUCK + i] != 0.0:
            out[i] = environment[ENV_STUCK_ANGLE + i]
        elif options.servo_time_constant_s > 0.0:
            out[i] = state[STATE_TILT + i]
        else:
            out[i] = _clamp(command_rad[i], options.servo_min_rad, options.servo_max_rad)


@inner_stage
def servo_rate(tilt_rad: float, command_rad: float, stuck: bool, options: PhysicsOptions) -> float:
    """α̇ [rad/s] of a servo with dynamics (docs/model.md §11): first-order toward the command held inside the
    travel, rate-limited; 0 when stuck."""
    if stuck:
        return 0.0
    target = _clamp(command_rad, options.servo_min_rad, options.servo_max_rad)
    return _clamp(
        (target - tilt_rad) / options.servo_time_constant_s,
        -options.servo_rate_limit_rad_s,
        options.servo_rate_limit_rad_s,
    )


@stage
def servo_feedback(
    state: np.ndarray,
    command_rad: np.ndarray,
    command_rate_rad_s: np.ndarray,
    options: PhysicsOptions,
    environment: np.ndarray,
    tilt_out: np.ndarray,
    rate_out: np.ndarray,
) -> None:
    """What the servos report (4,): the actual α [rad] and α̇ [rad/s] (docs/model.md §11). Without servo dynamics the
    gait's α_cmd and α̇_cmd within the travel (α̇ = 0 at a travel limit); a stuck servo reports its angle at rest."""
    actual_tilt(state, command_rad, options, environment, tilt_out)
    dynamic = options.servo_time_constant_s > 0.0
    for i in range(4):
        stuck = environment[ENV_SERVO_STUCK + i] != 0.0
        if stuck:
            rate_out[i] = 0.0
        elif dynamic:
            rate_out[i] = servo_rate(state[STATE_TILT + i], command_rad[i], stuck, options)
        elif tilt_out[i] != command_rad[i]:
            rate_out[i] = 0.0
        else:
            rate_out[i] = command_rate_rad_s[i]


@inner_stage
def _rotor_drag(
    state: np.ndarray,
    force: np.ndarray,
    va_x: float,
    va_y: float,
    va_z: float,
    params: VehicleParameters,
    options: PhysicsOptions,
) -> tuple[float, float, float, float, float, float]:
    """Σ of the rotors' in-plane drag −k_d |ϖᵢ| (v_b − (v_b·nᵢ) nᵢ) [N] and its torque about the rotor-plane centre
    [N·m], body frame; v_b = Rᵀ v_a, nᵢ the unit thrust axis of rotor i (column i of F(α) / K_f, signed)."""
    R = STATE_ROTATION
    vbx = state[R] * va_x + state[R + 3] * va_y + state[R + 6] * va_z
    vby = state[R + 1] * va_x + state[R + 4] * va_y + state[R + 7] * va_z
    vbz = state[R + 2] * va_x + state[R + 5] * va_y + state[R + 8] * va_z
    fx = fy = fz = tx = ty = tz = 0.0
    arm = params.arm_length_m
    for i in range(4):
        axis_sign = ROTOR_SPIN_SIGN[i] / params.thrust_coefficient_n_s2
        nx, ny, nz = force[0, i] * axis_sign, force[1, i] * axis_sign, force[2, i] * axis_sign
        along = vbx * nx + vby * ny + vbz * nz
        k = -options.rotor_drag_coefficient * abs(state[STATE_ROTOR_SPEED + i])
        dx, dy, dz = k * (vbx - along * nx), k * (vby - along * ny), k * (vbz - along * nz)
        rx, ry = arm * ROTOR_ARM_X[i], arm * ROTOR_ARM_Y[i]
        fx += dx
        fy += dy
        fz += dz
        tx += ry * dz
        ty -= rx * dz
        tz += rx * dy - ry * dx
    return fx, fy, fz, tx, ty, tz


@inner_stage
def _rotor_wrench(
    state: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    params: VehicleParameters,
    environment: np.ndarray,
    effectiveness: np.ndarray,
    w: np.ndarray,
) -> tuple[float, float, float, float, float, float]:
    """Eqs. (3), (5): F(α), τ(α) into ``effectiveness`` (6, 4), wᵢ = ϖᵢ|ϖᵢ| times each rotor's efficiency into ``w``
    (4,), and the body wrench f = F w [N], t = τ w [N·m] about the rotor plane's centre."""
    force = effectiveness[WRENCH_FORCE]
    torque = effectiveness[WRENCH_TORQUE]
    force_matrix(sin_tilt, cos_tilt, params, force)
    torque_matrix(sin_tilt, cos_tilt, params, torque)
    for i in range(4):
        w[i] = thrust_signal(state[STATE_ROTOR_SPEED + i]) * environment[ENV_EFFICIENCY + i]
    return body_wrench(force, torque, w)


@inner_stage
def _air_velocity(state: np.ndarray, environment: np.ndarray) -> tuple[float, float, float]:
    """The velocity relative to the air v_a = V − wind [m/s], world frame (§11)."""
    return (
        state[STATE_VELOCITY] - environment[ENV_WIND],
        state[STATE_VELOCITY + 1] - environment[ENV_WIND + 1],
        state[STATE_VELOCITY + 2] - environment[ENV_WIND + 2],
    )


@inner_stage
def _rotor_inertia_torque(
    state: np.ndarray, force: np.ndarray, rates: np.ndarray, params: VehicleParameters, options: PhysicsOptions
) -> tuple[float, float, float]:
    """τ_r [N·m], body frame, of the rotors' angular momentum I_r ϖᵢ zᵢ (PhysicsOptions): zᵢ = σᵢ Fᵢ/K_f, its tilt
    derivative ∂zᵢ/∂αᵢ = aᵢ × zᵢ (rotor i tilts about its arm aᵢ); ϖ̇ᵢ and α̇ᵢ from ``rates`` (the state
    derivative's rotor speed and tilt blocks, already written)."""
    p, q, r = state[STATE_BODY_RATE], state[STATE_BODY_RATE + 1], state[STATE_BODY_RATE + 2]
    hx = hy = hz = 0.0  # Σ ϖᵢ zᵢ
    dx = dy = dz = 0.0  # Σ (ϖ̇ᵢ zᵢ + ϖᵢ α̇ᵢ aᵢ × zᵢ)
    for i in range(4):
        axis_sign = ROTOR_SPIN_SIGN[i] / params.thrust_coefficient_n_s2
        zx, zy, zz = force[0, i] * axis_sign, force[1, i] * axis_sign, force[2, i] * axis_sign
        ax, ay = ROTOR_ARM_X[i], ROTOR_ARM_Y[i]
        speed = state[STATE_ROTOR_SPEED + i]
        spin_up = rates[STATE_ROTOR_SPEED + i]
        turn = speed * rates[STATE_TILT + i]
        hx += speed * zx
        hy += speed * zy
        hz += speed * zz
        dx += spin_up * zx + turn * (ay * zz)
        dy += spin_up * zy + turn * (-ax * zz)
        dz += spin_up * zz + turn * (ax * zy - ay * zx)
    k = -options.rotor_inertia_kg_m2
    return k * (dx + q * hz - r * hy), k * (dy + r * hx - p * hz), k * (dz + p * hy - q * hx)


@inner_stage
def _torque_about_cog(
    fx: float, fy: float, fz: float, tx: float, ty: float, tz: float, options: PhysicsOptions
) -> tuple[float, float, float]:
    """The rotor forces act about the plant's centre of gravity, c away from the rotor plane's centre: τ − c × f."""
    cx, cy, cz = options.cog_offset_x_m, options.cog_offset_y_m, options.cog_offset_z_m
    if cx != 0.0 or cy != 0.0 or cz != 0.0:
        tx -= cy * fz - cz * fy
        ty -= cz * fx - cx * fz
        tz -= cx * fy - cy * fx
    return tx, ty, tz


@inner_stage
def _rigid_body_rates(
    state: np.ndarray,
    fx: float,
    fy: float,
    fz: float,
    tx: float,
    ty: float,
    tz: float,
    va_x: float,
    va_y: float,
    va_z: float,
    params: VehicleParameters,
    options: PhysicsOptions,
    environment: np.ndarray,
    out: np.ndarray,
) -> None:
    """Ṗ, V̇ (eq. 1 with body drag), Ṙ (eq. 6) and ω̇ (eq. 4 with the gyroscopic term) into ``out`` from the body
    wrench (fx..tz) [N, N·m] and the air velocity [m/s]; a rigid ground cancels the accelerations while pressed."""
    R = STATE_ROTATION
    r00, r01, r02 = state[R], state[R + 1], state[R + 2]
    r10, r11, r12 = state[R + 3], state[R + 4], state[R + 5]
    r20, r21, r22 = state[R + 6], state[R + 7], state[R + 8]
    p, q, r = state[STATE_BODY_RATE], state[STATE_BODY_RATE + 1], state[STATE_BODY_RATE + 2]

    # Eq. (1): world acceleration.
    inv_m = 1.0 / (params.mass_kg + environment[ENV_PAYLOAD_KG])
    ax = (r00 * fx + r01 * fy + r02 * fz) * inv_m
    ay = (r10 * fx + r11 * fy + r12 * fz) * inv_m
    az = (r20 * fx + r21 * fy + r22 * fz) * inv_m - params.gravity_m_s2
    if options.body_drag_area_m2 != 0.0:
        k = (
            -0.5
            * options.air_density_kg_m3
            * options.body_drag_area_m2
            * math.sqrt(va_x * va_x + va_y * va_y + va_z * va_z)
            * inv_m
        )
        ax += k * va_x
        ay += k * va_y
        az += k * va_z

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


@inner_stage
def _motor_rates(
    state: np.ndarray, rotor_accel: np.ndarray, params: VehicleParameters, options: PhysicsOptions, out: np.ndarray
) -> None:
    """Motors (§11): ϖ̇ = U within the speed limits (and the acceleration bound), or the ESC's ∫U followed with a
    lag, into ``out``'s rotor speed and rotor command rates."""
    accel_limit = options.motor_max_accel_rad_s2
    lagged = options.motor_time_constant_s > 0.0
    for i in range(4):
        sign = ROTOR_SPIN_SIGN[i]
        if lagged:
            out[STATE_ROTOR_COMMAND + i] = _rotor_speed_rate(
                state[STATE_ROTOR_COMMAND + i], rotor_accel[i], sign, params
            )
            follow = (state[STATE_ROTOR_COMMAND + i] - state[STATE_ROTOR_SPEED + i]) / options.motor_time_constant_s
            out[STATE_ROTOR_SPEED + i] = _rotor_speed_rate(
                state[STATE_ROTOR_SPEED + i], _clamp(follow, -accel_limit, accel_limit), sign, params
            )
        else:
            out[STATE_ROTOR_COMMAND + i] = 0.0
            out[STATE_ROTOR_SPEED + i] = _rotor_speed_rate(
                state[STATE_ROTOR_SPEED + i], _clamp(rotor_accel[i], -accel_limit, accel_limit), sign, params
            )


@inner_stage
def _servo_rates(
    state: np.ndarray, tilt_command: np.ndarray, options: PhysicsOptions, environment: np.ndarray, out: np.ndarray
) -> None:
    """Tilt servos (§11): α̇ into ``out`` with servo dynamics (0 for a stuck servo), else 0 (α is the command)."""
    servo_dynamics = options.servo_time_constant_s > 0.0
    for i in range(4):
        if servo_dynamics:
            out[STATE_TILT + i] = servo_rate(
                state[STATE_TILT + i], tilt_command[i], environment[ENV_SERVO_STUCK + i] != 0.0, options
            )
        else:
            out[STATE_TILT + i] = 0.0


@stage
def state_derivative(
    state: np.ndarray,
    rotor_accel: np.ndarray,
    sin_tilt: np.ndarray,
    cos_tilt: np.ndarray,
    tilt_command: np.ndarray,
    params: VehicleParameters,
    options: PhysicsOptions,
    environment: np.ndarray,
    effectiveness: np.ndarray,
    out: np.ndarray,
) -> None:
    """Write dstate/dt into ``out`` (STATE_SIZE,): the rotor wrench, the air's (rotor drag), the CoG offset, the motors,
    the servos, the rotors' inertia (from their rates), the rigid body with its ground (docs/model.md §3, §11).

    ``rotor_accel``: U [rad/s²] (4,); ``sin_tilt``, ``cos_tilt``: sin αᵢ, cos αᵢ of the actual tilt (4,);
    ``tilt_command``: the gait's α_cmd [rad] (4,), read only with servo dynamics; ``environment``: ENV_* layout;
    ``effectiveness``: caller-owned scratch (6, 4) that receives F(α) (rows 0–2) and τ(α) (rows 3–5).
    """
    # out's rotor speed block is wᵢ's scratch until _motor_rates writes ϖ̇ there.
    fx, fy, fz, tx, ty, tz = _rotor_wrench(
        state, sin_tilt, cos_tilt, params, environment, effectiveness, out[ROTOR_SPEED]
    )
    va_x, va_y, va_z = _air_velocity(state, environment)
    if options.rotor_drag_coefficient != 0.0:
        dfx, dfy, dfz, dtx, dty, dtz = _rotor_drag(
            state, effectiveness[WRENCH_FORCE], va_x, va_y, va_z, params, options
        )
        fx += dfx
        fy += dfy
        fz += dfz
        tx += dtx
        ty += dty
        tz += dtz
    tx, ty, tz = _torque_about_cog(fx, fy, fz, tx, ty, tz, options)
    _motor_rates(state, rotor_accel, params, options, out)
    _servo_rates(state, tilt_command, options, environment, out)
    if options.rotor_inertia_kg_m2 != 0.0:  # ϖ̇ and α̇ are in out now
        rx, ry, rz = _rotor_inertia_torque(state, effectiveness[WRENCH_FORCE], out, params, options)
        tx += rx
        ty += ry
        tz += rz
    _rigid_body_rates(state, fx, fy, fz, tx, ty, tz, va_x, va_y, va_z, params, options, environment, out)


@inner_stage
def apply_constraints(
    state: np.ndarray,
    rotor_accel: np.ndarray,
    params: VehicleParameters,
    options: PhysicsOptions,
    environment: np.ndarray,
    start_tilt: np.ndarray,
) -> int:
    """Project an integrated state back onto the admissible set, in place; return the step flags.

    - rotor speeds: |ϖᵢ| clamped to [min, max] with the sign of rotor i; bit i set if rotor i is at a limit that
      Uᵢ pushes against;
    - attitude: Newton steps of the polar decomposition, R ← R (3I − RᵀR)/2, until RᵀR = I to rounding;
    - ground: below the plane the vehicle is put back on it, and a downward velocity is removed with the body rates
      (a touchdown neither bounces nor slides);
    - the world's states (§11): the ESC command within the speed limits (= ϖ without motor lag); the tilt within the
      servo travel, a stuck servo at its angle (without servo dynamics: ``start_tilt``, the step's actual α).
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
        if options.motor_time_constant_s > 0.0:
            command = state[STATE_ROTOR_COMMAND + i] * sign
            state[STATE_ROTOR_COMMAND + i] = sign * _clamp(
                command, params.rotor_speed_min_rad_s, params.rotor_speed_max_rad_s
            )
        else:
            state[STATE_ROTOR_COMMAND + i] = state[STATE_ROTOR_SPEED + i]
        if environment[ENV_SERVO_STUCK + i] != 0.0:
            state[STATE_TILT + i] = environment[ENV_STUCK_ANGLE + i]
        elif options.servo_time_constant_s > 0.0:
            state[STATE_TILT + i] = _clamp(state[STATE_TILT + i], options.servo_min_rad, options.servo_max_rad)
        else:
            state[STATE_TILT + i] = start_tilt[i]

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
