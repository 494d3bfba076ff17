"""The navigation state: what the autopilot knows of its own vehicle, in the layout the autopilot owns.

The autopilot never reads the simulator's state array. Whoever feeds it (the in-process loop and the vehicle process
with the truth, as an explicit choice for the seed's reproduction; a navigation filter later) writes this layout.
Frames as everywhere in the autopilot: world Z up, body FLU, ᵂR = Rz(ψ)·Ry(θ)·Rx(φ) body → world (docs/model.md §2).

Compiled code carries it as a flat float64 array of ``NAV_SIZE``; the integer offsets below are compile-time
constants inside numba.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.layout import Layout

NAV = Layout(
    "navigation",
    position=3,  # world position [m]
    velocity=3,  # world velocity [m/s]
    rotation=9,  # ᵂR, row-major
    body_rate=3,  # body angular velocity ω = (p, q, r) [rad/s]
    rotor_speed=4,  # signed rotor speeds ϖ₁..ϖ₄ [rad/s] (ESC telemetry)
)
NAV_POSITION, NAV_VELOCITY, NAV_ROTATION = NAV.position.start, NAV.velocity.start, NAV.rotation.start
NAV_BODY_RATE, NAV_ROTOR_SPEED = NAV.body_rate.start, NAV.rotor_speed.start
NAV_SIZE = NAV.size
# Single entries by name.
NAV_X, NAV_Y, NAV_Z = (NAV.position.at(i) for i in range(3))
NAV_VX, NAV_VY, NAV_VZ = (NAV.velocity.at(i) for i in range(3))
NAV_R00, NAV_R01, NAV_R02, NAV_R10, NAV_R11, NAV_R12, NAV_R20, NAV_R21, NAV_R22 = (NAV.rotation.at(i) for i in range(9))
NAV_P, NAV_Q, NAV_R = (NAV.body_rate.at(i) for i in range(3))


@dataclass(frozen=True)
class NavigationState:
    """Named navigation state: ``position_m``, ``velocity_m_s`` (world), ``rotation`` (3×3, body → world),
    ``body_rate_rad_s`` (body), ``rotor_speed_rad_s`` (signed)."""

    position_m: np.ndarray
    velocity_m_s: np.ndarray
    rotation: np.ndarray
    body_rate_rad_s: np.ndarray
    rotor_speed_rad_s: np.ndarray

    def to_array(self) -> np.ndarray:
        """The flat layout (NAV_SIZE,)."""
        out = np.empty(NAV_SIZE)
        out[NAV.position.slice] = self.position_m
        out[NAV.velocity.slice] = self.velocity_m_s
        out[NAV.rotation.slice] = np.asarray(self.rotation, dtype=np.float64).reshape(9)
        out[NAV.body_rate.slice] = self.body_rate_rad_s
        out[NAV.rotor_speed.slice] = self.rotor_speed_rad_s
        return out

    @classmethod
    def from_array(cls, values: np.ndarray) -> NavigationState:
        """Named copy of a flat navigation state."""
        v = np.array(values, dtype=np.float64).reshape(NAV_SIZE)
        return cls(
            v[NAV.position.slice],
            v[NAV.velocity.slice],
            v[NAV.rotation.slice].reshape(3, 3),
            v[NAV.body_rate.slice],
            v[NAV.rotor_speed.slice],
        )
