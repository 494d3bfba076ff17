"""F(α) and τ(α) of eqs. (3), (5) against the rotor geometry of docs/model.md §2."""

from __future__ import annotations

import math

import numpy as np

from autopilot.airframe import (
    ROTOR_SPIN_SIGN,
    effectiveness,
    rotor_speed_from_thrust_vector,
)
from autopilot.vehicle_parameters import SEED


def _rx(a: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def _rz(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def test_matrices_follow_from_the_rotor_geometry(rng: np.random.Generator) -> None:
    """Rotor i: frame Rz((i−1)π/2)·Rx(αᵢ) at rᵢ = Rz((i−1)π/2)(L, 0, 0); thrust K_f |wᵢ| along its z axis;
    reaction torque opposite to the spin, K_m wᵢ about its z axis."""
    kappa = SEED.drag_coefficient_nm_s2 / SEED.thrust_coefficient_n_s2
    for _ in range(100):
        tilt = rng.uniform(-1.5, 1.5, size=4)
        force, torque = effectiveness(tilt, SEED)
        for i in range(4):
            arm = _rz(i * math.pi / 2)
            rotor_axis = arm @ _rx(tilt[i]) @ np.array([0.0, 0.0, 1.0])
            position = arm @ np.array([SEED.arm_length_m, 0.0, 0.0])
            # w has the sign of the rotor, so the column is sign · K_f · axis (thrust always along +axis).
            column_force = ROTOR_SPIN_SIGN[i] * SEED.thrust_coefficient_n_s2 * rotor_axis
            np.testing.assert_allclose(force[:, i], column_force, atol=1e-20)
            column_torque = np.cross(position, column_force) - ROTOR_SPIN_SIGN[i] * kappa * column_force
            np.testing.assert_allclose(torque[:, i], column_torque, atol=1e-20)


def test_untilted_vehicle_is_an_ordinary_quadrotor() -> None:
    force, torque = effectiveness(np.zeros(4), SEED)
    w = (SEED.hover_rotor_speed_rad_s() * ROTOR_SPIN_SIGN) ** 2 * ROTOR_SPIN_SIGN
    np.testing.assert_allclose(force @ w, [0.0, 0.0, SEED.mass_kg * SEED.gravity_m_s2], rtol=1e-15)
    np.testing.assert_allclose(torque @ w, [0.0, 0.0, 0.0], atol=1e-18)


def test_rotor_speed_from_thrust_vector_inverts_w() -> None:
    speed = np.array([-300.0, 420.0, -55.0, 1.0])
    np.testing.assert_allclose(rotor_speed_from_thrust_vector(speed * np.abs(speed)), speed, rtol=1e-15)
