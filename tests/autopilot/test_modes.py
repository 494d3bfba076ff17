"""The mode logic and the parameter table, without a process or a socket."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.modes import Mode, ModeLogic, Motors
from autopilot.parameter_table import DEFINITIONS, ParameterError, build_configuration, check_value, default_values
from autopilot.setpoint import SETPOINT_SIZE

HOME = np.zeros(3)


def test_arming_takeoff_and_landing_sequence() -> None:
    logic = ModeLogic()
    assert logic.update(0.0, HOME, True, 0.0).motors == Motors.DISARMED
    assert logic.arm(0.0, ["gait singular"]) == "PreArm: gait singular"
    assert logic.arm(0.0, []) is None and logic.armed
    assert logic.update(0.1, HOME, True, 0.0).motors == Motors.IDLE
    assert logic.takeoff(5.0, 0.2, HOME) == "Takeoff: not in GUIDED"
    assert logic.set_mode(Mode.GUIDED, 0.2, HOME) is None
    assert logic.takeoff(500.0, 0.2, HOME).startswith("Takeoff: altitude")
    assert logic.takeoff(5.0, 0.3, HOME) is None
    command = logic.update(1.3, HOME, False, 0.0)
    assert command.motors == Motors.FLYING and command.target[5] == 1.0  # climbing at 1 m/s
    command = logic.update(5.4, np.array([0.0, 0.0, 5.0]), False, 0.0)
    assert command.target[2] == 5.0 and command.target[5] == 0.0 and "Takeoff complete" in logic.events
    assert logic.disarm() == "Disarm: vehicle is flying (use force)"
    assert logic.land(6.0, np.array([1.0, 2.0, 5.0])) is None
    command = logic.update(7.0, np.array([1.0, 2.0, 4.5]), False, 0.0)
    assert command.target[5] == -0.5 and list(command.target[0:2]) == [1.0, 2.0]
    assert logic.update(20.0, np.array([1.0, 2.0, 0.0]), True, 0.0).motors == Motors.DISARMED
    assert not logic.armed and "Land complete, disarming" in logic.events


def test_failsafes() -> None:
    logic = ModeLogic(gcs_timeout_s=2.0, target_timeout_s=1.0)
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    logic.arm(0.0, [])
    logic.takeoff(2.0, 0.0, HOME)
    target = np.zeros(SETPOINT_SIZE)
    target[3] = 1.0  # a velocity target
    assert logic.set_target(target, True, 1.0) is None
    logic.update(1.5, HOME, False, 0.0)
    assert logic.mode == Mode.GUIDED
    logic.update(2.1, HOME, False, 0.0)
    assert logic.mode == Mode.BRAKE and any("stale" in e for e in logic.events)
    logic.set_mode(Mode.GUIDED, 2.2, HOME)
    logic.update(2.3, HOME, False, gcs_silent_s=2.5)
    assert logic.mode == Mode.LAND and any("GCS link lost" in e for e in logic.events)


def test_targets_are_refused_outside_guided_flight_and_when_not_finite() -> None:
    logic = ModeLogic()
    target = np.zeros(SETPOINT_SIZE)
    assert logic.set_target(target, False, 0.0) == "target ignored: not in GUIDED"
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    assert logic.set_target(target, False, 0.0).startswith("target ignored: not flying")
    logic.arm(0.0, [])
    logic.takeoff(2.0, 0.0, HOME)
    target[1] = math.nan
    assert logic.set_target(target, False, 0.1) == "target refused: not finite"
    assert logic.set_mode(99, 0.1, HOME) == "Mode 99 not supported"


def test_jerk_estimate_from_consecutive_targets() -> None:
    logic = ModeLogic()
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    logic.arm(0.0, [])
    logic.takeoff(2.0, 0.0, HOME)
    first, second = np.zeros(SETPOINT_SIZE), np.zeros(SETPOINT_SIZE)
    first[6], second[6] = 0.10, 0.12
    logic.set_target(first, True, 1.0)
    logic.set_target(second, True, 1.05)
    command = logic.update(1.06, HOME, False, 0.0)
    assert command.target_jerk[0] == pytest.approx(0.4)
    step = np.zeros(SETPOINT_SIZE)
    step[6] = 3.0  # a step in acceleration is not a jerk
    logic.set_target(step, True, 1.10)
    assert np.all(logic.update(1.11, HOME, False, 0.0).target_jerk == 0.0)


def test_parameter_table() -> None:
    values = default_values()
    assert len(values) == len(DEFINITIONS) and values["GAIT_TYPE"] == 1
    configuration = build_configuration(values)
    assert configuration.gait.name == "walk" and configuration.gait.scale == 3
    assert configuration.law == "exact" and configuration.decoupler == "modified"
    assert configuration.spec.attitude_poles_rad_s == (-10.0, -12.0, -14.0)
    assert build_configuration({**values, "GAIT_TYPE": 0, "FL_LAW": 0}).gait.name == "trot"
    for name, value, reason in [("NOPE", 1.0, "unknown parameter"), ("GAIT_TYPE", 1.5, "must be an integer"),
                                ("LAND_SPEED", 99.0, "must be in"), ("GAIT_PERIOD", math.inf, "finite")]:
        with pytest.raises(ParameterError, match=reason):
            check_value(name, value)
    with pytest.raises(ParameterError, match="IDLE_SPEED must be above"):
        build_configuration({**values, "IDLE_SPEED": 20.0})
