"""The baseline cascaded controller (autopilot/cascade.py; docs/control.md, "The baseline controller"): tuned to the
FL law's bandwidths, it flies every catalog gait on the seed's circle and refuses nothing the FL law accepts."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.cascade import (
    CLIMB_PI_ZERO_RAD_S,
    PI_DAMPING_FLOOR,
    RATE_PI_ZERO_RAD_S,
    VELOCITY_PI_ZERO_RAD_S,
    cascade_gains,
    cascade_polynomials,
)
from autopilot.controller import Autopilot, ControlChoice
from autopilot.gains import control_spec
from autopilot.gaits import load_gait
from autopilot.navigation import NavigationState
from autopilot.setpoint import SETPOINT_SIZE
from autopilot.singularity import flying_scale
from autopilot.vehicle_parameters import SEED
from sitl.closed_loop import FlightConfig, fly

OFF = control_spec("pd", "off")
ON = control_spec("pd", "on")


def _damping(poly: np.ndarray) -> float:
    roots = np.roots(poly)
    pairs = [r for r in roots if abs(r.imag) > 1e-9]
    return min((-r.real / abs(r) for r in pairs), default=1.0)


def test_without_integrals_the_cascade_has_the_fl_laws_poles() -> None:
    polys = cascade_polynomials(cascade_gains(OFF))
    np.testing.assert_allclose(polys.attitude, np.poly(OFF.attitude_poles_rad_s), rtol=1e-12)
    np.testing.assert_allclose(polys.horizontal, np.poly(OFF.position_poles_rad_s), rtol=1e-12)
    gains = cascade_gains(OFF)
    assert (gains.motor_p, gains.rate_p, gains.attitude_p) == pytest.approx((36.0, 428 / 36, 1680 / 428))
    assert gains.rate_i == gains.climb_i == gains.velocity_i == 0.0
    # The vertical loop shares the ESC: its two lower coefficients are the FL altitude chain's.
    np.testing.assert_allclose(polys.vertical[2:], np.poly(OFF.altitude_poles_rad_s)[2:], rtol=1e-12)


def test_the_pi_zeros_are_the_fastest_that_keep_the_damping() -> None:
    gains = cascade_gains(ON)
    assert gains.rate_i == pytest.approx(gains.rate_p * RATE_PI_ZERO_RAD_S)
    polys = cascade_polynomials(gains)
    for loop, zero in (
        ("attitude", RATE_PI_ZERO_RAD_S),
        ("vertical", CLIMB_PI_ZERO_RAD_S),
        ("horizontal", VELOCITY_PI_ZERO_RAD_S),
    ):
        assert _damping(getattr(polys, loop)) >= PI_DAMPING_FLOOR, loop
        faster = cascade_gains(ON)
        bump = {
            "attitude": {"rate_i": faster.rate_p * (zero + 0.05)},
            "vertical": {"climb_i": faster.climb_p * (zero + 0.05)},
            "horizontal": {"velocity_i": faster.velocity_p * (zero + 0.05)},
        }[loop]
        assert _damping(getattr(cascade_polynomials(faster._replace(**bump)), loop)) < PI_DAMPING_FLOOR, loop
        assert np.all(np.roots(getattr(polys, loop)).real < 0.0)
    # docs/control.md's table
    np.testing.assert_allclose(
        np.sort_complex(np.roots(polys.attitude)), [-22.09, -5.83 - 7.77j, -5.83 + 7.77j, -2.26], atol=0.01
    )


# Sup error [m] of the seed's circle over 60 s (T = 1 s, exact law, modified decoupler for FL), ideal world:
# (gait, cascade without / with integrals). docs/reproduction.md, "Disturbance rejection" compares them with FL.
CIRCLE = {
    "fixed:0,0,0,0": (0.000423143, 3.36235e-05),
    "trot": (0.172172, 0.182218),
    "walk": (0.0479495, 0.0309737),
    "run": (0.0489097, 0.0423862),
    "transverse_gallop": (0.0296018, 0.0222333),
    "rotary_gallop": (0.00940698, 0.00574898),
    "pace": (0.00578383, 0.0055384),
    "bound": (0.00548062, 0.00597725),
}


@pytest.mark.parametrize("name", list(CIRCLE))
def test_the_cascade_tracks_the_seeds_circle_with_every_catalog_gait(name: str) -> None:
    gait = load_gait(name)
    gait = gait.with_scale(1 if name.startswith("fixed") else flying_scale(gait))
    for spec, expected in zip((OFF, ON), CIRCLE[name]):
        flight = fly(
            gait, "circle", FlightConfig(choice=ControlChoice(controller="cascade"), duration_s=60.0, spec=spec)
        )
        assert flight.metrics.sup_error_m == pytest.approx(expected, rel=1e-4), spec
        assert flight.singular_events == flight.non_finite_events == flight.rotor_saturated_steps == 0


def test_the_cascade_refuses_nothing_the_fl_law_accepts() -> None:
    """Every catalog gait and both laws and decouplers build; a non-finite setpoint is refused, counted and the last
    valid one flown, as by the FL law; the output is finite."""
    speed = SEED.hover_rotor_speed_rad_s()
    nav = NavigationState(np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), speed * np.array([-1.0, 1.0, -1.0, 1.0]))
    for name in ("trot", "walk", "run", "transverse_gallop", "rotary_gallop", "pace", "bound"):
        gait = load_gait(name)
        for law in ("exact", "paper"):
            for decoupler in ("modified", "conventional"):
                pilots = [
                    Autopilot(gait, law, decoupler, spec=ON, controller=controller) for controller in ("fl", "cascade")
                ]
                for pilot in pilots:
                    bad = np.full(SETPOINT_SIZE, math.nan)
                    out = pilot.update(nav, bad, 0.0)
                    assert pilot.refused_setpoints == 1 and np.all(np.isfinite(out.rotor_accel_rad_s2))
    with pytest.raises(ValueError, match="unknown controller 'pid'"):
        Autopilot(load_gait("walk"), controller="pid")
