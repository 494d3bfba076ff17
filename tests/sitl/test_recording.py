"""Rerun recordings read back with the Rerun SDK."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from autopilot.estimator import E_POSITION
from autopilot.frames import quaternion_from_rotation, rotation_from_euler
from autopilot.gaits import load_gait
from sitl.closed_loop import FlightConfig, fly
from sitl.offline import sim_cli
from sitl.recording import record_in_process_flight
from sitl.sensors import sensor_config
from tests.cli import run_main
from tests.rrd import columns as _columns
from tests.rrd import entities as _entities
from tests.rrd import times_s as _times_s


def test_in_process_recording_has_the_layout_and_the_values(tmp_path: Path) -> None:
    gait = load_gait("walk").with_scale(3)
    flight = fly(gait, "circle", FlightConfig(duration_s=5.0, log_rate_hz=1000.0))
    rrd = tmp_path / "flight.rrd"
    record_in_process_flight(flight, gait.period_s, rrd, "test", batch=1_500)
    entities = _entities(rrd)
    for expected in (
        "/world/vehicle",
        "/world/vehicle/arms",
        "/world/vehicle/rotor1/thrust",
        "/world/path",
        "/world/reference",
        "/world/setpoint",
        "/plots/position/x",
        "/plots/position/x_reference",
        "/plots/error/position_error_m",
        "/plots/attitude/roll_desired",
        "/plots/tilt/alpha4",
        "/plots/rotor_speed/rotor2",
        "/plots/decoupling/det",
        "/plots/decoupling/gait_phase",
    ):
        assert expected in entities, expected
    log = flight.log
    np.testing.assert_allclose(_columns(rrd, "/plots/position/y", "Scalars:scalars").ravel(), log.position_m[:, 1])
    np.testing.assert_allclose(
        _columns(rrd, "/plots/rotor_speed/rotor3", "Scalars:scalars").ravel(), log.rotor_speed_rad_s[:, 2]
    )
    np.testing.assert_allclose(
        _columns(rrd, "/plots/error/position_error_m", "Scalars:scalars").ravel(), log.position_error_m, atol=1e-12
    )
    translation = _columns(rrd, "/world/vehicle", "Transform3D:translation")
    np.testing.assert_allclose(translation, log.position_m, rtol=1e-6, atol=1e-6)
    # Rotor 2's transform is Rz(90°)·Rx(α₂): compare with the matrix route, sample 1234.
    quaternion = _columns(rrd, "/world/vehicle/rotor2", "Transform3D:quaternion")[1234]
    alpha = log.tilt_rad[1234, 1]
    rz = rotation_from_euler(0.0, 0.0, math.pi / 2)
    rx = rotation_from_euler(alpha, 0.0, 0.0)
    w, x, y, z = quaternion_from_rotation(rz @ rx)
    np.testing.assert_allclose(np.abs(quaternion), np.abs([x, y, z, w]), atol=1e-6)


def test_a_flight_on_the_ekf_records_the_estimate_beside_the_truth(tmp_path: Path) -> None:
    """Position and attitude estimate and truth, the IMU biases both ways, the NIS and the filter's 1σ, read back."""
    gait = load_gait("walk").with_scale(3)
    flight = fly(gait, "hover", FlightConfig(nav="ekf", duration_s=6.0, log_rate_hz=100.0, sensor_seed=1))
    rrd = tmp_path / "ekf.rrd"
    record_in_process_flight(flight, gait.period_s, rrd, "test", on_ekf=True, batch=250)
    log = flight.log
    np.testing.assert_allclose(
        _columns(rrd, "/plots/estimation/position/x_estimate", "Scalars:scalars").ravel(), log.nav_position_m[:, 0]
    )
    np.testing.assert_allclose(
        _columns(rrd, "/plots/estimation/position/x_truth", "Scalars:scalars").ravel(), log.position_m[:, 0]
    )
    gyro_estimate = _columns(rrd, "/plots/estimation/bias/gyro_z_estimate", "Scalars:scalars").ravel()
    gyro_truth = _columns(rrd, "/plots/estimation/bias/gyro_z_truth", "Scalars:scalars").ravel()
    np.testing.assert_allclose(gyro_truth, log.true_bias[:, 2])
    assert abs(gyro_truth[-1]) > 1e-4 and abs(gyro_estimate[-1] - gyro_truth[-1]) < abs(gyro_truth[-1])  # learning it
    nis = _columns(rrd, "/plots/estimation/innovations/gps_position_nis", "Scalars:scalars").ravel()
    np.testing.assert_allclose(nis, flight.nis[:, 0])
    sigma = _columns(rrd, "/plots/estimation/sigma/vertical_m", "Scalars:scalars").ravel()
    np.testing.assert_allclose(sigma, np.sqrt(flight.covariance[:, E_POSITION + 2, E_POSITION + 2]))
    assert "/world/truth_path" in _entities(rrd)


def test_the_navigation_tab_shows_the_health_flags_drop_in_a_gps_outage(tmp_path: Path) -> None:
    """The health record's flags at each logged row (from the logged covariance, innovations and GPS samples): a GPS
    outage from 4 s to 6 s clears the GPS health and the absolute horizontal position within the 0.5 s timeout, sets
    constant-position mode, keeps the attitude (once the first heading fixes have brought its σ inside the gate),
    and all return after it."""
    gait = load_gait("walk").with_scale(3)
    sensors = sensor_config(gps_outage_start_s=4.0, gps_outage_end_s=6.0)
    flight = fly(
        gait, "hover", FlightConfig(nav="ekf", duration_s=9.0, log_rate_hz=50.0, sensors=sensors, sensor_seed=1)
    )
    rrd = tmp_path / "outage.rrd"
    record_in_process_flight(flight, gait.period_s, rrd, "test", on_ekf=True, batch=100)
    t = _times_s(rrd, "/plots/estimation/health/gps")

    def flag(name: str) -> np.ndarray:
        return _columns(rrd, f"/plots/estimation/health/{name}", "Scalars:scalars").ravel()

    before, during, after = (t > 3.5) & (t < 3.9), (t > 4.8) & (t < 6.0), t > 7.0  # aligned after 30 fixes, 3.2 s
    for name in ("gps", "position_horizontal_absolute"):
        assert np.all(flag(name)[before] == 1.0) and np.all(flag(name)[during] == 0.0), name
        assert np.all(flag(name)[after] == 1.0), name
        lost = t[(t > 4.0) & (flag(name) == 0.0)][0]
        assert lost - 4.0 <= 0.5 + 0.2 + 0.05, (name, lost)  # the timeout after the last fix (taken 0.2 s earlier)
    assert np.all(flag("constant_position_mode")[during] == 1.0) and np.all(flag("constant_position_mode")[after] == 0)
    settled = t > 1.0  # the initial yaw σ (0.1 rad) sits at the attitude gate
    assert np.all(flag("attitude")[settled] == 1.0) and np.all(flag("ahrs")[settled] == 1.0)


def test_tiltrotor_sim_fly_writes_a_recording(tmp_path: Path) -> None:
    rrd = tmp_path / "cli.rrd"
    run = run_main(sim_cli.main, "fly", "--gait", "trot", "--reference", "hover", "--duration", "3", "--rrd", str(rrd))
    assert run.returncode == 0, run.stderr
    assert "rerun " in run.stdout
    values = _columns(rrd, "/plots/position/z", "Scalars:scalars")
    assert values.shape[0] == 3000  # the full physics rate
