"""The flight envelope: every GUIDED target shaped to the vehicle's speed, acceleration, jerk and lean limits.

ArduPilot passes each GUIDED target through its position controller's kinematic shaping (``pos_control`` with the
WPNAV_SPEED / WPNAV_ACCEL / WPNAV_SPEED_UP / WPNAV_SPEED_DN limits and ANGLE_MAX) before the controller sees it. This
is the same idea, as one compiled stage run at every tick on the raw (propagated) setpoint: a shaped state S = (p, v, a)
follows the raw setpoint R = (p_R, v_R, a_R) within the limits, and the autopilot flies S. Frames: the seed's world
frame (Z up); horizontal (x, y) and vertical (z) are limited apart.

Per tick (dt, the tick length), first the state is brought from the last tick to this one with the acceleration
it had (p += v dt + ½ a dt², v += a dt), kept within the leashes of the vehicle's own position and velocity
(``LEASH_M``, ``LEASH_M_S``) and above the floor (−``TOUCHDOWN_DEPTH_M``, a firm touchdown, when slower than
``TOUCHDOWN_SPEED_M_S`` horizontally; ``CLEARANCE_M`` above the ground when faster), then in each of the two groups
(horizontal as a 2-vector, vertical as a scalar):

    e      = p_R − p                                         (position error of the shaped state)
    v_cmd  = v_R + √-controller(e)   POSITION                   √-controller: k e for |e| ≤ A_b/k²,
           = v_R                      VELOCITY                   else √(2 A_b (|e| − A_b/(2k²))) along e
           = v + a_R / k_v            ACCELERATION
    v_cmd  limited: ‖v_xy‖ ≤ V_xy;  −min(V_down, √(2 A_b,z (p_z − floor))) ≤ v_z ≤ V_up
    a_cmd  = a_R + k_v (v_cmd − v)   (POSITION, VELOCITY; a_R dropped in a group whose v_cmd was limited: the
                                      feed-forward of a velocity that cannot be flown would push past the limit)
           = k_v (v_cmd − v)         (ACCELERATION)
    a_cmd  limited: ‖a_xy‖ ≤ min(A_xy, g tan ANGLE_MAX);  |a_z| ≤ A_z;  along v̂_xy at most √(2 J (V_xy − ‖v_xy‖))
    a     += (a_cmd − a) limited to J dt in norm (jerk)

and (p, v, a) is this tick's setpoint.

The braking acceleration A_b is half the acceleration limit, so that the velocity loop (1/k_v) and the jerk limit have
room to follow the braking curve without overshoot. A raw setpoint that is inside the limits and equal to S is
followed exactly (e = 0, v_cmd = v_R, a_cmd = a_R). With the mode OFF the shaped state copies the raw setpoint each
tick, so that shaping always starts from the setpoint being flown.

Layouts (owned here): the limits :data:`LIMIT_*` (``LIMITS_SIZE``), the shaped state :data:`SHAPED_*`
(``SHAPED_SIZE``).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.kernel import inner_stage, stage
from autopilot.layout import Layout
from autopilot.navigation import NAV_POSITION, NAV_VELOCITY
from autopilot.setpoint import SETPOINT_AX, SETPOINT_VX, SETPOINT_X

# Shaping modes (LIMIT_MODE): what the raw setpoint's fields mean.
SHAPE_OFF = 0  # not shaped (the seed's references, mission legs, LAND, takeoff)
SHAPE_POSITION = 1  # follow position, with velocity and acceleration as feed-forward (POSITION, POS_VEL, holds)
SHAPE_VELOCITY = 2  # follow velocity (acceleration as feed-forward); position is not used
SHAPE_ACCELERATION = 3  # follow acceleration, speed limited

# Layout of the limits.
LIMITS = Layout(
    "envelope limits",
    mode=1,  # SHAPE_*
    speed_xy=1,  # V_xy [m/s] (WPNAV_SPEED)
    speed_up=1,  # V_up [m/s] (WPNAV_SPEED_UP)
    speed_down=1,  # V_down [m/s] (WPNAV_SPEED_DN)
    accel_xy=1,  # min(A_xy, g tan ANGLE_MAX) [m/s²] (WPNAV_ACCEL, ANGLE_MAX)
    accel_z=1,  # A_z [m/s²] (WPNAV_ACCEL_Z)
    jerk=1,  # J [m/s³]
)
LIMIT_MODE, LIMIT_SPEED_XY, LIMIT_SPEED_UP = LIMITS.mode.start, LIMITS.speed_xy.start, LIMITS.speed_up.start
LIMIT_SPEED_DOWN, LIMIT_ACCEL_XY = LIMITS.speed_down.start, LIMITS.accel_xy.start
LIMIT_ACCEL_Z, LIMIT_JERK = LIMITS.accel_z.start, LIMITS.jerk.start
LIMITS_SIZE = LIMITS.size

# Layout of the shaped state.
SHAPED = Layout("shaped setpoint", position=3, velocity=3, acceleration=3)  # p [m], v [m/s], a [m/s²]
SHAPED_POSITION, SHAPED_VELOCITY, SHAPED_ACCELERATION = (
    SHAPED.position.slice,
    SHAPED.velocity.slice,
    SHAPED.acceleration.slice,
)
SHAPED_P, SHAPED_V, SHAPED_A = SHAPED.position.start, SHAPED.velocity.start, SHAPED.acceleration.start
SHAPED_SIZE = SHAPED.size

#: The √-controller's position gain k [1/s] and the velocity loop's gain k_v [1/s].
POSITION_GAIN_PER_S = 1.0
VELOCITY_GAIN_PER_S = 2.0
#: The braking acceleration A_b as a fraction of the acceleration limit.
BRAKING_FRACTION = 0.5
#: Jerk limit J [m/s³]: ArduPilot's PSC_JERK_XY default.
JERK_M_S3 = 5.0
#: A target at or below the ground (z ≤ 0) is a touchdown: flown this far into it [m], so that the vehicle rests its
#: weight on the ground and the land detector sees the contact (LAND's descent does the same by going on down).
TOUCHDOWN_DEPTH_M = 0.2
#: A touchdown only below this horizontal speed [m/s]: faster, the setpoint keeps ``CLEARANCE_M`` above the ground
#: (a contact while moving drags and tips the vehicle).
TOUCHDOWN_SPEED_M_S = 0.5
CLEARANCE_M = 0.5
#: Leashes: the shaped state is kept within this distance [m] and this speed difference [m/s] of the vehicle's own
#: (navigation) state, so that a vehicle held back (by the ground, a gust) is not then chased by a setpoint that ran on
#: (ArduPilot's position controller limits its position error alike). Far above the tracking errors of a flight.
LEASH_M = 2.0
LEASH_M_S = 2.0


def envelope_limits(
    mode: int,
    speed_xy_m_s: float,
    speed_up_m_s: float,
    speed_down_m_s: float,
    accel_xy_m_s2: float,
    accel_z_m_s2: float,
    angle_max_rad: float,
    gravity_m_s2: float,
    jerk_m_s3: float = JERK_M_S3,
) -> np.ndarray:
    """The flat limits for ``mode`` (``SHAPE_*``): speeds [m/s], accelerations [m/s²] (the horizontal one lowered to
    g tan ``angle_max_rad``), jerk [m/s³]. Raises ``ValueError`` naming a limit that is not finite and positive."""
    values = {
        "speed_xy_m_s": speed_xy_m_s,
        "speed_up_m_s": speed_up_m_s,
        "speed_down_m_s": speed_down_m_s,
        "accel_xy_m_s2": accel_xy_m_s2,
        "accel_z_m_s2": accel_z_m_s2,
        "jerk_m_s3": jerk_m_s3,
        "gravity_m_s2": gravity_m_s2,
    }
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"envelope limit {name} must be finite and > 0, got {value}")
    if not 0.0 < angle_max_rad < 0.5 * math.pi:
        raise ValueError(f"envelope angle_max_rad must be in (0, π/2), got {angle_max_rad}")
    limits = np.zeros(LIMITS_SIZE)
    limits[LIMIT_MODE] = mode
    limits[LIMIT_SPEED_XY], limits[LIMIT_SPEED_UP], limits[LIMIT_SPEED_DOWN] = (
        speed_xy_m_s,
        speed_up_m_s,
        speed_down_m_s,
    )
    limits[LIMIT_ACCEL_XY] = min(accel_xy_m_s2, gravity_m_s2 * math.tan(angle_max_rad))
    limits[LIMIT_ACCEL_Z] = accel_z_m_s2
    limits[LIMIT_JERK] = jerk_m_s3
    return limits


#: Limits that shape nothing (the default of a reference).
UNSHAPED = np.zeros(LIMITS_SIZE)


def stopping_point(shaped: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Where the shaped state can stop [m]: p + v ‖v‖ / (2 A_b) per group (ArduPilot's stopping point)."""
    out = np.array(shaped[SHAPED_POSITION], dtype=np.float64)
    v = shaped[SHAPED_VELOCITY]
    for group, accel in (((0, 1), limits[LIMIT_ACCEL_XY]), ((2,), limits[LIMIT_ACCEL_Z])):
        speed = math.sqrt(sum(v[i] * v[i] for i in group))
        braking = BRAKING_FRACTION * accel
        if speed > 0.0 and braking > 0.0:
            for i in group:
                out[i] += v[i] * speed / (2.0 * braking)
    out[2] = max(out[2], 0.0)
    return out


