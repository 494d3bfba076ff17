"""GUIDED targets: what a ground station asked for, and how the autopilot propagates it between messages.

Pure functions of their arguments (no socket, no clock). The MAVLink layer decodes SET_POSITION_TARGET_* into a
:class:`TargetRequest` (seed frame, Z up); :func:`next_target` turns it into a :class:`Target`, which the mode logic
holds and the closed loop samples at every tick through :meth:`Target.reference`.

The four kinds are ArduPilot Copter's GUIDED sub-modes (ModeGuided::set_destination, set_destination_posvelaccel,
set_velaccel, set_accel); any other combination of given fields means "stop" (ModeGuided::init), as in ArduPilot:

    kind        given                      the rest
    POSITION    position                   velocity = acceleration = 0
    POS_VEL     position, velocity (acc)   acceleration 0 when not given
    VEL         velocity (acc)             position continues (integrated)
    ACCEL       acceleration               position and velocity continue (integrated)

"Continues" means: taken from the current target propagated to the new target's time when the current target is of
the same kind, else from the vehicle's own position and velocity (ArduPilot initialises its position controller from
the vehicle when the sub-mode changes).

Propagation of a target given at t₀ with position P, velocity V, acceleration A (dt = t − t₀ ≥ 0):

    P + V dt + ½ A dt² (+ jerk terms),   V + A dt (+ …),   A (+ J τ),   ψ + ψ̇ dt

A jerk J is estimated only between two consecutive targets of one kind that **both carry acceleration**, at most
``JERK_ESTIMATE_MAX_M_S3`` and only when they are at most ``JERK_ESTIMATE_WINDOW_S`` apart; it acts for τ = min(dt,
``JERK_HOLD_S``) (long enough to bridge a client's latency at a high speedup on a loaded machine), after which the
acceleration stays at A + J τ. A velocity or acceleration target that is not renewed within ``timeout_s`` (GUID_TIMEOUT)
stops where its propagation has reached: velocity, acceleration and yaw rate become zero and the position holds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import IntEnum
from functools import cached_property

import numpy as np

from autopilot.envelope import LIMIT_MODE, SHAPE_OFF, TOUCHDOWN_DEPTH_M, UNSHAPED
from autopilot.references import Reference
from autopilot.setpoint import (
    SETPOINT_ACCELERATION,
    SETPOINT_POSITION,
    SETPOINT_SIZE,
    SETPOINT_VELOCITY,
    SETPOINT_YAW,
    SETPOINT_YAW_RATE,
    SETPOINT_Z,
)

#: Consecutive acceleration targets at most this far apart in time give a jerk estimate [s].
JERK_ESTIMATE_WINDOW_S = 0.5
#: How long an estimated jerk acts after its target [s]: a 20 Hz stream at --speedup 20 whose client lags 50 ms of
#: wall time is 1 s of sim time late (the gcs-fly circle test measured that on a loaded machine).
JERK_HOLD_S = 1.0
#: Largest estimated jerk used [m/s³]; a step in the acceleration target is not turned into a jerk spike.
JERK_ESTIMATE_MAX_M_S3 = 5.0

#: What a target may ask for before it is refused (the envelope, :mod:`autopilot.envelope`, then shapes what is
#: accepted): a position on the Earth (within half its circumference, 20 000 km, of home horizontally: ArduPilot
#: flies towards a far target, within its speed limits, and so does the envelope) and 10 km vertically, a speed up to
#: 1000 m/s, an acceleration up to 100 m/s² (about 10 g), a yaw rate up to 100 rad/s.
TARGET_MAX_DISTANCE_M = 2.0e7
TARGET_MAX_ALTITUDE_M = 10_000.0
TARGET_MAX_SPEED_M_S = 1000.0
TARGET_MAX_ACCEL_M_S2 = 100.0
TARGET_MAX_YAW_RATE_RAD_S = 100.0


class TargetKind(IntEnum):
    """Which fields a target carries (ArduPilot Copter's GUIDED sub-modes); HOLD: a position the autopilot set itself
    (mode entry, stop, timeout), which never times out."""

    HOLD = 0
    POSITION = 1
    POS_VEL = 2
    VEL = 3
    ACCEL = 4


#: Kinds whose velocity or acceleration must be renewed (GUID_TIMEOUT).
TIMED_KINDS = frozenset({TargetKind.POS_VEL, TargetKind.VEL, TargetKind.ACCEL})


@dataclass(frozen=True)
class TargetRequest:
    """A decoded GUIDED target in the seed frame (world Z up): each field given, or None when the message ignores it.
    Positions [m], velocities [m/s], accelerations [m/s²], yaw ψ [rad] (seed convention), yaw rate ψ̇ [rad/s]."""

    position_m: np.ndarray | None = None
    velocity_m_s: np.ndarray | None = None
    acceleration_m_s2: np.ndarray | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None

    def kind(self) -> TargetKind | None:
        """The sub-mode this request selects, or None for a combination ArduPilot answers with "stop"."""
        has_p, has_v, has_a = (x is not None for x in (self.position_m, self.velocity_m_s, self.acceleration_m_s2))
        if has_p and has_v:
            return TargetKind.POS_VEL
        if has_v:
            return TargetKind.VEL
        if has_a and not has_p:
            return TargetKind.ACCEL
        if has_p and not has_a:
            return TargetKind.POSITION
        return None

    def check(self) -> None:
        """Raise :class:`TargetRefused` naming the first field that is not finite or outside the bounds above."""
        for name in ("position_m", "velocity_m_s", "acceleration_m_s2", "yaw_rad", "yaw_rate_rad_s"):
            value = getattr(self, name)
            if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=np.float64))):
                raise TargetRefused(f"target refused: {name} not finite")
        if self.position_m is not None:
            if math.hypot(self.position_m[0], self.position_m[1]) > TARGET_MAX_DISTANCE_M:
                raise TargetRefused(f"target refused: position beyond {TARGET_MAX_DISTANCE_M / 1000:g} km")
            if abs(self.position_m[2]) > TARGET_MAX_ALTITUDE_M:
                raise TargetRefused(f"target refused: altitude beyond {TARGET_MAX_ALTITUDE_M / 1000:g} km")
        for name, vector, bound in (
            ("velocity", self.velocity_m_s, TARGET_MAX_SPEED_M_S),
            ("acceleration", self.acceleration_m_s2, TARGET_MAX_ACCEL_M_S2),
        ):
            if vector is not None and float(np.linalg.norm(vector)) > bound:
                raise TargetRefused(f"target refused: {name} above {bound:g}")
        if self.yaw_rate_rad_s is not None and abs(self.yaw_rate_rad_s) > TARGET_MAX_YAW_RATE_RAD_S:
            raise TargetRefused(f"target refused: yaw rate above {TARGET_MAX_YAW_RATE_RAD_S:g} rad/s")


class TargetRefused(ValueError):
    """A target the vehicle does not fly (the reason is the message); the current target stays."""


@dataclass(frozen=True)
class Target:
    """A target the closed loop follows: the flat setpoint ``setpoint`` (layout of :mod:`autopilot.setpoint`) valid at
    ``time_s`` [sim s], propagated as the module docstring says with ``jerk_m_s3`` for ``jerk_duration_s`` and held
    after ``timeout_s`` (inf: never)."""

    setpoint: np.ndarray
    time_s: float
    kind: TargetKind = TargetKind.HOLD
    jerk_m_s3: np.ndarray = field(default_factory=lambda: np.zeros(3))
    jerk_duration_s: float = 0.0
    timeout_s: float = math.inf
    acceleration_given: bool = False  # by the ground station (a jerk may be formed against it)
    path: Reference | None = None  # a whole path instead (a mission leg); ``setpoint`` is then its start
    envelope: np.ndarray = field(default_factory=lambda: UNSHAPED)  # how the loop shapes it (autopilot.envelope)

    @cached_property
    def _reference(self) -> Reference:
        if self.path is not None:
            return self.path
        return Reference.propagated(
            self.setpoint, self.time_s, self.jerk_m_s3, self.jerk_duration_s, self.timeout_s, self.envelope
        )

    @property
    def shaped(self) -> bool:
        """Whether the closed loop flies this target through the envelope."""
        return self.path is None and self.envelope[LIMIT_MODE] != SHAPE_OFF

    def reference(self) -> Reference:
        """The compiled reference the closed loop samples at every tick (built once per target)."""
        return self._reference

    def sample(self, time_s: float) -> np.ndarray:
        """The propagated flat setpoint at ``time_s`` [sim s]."""
        return self.reference().sample(time_s)

    def timed_out(self, time_s: float) -> bool:
        """Whether the target has not been renewed within its timeout at ``time_s``."""
        return time_s - self.time_s > self.timeout_s


def hold(position_m: np.ndarray, yaw_rad: float, time_s: float) -> Target:
    """Hold ``position_m`` (seed frame) at yaw ψ = ``yaw_rad`` from ``time_s`` on."""
    setpoint = np.zeros(SETPOINT_SIZE)
    setpoint[SETPOINT_POSITION] = position_m
    setpoint[SETPOINT_YAW] = yaw_rad
    return Target(setpoint, float(time_s))


def moving(position_m: np.ndarray, velocity_m_s: np.ndarray, yaw_rad: float, time_s: float) -> Target:
    """A constant-velocity target that never times out (takeoff climb, landing descent)."""
    target = hold(position_m, yaw_rad, time_s)
    target.setpoint[SETPOINT_VELOCITY] = velocity_m_s
    return target


def leg(
    start_m: np.ndarray, end_m: np.ndarray, yaw_rad: float, time_s: float, speed_m_s: float, accel_m_s2: float
) -> Target:
    """A straight leg from ``start_m`` to ``end_m`` (seed frame) begun at ``time_s``, at cruise speed ``speed_m_s``
    and peak acceleration ``accel_m_s2`` (:meth:`autopilot.references.Reference.leg`); it holds the end after."""
    path = Reference.leg(start_m, end_m, time_s, speed_m_s, accel_m_s2, yaw_rad)
    return Target(path.target.copy(), float(time_s), path=path)


def orbit(
    centre_m: np.ndarray,
    radius_m: float,
    start_angle_rad: float,
    total_angle_rad: float,
    counter_clockwise: bool,
    time_s: float,
    rate_rad_s: float,
    accel_m_s2: float,
) -> Target:
    """Turns around ``centre_m`` (seed frame) at ``radius_m`` from ``start_angle_rad`` through ``total_angle_rad``,
    begun at ``time_s``, facing the centre (:meth:`autopilot.references.Reference.orbit`); it holds the end after."""
    path = Reference.orbit(
        centre_m, radius_m, start_angle_rad, total_angle_rad, counter_clockwise, time_s, rate_rad_s, accel_m_s2
    )
    return Target(path.target.copy(), float(time_s), path=path)


def with_yaw(target: Target, yaw_rad: float) -> Target:
    """``target`` turned to yaw ψ = ``yaw_rad`` [rad] (yaw rate zero); its position, velocity and acceleration as they
    were (CONDITION_YAW in GUIDED)."""
    setpoint = target.setpoint.copy()
    setpoint[SETPOINT_YAW], setpoint[SETPOINT_YAW_RATE] = yaw_rad, 0.0
    path = None if target.path is None else target.path._replace(target=setpoint)
    return replace(target, setpoint=setpoint, path=path)


def stopped(target: Target, time_s: float) -> Target:
    """``target`` frozen where its propagation is at ``time_s``: zero velocity, acceleration and yaw rate."""
    now = target.sample(min(time_s, target.time_s + target.timeout_s))
    return hold(now[SETPOINT_POSITION], float(now[SETPOINT_YAW]), time_s)


def next_target(
    current: Target,
    request: TargetRequest,
    time_s: float,
    vehicle_position_m: np.ndarray,
    vehicle_velocity_m_s: np.ndarray,
    timeout_s: float,
) -> Target:
    """The target after ``request`` arrives valid at ``time_s`` [sim s] (seed frame throughout).

    ``current`` is the target being flown, ``vehicle_*`` the vehicle's own state (used when the kind changes),
    ``timeout_s`` GUID_TIMEOUT [s]. A request ArduPilot answers with "stop" (``request.kind()`` is None) gives a hold
    where ``current`` is now. Raises ``ValueError`` for a non-finite or absurd field (``current`` stays as it was).
    """
    request.check()
    kind = request.kind()
    now = current.sample(time_s)
    if kind is None:
        return stopped(current, time_s)
    continuing = current.kind == kind
    setpoint = np.zeros(SETPOINT_SIZE)
    if request.position_m is not None:
        setpoint[SETPOINT_POSITION] = request.position_m
        if setpoint[SETPOINT_Z] <= 0.0:  # at or below the ground at home: a touchdown, flown firmly onto the ground
            setpoint[SETPOINT_Z] = -TOUCHDOWN_DEPTH_M
    else:
        setpoint[SETPOINT_POSITION] = now[SETPOINT_POSITION] if continuing else vehicle_position_m
    if request.velocity_m_s is not None:
        setpoint[SETPOINT_VELOCITY] = request.velocity_m_s
    elif kind == TargetKind.ACCEL:
        setpoint[SETPOINT_VELOCITY] = now[SETPOINT_VELOCITY] if continuing else vehicle_velocity_m_s
    if request.acceleration_m_s2 is not None:
        setpoint[SETPOINT_ACCELERATION] = request.acceleration_m_s2
    setpoint[SETPOINT_YAW] = now[SETPOINT_YAW] if request.yaw_rad is None else request.yaw_rad
    setpoint[SETPOINT_YAW_RATE] = 0.0 if request.yaw_rate_rad_s is None else request.yaw_rate_rad_s

    jerk = np.zeros(3)
    jerk_duration_s = 0.0
    interval = time_s - current.time_s
    both_accelerate = request.acceleration_m_s2 is not None and current.acceleration_given and continuing
    if both_accelerate and 0.0 < interval <= JERK_ESTIMATE_WINDOW_S and not current.timed_out(time_s):
        estimate = (setpoint[SETPOINT_ACCELERATION] - current.setpoint[SETPOINT_ACCELERATION]) / interval
        if np.linalg.norm(estimate) <= JERK_ESTIMATE_MAX_M_S3:
            jerk, jerk_duration_s = estimate, JERK_HOLD_S
    return Target(
        setpoint,
        float(time_s),
        kind,
        jerk,
        jerk_duration_s,
        timeout_s if kind in TIMED_KINDS else math.inf,
        request.acceleration_m_s2 is not None,
    )
