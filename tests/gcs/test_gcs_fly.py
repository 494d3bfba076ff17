"""gcs-fly against a real spawned vehicle process, and against none."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from autopilot.gaits import load_gait
from sitl.closed_loop import fly
from tests.e2e.conftest import free_udp_port
from tests.gcs.test_recording import _columns, _entities

FOOTER = b"RRF2FOOT"


def _gcs_fly(*args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "gcs_scripts.fly", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_no_vehicle_times_out_with_a_clear_message() -> None:
    port = free_udp_port()
    run = _gcs_fly("hover", "--connect", f"udpin:127.0.0.1:{port}", "--timeout", "2")
    assert run.returncode == 1
    assert f"no heartbeat from a vehicle on udpin:127.0.0.1:{port} within 2 s" in run.stderr


def test_circle_over_mavlink_matches_in_process_and_is_recorded(tmp_path: Path) -> None:
    rrd = tmp_path / "sitl.rrd"
    port = free_udp_port()
    run = _gcs_fly("circle", "--connect", f"udpin:127.0.0.1:{port}", "--spawn-sitl", "--speedup", "20",
                   "--period", "2", "--json", "--rrd", str(rrd))
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    in_process = fly(load_gait("walk").with_scale(3).with_period(2.0), "circle", duration_s=120.0)
    print(f"sup error over MAVLink {result['sup_error_m']:.6f} m, in process {in_process.metrics.sup_error_m:.6f} m")
    assert result["sup_error_m"] == pytest.approx(in_process.metrics.sup_error_m, rel=0.05)
    assert result["achieved_speedup"] == pytest.approx(20.0, rel=0.1)
    assert rrd.read_bytes()[-12:].startswith(FOOTER)
    entities = _entities(rrd)
    assert {"/world/vehicle", "/world/vehicle/rotor1/thrust", "/plots/error/position_error_m",
            "/plots/position/x_reference", "/world/path"} <= entities
    time_logged = _columns(rrd, "/plots/error/position_error_m", "Scalars:scalars").ravel()
    assert time_logged.size == result["samples"]
    # The logged errors are the ones the metric came from: their max over the last half is the sup.
    assert np.max(time_logged[time_logged.size // 2 + 1:]) == pytest.approx(result["sup_error_m"], rel=1e-6)


def test_sigint_mid_flight_still_writes_the_footer(tmp_path: Path) -> None:
    rrd = tmp_path / "interrupted.rrd"
    port = free_udp_port()
    process = subprocess.Popen([sys.executable, "-m", "gcs_scripts.fly", "circle", "--connect",
                                f"udpin:127.0.0.1:{port}", "--spawn-sitl", "--speedup", "2", "--rrd", str(rrd)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not rrd.exists():
        time.sleep(0.2)
    time.sleep(1.0)
    static_size = rrd.stat().st_size  # the static scene and the blueprint
    while time.monotonic() < deadline and rrd.stat().st_size < static_size + 20_000:
        time.sleep(0.5)  # wait until the flight has logged samples
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 1 and "interrupted" in stderr
    assert rrd.read_bytes()[-12:].startswith(FOOTER)
    assert "/plots/position/x" in _entities(rrd)


def test_gcs_rerun_streams_a_vehicle_to_a_recording(tmp_path: Path) -> None:
    from tests.e2e.conftest import start_sitl

    listen = free_udp_port()
    rrd = tmp_path / "telemetry.rrd"
    vehicle = start_sitl(tmp_path, "--out", f"127.0.0.1:{listen}", speedup=10.0)
    recorder = subprocess.Popen([sys.executable, "-m", "gcs_scripts.rerun_stream", "--connect",
                                 f"udpin:127.0.0.1:{listen}", "--rrd", str(rrd), "--batch", "20"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        vehicle.takeoff(3.0)
        vehicle.goto_ned(2.0, -1.0, -3.0)
        vehicle.wait("LOCAL_POSITION_NED", lambda m: abs(m.x - 2.0) < 0.05 and abs(m.y + 1.0) < 0.05, 60)
        time.sleep(1.0)
    finally:
        recorder.send_signal(signal.SIGINT)
        stdout, stderr = recorder.communicate(timeout=60)
        vehicle.stop()
    assert recorder.returncode == 0, stderr
    assert rrd.read_bytes()[-12:].startswith(FOOTER)
    x = _columns(rrd, "/plots/position/x", "Scalars:scalars").ravel()
    y = _columns(rrd, "/plots/position/y", "Scalars:scalars").ravel()
    assert x.size > 50 and x[-1] == pytest.approx(2.0, abs=0.05) and y[-1] == pytest.approx(1.0, abs=0.05)  # seed Y = −E
    target = _columns(rrd, "/plots/position/x_reference", "Scalars:scalars").ravel()
    assert target[-1] == pytest.approx(2.0, abs=1e-3)
    assert {"/world/vehicle", "/world/vehicle/rotor4/thrust", "/plots/decoupling/mode"} <= _entities(rrd)
