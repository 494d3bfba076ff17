"""Every frame and attitude convention of the project, in one module (docs/model.md §2).

Seed frames: world X, Y horizontal, **Z up** (gravity (0, 0, −g)); body x toward rotor 1, y toward rotor 2, z up (FLU).
Attitude: ᵂR = Rz(ψ)·Ry(θ)·Rx(φ) maps body vectors to world vectors (seed eq. 2); (φ, θ, ψ) = (roll, pitch, yaw).

MAVLink frames: world NED, body FRD. The mapping, with no yaw offset, is the rotation by π about x:

    NED = (X, −Y, −Z),   FRD = (x, −y, −z),   R_NED = S·R·S with S = diag(1, −1, −1)

so roll_NED = φ, pitch_NED = −θ, yaw_NED = −ψ, and a unit quaternion (w, x, y, z) maps to (w, x, −y, −z).
Quaternions are Hamilton, scalar first, body → world (MAVLink's ATTITUDE_QUATERNION convention).

Vector functions accept arrays of shape (..., 3) and are their own inverse where the map is an involution; both
directions are named anyway so that call sites read in the direction of the data.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from autopilot.kernel import inner_stage, stage

_FLIP_YZ = np.array([1.0, -1.0, -1.0])
EARTH_RADIUS_M = 6378137.0  # WGS-84 equatorial radius: the flat-earth map between a local NED offset and lat/lon


def global_from_local(
    origin_lat_deg: float, origin_lon_deg: float, north_m: float, east_m: float
) -> tuple[float, float]:
    """Flat-earth (latitude, longitude) [deg] of a local (north, east) offset [m] from an origin."""
    lat = origin_lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = origin_lon_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(origin_lat_deg))))
    return lat, lon


def local_from_global(
    origin_lat_deg: float, origin_lon_deg: float, lat_deg: float, lon_deg: float
) -> tuple[float, float]:
    """Local (north, east) [m] of a position about an origin, flat earth (the inverse of global_from_local)."""
    north = math.radians(lat_deg - origin_lat_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - origin_lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(origin_lat_deg))
    return north, east


# --- attitude representations in one frame -------------------------------------------------------------------------


@njit(cache=True, error_model="numpy")
def rotation_from_euler(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """ᵂR = Rz(ψ)·Ry(θ)·Rx(φ), seed eq. (2): 3×3, body → world."""
    sphi, cphi = math.sin(roll_rad), math.cos(roll_rad)
    sth, cth = math.sin(pitch_rad), math.cos(pitch_rad)
    spsi, cpsi = math.sin(yaw_rad), math.cos(yaw_rad)
    rot = np.empty((3, 3))
    rot[0, 0] = cth * cpsi
    rot[0, 1] = sphi * sth * cpsi - cphi * spsi
    rot[0, 2] = cphi * sth * cpsi + sphi * spsi
    rot[1, 0] = cth * spsi
    rot[1, 1] = sphi * sth * spsi + cphi * cpsi
    rot[1, 2] = cphi * sth * spsi - sphi * cpsi
    rot[2, 0] = -sth
    rot[2, 1] = sphi * cth
    rot[2, 2] = cphi * cth
    return rot


@stage
def rotation_vector_exp(
    wx: float, wy: float, wz: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Exp([w]×) of a rotation vector w [rad] (Rodrigues): E = I + a [w]× + b [w]×² with a = sin θ/θ,
    b = (1 − cos θ)/θ², θ = |w|; its entries row by row."""
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle < 1e-12:
        a, b = 1.0, 0.5
    else:
        a, b = math.sin(angle) / angle, (1.0 - math.cos(angle)) / (angle * angle)
    return (
        1.0 - b * (wy * wy + wz * wz),
        -a * wz + b * wx * wy,
        a * wy + b * wx * wz,
        a * wz + b * wx * wy,
        1.0 - b * (wx * wx + wz * wz),
        -a * wx + b * wy * wz,
        -a * wy + b * wx * wz,
        a * wx + b * wy * wz,
        1.0 - b * (wx * wx + wy * wy),
    )


