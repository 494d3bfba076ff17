"""Seed frame (Z up, FLU) ↔ MAVLink (NED, FRD): known values and round trips both ways."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot import frames


def _random_euler(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.column_stack(
        [rng.uniform(-math.pi, math.pi, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-math.pi, math.pi, n)]
    )


def test_known_vectors() -> None:
    assert frames.vector_seed_to_ned([1.0, 2.0, 3.0]) == pytest.approx([1.0, -2.0, -3.0])
    assert frames.vector_ned_to_seed([1.0, 2.0, -10.0]) == pytest.approx([1.0, -2.0, 10.0])  # 10 m up
    assert frames.body_vector_flu_to_frd([0.1, 0.2, 0.3]) == pytest.approx([0.1, -0.2, -0.3])


def test_known_attitudes() -> None:
    # Seed yaw +90° turns body x from world X toward world Y (left of north in NED terms): NED yaw −90°.
    assert frames.euler_seed_to_ned([0.0, 0.0, math.pi / 2]) == pytest.approx([0.0, 0.0, -math.pi / 2])
    # Seed pitch +θ tips body x down (R[2,0] = −sθ): NED pitch (nose up positive) is −θ.
    rot = frames.rotation_from_euler(0.0, 0.2, 0.0)
    assert (rot @ [1.0, 0.0, 0.0])[2] < 0.0
    assert frames.euler_seed_to_ned([0.0, 0.2, 0.0]) == pytest.approx([0.0, -0.2, 0.0])
    # Seed roll +φ lifts body y (left) up, i.e. drops the right side: NED roll (right wing down positive) is +φ.
    assert (frames.rotation_from_euler(0.2, 0.0, 0.0) @ [0.0, 1.0, 0.0])[2] > 0.0
    assert frames.euler_seed_to_ned([0.2, 0.0, 0.0]) == pytest.approx([0.2, 0.0, 0.0])


def test_rotation_from_euler_is_eq_2_and_inverts(rng: np.random.Generator) -> None:
    for roll, pitch, yaw in _random_euler(rng, 200):
        rot = frames.rotation_from_euler(roll, pitch, yaw)
        rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        ry = np.array([[math.cos(pitch), 0, math.sin(pitch)], [0, 1, 0], [-math.sin(pitch), 0, math.cos(pitch)]])
        rx = np.array([[1, 0, 0], [0, math.cos(roll), -math.sin(roll)], [0, math.sin(roll), math.cos(roll)]])
        np.testing.assert_allclose(rot, rz @ ry @ rx, atol=1e-15)
        np.testing.assert_allclose(frames.euler_from_rotation(rot), [roll, pitch, yaw], atol=1e-12)


def test_quaternion_round_trip_and_agrees_with_matrix(rng: np.random.Generator) -> None:
    for roll, pitch, yaw in _random_euler(rng, 200):
        rot = frames.rotation_from_euler(roll, pitch, yaw)
        q = frames.quaternion_from_rotation(rot)
        assert np.linalg.norm(q) == pytest.approx(1.0) and q[0] >= 0.0
        np.testing.assert_allclose(frames.rotation_from_quaternion(q), rot, atol=1e-14)
        # Hamilton, body → world: q ⊗ (0, v) ⊗ q* equals R v.
        v = rng.normal(size=3)
        w, x, y, z = q
        qv = np.array([w, x, y, z])
        u = qv[1:]
        rotated = v + 2.0 * np.cross(u, np.cross(u, v) + w * v)
        np.testing.assert_allclose(rotated, rot @ v, atol=1e-13)


def test_seed_ned_round_trips(rng: np.random.Generator) -> None:
    vectors = rng.normal(size=(50, 3))
    np.testing.assert_array_equal(frames.vector_ned_to_seed(frames.vector_seed_to_ned(vectors)), vectors)
    np.testing.assert_array_equal(frames.vector_seed_to_ned(frames.vector_ned_to_seed(vectors)), vectors)
    np.testing.assert_array_equal(frames.body_vector_frd_to_flu(frames.body_vector_flu_to_frd(vectors)), vectors)
    euler = _random_euler(rng, 50)
    np.testing.assert_allclose(frames.euler_ned_to_seed(frames.euler_seed_to_ned(euler)), euler, atol=1e-15)
    np.testing.assert_allclose(frames.euler_seed_to_ned(frames.euler_ned_to_seed(euler)), euler, atol=1e-15)
    for roll, pitch, yaw in euler:
        rot = frames.rotation_from_euler(roll, pitch, yaw)
        q = frames.quaternion_from_rotation(rot)
        np.testing.assert_allclose(frames.quaternion_ned_to_seed(frames.quaternion_seed_to_ned(q)), q, atol=0)
        np.testing.assert_allclose(frames.rotation_ned_to_seed(frames.rotation_seed_to_ned(rot)), rot, atol=0)


def test_the_conversions_agree_with_each_other(rng: np.random.Generator) -> None:
    """Euler, matrix and quaternion conversions describe one and the same NED attitude."""
    for roll, pitch, yaw in _random_euler(rng, 200):
        rot_seed = frames.rotation_from_euler(roll, pitch, yaw)
        rot_ned = frames.rotation_seed_to_ned(rot_seed)
        euler_ned = frames.euler_seed_to_ned([roll, pitch, yaw])
        # MAVLink's NED Euler angles compose the same way: R_NED = Rz(yaw)·Ry(pitch)·Rx(roll).
        np.testing.assert_allclose(frames.rotation_from_euler(*euler_ned), rot_ned, atol=1e-14)
        q_ned = frames.quaternion_seed_to_ned(frames.quaternion_from_rotation(rot_seed))
        np.testing.assert_allclose(frames.rotation_from_quaternion(q_ned), rot_ned, atol=1e-14)
        # A world vector and a body vector transform consistently: R_NED · FRD(v) = NED(R · v).
        v = rng.normal(size=3)
        np.testing.assert_allclose(
            rot_ned @ frames.body_vector_flu_to_frd(v), frames.vector_seed_to_ned(rot_seed @ v), atol=1e-14
        )


def test_yaw_is_wrapped() -> None:
    assert frames.euler_seed_to_ned([0.0, 0.0, -math.pi])[2] == pytest.approx(math.pi)
    assert frames.euler_ned_to_seed([0.0, 0.0, 3 * math.pi / 2])[2] == pytest.approx(math.pi / 2)


def test_bad_quaternion_is_refused() -> None:
    with pytest.raises(ValueError, match="quaternion must be finite and non-zero"):
        frames.rotation_from_quaternion([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="quaternion must be finite"):
        frames.rotation_from_quaternion([1.0, np.nan, 0.0, 0.0])


def test_quaternion_from_euler_matches_the_matrix(rng: np.random.Generator) -> None:
    euler = _random_euler(rng, 100)
    quaternions = frames.quaternion_from_euler(euler)
    for e, q in zip(euler, quaternions):
        np.testing.assert_allclose(frames.rotation_from_quaternion(q), frames.rotation_from_euler(*e), atol=1e-14)


def test_euler_from_quaternion_inverts_quaternion_from_euler(rng: np.random.Generator) -> None:
    euler = np.column_stack([rng.uniform(-3.1, 3.1, 500), rng.uniform(-1.5, 1.5, 500), rng.uniform(-3.1, 3.1, 500)])
    quaternions = frames.quaternion_from_euler(euler)
    np.testing.assert_allclose(frames.euler_from_quaternion(quaternions), euler, atol=1e-9)
    # Scaled and sign-flipped quaternions are the same attitude.
    np.testing.assert_allclose(frames.euler_from_quaternion(-3.0 * quaternions), euler, atol=1e-9)
    # A NED quaternion on the wire → the seed's angles, as the Euler route does.
    ned = frames.quaternion_seed_to_ned(quaternions[:20])
    np.testing.assert_allclose(
        frames.euler_from_quaternion(frames.quaternion_ned_to_seed(ned)),
        frames.euler_ned_to_seed(frames.euler_seed_to_ned(euler[:20])),
        atol=1e-9,
    )
