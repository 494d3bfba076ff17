"""The autopilot's middle stages without a flight: the position loop's norm limit and integral freeze, the desired
attitude's tilt limit and the setpoint guard (autopilot.controller), called as the compiled loop calls them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.controller import (
    COUNT_REFUSED_SETPOINT,
    COUNT_TILT_LIMITED,
    accept_setpoint,
    autopilot_config,
    new_memory,
    new_workspace,
)
from autopilot.controllers.fl import desired_attitude, horizontal_acceleration
from autopilot.feedback_linearization import CH_PITCH, CH_ROLL
from autopilot.gains import SEED_CONTROL, design_gains
from autopilot.gaits import load_gait
from autopilot.navigation import NavigationState
from autopilot.setpoint import SETPOINT_AX, SETPOINT_SIZE, SETPOINT_X, SETPOINT_Y, SETPOINT_Z

PID = SEED_CONTROL._replace(position_poles_rad_s=(-1.0, -1.5, -2.0), max_horizontal_accel_m_s2=2.0)


def _nav(x: float = 0.0, y: float = 0.0) -> np.ndarray:
    return NavigationState(
        np.array([x, y, 5.0]), np.zeros(3), np.eye(3), np.zeros(3), np.array([-361.0, 361.0, -361.0, 361.0])
    ).to_array()


def _setpoint(x: float = 0.0, y: float = 0.0, ax: float = 0.0) -> np.ndarray:
    sp = np.zeros(SETPOINT_SIZE)
    sp[SETPOINT_X], sp[SETPOINT_Y], sp[SETPOINT_Z], sp[SETPOINT_AX] = x, y, 5.0, ax
    return sp


def test_position_loop_is_pd_plus_feedforward_below_the_limit() -> None:
    gains = design_gains(SEED_CONTROL)  # k_p = 3, k_d = 3.5
    memory = new_memory(np.zeros(SETPOINT_SIZE)).control  # fl's own memory
    ax, ay = horizontal_acceleration(gains, memory, _nav(x=0.1), _setpoint(ax=0.2), 1e-3)
    assert ax == pytest.approx(0.2 - 3.0 * 0.1) and ay == 0.0


def test_position_loop_limits_the_norm_and_keeps_the_direction() -> None:
    gains = design_gains(SEED_CONTROL._replace(max_horizontal_accel_m_s2=2.0))
    memory = new_memory(np.zeros(SETPOINT_SIZE)).control  # fl's own memory
    ax, ay = horizontal_acceleration(gains, memory, _nav(), _setpoint(x=3.0, y=4.0), 1e-3)
    assert math.hypot(ax, ay) == pytest.approx(2.0)
    assert math.atan2(ay, ax) == pytest.approx(math.atan2(4.0, 3.0))


def test_position_integral_grows_below_the_limit_and_freezes_at_it() -> None:
    gains = design_gains(PID)
    assert gains.position_integral
    memory = new_memory(np.zeros(SETPOINT_SIZE)).control  # fl's own memory
    for _ in range(100):  # 0.1 m error, well inside the limit: the integral accumulates 0.1 m · 0.1 s
        horizontal_acceleration(gains, memory, _nav(), _setpoint(x=0.1), 1e-3)
    assert memory.position_integral[0] == pytest.approx(0.01) and memory.position_integral[1] == 0.0
    frozen = memory.position_integral.copy()
    for _ in range(100):  # 10 m error: the command is limited, the integral does not wind up
        ax, _ = horizontal_acceleration(gains, memory, _nav(), _setpoint(x=10.0), 1e-3)
        assert ax == pytest.approx(2.0)
    np.testing.assert_array_equal(memory.position_integral, frozen)


def test_tilt_limit_clamps_zeroes_the_derivatives_and_counts() -> None:
    config = autopilot_config(load_gait("trot"), decoupler="conventional")
    memory = new_memory(np.zeros(SETPOINT_SIZE), config)
    work = new_workspace(config)
    own, scratch = memory.control, work.control  # fl's own memory and scratch
    limit = config.gains.max_tilt_rad
    own.filter_state[CH_ROLL, 0] = 2.0 * limit  # a filtered roll command beyond the limit, still rising
    own.filter_state[CH_ROLL, 1] = 1.0
    own.filter_state[CH_PITCH, 0] = 0.5 * limit  # pitch inside it
    own.filter_state[CH_PITCH, 1] = 0.3
    desired = scratch.desired
    desired_attitude(
        config.control.command_filter,
        config.control.feedforward,
        False,
        limit,
        own.filter_state,
        memory.counters,
        2.0 * limit,
        0.5 * limit,
        0.0,
        scratch.filtered,
        scratch.feedforward,
        desired,
    )
    assert desired[0, 0] == limit and np.all(desired[1:4, 0] == 0.0)
    assert desired[0, 1] == pytest.approx(0.5 * limit) and desired[1, 1] == pytest.approx(0.3)
    assert memory.counters[COUNT_TILT_LIMITED] == 1
    own.filter_state[CH_ROLL, 0] = -3.0 * limit
    desired_attitude(
        config.control.command_filter,
        config.control.feedforward,
        False,
        limit,
        own.filter_state,
        memory.counters,
        -3.0 * limit,
        0.0,
        0.0,
        scratch.filtered,
        scratch.feedforward,
        desired,
    )
    assert desired[0, 0] == -limit and memory.counters[COUNT_TILT_LIMITED] == 2


def test_setpoint_guard_keeps_the_last_valid_setpoint() -> None:
    memory = new_memory(np.zeros(SETPOINT_SIZE))
    good = _setpoint(x=1.0)
    assert accept_setpoint(memory, good)
    np.testing.assert_array_equal(memory.last_setpoint, good)
    bad = good.copy()
    bad[4] = math.inf
    assert not accept_setpoint(memory, bad)
    np.testing.assert_array_equal(memory.last_setpoint, good)
    assert memory.counters[COUNT_REFUSED_SETPOINT] == 1
