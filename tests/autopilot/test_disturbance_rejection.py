"""Disturbance rejection (docs/control.md, "Disturbance rejection"): the augmented chains place their poles, the
integrals do not wind up, and a vehicle pushed by what the model does not know (a centre-of-gravity offset, model
errors, a rotor that loses thrust, the realistic world) holds its target."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from autopilot.controller import Autopilot, ControlChoice
from autopilot.feedback_linearization import CH_Z
from autopilot.gains import (
    ALTITUDE_INTEGRAL_POLE_RAD_S,
    ATTITUDE_INTEGRAL_POLE_RAD_S,
    GAIN_D,
    GAIN_I,
    GAIN_K0,
    GAIN_K1,
    GAIN_K2,
    GAIN_P,
    SEED_CONTROL,
    chain_of_integrators,
    control_spec,
    design_gains,
)
from autopilot.gaits import load_gait
from autopilot.navigation import NavigationState
from autopilot.setpoint import SETPOINT_SIZE, SETPOINT_Z
from autopilot.vehicle_parameters import SEED
from sitl.closed_loop import FlightConfig, fly
from sitl.world import load_world
from tests.uncompiled import run_uncompiled

ON = control_spec("pd", "on")
OFF = control_spec("pd", "off")
HOVER = load_gait("fixed:0,0,0,0")


def _world(tmp_path: Path, text: str) -> object:
    path = tmp_path / "world.toml"
    path.write_text('name = "test"\ndescription = "a test world"\n' + text)
    return load_world(str(path))


def _closed_loop_poles(gains: np.ndarray) -> np.ndarray:
    """Eigenvalues of the chain of len(gains) integrators closed by u = −gains·x (state lowest derivative first)."""
    a, b = chain_of_integrators(gains.size)
    return np.sort_complex(np.linalg.eigvals(a - b @ gains.reshape(1, -1)))


def test_each_augmented_chain_places_its_poles() -> None:
    gains = design_gains(ON)
    assert gains.output_integral_on
    attitude = np.array([gains.output_integral[0], *gains.attitude])
    altitude = np.array([gains.output_integral[CH_Z], *gains.altitude])
    position = gains.position[[GAIN_I, GAIN_P, GAIN_D]]
    for chain, poles in (
        (attitude, ON.attitude_poles_rad_s),
        (altitude, ON.altitude_poles_rad_s),
        (position, ON.position_poles_rad_s),
    ):
        np.testing.assert_allclose(_closed_loop_poles(chain), np.sort_complex(np.array(poles, complex)), atol=1e-9)
        # s⁴ + k₂ s³ + k₁ s² + k₀ s + k_I (and s³ + k_d s² + k_p s + k_i) is the placed polynomial.
        np.testing.assert_allclose(np.r_[1.0, chain[::-1]], np.real(np.poly(poles)), rtol=1e-12)
    assert ON.attitude_poles_rad_s[3] == ATTITUDE_INTEGRAL_POLE_RAD_S
    assert ON.altitude_poles_rad_s[3] == ALTITUDE_INTEGRAL_POLE_RAD_S
    # (s+4)(s+10)(s+12)(s+14): k_I = 6720, k₀ = 3392, k₁ = 572, k₂ = 40.
    assert gains.output_integral[0] == pytest.approx(6720.0)
    assert gains.attitude[[GAIN_K0, GAIN_K1, GAIN_K2]] == pytest.approx([3392.0, 572.0, 40.0])
    off = design_gains(OFF)
    assert not off.output_integral_on and np.all(off.output_integral == 0.0)
    assert off.attitude == pytest.approx([1680.0, 428.0, 36.0])  # the seed's chain, untouched


def test_specs_name_what_they_are() -> None:
    assert control_spec("pd", "off") == SEED_CONTROL
    assert control_spec("pid", "on") == ON
    with pytest.raises(ValueError, match="unknown disturbance rejection 'maybe'"):
        control_spec("pd", "maybe")
    with pytest.raises(ValueError, match="same number of poles"):
        design_gains(SEED_CONTROL._replace(attitude_poles_rad_s=(-10.0, -12.0, -14.0, -4.0)))


def _hover_nav(z_m: float = 0.0) -> NavigationState:
    speed = SEED.hover_rotor_speed_rad_s()
    return NavigationState(
        np.array([0.0, 0.0, z_m]), np.zeros(3), np.eye(3), np.zeros(3), speed * np.array([-1.0, 1.0, -1.0, 1.0])
    )


def test_the_integral_integrates_a_small_error_and_freezes_while_u_is_clipped() -> None:
    setpoint = np.zeros(SETPOINT_SIZE)
    small = Autopilot(HOVER, spec=ON)
    for _ in range(100):
        small.update(_hover_nav(-0.01), setpoint, 0.0)  # 1 cm low, U far inside its limit
    assert small.memory.output_integral[CH_Z] == pytest.approx(100 * 0.01 * 1e-3, rel=1e-12)
    assert small.clipped_events == 0
    far = Autopilot(HOVER, spec=ON)
    setpoint[SETPOINT_Z] = 50.0  # 50 m above: U saturates on every tick
    for _ in range(100):
        far.update(_hover_nav(), setpoint, 0.0)
    assert far.clipped_events == 100 and np.all(far.memory.output_integral == 0.0)


def test_a_saturated_flight_does_not_wind_the_integrals_up(tmp_path: Path) -> None:
    """A payload the rotors cannot lift (1.75 kg on 0.43 kg) for 5 s, then dropped: while a rotor sits at its speed
    limit nothing integrates; the altitude integral never leaves its bound; the recovery overshoots no more than
    1.3 times the seed's law (no integral) does: the overshoot is the linear altitude law's under clipped U."""
    world = _world(
        tmp_path,
        "[[failure]]\ntime_s = 3.0\nkind = 'payload'\nmass_kg = 1.75\n"
        "[[failure]]\ntime_s = 8.0\nkind = 'payload'\nmass_kg = -1.75\n",
    )
    flights = {
        r: fly(
            HOVER, "hover", FlightConfig(world=world, duration_s=20.0, spec=control_spec("pd", r), log_rate_hz=1000.0)
        )
        for r in ("off", "on")
    }
    on = flights["on"]
    limit = design_gains(ON).output_integral_limit
    assert np.all(np.abs(on.log.integral) <= limit + 1e-15)
    speed = np.abs(on.log.rotor_speed_rad_s)
    at_limit = np.any(speed >= SEED.rotor_speed_max_rad_s * (1 - 1e-3), axis=1)
    assert at_limit.sum() > 3000  # it did saturate, for seconds
    # Row k: the state before tick k and the integral after it; a rotor at its limit at tick k leaves it unchanged.
    rows = np.flatnonzero(at_limit[1:]) + 1
    np.testing.assert_array_equal(on.log.integral[rows], on.log.integral[rows - 1])
    overshoot = {r: f.log.position_m[f.log.time_s > 8.0, 2].max() for r, f in flights.items()}
    assert overshoot["on"] <= 1.3 * overshoot["off"], overshoot
    assert np.linalg.norm(on.final.position_m) < 1e-3


def test_a_centre_of_gravity_offset_is_held_level_and_on_target(tmp_path: Path) -> None:
    """docs/reproduction.md, "Disturbance rejection": without the integrals the commanded attitude sits 0.19 rad
    from level and the vehicle 0.63 m from its target; with them both vanish."""
    world = _world(tmp_path, "[mismatch]\ncog_offset_m = [0.005, -0.003, 0.0]\n")
    off = fly(HOVER, "hover", FlightConfig(world=world, duration_s=30.0, spec=OFF))
    on = fly(HOVER, "hover", FlightConfig(world=world, duration_s=30.0, spec=ON))
    assert off.outcome().attitude_error_rms_rad == pytest.approx(0.1930, abs=5e-4)
    assert off.metrics.sup_error_m == pytest.approx(0.6305, abs=5e-4)
    assert on.outcome().attitude_error_rms_rad <= 1e-6  # the floor: 0.01 rad
    assert on.metrics.sup_error_m <= 1e-5  # the floor: 0.05 m


@pytest.mark.parametrize(
    ("mismatch", "offset_off"),
    [
        ("mass = 0.10", 0.0445),
        ("thrust_coefficient = -0.05", 0.0245),
        ("inertia = -0.10", 0.0),
        ("drag_torque_coefficient = 0.10", 0.0),
    ],
)
def test_model_errors_leave_no_steady_offset(tmp_path: Path, mismatch: str, offset_off: float) -> None:
    """One mismatch at a time, hovering with a rotor tilted 0.3 rad (so that the yaw drag and the inertia enter
    the trim): the seed's law settles off (in height for mass and K_f, in yaw for K_m); with the integrals nothing
    is left, in position or attitude."""
    world = _world(tmp_path, f"[mismatch]\n{mismatch}\n")
    gait = load_gait("fixed:17.19,0,0,0")
    off = fly(gait, "hover", FlightConfig(world=world, duration_s=40.0, spec=OFF))
    on = fly(gait, "hover", FlightConfig(world=world, duration_s=40.0, spec=ON))
    assert abs(off.final.position_m[2]) == pytest.approx(offset_off, abs=1e-3)
    assert on.metrics.sup_error_m < 1e-6
    assert np.all(np.abs(on.final.euler_rad() - on.log.desired_rpy_rad[-1]) < 1e-6)
    if "drag" in mismatch:
        assert abs(off.final.euler_rad()[2]) > 1e-4 > abs(on.final.euler_rad()[2])  # the yaw offset, then none


def test_a_rotor_losing_a_fifth_of_its_thrust_is_recovered(tmp_path: Path) -> None:
    """Rotor 1 at 0.8 efficiency from 10 s (a step torque and a loss of lift): back within 0.05 m, and the time."""
    world = _world(tmp_path, "[[failure]]\ntime_s = 10.0\nkind = 'rotor_efficiency'\nrotor = 1\nfactor = 0.8\n")
    off = fly(HOVER, "hover", FlightConfig(world=world, duration_s=40.0, spec=OFF))
    on = fly(HOVER, "hover", FlightConfig(world=world, duration_s=40.0, spec=ON))
    assert off.metrics.sup_error_m > 1.0  # the seed's law settles over a metre away
    after = on.error_time_s >= 10.0
    peak = on.error_norm_m[after].max()
    outside = on.error_time_s[after][on.error_norm_m[after] > 0.05]
    recovery_s = outside[-1] - 10.0 if outside.size else 0.0
    print(f"rotor 1 at 0.8: peak {peak:.4f} m, back within 0.05 m after {recovery_s:.3f} s")
    assert peak == pytest.approx(0.1422, abs=2e-3)
    assert recovery_s == pytest.approx(3.30, abs=0.1)
    assert on.metrics.sup_error_m < 0.05 and np.linalg.norm(on.final.position_m) < 1e-6


def test_the_seeds_circle_in_the_realistic_world_tracks_within_three_decimetres() -> None:
    """The walk at T = 2 s on the circle, realistic world, truth navigation, modified decoupler: about 1 m
    without the integrals, 6 cm with them (0.22 m in the world before issue 28, with 2.8× its turbulence)."""
    gait = load_gait("walk").with_scale(3).with_period(2.0)
    world = load_world("realistic")
    off = fly(gait, "circle", FlightConfig(world=world, duration_s=60.0, spec=OFF))
    on = fly(gait, "circle", FlightConfig(world=world, duration_s=60.0, spec=ON))
    assert off.metrics.sup_error_m == pytest.approx(1.025, abs=0.01)
    assert on.metrics.sup_error_m == pytest.approx(0.0618, abs=0.002)
    assert on.metrics.sup_error_m <= 0.3


def rejecting_flights(_: None = None) -> list[list[float]]:
    """0.1 s in the realistic world with disturbance rejection on, by the FL law and by the cascade: the error norms,
    the integrators at every tick and the final state."""
    gait = load_gait("walk").with_scale(3)
    out = []
    for controller in ("fl", "cascade"):
        flight = fly(
            gait,
            "circle",
            FlightConfig(
                choice=ControlChoice(controller=controller),
                world=load_world("realistic"),
                duration_s=0.1,
                spec=ON,
                log_rate_hz=1000.0,
            ),
        )
        out += [flight.error_norm_m.tolist(), flight.log.integral.ravel().tolist(), flight.final.to_array().tolist()]
    return out


@pytest.mark.subprocess  # the NUMBA_DISABLE_JIT run is a child process
def test_rejection_and_the_cascade_agree_compiled_and_uncompiled() -> None:
    uncompiled = run_uncompiled(rejecting_flights)
    compiled = rejecting_flights()
    assert np.any(np.asarray(compiled[1]) != 0.0) and np.any(np.asarray(compiled[4]) != 0.0)  # the integrals act
    for got, expected in zip(compiled, uncompiled):
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
