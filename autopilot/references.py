"""The seed's references (Section 5, eqs. 19–20) and hover, as setpoints sampled at the vehicle's clock.

    hover:        P = start
    rectilinear:  X = X₀ + 1.5 t,  Y = Y₀ + 1.5 t                 (eq. 19)
    circle:       X = X₀ + 5 cos(0.1 t),  Y = Y₀ + 5 sin(0.1 t)   (eq. 20)

with Z = altitude and ψ = 0 throughout; velocity and acceleration are the exact derivatives (feed-forward). World
frame of the seed (Z up). Times in s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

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
REFERENCES: dict[str, int] = {"hover": HOVER, "rectilinear": RECTILINEAR, "circle": CIRCLE}

RECTILINEAR_SPEED_M_S = 1.5  # per axis, eq. (19)
CIRCLE_RADIUS_M = 5.0  # eq. (20)
CIRCLE_RATE_RAD_S = 0.1  # eq. (20)


class Reference(NamedTuple):
    """A reference trajectory: ``kind`` (HOVER, RECTILINEAR, CIRCLE, TARGET), ``origin_m`` (X₀, Y₀, altitude);
    for TARGET, ``target`` is a flat setpoint valid at ``target_time_s``, propagated in time with its own velocity V
    and acceleration A and a jerk J [m/s³] that acts for τ = min(dt, ``target_jerk_duration_s``):
    A + J τ,  V + A dt + J (τ²/2 + τ (dt − τ)),  P + V dt + ½ A dt² + J (τ³/6 + τ² (dt − τ)/2 + τ (dt − τ)²/2),
    ψ + ψ̇ dt; after ``target_hold_after_s`` it holds where it got to (V = A = ψ̇ = 0). See
    :mod:`autopilot.targets`."""

    kind: int
    origin_m: np.ndarray
    target: np.ndarray = np.zeros(SETPOINT_SIZE)
    target_time_s: float = 0.0
    target_jerk: np.ndarray = np.zeros(3)
    target_jerk_duration_s: float = 0.0
    target_hold_after_s: float = math.inf

    @classmethod
    def propagated(cls, setpoint: np.ndarray, time_s: float, jerk_m_s3: np.ndarray | None = None,
                   jerk_duration_s: float = 0.0, hold_after_s: float = math.inf) -> "Reference":
        """A TARGET reference from a flat setpoint valid at ``time_s`` [s], a jerk [m/s³] acting for
        ``jerk_duration_s`` [s] (default none) and a hold after ``hold_after_s`` [s] (default never)."""
        target = np.array(setpoint, dtype=np.float64).reshape(SETPOINT_SIZE)
        jerk = np.zeros(3) if jerk_m_s3 is None else np.array(jerk_m_s3, dtype=np.float64).reshape(3)
        return cls(TARGET, target[SETPOINT_POSITION].copy(), target, float(time_s), jerk, float(max(0.0, jerk_duration_s)),
                   float(hold_after_s))

    @classmethod
    def named(cls, name: str, origin_m: np.ndarray | list[float] = (0.0, 0.0, 0.0)) -> "Reference":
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


@njit(cache=True, error_model="numpy", inline="always")
def reference_setpoint(reference: Reference, time_s: float, out: np.ndarray) -> None:
    """Write the setpoint of ``reference`` at ``time_s`` into ``out`` (flat layout of :mod:`autopilot.setpoint`)."""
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