def rotation_from_vector(rotation_vector: np.ndarray) -> np.ndarray:
    """Exp of a rotation vector [rad] as a 3×3 matrix (:func:`rotation_vector_exp`)."""
    wx, wy, wz = (float(x) for x in np.asarray(rotation_vector, dtype=np.float64).reshape(3))
    return np.array(rotation_vector_exp(wx, wy, wz)).reshape(3, 3)


@inner_stage
def yaw_from_rotation_entries(r00: float, r10: float) -> float:
    """ψ [rad] of R = Rz(ψ)·Ry(θ)·Rx(φ) from its first column (cψ cθ, sψ cθ, ·), in (−π, π]."""
    return math.atan2(r10, r00)


@inner_stage
def euler_from_rotation_entries(
    r00: float, r10: float, r20: float, r21: float, r22: float
) -> tuple[float, float, float]:
    """(φ, θ, ψ) [rad] from the entries of R = Rz(ψ)·Ry(θ)·Rx(φ) they depend on (eq. 2): the third row
    (−sθ, sφ cθ, cφ cθ) and the first column (cψ cθ, sψ cθ, ·); θ in [−π/2, π/2], φ, ψ in (−π, π]."""
    return math.atan2(r21, r22), -math.asin(min(1.0, max(-1.0, r20))), yaw_from_rotation_entries(r00, r10)


@njit(cache=True, error_model="numpy")
def euler_from_rotation(rot: np.ndarray) -> np.ndarray:
    """(φ, θ, ψ) [rad] of a rotation matrix in the Rz·Ry·Rx convention; θ in [−π/2, π/2], φ, ψ in (−π, π]."""
    out = np.empty(3)
    out[0], out[1], out[2] = euler_from_rotation_entries(rot[0, 0], rot[1, 0], rot[2, 0], rot[2, 1], rot[2, 2])
    return out


@njit(cache=True, error_model="numpy")  # not a stage: the array form allocates (the loop calls the float form)
def wrap_angle(angle_rad):
    """Angle [rad] wrapped to (−π, π]; a float or an array of any shape."""
    wrapped = angle_rad - 2.0 * math.pi * np.floor((angle_rad + math.pi) / (2.0 * math.pi))
    return wrapped + (wrapped == -math.pi) * (2.0 * math.pi)


