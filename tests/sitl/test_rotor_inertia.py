"""The rotors' inertia in the plant (sitl.physics, docs/model.md §11): the spin-up reaction, the gyroscopic torque and
the tilt-rate torque, each against its formula with the rotor axis taken from eq. (3) (its tilt derivative by central
differences), and nothing at all with I_r = 0."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.airframe import ROTOR_SPIN_SIGN, force_matrix
from autopilot.vehicle_parameters import SEED
from sitl.physics import (
    BODY_RATE,
    FREE_FLIGHT,
    ROTOR_COMMAND,
    ROTOR_SPEED,
    STATE_SIZE,
    TILT,
    ideal_environment,
    state_derivative,
)
from sitl.plant import VehicleState
from sitl.world import IDEAL, WorldError, load_world
from sitl.world.profile import Motor, Servo, profile_from_dict
from sitl.world.runtime import World

I_R = 3.0e-5  # kg·m², about a 9-inch rotor's
INERTIA = np.array([SEED.inertia_xx_kg_m2, SEED.inertia_yy_kg_m2, SEED.inertia_zz_kg_m2])


def _axis(tilt: np.ndarray, i: int) -> np.ndarray:
    """Rotor i's spin axis zᵢ = σᵢ Fᵢ / K_f, from eq. (3)."""
    force = np.empty((3, 4))
    force_matrix(np.sin(tilt), np.cos(tilt), SEED, force)
    return ROTOR_SPIN_SIGN[i] * force[:, i] / SEED.thrust_coefficient_n_s2


def _axis_rate(tilt: np.ndarray, i: int, h: float = 1e-6) -> np.ndarray:
    up, down = tilt.copy(), tilt.copy()
    up[i] += h
    down[i] -= h
    return (_axis(up, i) - _axis(down, i)) / (2 * h)


def _state(body_rate, tilt, speed=None) -> np.ndarray:
    state = VehicleState.level(rotor_speed_rad_s=SEED.hover_rotor_speed_rad_s() * ROTOR_SPIN_SIGN).to_array()
    state[BODY_RATE] = body_rate
    state[TILT] = tilt
    if speed is not None:
        state[ROTOR_SPEED] = speed
    state[ROTOR_COMMAND] = state[ROTOR_SPEED]
    return state


def _body_accel(state, command, rotor_accel, options) -> np.ndarray:
    tilt = state[TILT]
    out = np.empty(STATE_SIZE)
    state_derivative(
        state,
        np.asarray(rotor_accel, dtype=np.float64),
        np.sin(tilt),
        np.cos(tilt),
        np.asarray(command, dtype=np.float64),
        SEED,
        options,
        ideal_environment(),
        np.empty((6, 4)),
        out,
    )
    return out


SERVO = FREE_FLIGHT._replace(servo_time_constant_s=0.05)


def _torque(state, command, rotor_accel, options=SERVO) -> tuple[np.ndarray, np.ndarray]:
    """(the body torque the rotor inertia adds, from the state derivative; the whole derivative with it)."""
    with_inertia = _body_accel(state, command, rotor_accel, options._replace(rotor_inertia_kg_m2=I_R))
    without = _body_accel(state, command, rotor_accel, options)
    return INERTIA * (with_inertia[BODY_RATE] - without[BODY_RATE]), with_inertia


def test_the_spin_up_reaction_is_minus_i_r_times_the_rotor_acceleration_along_its_axis() -> None:
    tilt = np.array([0.0, 0.3, 0.0, -0.2])
    state = _state([0.0, 0.0, 0.0], tilt)
    torque, _ = _torque(state, tilt, [0.0, 50.0, 0.0, 0.0])
    np.testing.assert_allclose(torque, -I_R * 50.0 * _axis(tilt, 1), rtol=1e-9, atol=1e-15)
    assert abs(torque[2]) > 1e-4  # mostly yaw: what the law, commanding ϖ̇, does not model


def test_the_gyroscopic_torque_is_minus_i_r_omega_cross_the_rotors_momentum() -> None:
    tilt = np.array([0.2, -0.1, 0.4, 0.0])
    omega = np.array([0.5, -0.3, 0.2])
    speed = np.array([-350.0, 370.0, -360.0, 340.0])
    state = _state(omega, tilt, speed)
    torque, _ = _torque(state, tilt, [0.0] * 4)
    momentum = sum(speed[i] * _axis(tilt, i) for i in range(4))
    np.testing.assert_allclose(torque, -I_R * np.cross(omega, momentum), rtol=1e-9, atol=1e-15)


def test_the_tilt_rate_torque_is_minus_i_r_speed_times_the_axis_rate() -> None:
    """A servo (τ = 50 ms) at 0.1 rad commanded to 0.3: α̇ = 4 rad/s; the axis turns at α̇ ∂z/∂α."""
    tilt = np.array([0.1, 0.0, 0.0, 0.0])
    state = _state([0.0, 0.0, 0.0], tilt)
    command = np.array([0.3, 0.0, 0.0, 0.0])
    torque, derivative = _torque(state, command, [0.0] * 4)
    assert derivative[TILT][0] == pytest.approx(4.0)
    expected = -I_R * state[ROTOR_SPEED][0] * 4.0 * _axis_rate(tilt, 0)
    np.testing.assert_allclose(torque, expected, rtol=1e-7, atol=1e-12)


def test_no_rotor_inertia_changes_nothing_bit_for_bit() -> None:
    tilt = np.array([0.2, -0.1, 0.4, 0.0])
    state = _state([0.5, -0.3, 0.2], np.array([0.1, 0.0, 0.3, 0.0]))
    a = _body_accel(state, tilt, [10.0, -20.0, 5.0, 0.0], SERVO)
    b = _body_accel(state, tilt, [10.0, -20.0, 5.0, 0.0], SERVO._replace(rotor_inertia_kg_m2=0.0))
    assert np.array_equal(a, b)


def test_a_profile_gives_the_plant_its_rotor_inertia_and_needs_servo_dynamics_for_it() -> None:
    world = replace(IDEAL, servo=Servo(0.02), motor=Motor(rotor_inertia_kg_m2=I_R))
    assert World(world).physics_options().rotor_inertia_kg_m2 == I_R
    assert load_world("ideal").motor.rotor_inertia_kg_m2 == 0.0
    with pytest.raises(WorldError, match=r"rotor_inertia_kg_m2 needs \[servo\] time_constant_s > 0"):
        profile_from_dict({"motor": {"rotor_inertia_kg_m2": I_R}}, "w.toml")
    assert math.isfinite(I_R)
