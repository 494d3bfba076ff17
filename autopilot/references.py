"""The seed's references (Section 5, eqs. 19–20) and hover, as setpoints sampled at the vehicle's clock.

    hover:        P = start
    rectilinear:  X = X₀ + 1.5 t,  Y = Y₀ + 1.5 t                 (eq. 19)
    circle:       X = X₀ + 5 cos(0.1 t),  Y = Y₀ + 5 sin(0.1 t)   (eq. 20)

with Z = altitude and ψ = 0 throughout; velocity and acceleration are the exact derivatives (feed-forward). World
frame of the seed (Z up). Times in s.

Two more kinds carry the autopilot's own targets: TARGET (a setpoint propagated from one instant, see
:mod:`autopilot.targets`) and SEGMENT, a straight leg from ``origin_m`` to an end point flown with a smooth trapezoid of
speed: the acceleration rises and falls as A sin²(π t / T_a) over T_a = 2V/A, so the speed goes 0 → V with no step in
the acceleration, cruises at V, and comes back to 0 the same way at the end (V lowered to √(D A / 2) when the leg of
length D is too short to reach it). Over the acceleration phase

    a(t) = A sin²(π t/T_a),  v(t) = ½A (t − T_a/(2π) sin(2π t/T_a)),  s(t) = ½A (t²/2 + (T_a/(2π))² (cos(2π t/T_a) − 1))

with s(T_a) = V T_a / 2; the deceleration mirrors it. After the leg the reference holds the end point.

ORBIT (a mission's NAV_LOITER_TURNS) flies the same profile in angle: θ(t) = θ₀ + σ s(t) around a centre at radius R,
s going 0 → Θ (the turns' total angle) at an angular speed ω and angular acceleration A/R, σ = +1 counter-clockwise
seen from above (the seed's X → Y) and −1 clockwise. Position c + R(cos θ, sin θ), velocity R σ ṡ (−sin θ, cos θ),
acceleration R σ s̈ (−sin θ, cos θ) − R ṡ² (cos θ, sin θ); the yaw faces the centre, ψ = θ + π, ψ̇ = σ ṡ. After the
last turn it holds where it ended.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from autopilot.envelope import UNSHAPED
from autopilot.kernel import inner_stage, stage
from autopilot.layout import Layout
from autopilot.setpoint import (
    SETPOINT_AX,
    SETPOINT_AY,
    SETPOINT_POSITION,
    SETPOINT_SIZE,
    SETPOINT_VX,
    SETPOINT_VY,
    SETPOINT_X,
    SETPOINT_Y,
    SETPOINT_YAW,
    SETPOINT_YAW_RATE,
    SETPOINT_Z,
)

HOVER = 0
RECTILINEAR = 1
CIRCLE = 2
TARGET = 3  # a setpoint given at one instant, propagated with its own velocity and acceleration
SEGMENT = 4  # a straight leg with a smooth trapezoid of speed (module docstring)
ORBIT = 5  # turns around a centre with the same profile in angle (module docstring)
REFERENCES: dict[str, int] = {"hover": HOVER, "rectilinear": RECTILINEAR, "circle": CIRCLE}

RECTILINEAR_SPEED_M_S = 1.5  # per axis, eq. (19)
CIRCLE_RADIUS_M = 5.0  # eq. (20)
CIRCLE_RATE_RAD_S = 0.1  # eq. (20)

# Layout of Reference.segment (SEGMENT).
SEGMENT_LAYOUT = Layout(
    "segment",
    direction=3,  # unit direction
    length=1,  # [m]
    speed=1,  # cruise speed V [m/s]
    accel_time=1,  # acceleration time T_a [s]
    cruise_time=1,  # [s]
    peak_accel=1,  # peak acceleration A [m/s²]
)
SEG_DIRECTION, SEG_LENGTH, SEG_SPEED = (
    SEGMENT_LAYOUT.direction.start,
    SEGMENT_LAYOUT.length.start,
    SEGMENT_LAYOUT.speed.start,
)
SEG_ACCEL_TIME, SEG_CRUISE_TIME = SEGMENT_LAYOUT.accel_time.start, SEGMENT_LAYOUT.cruise_time.start
SEG_PEAK_ACCEL = SEGMENT_LAYOUT.peak_accel.start
SEGMENT_SIZE = SEGMENT_LAYOUT.size
# Layout of Reference.segment for an ORBIT: the profile's five entries sit where a SEGMENT's do (the profile reads them
# by the SEG_* indices), the angle's sense, the radius and the start angle where a SEGMENT has its direction.
ORBIT_LAYOUT = Layout(
    "orbit",
    sense=1,  # +1 counter-clockwise seen from above, −1 clockwise
    radius=1,  # [m]
    start_angle=1,  # θ₀ [rad] from the seed's X axis
    length=1,  # total angle Θ [rad]
    speed=1,  # angular speed ω [rad/s]
    accel_time=1,  # [s]
    cruise_time=1,  # [s]
    peak_accel=1,  # angular acceleration [rad/s²]
)
ORB_SENSE, ORB_RADIUS, ORB_START = (
    ORBIT_LAYOUT.sense.start,
    ORBIT_LAYOUT.radius.start,
    ORBIT_LAYOUT.start_angle.start,
)
assert ORBIT_LAYOUT.size == SEGMENT_SIZE and all(
    getattr(ORBIT_LAYOUT, name).start == getattr(SEGMENT_LAYOUT, name).start
    for name in ("length", "speed", "accel_time", "cruise_time", "peak_accel")
)


class Reference(NamedTuple):
    """A reference trajectory: ``kind`` (HOVER, RECTILINEAR, CIRCLE, TARGET), ``origin_m`` (X₀, Y₀, altitude);
    for TARGET, ``target`` is a flat setpoint valid at ``target_time_s``, propagated in time with its own velocity V
    and acceleration A and a jerk J [m/s³] that acts for τ = min(dt, ``target_jerk_duration_s``):
    A + J τ,  V + A dt + J (τ²/2 + τ (dt − τ)),  P + V dt + ½ A dt² + J (τ³/6 + τ² (dt − τ)/2 + τ (dt − τ)²/2),
    ψ + ψ̇ dt; after ``target_hold_after_s`` it holds where it got to (V = A = ψ̇ = 0). See
    :mod:`autopilot.targets`. ``envelope``: how the closed loop shapes the sampled setpoint
    (:mod:`autopilot.envelope`; default not at all)."""

    kind: int
    origin_m: np.ndarray
    target: np.ndarray = np.zeros(SETPOINT_SIZE)
    target_time_s: float = 0.0
    target_jerk: np.ndarray = np.zeros(3)
    target_jerk_duration_s: float = 0.0
    target_hold_after_s: float = math.inf
    segment: np.ndarray = np.zeros(SEGMENT_SIZE)
    envelope: np.ndarray = UNSHAPED  # limits of :mod:`autopilot.envelope` the loop shapes this reference with

    @classmethod
    def propagated(
        cls,
        setpoint: np.ndarray,
        time_s: float,
        jerk_m_s3: np.ndarray | None = None,
        jerk_duration_s: float = 0.0,
        hold_after_s: float = math.inf,
        envelope: np.ndarray = UNSHAPED,
    ) -> Reference:
        """A TARGET reference from a flat setpoint valid at ``time_s`` [s], a jerk [m/s³] acting for
        ``jerk_duration_s`` [s] (default none), a hold after ``hold_after_s`` [s] (default never), shaped by
        ``envelope`` (default not)."""
        target = np.array(setpoint, dtype=np.float64).reshape(SETPOINT_SIZE)
        jerk = np.zeros(3) if jerk_m_s3 is None else np.array(jerk_m_s3, dtype=np.float64).reshape(3)
        return cls(
            TARGET,
            target[SETPOINT_POSITION].copy(),
            target,
            float(time_s),
            jerk,
            float(max(0.0, jerk_duration_s)),
            float(hold_after_s),
            envelope=np.array(envelope, dtype=np.float64),
        )

    @classmethod
    def leg(
        cls,
        start_m: np.ndarray,
        end_m: np.ndarray,
        time_s: float,
        speed_m_s: float,
        accel_m_s2: float,
        yaw_rad: float = 0.0,
    ) -> Reference:
        """A SEGMENT from ``start_m`` to ``end_m`` [m] begun at ``time_s`` [s] with cruise speed ``speed_m_s`` and
        peak acceleration ``accel_m_s2`` (both > 0), at yaw ψ = ``yaw_rad``."""
        start = np.array(start_m, dtype=np.float64).reshape(3)
        delta = np.array(end_m, dtype=np.float64).reshape(3) - start
        if not (np.all(np.isfinite(delta)) and speed_m_s > 0.0 and accel_m_s2 > 0.0):
            raise ValueError(
                f"a leg needs finite ends and speed, acceleration > 0, got {delta}, {speed_m_s}, {accel_m_s2}"
            )
        length = float(np.linalg.norm(delta))
        speed = min(speed_m_s, math.sqrt(0.5 * length * accel_m_s2))
        segment = np.zeros(SEGMENT_SIZE)
        if length > 0.0:
            segment[SEGMENT_LAYOUT.direction.slice] = delta / length
            accel_time = 2.0 * speed / accel_m_s2
            segment[SEG_LENGTH], segment[SEG_SPEED], segment[SEG_ACCEL_TIME] = length, speed, accel_time
            segment[SEG_CRUISE_TIME] = max(0.0, (length - speed * accel_time) / speed)
            segment[SEG_PEAK_ACCEL] = accel_m_s2
        target = np.zeros(SETPOINT_SIZE)
        target[SETPOINT_POSITION] = start
        target[SETPOINT_YAW] = yaw_rad
        return cls(SEGMENT, start, target, float(time_s), segment=segment)

    @classmethod
    def orbit(
        cls,
        centre_m: np.ndarray,
        radius_m: float,
        start_angle_rad: float,
        total_angle_rad: float,
        counter_clockwise: bool,
        time_s: float,
        rate_rad_s: float,
        accel_m_s2: float,
    ) -> Reference:
        """An ORBIT around ``centre_m`` [m] (its Z the altitude) at ``radius_m`` > 0 from ``start_angle_rad`` through
        ``total_angle_rad`` ≥ 0, begun at ``time_s`` [s], at most ``rate_rad_s`` > 0 and ``accel_m_s2`` > 0 along the
        circle."""
        centre = np.array(centre_m, dtype=np.float64).reshape(3)
        values = (radius_m, start_angle_rad, total_angle_rad, rate_rad_s, accel_m_s2)
        if not (np.all(np.isfinite(centre)) and all(math.isfinite(v) for v in values)):
            raise ValueError(f"an orbit needs finite values, got {centre}, {values}")
        if radius_m <= 0.0 or total_angle_rad < 0.0 or rate_rad_s <= 0.0 or accel_m_s2 <= 0.0:
            raise ValueError(f"an orbit needs radius, rate, acceleration > 0 and an angle ≥ 0, got {values}")
        angular_accel = accel_m_s2 / radius_m
        rate = min(rate_rad_s, math.sqrt(0.5 * total_angle_rad * angular_accel))
        orbit = np.zeros(SEGMENT_SIZE)
        orbit[ORB_SENSE] = 1.0 if counter_clockwise else -1.0
        orbit[ORB_RADIUS], orbit[ORB_START] = radius_m, start_angle_rad
        if rate > 0.0:
            accel_time = 2.0 * rate / angular_accel
            orbit[SEG_LENGTH], orbit[SEG_SPEED], orbit[SEG_ACCEL_TIME] = total_angle_rad, rate, accel_time
            orbit[SEG_CRUISE_TIME] = max(0.0, (total_angle_rad - rate * accel_time) / rate)
            orbit[SEG_PEAK_ACCEL] = angular_accel
        target = np.zeros(SETPOINT_SIZE)
        on_circle = np.array([math.cos(start_angle_rad), math.sin(start_angle_rad), 0.0])
        target[SETPOINT_POSITION] = centre + radius_m * on_circle
        target[SETPOINT_YAW] = start_angle_rad + math.pi
        return cls(ORBIT, centre, target, float(time_s), segment=orbit)

    @property
    def duration_s(self) -> float:
        """How long a SEGMENT or an ORBIT takes [s] (0 for the other kinds)."""
        if self.kind not in (SEGMENT, ORBIT):
            return 0.0
        return 2.0 * float(self.segment[SEG_ACCEL_TIME]) + float(self.segment[SEG_CRUISE_TIME])

    @classmethod
    def named(cls, name: str, origin_m: np.ndarray | Sequence[float] = (0.0, 0.0, 0.0)) -> Reference:
        """The reference called ``name`` (hover, rectilinear, circle); unknown names raise ``ValueError``."""
        if name not in REFERENCES:
            raise ValueError(f"unknown reference {name!r}; known: {', '.join(REFERENCES)}")
        origin = np.asarray(origin_m, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(origin)):
            raise ValueError(f"reference origin must be finite, got {origin.tolist()}")
        return cls(REFERENCES[name], origin)

    def sample(self, time_s: float) -> np.ndarray:
        """The flat setpoint at ``time_s``."""
        out = np.empty(SETPOINT_SIZE)
        reference_setpoint(self, time_s, out)
        return out


@inner_stage
def _accel_phase(peak_accel: float, accel_time: float, t: float) -> tuple[float, float, float]:
    """(s, v, a) after ``t`` ∈ [0, T_a] of the acceleration phase (module docstring)."""
    w = 2.0 * math.pi / accel_time
    return (
        0.5 * peak_accel * (0.5 * t * t + (math.cos(w * t) - 1.0) / (w * w)),
        0.5 * peak_accel * (t - math.sin(w * t) / w),
        0.5 * peak_accel * (1.0 - math.cos(w * t)),
    )


@inner_stage
def _leg_profile(segment: np.ndarray, dt: float) -> tuple[float, float, float]:
    """Distance [m], speed [m/s] and acceleration [m/s²] along a SEGMENT ``dt`` [s] after its start."""
    length, speed = segment[SEG_LENGTH], segment[SEG_SPEED]
    accel_time, cruise_time, peak = segment[SEG_ACCEL_TIME], segment[SEG_CRUISE_TIME], segment[SEG_PEAK_ACCEL]
    if length <= 0.0 or dt >= 2.0 * accel_time + cruise_time:
        return length, 0.0, 0.0
    if dt <= 0.0:
        return 0.0, 0.0, 0.0
    if dt < accel_time:
        return _accel_phase(peak, accel_time, dt)
    ramp = 0.5 * speed * accel_time  # s(T_a)
    if dt < accel_time + cruise_time:
        return ramp + speed * (dt - accel_time), speed, 0.0
    t = dt - accel_time - cruise_time
    s, v, a = _accel_phase(peak, accel_time, t)
    return ramp + speed * cruise_time + speed * t - s, speed - v, -a


@stage
def reference_setpoint(reference: Reference, time_s: float, out: np.ndarray) -> None:
    """Write the setpoint of ``reference`` at ``time_s`` into ``out`` (flat layout of :mod:`autopilot.setpoint`)."""
    if reference.kind == SEGMENT:
        distance, speed, accel = _leg_profile(reference.segment, time_s - reference.target_time_s)
        for i in range(SETPOINT_SIZE):
            out[i] = 0.0
        u = reference.segment
        for i in range(3):
            out[SETPOINT_X + i] = reference.origin_m[i] + u[SEG_DIRECTION + i] * distance
            out[SETPOINT_VX + i] = u[SEG_DIRECTION + i] * speed
            out[SETPOINT_AX + i] = u[SEG_DIRECTION + i] * accel
        out[SETPOINT_YAW] = reference.target[SETPOINT_YAW]
        return
    if reference.kind == ORBIT:
        turned, rate, angular_accel = _leg_profile(reference.segment, time_s - reference.target_time_s)
        for i in range(SETPOINT_SIZE):
            out[i] = 0.0
        sense, radius = reference.segment[ORB_SENSE], reference.segment[ORB_RADIUS]
        theta = reference.segment[ORB_START] + sense * turned
        c, s = math.cos(theta), math.sin(theta)
        out[SETPOINT_X] = reference.origin_m[0] + radius * c
        out[SETPOINT_Y] = reference.origin_m[1] + radius * s
        out[SETPOINT_Z] = reference.origin_m[2]
        out[SETPOINT_VX] = -radius * sense * rate * s
        out[SETPOINT_VY] = radius * sense * rate * c
        out[SETPOINT_AX] = -radius * sense * angular_accel * s - radius * rate * rate * c
        out[SETPOINT_AY] = radius * sense * angular_accel * c - radius * rate * rate * s
        out[SETPOINT_YAW] = theta + math.pi
        out[SETPOINT_YAW_RATE] = sense * rate
        return
    if reference.kind == TARGET:
        dt = max(0.0, time_s - reference.target_time_s)
        holding = dt > reference.target_hold_after_s
        if holding:
            dt = reference.target_hold_after_s
        tau = min(dt, reference.target_jerk_duration_s)
        rest = dt - tau
        target = reference.target
        jerk = reference.target_jerk
        jerk_p = tau * tau * tau / 6.0 + 0.5 * tau * tau * rest + 0.5 * tau * rest * rest
        jerk_v = 0.5 * tau * tau + tau * rest
        for i in range(3):
            p, v, a = SETPOINT_X + i, SETPOINT_VX + i, SETPOINT_AX + i
            out[p] = target[p] + target[v] * dt + 0.5 * target[a] * dt * dt + jerk[i] * jerk_p
            out[v] = 0.0 if holding else target[v] + target[a] * dt + jerk[i] * jerk_v
            out[a] = 0.0 if holding else target[a] + jerk[i] * tau
        out[SETPOINT_YAW] = target[SETPOINT_YAW] + target[SETPOINT_YAW_RATE] * dt
        out[SETPOINT_YAW_RATE] = 0.0 if holding else target[SETPOINT_YAW_RATE]
        return
    for i in range(SETPOINT_SIZE):
        out[i] = 0.0
    out[SETPOINT_X] = reference.origin_m[0]
    out[SETPOINT_Y] = reference.origin_m[1]
    out[SETPOINT_Z] = reference.origin_m[2]
    if reference.kind == RECTILINEAR:
        out[SETPOINT_X] += RECTILINEAR_SPEED_M_S * time_s
        out[SETPOINT_Y] += RECTILINEAR_SPEED_M_S * time_s
        out[SETPOINT_VX] = RECTILINEAR_SPEED_M_S
        out[SETPOINT_VY] = RECTILINEAR_SPEED_M_S
    elif reference.kind == CIRCLE:
        w = CIRCLE_RATE_RAD_S
        c = math.cos(w * time_s)
        s = math.sin(w * time_s)
        out[SETPOINT_X] += CIRCLE_RADIUS_M * c
        out[SETPOINT_Y] += CIRCLE_RADIUS_M * s
        out[SETPOINT_VX] = -CIRCLE_RADIUS_M * w * s
        out[SETPOINT_VY] = CIRCLE_RADIUS_M * w * c
        out[SETPOINT_AX] = -CIRCLE_RADIUS_M * w * w * c
        out[SETPOINT_AY] = -CIRCLE_RADIUS_M * w * w * s