@inner_stage
def _sqrt_controller(error: float, gain: float, accel: float) -> float:
    """The speed toward a point ``error`` [m] away that brakes at ``accel`` [m/s²] onto it (ArduPilot's
    sqrt_controller): linear k e near it, √(2 A (|e| − A/(2k²))) further out."""
    distance = abs(error)
    linear = accel / (gain * gain)
    if distance <= linear:
        speed = gain * distance
    else:
        speed = math.sqrt(2.0 * accel * (distance - 0.5 * linear))
    return speed if error >= 0.0 else -speed


@inner_stage
def _limit_norm2(x: float, y: float, limit: float) -> tuple[float, float]:
    norm = math.sqrt(x * x + y * y)
    if norm > limit:
        return x * limit / norm, y * limit / norm
    return x, y


@inner_stage
def _leash(shaped: np.ndarray, offset: int, nav: np.ndarray, nav_offset: int, length: float) -> None:
    """Pull the shaped 3-vector at ``offset`` to within ``length`` of the navigation one at ``nav_offset``."""
    dx = shaped[offset] - nav[nav_offset]
    dy = shaped[offset + 1] - nav[nav_offset + 1]
    dz = shaped[offset + 2] - nav[nav_offset + 2]
    distance = math.sqrt(dx * dx + dy * dy + dz * dz)
    if distance > length:
        scale = length / distance
        shaped[offset] = nav[nav_offset] + dx * scale
        shaped[offset + 1] = nav[nav_offset + 1] + dy * scale
        shaped[offset + 2] = nav[nav_offset + 2] + dz * scale


