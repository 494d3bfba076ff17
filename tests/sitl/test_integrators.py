"""ode3 and RK4 against a DOP853 reference on a 10 s open-loop manoeuvre with time-varying tilt."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.vehicle_parameters import SEED
from sitl.physics import FREE_FLIGHT, POSITION, ROTATION, ROTOR_SPEED
from sitl.reference_solution import CHECK_MANOEUVRE, fly_manoeuvre, solve_reference


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    return solve_reference(CHECK_MANOEUVRE, SEED, FREE_FLIGHT)


def _position_error(method: str, step_s: float, reference: np.ndarray) -> float:
    flight = fly_manoeuvre(CHECK_MANOEUVRE, SEED, FREE_FLIGHT, method, step_s)
    assert flight.flags == 0  # no saturation, no ground: the comparison is of the smooth ODE
    return float(np.linalg.norm(flight.final.position_m - reference[:3]))


def test_ode3_is_third_order(reference: np.ndarray) -> None:
    errors = [_position_error("ode3", h, reference) for h in (4e-3, 2e-3, 1e-3)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    print(f"ode3 position error at 4, 2, 1 ms: {errors}; ratios {ratios}")
    for ratio in ratios:
        assert 7.0 < ratio < 9.0
    assert errors[2] < 2e-5  # 5.1e-6 m measured at 1 ms, after a 350 m open-loop flight


def test_rk4_is_fourth_order(reference: np.ndarray) -> None:
    # At 1 ms RK4 reaches the reference's own error (rtol 1e-10 of ~350 m), so compare the two coarser steps.
    errors = [_position_error("rk4", h, reference) for h in (8e-3, 4e-3)]
    ratio = errors[0] / errors[1]
    print(f"rk4 position error at 8, 4 ms: {errors}; ratio {ratio}")
    assert 13.0 < ratio < 19.0


def test_the_manoeuvre_is_not_trivial(reference: np.ndarray) -> None:
    # It moves, turns and changes the rotor speeds, so the comparison exercises every part of the state.
    assert np.linalg.norm(reference[POSITION]) > 10.0
    assert np.max(np.abs(reference[ROTATION] - np.eye(3).reshape(9))) > 0.5
    assert np.all(np.abs(reference[ROTOR_SPEED] - CHECK_MANOEUVRE.initial_state.rotor_speed_rad_s) > 20.0)
