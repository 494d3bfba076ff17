"""Closed-loop flights in process: hover, the tilted equilibrium, tracking, guards and the flight log."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.controller import ControlChoice
from autopilot.gaits import load_gait
from autopilot.metrics import tracking_metrics
from autopilot.setpoint import SETPOINT_X
from autopilot.singularity import analyze_gait
from autopilot.vehicle_parameters import SEED
from sitl.closed_loop import FlightConfig, fly
from sitl.world import load_world
from tests.uncompiled import run_uncompiled


@pytest.mark.parametrize("law", ["exact", "paper"])
def test_hover_converges_from_the_seed_start(law: str) -> None:
    flight = fly(load_gait("fixed:0,0,0,0"), "hover", FlightConfig(choice=ControlChoice(law=law), duration_s=20.0))
    speed = np.abs(flight.final.rotor_speed_rad_s)
    assert np.all(np.abs(speed - 361.4) <= 1.0)
    assert np.all(np.abs(speed - SEED.hover_rotor_speed_rad_s()) < 1e-6)
    assert np.linalg.norm(flight.final.position_m) < 1e-9
    assert flight.log.position_m[:, 2].min() < -0.01  # it did drop first (300 rad/s lift 69 % of the weight)
    assert flight.singular_events == 0 and flight.rotor_saturated_steps == 0


def test_tilted_rotors_hold_position_only_with_the_modified_decoupler() -> None:
    """α = (0.3, 0, −0.3, 0): the exact equilibrium rolls to φ = atan(F_Y / F_Z) = −0.1466 rad. The modified
    decoupler (PD position loop, no integral) holds position there; the conventional one leaves an offset."""
    gait = load_gait("fixed:17.19,0,-17.19,0")
    modified = fly(gait, "hover", FlightConfig(choice=ControlChoice(decoupler="modified"), duration_s=30.0))
    conventional = fly(gait, "hover", FlightConfig(choice=ControlChoice(decoupler="conventional"), duration_s=30.0))
    for flight in (modified, conventional):
        assert flight.final.euler_rad()[0] == pytest.approx(-0.1466, abs=0.003)
    assert np.linalg.norm(modified.final.position_m) < 0.01
    assert modified.metrics.sup_error_m < 0.01
    # Conventional: the position loop itself must supply the roll, so it settles off target by a = g·tan φ / k_p.
    offset = np.linalg.norm(conventional.final.position_m)
    assert offset > 0.3
    assert conventional.final.position_m[1] == pytest.approx(-SEED.gravity_m_s2 * np.tan(0.1466) / 3.0, rel=0.02)


@pytest.mark.parametrize("reference", ["circle", "rectilinear"])
def test_walk_tracks_the_seed_references(reference: str) -> None:
    gait = load_gait("walk").with_scale(3).with_period(2.0)
    flight = fly(gait, reference, FlightConfig(duration_s=40.0))
    assert flight.metrics.sup_error_m < 0.005
    assert flight.singular_events == 0
    final_error = np.linalg.norm(flight.final.position_m - flight.log.setpoint_position_m[-1])
    assert final_error < 0.05


def test_a_singular_gait_trips_the_guard_and_the_state_stays_finite() -> None:
    flight = fly(load_gait("walk").with_scale(1), "hover", FlightConfig(duration_s=10.0))
    assert flight.singular_events > 0
    assert flight.ticks == 10_000  # the flight ran to the end: no step was rejected
    for name in ("position_m", "attitude_rpy_rad", "rotor_speed_rad_s", "rotor_accel_rad_s2", "decoupling_det"):
        assert np.all(np.isfinite(getattr(flight.log, name))), name
    speeds = np.abs(flight.log.rotor_speed_rad_s)
    assert speeds.min() >= SEED.rotor_speed_min_rad_s and speeds.max() <= SEED.rotor_speed_max_rad_s
    assert np.all(np.sign(flight.log.rotor_speed_rad_s) == np.array([-1.0, 1.0, -1.0, 1.0]))


def test_flight_log_layout_and_ground_start(tmp_path) -> None:
    flight = fly(load_gait("trot"), "hover", FlightConfig(duration_s=5.0, start="ground", log_rate_hz=50.0))
    log = flight.log
    assert log.time_s.shape == (250,) and np.allclose(np.diff(log.time_s), 0.02)
    assert log.position_m.shape == (250, 3) and log.tilt_rad.shape == (250, 4)
    assert log.position_m[0, 2] == 0.0 and log.setpoint_position_m[0, 2] == 1.0  # on the ground, asked to climb 1 m
    assert log.position_m[-1, 2] == pytest.approx(1.0, abs=0.05)
    np.testing.assert_allclose(log.position_error_m, np.linalg.norm(log.position_m - log.setpoint_position_m, axis=1))
    # Near level, P stays inside the range the gait analysis finds at φ = θ = 0 (3.14 … 4 for the trot).
    level = analyze_gait(load_gait("trot"))
    assert np.all(log.det_polynomial[100:] > level.level_det_min - 0.1)
    assert np.all(log.det_polynomial[100:] < level.level_det_max + 0.1)
    csv = tmp_path / "flight.csv"
    log.to_csv(str(csv))
    header = csv.read_text().splitlines()[0].split(",")
    assert header[0] == "time_s" and "rotor_speed_rad_s[1]" in header and header[-1] == "position_error_m"
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape == (250, len(header))


def test_tracking_metric_is_the_sup_over_the_last_half() -> None:
    time = np.linspace(0.0, 120.0, 120_001)
    error = np.where(time < 60.0, 5.0, 0.1) + 0.01 * np.sin(time)
    metrics = tracking_metrics(time, error)
    assert metrics.window_start_s == 60.0
    assert metrics.sup_error_m == pytest.approx(0.11, abs=1e-4)
    assert metrics.rms_error_m == pytest.approx(np.sqrt(0.1**2 + 0.5 * 0.01**2), rel=1e-2)
    with pytest.raises(ValueError):
        tracking_metrics(np.zeros(0), np.zeros(0))


def test_bad_flight_arguments_are_refused() -> None:
    gait = load_gait("trot")
    with pytest.raises(ValueError, match="unknown start 'moon'"):
        fly(gait, "hover", FlightConfig(start="moon"))
    with pytest.raises(ValueError, match="unknown reference 'spiral'"):
        fly(gait, "spiral")
    with pytest.raises(ValueError, match="duration_s must be finite"):
        fly(gait, "hover", FlightConfig(duration_s=float("nan")))


def test_simulated_vehicle_reports_its_last_ticks_output() -> None:
    """After a batch, the desired attitude and det are the autopilot's output on the batch's last tick (they were the
    first tick's, so ATTITUDE_TARGET and DET_A lagged the state beside them by up to a batch)."""
    from autopilot.modes import Command, Motors
    from autopilot.parameter_table import build_configuration, default_values
    from autopilot.targets import hold
    from sitl.simulated_vehicle import SimulatedVehicle

    command = Command(Motors.FLYING, hold(np.array([1.0, -0.5, 2.0]), 0.3, 0.0))
    one_batch, two_batches = (SimulatedVehicle(build_configuration(default_values()), 150.0) for _ in range(2))
    one_batch.advance(50, command)
    two_batches.advance(49, command)
    before_last = two_batches.desired_rpy_rad
    two_batches.advance(1, command)
    np.testing.assert_array_equal(one_batch.state, two_batches.state)
    np.testing.assert_array_equal(one_batch.desired_rpy_rad, two_batches.desired_rpy_rad)
    assert one_batch.decoupling_det == two_batches.decoupling_det
    assert not np.array_equal(one_batch.desired_rpy_rad, before_last)  # it moves from tick to tick
    assert one_batch.setpoint[SETPOINT_X] == 1.0 and one_batch.time_s == pytest.approx(0.05)


def ekf_and_spool(_: None = None) -> list[list]:
    """A realistic-world flight on the EKF, and a vehicle on the EKF spooling (disarmed, idle) then flying."""
    from autopilot.modes import Command, Motors
    from autopilot.parameter_table import build_configuration, default_values
    from autopilot.targets import hold
    from sitl.simulated_vehicle import SimulatedVehicle

    world = load_world("realistic")
    flight = fly(load_gait("walk").with_scale(3), "circle", FlightConfig(world=world, nav="ekf", duration_s=0.2))
    vehicle = SimulatedVehicle(build_configuration(default_values()), 300.0, world=world, nav="ekf")
    vehicle.align(50)
    target = hold(np.zeros(3), 0.0, 0.0)
    for motors in (Motors.DISARMED, Motors.IDLE, Motors.FLYING):
        vehicle.advance(40, Command(motors, target))
    return [
        flight.error_norm_m.tolist(),
        flight.estimator_state.tolist(),
        flight.log.nav_position_m.ravel().tolist(),
        vehicle.state.tolist(),
        vehicle.navigation.tolist(),
    ]


@pytest.mark.subprocess  # the NUMBA_DISABLE_JIT run is a child process
def test_the_ekf_loop_and_the_spool_agree_compiled_and_uncompiled() -> None:
    """The EKF kernel (sensors, filter, its log) and the vehicle's spool batches, compiled and with
    NUMBA_DISABLE_JIT (the truth kernel's agreement: tests/sitl/test_world.py)."""

    uncompiled = run_uncompiled(ekf_and_spool)
    for got, expected in zip(ekf_and_spool(), uncompiled):
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