@stage
def shape_setpoint(
    limits: np.ndarray, shaped: np.ndarray, setpoint: np.ndarray, nav: np.ndarray, step_s: float
) -> None:
    """One tick of the envelope (module docstring): the raw ``setpoint`` (flat, :mod:`autopilot.setpoint`) is
    replaced by the shaped one of this tick, which ``shaped`` keeps; with mode OFF, ``shaped`` copies the setpoint and
    the setpoint is left as it is. ``nav``: the vehicle's navigation state (NAV_* layout; the leashes); ``step_s``:
    the tick [s]."""
    mode = int(limits[LIMIT_MODE])
    if mode == SHAPE_OFF:
        for i in range(3):
            shaped[SHAPED_P + i] = setpoint[SETPOINT_X + i]
            shaped[SHAPED_V + i] = setpoint[SETPOINT_VX + i]
            shaped[SHAPED_A + i] = setpoint[SETPOINT_AX + i]
        return
    # The state held the last tick's setpoint: bring it to this tick with the acceleration it had (so that the
    # setpoint written below is this tick's, not one tick ahead: 0.5 mm at 0.5 m/s).
    for i in range(3):
        a = shaped[SHAPED_A + i]
        shaped[SHAPED_P + i] += shaped[SHAPED_V + i] * step_s + 0.5 * a * step_s * step_s
        shaped[SHAPED_V + i] += a * step_s
    _leash(shaped, SHAPED_P, nav, NAV_POSITION, LEASH_M)
    _leash(shaped, SHAPED_V, nav, NAV_VELOCITY, LEASH_M_S)
    moving = math.sqrt(shaped[SHAPED_V] ** 2 + shaped[SHAPED_V + 1] ** 2) > TOUCHDOWN_SPEED_M_S
    floor = CLEARANCE_M if moving else -TOUCHDOWN_DEPTH_M  # a firm touchdown at the ground (home), at rest only
    if shaped[SHAPED_P + 2] <= floor:
        shaped[SHAPED_P + 2] = floor
        shaped[SHAPED_V + 2] = max(shaped[SHAPED_V + 2], 0.0)
        shaped[SHAPED_A + 2] = max(shaped[SHAPED_A + 2], 0.0)
    k, kv = POSITION_GAIN_PER_S, VELOCITY_GAIN_PER_S
    accel_xy, accel_z = limits[LIMIT_ACCEL_XY], limits[LIMIT_ACCEL_Z]
    vx, vy, vz = shaped[SHAPED_V], shaped[SHAPED_V + 1], shaped[SHAPED_V + 2]
    if mode == SHAPE_POSITION:
        ex = setpoint[SETPOINT_X] - shaped[SHAPED_P]
        ey = setpoint[SETPOINT_X + 1] - shaped[SHAPED_P + 1]
        ez = setpoint[SETPOINT_X + 2] - shaped[SHAPED_P + 2]
        distance = math.sqrt(ex * ex + ey * ey)
        correction = _sqrt_controller(distance, k, BRAKING_FRACTION * accel_xy)
        scale = correction / distance if distance > 0.0 else 0.0
        v_cmd = (
            setpoint[SETPOINT_VX] + ex * scale,
            setpoint[SETPOINT_VX + 1] + ey * scale,
            setpoint[SETPOINT_VX + 2] + _sqrt_controller(ez, k, BRAKING_FRACTION * accel_z),
        )
    elif mode == SHAPE_VELOCITY:
        v_cmd = (setpoint[SETPOINT_VX], setpoint[SETPOINT_VX + 1], setpoint[SETPOINT_VX + 2])
    else:
        v_cmd = (
            vx + setpoint[SETPOINT_AX] / kv,
            vy + setpoint[SETPOINT_AX + 1] / kv,
            vz + setpoint[SETPOINT_AX + 2] / kv,
        )
    cx, cy = _limit_norm2(v_cmd[0], v_cmd[1], limits[LIMIT_SPEED_XY])
    # Descend no faster than the speed that can brake onto the floor.
    above = max(0.0, shaped[SHAPED_P + 2] - floor)
    descent = min(limits[LIMIT_SPEED_DOWN], math.sqrt(2.0 * BRAKING_FRACTION * accel_z * above))
    cz = min(limits[LIMIT_SPEED_UP], max(-descent, v_cmd[2]))
    # The acceleration feed-forward belongs to a feasible velocity: where v_cmd was limited, it is dropped.
    ff_xy = 0.0 if mode == SHAPE_ACCELERATION or cx != v_cmd[0] or cy != v_cmd[1] else 1.0
    ff_z = 0.0 if mode == SHAPE_ACCELERATION or cz != v_cmd[2] else 1.0
    ax, ay = _limit_norm2(
        ff_xy * setpoint[SETPOINT_AX] + kv * (cx - vx), ff_xy * setpoint[SETPOINT_AX + 1] + kv * (cy - vy), accel_xy
    )
    # Approach the speed limit no faster than the jerk limit can level off at it: along the velocity, at most
    # √(2 J (V_xy − ‖v‖)) (the acceleration then falls at J exactly as the speed reaches V_xy: no overshoot).
    speed = math.sqrt(vx * vx + vy * vy)
    if speed > 1e-9:
        ux, uy = vx / speed, vy / speed
        along = ax * ux + ay * uy
        cap = math.sqrt(2.0 * limits[LIMIT_JERK] * max(0.0, limits[LIMIT_SPEED_XY] - speed))
        if along > cap:
            ax -= (along - cap) * ux
            ay -= (along - cap) * uy
    az = min(accel_z, max(-accel_z, ff_z * setpoint[SETPOINT_AX + 2] + kv * (cz - vz)))
    dx, dy, dz = ax - shaped[SHAPED_A], ay - shaped[SHAPED_A + 1], az - shaped[SHAPED_A + 2]
    jump = math.sqrt(dx * dx + dy * dy + dz * dz)
    largest = limits[LIMIT_JERK] * step_s
    if jump > largest:
        dx, dy, dz = dx * largest / jump, dy * largest / jump, dz * largest / jump
    shaped[SHAPED_A] += dx
    shaped[SHAPED_A + 1] += dy
    shaped[SHAPED_A + 2] += dz
    for i in range(3):
        setpoint[SETPOINT_X + i] = shaped[SHAPED_P + i]
        setpoint[SETPOINT_VX + i] = shaped[SHAPED_V + i]
        setpoint[SETPOINT_AX + i] = shaped[SHAPED_A + i]
