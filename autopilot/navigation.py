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

NAV_POSITION = 0  # 3: world position [m]
NAV_VELOCITY = 3  # 3: world velocity [m/s]
NAV_ROTATION = 6  # 9: ᵂR, row-major
NAV_BODY_RATE = 15  # 3: body angular velocity ω = (p, q, r) [rad/s]
NAV_ROTOR_SPEED = 18  # 4: signed rotor speeds ϖ₁..ϖ₄ [rad/s] (ESC telemetry)
NAV_SIZE = 22

# Single entries the control law reads by name.
NAV_X, NAV_Y, NAV_Z = NAV_POSITION, NAV_POSITION + 1, NAV_POSITION + 2
NAV_VX, NAV_VY, NAV_VZ = NAV_VELOCITY, NAV_VELOCITY + 1, NAV_VELOCITY + 2
NAV_R00, NAV_R01, NAV_R02 = NAV_ROTATION, NAV_ROTATION + 1, NAV_ROTATION + 2
NAV_R10, NAV_R11, NAV_R12 = NAV_ROTATION + 3, NAV_ROTATION + 4, NAV_ROTATION + 5
NAV_R20, NAV_R21, NAV_R22 = NAV_ROTATION + 6, NAV_ROTATION + 7, NAV_ROTATION + 8
NAV_P, NAV_Q, NAV_R = NAV_BODY_RATE, NAV_BODY_RATE + 1, NAV_BODY_RATE + 2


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
        out[NAV_POSITION : NAV_POSITION + 3] = self.position_m
        out[NAV_VELOCITY : NAV_VELOCITY + 3] = self.velocity_m_s
        out[NAV_ROTATION : NAV_ROTATION + 9] = np.asarray(self.rotation, dtype=np.float64).reshape(9)
        out[NAV_BODY_RATE : NAV_BODY_RATE + 3] = self.body_rate_rad_s
        out[NAV_ROTOR_SPEED : NAV_ROTOR_SPEED + 4] = self.rotor_speed_rad_s
        return out

    @classmethod
    def from_array(cls, values: np.ndarray) -> NavigationState:
        """Named copy of a flat navigation state."""
        v = np.array(values, dtype=np.float64).reshape(NAV_SIZE)
        return cls(
            v[NAV_POSITION : NAV_POSITION + 3],
            v[NAV_VELOCITY : NAV_VELOCITY + 3],
            v[NAV_ROTATION : NAV_ROTATION + 9].reshape(3, 3),
            v[NAV_BODY_RATE : NAV_BODY_RATE + 3],
            v[NAV_ROTOR_SPEED : NAV_ROTOR_SPEED + 4],
        )