def quaternion_from_rotation(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w ≥ 0, of a 3×3 rotation matrix (Shepperd's method, stable for any angle)."""
    r = np.asarray(rot, dtype=np.float64)
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    candidates = np.array([trace, r[0, 0], r[1, 1], r[2, 2]])
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s])
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = np.array([(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s])
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 - r[0, 0] + r[1, 1] - r[2, 2])
        q = np.array([(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s])
    else:
        s = 2.0 * math.sqrt(1.0 - r[0, 0] - r[1, 1] + r[2, 2])
        q = np.array([(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s])
    q /= np.linalg.norm(q)
    return q if q[0] >= 0.0 else -q


def quaternion_from_euler(euler_rad: np.ndarray) -> np.ndarray:
    """Unit quaternions (w, x, y, z) of Rz(ψ)·Ry(θ)·Rx(φ) for (φ, θ, ψ) rows; shape (..., 3) → (..., 4), vectorised."""
    e = np.asarray(euler_rad, dtype=np.float64) * 0.5
    cr, sr = np.cos(e[..., 0]), np.sin(e[..., 0])
    cp, sp = np.cos(e[..., 1]), np.sin(e[..., 1])
    cy, sy = np.cos(e[..., 2]), np.sin(e[..., 2])
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def euler_from_quaternion(quaternion: np.ndarray) -> np.ndarray:
    """(φ, θ, ψ) [rad] of quaternions (w, x, y, z) in the Rz·Ry·Rx convention (inverse of
    :func:`quaternion_from_euler`); shape (..., 4) → (..., 3), vectorised, normalised first."""
    q = np.asarray(quaternion, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def rotation_from_quaternion(quaternion: np.ndarray) -> np.ndarray:
    """3×3 rotation matrix of a quaternion (w, x, y, z); the quaternion is normalised first."""
    q = np.asarray(quaternion, dtype=np.float64)
    norm = np.linalg.norm(q)
    if not np.isfinite(norm) or norm == 0.0:
        raise ValueError(f"quaternion must be finite and non-zero, got {q!r}")
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


# --- seed frame (Z up, FLU) <-> MAVLink (NED, FRD) --------------------------------------------------------------------


def vector_seed_to_ned(vector_seed: np.ndarray) -> np.ndarray:
    """World position, velocity or acceleration (X, Y, Z up) → NED (X, −Y, −Z); shape (..., 3)."""
    return np.asarray(vector_seed, dtype=np.float64) * _FLIP_YZ


def vector_ned_to_seed(vector_ned: np.ndarray) -> np.ndarray:
    """World position, velocity or acceleration NED → seed (N, −E, −D); shape (..., 3)."""
    return np.asarray(vector_ned, dtype=np.float64) * _FLIP_YZ


def body_vector_flu_to_frd(vector_flu: np.ndarray) -> np.ndarray:
    """Body-frame vector (body rates, forces) FLU → FRD (x, −y, −z); shape (..., 3)."""
    return np.asarray(vector_flu, dtype=np.float64) * _FLIP_YZ


def body_vector_frd_to_flu(vector_frd: np.ndarray) -> np.ndarray:
    """Body-frame vector FRD → FLU (x, −y, −z); shape (..., 3)."""
    return np.asarray(vector_frd, dtype=np.float64) * _FLIP_YZ


def euler_seed_to_ned(euler_seed_rad: np.ndarray) -> np.ndarray:
    """(φ, θ, ψ) of the seed → MAVLink (roll, pitch, yaw) = (φ, −θ, −ψ), yaw wrapped to (−π, π]; shape (..., 3)."""
    e = np.asarray(euler_seed_rad, dtype=np.float64)
    out = e * _FLIP_YZ
    out[..., 2] = wrap_angle(np.ascontiguousarray(out[..., 2]))
    return out


def euler_ned_to_seed(euler_ned_rad: np.ndarray) -> np.ndarray:
    """MAVLink (roll, pitch, yaw) → seed (φ, θ, ψ) = (roll, −pitch, −yaw), ψ wrapped to (−π, π]; shape (..., 3)."""
    e = np.asarray(euler_ned_rad, dtype=np.float64)
    out = e * _FLIP_YZ
    out[..., 2] = wrap_angle(np.ascontiguousarray(out[..., 2]))
    return out


def quaternion_seed_to_ned(quaternion_seed: np.ndarray) -> np.ndarray:
    """Body(FLU) → world(Z up) quaternion (w, x, y, z) → body(FRD) → NED quaternion (w, x, −y, −z)."""
    return np.asarray(quaternion_seed, dtype=np.float64) * np.array([1.0, 1.0, -1.0, -1.0])


def quaternion_ned_to_seed(quaternion_ned: np.ndarray) -> np.ndarray:
    """Body(FRD) → NED quaternion (w, x, y, z) → body(FLU) → world(Z up) quaternion (w, x, −y, −z)."""
    return np.asarray(quaternion_ned, dtype=np.float64) * np.array([1.0, 1.0, -1.0, -1.0])


def rotation_seed_to_ned(rot_seed: np.ndarray) -> np.ndarray:
    """ᵂR (body FLU → world Z up) → R_NED (body FRD → NED) = S·R·S."""
    r = np.asarray(rot_seed, dtype=np.float64)
    return _FLIP_YZ[:, None] * r * _FLIP_YZ[None, :]


def rotation_ned_to_seed(rot_ned: np.ndarray) -> np.ndarray:
    """R_NED (body FRD → NED) → ᵂR (body FLU → world Z up) = S·R·S."""
    r = np.asarray(rot_ned, dtype=np.float64)
    return _FLIP_YZ[:, None] * r * _FLIP_YZ[None, :]
