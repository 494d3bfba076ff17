"""gcs-fly against a real spawned vehicle process, and against none."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from autopilot.gains import control_spec
from autopilot.gaits import load_gait
from autopilot.setpoint import SETPOINT_POSITION, SETPOINT_VELOCITY
from sitl.closed_loop import FlightConfig, fly
from sitl.mavlink.pacing import catch_up_limit_s
from tests.e2e.conftest import wait_for_line
from tests.rrd import columns as _columns
from tests.rrd import entities as _entities
from tests.rrd import times_s as _times_s

pytestmark = pytest.mark.subprocess  # gcs-fly, gcs-rerun and their vehicle processes

FOOTER = b"RRF2FOOT"


def _gcs_fly(*args: str, timeout: float | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "gcs_scripts.fly", *args], capture_output=True, text=True, timeout=timeout
    )


def test_no_vehicle_times_out_with_a_clear_message() -> None:
    run = _gcs_fly("hover", "--connect", "udpin:127.0.0.1:0", "--timeout", "2")
    assert run.returncode == 1
    assert "no heartbeat from a vehicle on udpin:127.0.0.1:0 within 2 s" in run.stderr


def test_refused_arming_ends_with_the_vehicles_reason() -> None:
    # The walk unscaled is singular at level: the vehicle's pre-arm check refuses, gcs-fly says why and exits 1.
    run = _gcs_fly("hover", "--connect", "udpin:127.0.0.1:0", "--spawn-sitl", "--speedup", "10", "--scale", "1")
    assert run.returncode == 1
    assert "gcs-fly: arm refused:" in run.stderr and "singular at level" in run.stderr, run.stderr
    assert "ending the flight" in run.stderr


@pytest.mark.long
def test_circle_over_mavlink_matches_in_process_and_is_recorded(tmp_path: Path) -> None:
    rrd = tmp_path / "sitl.rrd"
    # --speedup 5: a setpoint late by a wall millisecond is late by five of the vehicle's (at 20x, on a loaded
    # machine, late setpoints took the error from 0.66 mm to 7 mm); 40 s of the reference, 5 gait periods.
    run = _gcs_fly(
        "circle",
        "--connect",
        "udpin:127.0.0.1:0",
        "--spawn-sitl",
        "--speedup",
        "5",
        "--period",
        "2",
        "--duration",
        "40",
        "--json",
        "--rrd",
        str(rrd),
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    # The vehicle flies with disturbance rejection on (its default, DIST_REJ 1), and says so.
    assert result["disturbance_rejection"] == "on" and result["controller"] == "fl"
    assert result["feedforward"] == "preview"  # the vehicle's FF_TYPE 0, left alone
    assert "flies the fl controller with disturbance rejection on and the preview feed-forward" in run.stderr
    in_process = fly(
        load_gait("walk").with_scale(3).with_period(2.0),
        "circle",
        FlightConfig(duration_s=40.0, spec=control_spec("pd", "on")),
    )
    print(f"sup error over MAVLink {result['sup_error_m']:.6f} m, in process {in_process.metrics.sup_error_m:.6f} m")
    assert result["sup_error_m"] == pytest.approx(in_process.metrics.sup_error_m, rel=0.05)
    # Never faster than asked beyond the pacing's catch-up; how close to 5x a loaded machine gets is the benchmarks'.
    wall_s = result["reference_wall_s"]
    assert 0.0 < result["achieved_speedup"] * wall_s <= 5.0 * wall_s + catch_up_limit_s(5.0) + 0.05
    assert rrd.read_bytes()[-12:].startswith(FOOTER)
    entities = _entities(rrd)
    assert {
        "/world/vehicle",
        "/world/vehicle/rotor1/thrust",
        "/plots/error/position_error_m",
        "/plots/position/x_reference",
        "/world/path",
    } <= entities
    time_logged = _columns(rrd, "/plots/error/position_error_m", "Scalars:scalars").ravel()
    assert time_logged.size == result["samples"]
    # The logged errors are the ones the metric came from: their max over the last half is the sup.
    assert np.max(time_logged[time_logged.size // 2 + 1 :]) == pytest.approx(result["sup_error_m"], rel=1e-6)


@pytest.mark.long
def test_sigint_mid_flight_still_writes_the_footer(tmp_path: Path) -> None:
    rrd = tmp_path / "interrupted.rrd"
    process = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gcs_scripts.fly",
            "circle",
            "--connect",
            "udpin:127.0.0.1:0",
            "--spawn-sitl",
            "--speedup",
            "5",
            "--rrd",
            str(rrd),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    # The script's progress, until 10 s of the reference are flown (samples are logged in batches meanwhile).
    wait_for_line(process, process.stderr, "gcs-fly: flown 10 s")
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130 and "interrupted by SIGINT" in stderr
    assert rrd.read_bytes()[-12:].startswith(FOOTER)
    assert "/plots/position/x" in _entities(rrd)
    assert _times_s(rrd, "/plots/position/x").size >= 100  # at least the 10 s flown, at 10 Hz and more


def _listening_port(process: subprocess.Popen, script: str) -> int:
    """The UDP port a ground-station script bound to (``udpin:…:0``), from its readiness line on stderr."""
    line = wait_for_line(process, process.stderr, f"{script}: ")
    while "listening on udpin:" not in line:
        line = wait_for_line(process, process.stderr, f"{script}: ")
    return int(line.rsplit(":", 1)[1])


def _tlog_messages(path: Path, kind: str) -> list:
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    messages = []
    while (message := log.recv_match(type=kind)) is not None:
        messages.append(message)
    return messages


@pytest.mark.long
def test_reference_follows_the_vehicle_clock_at_speedup_20(tmp_path: Path) -> None:
    from gcs_scripts.fly import reference_from_start
    from tests.e2e.conftest import start_sitl

    tlog = tmp_path / "vehicle.tlog"
    script = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gcs_scripts.fly",
            "circle",
            "--connect",
            "udpin:127.0.0.1:0",
            "--duration",
            "20",
            "--start",
            "3,-2",
            "--altitude",
            "4",
            "--json",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    listen = _listening_port(script, "gcs-fly")
    vehicle = start_sitl(tmp_path, "--out", f"127.0.0.1:{listen}", "--tlog", str(tlog), speedup=20.0)
    try:
        stdout, stderr = script.communicate(timeout=300)
    finally:
        vehicle.stop()
    assert script.returncode == 0, stderr
    result = json.loads(stdout)
    assert result["start_ned_m"] == pytest.approx([3.0, -2.0, -4.0])
    # Never faster than asked beyond the catch-up the pacing allows (a vehicle behind its clock catches up); how
    # close to 20x a loaded machine gets is the benchmarks' business, not a test's.
    vehicle_s, wall_s = result["achieved_speedup"] * result["reference_wall_s"], result["reference_wall_s"]
    assert 0.0 < vehicle_s <= 20.0 * wall_s + catch_up_limit_s(20.0) + 0.05  # + one telemetry period
    reference = reference_from_start("circle", (3.0, -2.0), 4.0)
    start_ms = result["reference_start_time_boot_ms"]
    # What the vehicle was flying to (its POSITION_TARGET_LOCAL_NED, propagated from the last setpoint) is the
    # reference at the vehicle's own time: 20 s of reference in 20 s of vehicle time, 1 s of wall.
    targets = [
        m
        for m in _tlog_messages(tlog, "POSITION_TARGET_LOCAL_NED")
        if start_ms + 100 <= m.time_boot_ms <= start_ms + 20_000
    ]
    assert len(targets) > 70  # POSITION_TARGET_LOCAL_NED's default 4 Hz over 20 s
    # The target is the last setpoint propagated with its acceleration, so it is off by the circle's jerk j = v³/R²
    # (0.5 m/s, 4 m: 0.0078 m/s³) over the setpoint's age τ: j τ²/2 in velocity, j τ³/6 in position. Bounds for
    # setpoints up to 0.5 s of vehicle time old (25 ms of wall at 20×, which a loaded machine reaches; measured 0.2 s).
    jerk, age = 0.5**3 / 4.0**2, 0.5
    for target in targets:
        expected = reference.sample((target.time_boot_ms - start_ms) / 1000.0)
        np.testing.assert_allclose(
            [target.x, -target.y, -target.z], expected[SETPOINT_POSITION], atol=max(1e-4, jerk * age**3 / 6)
        )
        np.testing.assert_allclose(
            [target.vx, -target.vy, -target.vz], expected[SETPOINT_VELOCITY], atol=jerk * age**2 / 2
        )


@pytest.mark.long
def test_gcs_rerun_streams_a_vehicle_to_a_recording(tmp_path: Path) -> None:
    from tests.e2e.conftest import start_sitl

    rrd, tlog = tmp_path / "telemetry.rrd", tmp_path / "vehicle.tlog"
    recorder = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gcs_scripts.rerun_stream",
            "--connect",
            "udpin:127.0.0.1:0",
            "--rrd",
            str(rrd),
            "--rate",
            "20",
            "--json",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    listen = _listening_port(recorder, "gcs-rerun")
    vehicle = start_sitl(tmp_path, "--out", f"127.0.0.1:{listen}", "--tlog", str(tlog), speedup=10.0)
    try:
        vehicle.takeoff(3.0)
        vehicle.goto_ned(2.0, -1.0, -3.0)
        there = vehicle.wait("LOCAL_POSITION_NED", lambda m: abs(m.x - 2.0) < 0.05 and abs(m.y + 1.0) < 0.05, 60)
        _recorded_until(recorder, there.time_boot_ms / 1000.0 + 1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        stdout, stderr = recorder.communicate(timeout=60)
        vehicle.stop()
    assert recorder.returncode == 0, stderr
    summary = json.loads(stdout)
    assert rrd.read_bytes()[-12:].startswith(FOOTER)
    x = _columns(rrd, "/plots/position/x", "Scalars:scalars").ravel()
    y = _columns(rrd, "/plots/position/y", "Scalars:scalars").ravel()
    assert x.size == summary["position_samples"] > 50
    # Two links at different rates (the harness at the defaults, gcs-rerun at 20 Hz): each has its own sequence.
    assert summary["lost_messages"] == 0
    # seed Y = −E; the vehicle flies on its EKF: the estimate wanders by a few centimetres after arriving
    assert x[-1] == pytest.approx(2.0, abs=0.3) and y[-1] == pytest.approx(1.0, abs=0.3)
    # The navigation tab: LOCAL_POSITION_NED (the estimate) beside SIM_STATE (the truth), within the GPS's error.
    estimate = _columns(rrd, "/plots/estimation/position/x_estimate", "Scalars:scalars").ravel()
    truth = _columns(rrd, "/plots/estimation/position/x_truth", "Scalars:scalars").ravel()
    assert estimate.size == truth.size > 0.8 * x.size  # from the first SIM_STATE after HOME_POSITION on
    assert np.max(np.abs(estimate - truth)) < 1.5 and np.std(truth) > 0.3  # the truth moved with the vehicle
    assert estimate[-1] == pytest.approx(x[-1], abs=1e-6)
    # ... and the health flags EKF_STATUS_REPORT and SYS_STATUS carry: a healthy vehicle, GPS and position included.
    for flag in ("attitude", "position_horizontal_absolute", "gps", "ahrs"):
        assert _columns(rrd, f"/plots/estimation/health/{flag}", "Scalars:scalars").ravel()[-1] == 1.0, flag
    assert _columns(rrd, "/plots/estimation/health/constant_position_mode", "Scalars:scalars").ravel()[-1] == 0.0
    # Every logged position is one the vehicle sent (its tlog), in the seed frame, at its own time_boot_ms.
    sent = {m.time_boot_ms: (m.x, -m.y, -m.z) for m in _tlog_messages(tlog, "LOCAL_POSITION_NED")}
    times = _times_s(rrd, "/plots/position/x")
    z = _columns(rrd, "/plots/position/z", "Scalars:scalars").ravel()
    assert times.size == x.size
    for t, logged in zip(times[::10], np.column_stack([x, y, z])[::10]):
        np.testing.assert_allclose(logged, sent[int(round(t * 1000))], atol=1e-6)
    target = _columns(rrd, "/plots/position/x_reference", "Scalars:scalars").ravel()
    assert target[-1] == pytest.approx(2.0, abs=1e-3)
    # The desired attitude (ATTITUDE_TARGET) moves with the gait, and the attitude follows it.
    for axis in ("roll", "pitch"):
        desired = _columns(rrd, f"/plots/attitude/{axis}_desired", "Scalars:scalars").ravel()
        actual = _columns(rrd, f"/plots/attitude/{axis}", "Scalars:scalars").ravel()
        airborne = slice(x.size // 2, None)
        print(
            axis,
            np.std(desired[airborne]),
            np.corrcoef(desired[airborne], actual[airborne])[0, 1],
            np.sqrt(np.mean((desired[airborne] - actual[airborne]) ** 2)),
        )
        assert np.std(desired[airborne]) > 0.005
        assert np.corrcoef(desired[airborne], actual[airborne])[0, 1] > 0.9
    assert {
        "/world/vehicle",
        "/world/vehicle/rotor4/thrust",
        "/plots/decoupling/mode",
        "/world/reference",
        "/world/setpoint",
    } <= _entities(rrd)


def _recorded_until(recorder: subprocess.Popen, time_s: float) -> None:
    """Wait until gcs-rerun says it has logged a sample at vehicle time ``time_s`` or later (its progress lines)."""
    while True:
        line = wait_for_line(recorder, recorder.stderr, "gcs-rerun: logged ")
        if float(line.split("vehicle time ")[1].split(" s")[0]) >= time_s:
            return


def _free_tcp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.mark.long
def test_gcs_rerun_streams_live_to_a_viewer_server(tmp_path: Path) -> None:
    """--rerun-connect to a running Rerun server (``rerun --save``: what a viewer would receive, written to disk)."""
    from tests.e2e.conftest import start_sitl

    grpc_port = _free_tcp_port()  # the rerun CLI takes no port 0: a port the system just gave out
    received = tmp_path / "received.rrd"
    import rerun_cli

    # The native server itself (the `rerun` script wraps it in subprocess.call, which SIGKILLs it on SIGINT), with
    # SIGINT's default action: a test run started in the background by a non-interactive shell inherits SIGINT
    # ignored, and the server then never ends on it (seen in CI runs started with `&`).
    native = Path(rerun_cli.__file__).with_name("rerun")
    server = subprocess.Popen(
        [str(native), "--port", str(grpc_port), "--save", str(received)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    recorder = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "gcs_scripts.rerun_stream",
            "--connect",
            "udpin:127.0.0.1:0",
            "--rerun-connect",
            f"rerun+http://127.0.0.1:{grpc_port}/proxy",
            "--rate",
            "20",
            "--json",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    listen = _listening_port(recorder, "gcs-rerun")
    vehicle = start_sitl(tmp_path, "--out", f"127.0.0.1:{listen}", speedup=10.0)
    try:
        vehicle.takeoff(2.0)
        _recorded_until(recorder, vehicle.wait("LOCAL_POSITION_NED").time_boot_ms / 1000.0 + 1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        stdout, stderr = recorder.communicate(timeout=60)  # the recorder flushed its stream before it exited
        vehicle.stop()
        server.send_signal(signal.SIGINT)
        server.wait(timeout=60)  # it writes the file out as it exits
    assert recorder.returncode == 0, stderr
    summary = json.loads(stdout)
    z = _columns(received, "/plots/position/z", "Scalars:scalars").ravel()
    assert z.size == summary["position_samples"] > 20
    # It took off to 2 m; the climb (a leg at WPNAV_SPEED_UP with WPNAV_ACCEL) overshoots little: the same takeoff in
    # process tops out 0.002 m above 2 m on truth, 0.058 m on the EKF; the plotted estimate adds its own noise.
    assert z.max() == pytest.approx(2.0, abs=0.15)
    assert {"/world/vehicle", "/world/reference", "/plots/attitude/roll_desired"} <= _entities(received)
