"""The position setpoint: what a reference or a ground station asks of the autopilot, in the seed frame.

One type for every source: the in-process references (:mod:`autopilot.references`) write it directly, the MAVLink
layer decodes SET_POSITION_TARGET_LOCAL_NED into it through :mod:`autopilot.frames`. Compiled code carries it as a flat
array of ``SETPOINT_SIZE`` floats (layout below).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.layout import Layout

# Flat layout, declared once.
SETPOINT = Layout(
    "setpoint",
    position=3,  # world position [m], Z up
    velocity=3,  # world velocity [m/s]
    acceleration=3,  # world acceleration [m/s²] (feed-forward)
    yaw=1,  # yaw ψ [rad]
    yaw_rate=1,  # ψ̇ [rad/s]
)
SETPOINT_POSITION, SETPOINT_VELOCITY = SETPOINT.position.slice, SETPOINT.velocity.slice
SETPOINT_ACCELERATION = SETPOINT.acceleration.slice
SETPOINT_YAW, SETPOINT_YAW_RATE = SETPOINT.yaw.start, SETPOINT.yaw_rate.start
SETPOINT_SIZE = SETPOINT.size
SETPOINT_MOTION = slice(SETPOINT.velocity.start, SETPOINT.acceleration.stop)  # velocity and acceleration
SETPOINT_KINEMATICS = slice(SETPOINT.position.start, SETPOINT.acceleration.stop)  # position, velocity, acceleration
# Single entries by name (compile-time constants inside numba).
SETPOINT_X, SETPOINT_Y, SETPOINT_Z = (SETPOINT.position.at(i) for i in range(3))
SETPOINT_VX, SETPOINT_VY, SETPOINT_VZ = (SETPOINT.velocity.at(i) for i in range(3))
SETPOINT_AX, SETPOINT_AY, SETPOINT_AZ = (SETPOINT.acceleration.at(i) for i in range(3))


@dataclass(frozen=True)
class Setpoint:
    """Desired position, velocity and acceleration (world frame, Z up) and yaw, yaw rate. Every field finite."""

    position_m: np.ndarray
    velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    acceleration_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0
    yaw_rate_rad_s: float = 0.0

    def to_array(self) -> np.ndarray:
        """The flat form (``SETPOINT_SIZE``,); raises ``ValueError`` naming a non-finite or misshapen field."""
        out = np.empty(SETPOINT_SIZE)
        for name, where in (
            ("position_m", SETPOINT_POSITION),
            ("velocity_m_s", SETPOINT_VELOCITY),
            ("acceleration_m_s2", SETPOINT_ACCELERATION),
        ):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,):
                raise ValueError(f"setpoint {name} must have 3 entries, got shape {value.shape}")
            out[where] = value
        out[SETPOINT_YAW] = self.yaw_rad
        out[SETPOINT_YAW_RATE] = self.yaw_rate_rad_s
        if not np.all(np.isfinite(out)):
            raise ValueError(f"setpoint must be finite, got {out.tolist()}")
        return out

    @classmethod
    def from_array(cls, values: np.ndarray) -> Setpoint:
        """Named copy of a flat setpoint."""
        v = np.array(values, dtype=np.float64)
        return cls(
            v[SETPOINT_POSITION],
            v[SETPOINT_VELOCITY],
            v[SETPOINT_ACCELERATION],
            float(v[SETPOINT_YAW]),
            float(v[SETPOINT_YAW_RATE]),
        )
