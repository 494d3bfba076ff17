"""SET_POSITION_TARGET_LOCAL_NED / _GLOBAL_INT → :class:`autopilot.targets.TargetRequest`: the type_mask and frame
decoding of ArduPilot Copter's GCS_MAVLINK_Copter::handle_message, without a socket.

Bits of type_mask (POSITION_TARGET_TYPEMASK): 0–2 position ignored, 3–5 velocity, 6–8 acceleration, 9 force
(with an acceleration given: not supported, the vehicle stops, as ArduPilot), 10 yaw, 11 yaw rate. A group counts as
ignored when any of its
bits is set, as ArduPilot tests it (MAVLINK_SET_POS_TYPE_MASK_POS_IGNORE etc. are the three bits together, tested with
``&``). Frames: LOCAL_NED (1), LOCAL_OFFSET_NED (7: position relative to the vehicle), BODY_NED (8) and BODY_OFFSET_NED
(9: position, velocity and acceleration rotated by the vehicle's heading, position relative to the vehicle, yaw relative
to the heading); global frames are converted by the caller. Every vector comes out in the seed frame (Z up).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot import frames
from autopilot.targets import TargetRequest

IGNORE_POSITION = 0b111
IGNORE_VELOCITY = 0b111 << 3
IGNORE_ACCELERATION = 0b111 << 6
FORCE_SETPOINT = 1 << 9
IGNORE_YAW = 1 << 10
IGNORE_YAW_RATE = 1 << 11

FRAME_LOCAL_NED = 1
FRAME_LOCAL_OFFSET_NED = 7
FRAME_BODY_NED = 8
FRAME_BODY_OFFSET_NED = 9
LOCAL_FRAMES = (FRAME_LOCAL_NED, FRAME_LOCAL_OFFSET_NED, FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)
BODY_FRAMES = (FRAME_BODY_NED, FRAME_BODY_OFFSET_NED)


class UnsupportedFrame(ValueError):
    """A coordinate frame the vehicle does not take targets in (ArduPilot stops the vehicle)."""


def _heading_to_north_east(vector_ned: np.ndarray, heading_rad: float) -> np.ndarray:
    """Rotate a body-heading vector (forward, right, down) to (north, east, down) by the heading ψ_NED [rad]."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    x, y, z = vector_ned
    return np.array([c * x - s * y, s * x + c * y, z])


def local_target_request(
    type_mask: int,
    frame: int,
    position_ned_m: np.ndarray,
    velocity_ned_m_s: np.ndarray,
    acceleration_ned_m_s2: np.ndarray,
    yaw_rad: float,
    yaw_rate_rad_s: float,
    vehicle_position_ned_m: np.ndarray,
    vehicle_heading_rad: float,
) -> TargetRequest:
    """Decode the fields of SET_POSITION_TARGET_LOCAL_NED (NED, MAVLink units; yaw, heading ψ_NED [rad]).
    Raises :class:`UnsupportedFrame` for a frame outside ``LOCAL_FRAMES``."""
    if frame not in LOCAL_FRAMES:
        raise UnsupportedFrame(f"target frame {frame} not supported (use 1, 7, 8 or 9)")
    body = frame in BODY_FRAMES
    if type_mask & FORCE_SETPOINT and not type_mask & IGNORE_ACCELERATION:
        return TargetRequest()  # force inputs are not supported: ArduPilot stops (no sub-mode)

    def oriented(vector: np.ndarray) -> np.ndarray:
        vector = np.asarray(vector, dtype=np.float64)
        return _heading_to_north_east(vector, vehicle_heading_rad) if body else vector

    position = velocity = acceleration = None
    if not type_mask & IGNORE_POSITION:
        position = oriented(position_ned_m)
        if frame != FRAME_LOCAL_NED:
            position = position + np.asarray(vehicle_position_ned_m, dtype=np.float64)
    if not type_mask & IGNORE_VELOCITY:
        velocity = oriented(velocity_ned_m_s)
    if not type_mask & IGNORE_ACCELERATION:
        acceleration = oriented(acceleration_ned_m_s2)
    yaw = None
    if not type_mask & IGNORE_YAW:
        yaw = float(yaw_rad) + (vehicle_heading_rad if body else 0.0)
    yaw_rate = None if type_mask & IGNORE_YAW_RATE else float(yaw_rate_rad_s)
    return ned_request(position, velocity, acceleration, yaw, yaw_rate)


def global_target_request(
    type_mask: int,
    position_ned_m: np.ndarray,
    velocity_ned_m_s: np.ndarray,
    acceleration_ned_m_s2: np.ndarray,
    yaw_rad: float,
    yaw_rate_rad_s: float,
) -> TargetRequest:
    """Decode SET_POSITION_TARGET_GLOBAL_INT once the caller has turned its position into local NED [m]."""
    return local_target_request(
        type_mask,
        FRAME_LOCAL_NED,
        position_ned_m,
        velocity_ned_m_s,
        acceleration_ned_m_s2,
        yaw_rad,
        yaw_rate_rad_s,
        np.zeros(3),
        0.0,
    )


def ned_request(
    position: np.ndarray | None,
    velocity: np.ndarray | None,
    acceleration: np.ndarray | None,
    yaw_ned_rad: float | None,
    yaw_rate_ned_rad_s: float | None,
) -> TargetRequest:
    """A request from NED values (None: not given), converted to the seed frame."""

    def seed(vector: np.ndarray | None) -> np.ndarray | None:
        return None if vector is None else frames.vector_ned_to_seed(np.asarray(vector, dtype=np.float64))

    return TargetRequest(
        seed(position),
        seed(velocity),
        seed(acceleration),
        None if yaw_ned_rad is None else -yaw_ned_rad,
        None if yaw_rate_ned_rad_s is None else -yaw_rate_ned_rad_s,
    )
