"""Motor-lag compensation (autopilot.motor_lag): the ESC command c = ϖ + τ̂ U within the speed limits, nothing
without a lag, and in flight a 9-inch rotor's motor (60 ms, 3000 rad/s²) that flies near the lag-free one and, left
uncompensated, loses the vehicle."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.gaits import load_gait
from autopilot.motor_lag import compensate_motor_lag
from autopilot.vehicle_parameters import SEED
from sitl.closed_loop import FlightConfig, fly
from sitl.world.profile import profile_from_dict
from tests.examples import examples

STEP_S = 1e-3
HOVER = SEED.hover_rotor_speed_rad_s()

finite = st.floats(-1e5, 1e5, allow_nan=False)


@given(st.lists(finite, min_size=4, max_size=4), st.lists(st.floats(0.0, 1000.0), min_size=4, max_size=4))
@settings(max_examples=examples(100), deadline=None)
def test_without_a_lag_the_command_is_the_law_s_bit_for_bit(accel, speed) -> None:
    rotor_accel = np.array(accel)
    before = rotor_accel.copy()
    compensate_motor_lag(0.0, STEP_S, np.array(speed) * ROTOR_SPIN_SIGN, np.zeros(4), SEED, rotor_accel)
    assert np.array_equal(rotor_accel, before)


@given(
    st.lists(finite, min_size=4, max_size=4),
    st.lists(st.floats(30.0, 1000.0), min_size=4, max_size=4),
    st.lists(st.floats(30.0, 1000.0), min_size=4, max_size=4),
    st.floats(0.001, 0.5),
)
@settings(max_examples=examples(200), deadline=None)
def test_the_command_reached_is_speed_plus_lag_times_u_within_the_limits(accel, speed, last, tau) -> None:
    speed = np.array(speed) * ROTOR_SPIN_SIGN
    last = np.array(last) * ROTOR_SPIN_SIGN
    law = np.array(accel)
    rate = law.copy()
    compensate_motor_lag(tau, STEP_S, speed, last, SEED, rate)
    reached = (last + rate * STEP_S) * ROTOR_SPIN_SIGN
    wanted = np.clip((speed + tau * law) * ROTOR_SPIN_SIGN, SEED.rotor_speed_min_rad_s, SEED.rotor_speed_max_rad_s)
    np.testing.assert_allclose(reached, wanted, rtol=1e-12, atol=1e-9)


def _lagged_world(compensated: bool) -> dict:
    world = {
        "name": "lagged motor",
        "servo": {"time_constant_s": 0.02, "rate_limit_rad_s": 8.7, "min_rad": -1.0472, "max_rad": 1.0472},
        "motor": {"time_constant_s": 0.06, "max_accel_rad_s2": 3000.0},
    }
    if not compensated:
        world["mismatch"] = {"motor_time_constant": -1.0}
    return world


@pytest.fixture(scope="module")
def flights() -> dict[str, float]:
    """Sup error [m] of the walk at T = 1 s on the circle (the analysis scale), 40 s, modified decoupler."""
    gait = load_gait("walk").with_period(1.0).with_scale(3)
    out = {}
    for name, world in (
        ("servo only", {"name": "servo only", "servo": _lagged_world(True)["servo"]}),
        ("compensated", _lagged_world(True)),
        ("uncompensated", _lagged_world(False)),
    ):
        out[name] = fly(
            gait, "circle", FlightConfig(world=profile_from_dict(world, name), duration_s=40.0)
        ).metrics.sup_error_m
    return out


def test_a_compensated_lagged_motor_flies_near_the_lag_free_one(flights) -> None:
    """Measured: 2.8 mm lag-free, 8.6 mm compensated (the limit of 3000 rad/s² never binds)."""
    assert flights["servo only"] < 0.004
    assert flights["compensated"] < 0.01


def test_the_same_motor_uncompensated_loses_the_vehicle(flights) -> None:
    """Measured: diverged (6420 m): the law's U, integrated to the ESC command, runs ahead of a rotor held at its
    acceleration limit."""
    assert not flights["uncompensated"] < 10.0
