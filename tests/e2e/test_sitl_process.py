"""End-to-end where the process boundary is the subject: a real ``sitl-tiltrotor`` process, a pymavlink client, UDP
on 127.0.0.1: pacing and speedup, signing and parameters across restarts, the tlog, the exit status of bad command
lines and busy ports. What the vehicle does over MAVLink is tested in process: ``tests/vehicle/``."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from sitl.mavlink.pacing import catch_up_limit_s
from tests.e2e.conftest import start_sitl, wait_for_line

MAV = mavutil.mavlink
pytestmark = pytest.mark.subprocess  # every test here starts a vehicle process


@pytest.mark.long
def test_speedup_is_honoured(tmp_path: Path) -> None:
    speedup = 20.0
    vehicle = start_sitl(tmp_path, speedup=speedup)
    try:
        samples = []
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            message = vehicle.wait("SYSTEM_TIME")
            samples.append((time.monotonic(), message.time_boot_ms))
        (wall0, boot0), (wall1, boot1) = samples[len(samples) // 4], samples[-1]
        window_s = wall1 - wall0
        advanced_s = (boot1 - boot0) / 1000.0
        # Never faster than asked: the pacing's stated bound, speedup × window + the catch-up limit (plus one
        # SYSTEM_TIME interval, 0.2 s of sim time: the samples are its instants). Slower only when the machine cannot
        # keep up, and then the vehicle says so (the rate itself is measured by benchmarks/sitl_speedup.py, not
        # asserted here: tests must not time a machine).
        assert advanced_s <= speedup * window_s + catch_up_limit_s(speedup) + 0.2
        ratio = advanced_s / window_s
        assert ratio >= 0.9 * speedup or any("lagging" in t for t in vehicle.texts), ratio
    finally:
        vehicle.stop()


@pytest.mark.long
def test_setup_signing_turns_signing_on_and_survives_a_restart(tmp_path: Path) -> None:
    """SETUP_SIGNING from the ground station: the vehicle signs from then on and drops unsigned commands; the key is
    kept beside the --params file, so a restarted vehicle signs too; an all-zero key turns signing off."""
    key = bytes(range(32))
    params = tmp_path / "vehicle.parm"
    vehicle = start_sitl(tmp_path, "--params", str(params))
    try:
        assert not vehicle.wait("HEARTBEAT").get_signed()
        vehicle.link.mav.setup_signing_send(1, 0, list(key), 0)
        vehicle.statustext("Signing on")
        vehicle.link.setup_signing(key, sign_outgoing=True)
        vehicle.wait("HEARTBEAT", lambda m: m.get_signed())
        assert vehicle.command(MAV.MAV_CMD_GET_HOME_POSITION).result == MAV.MAV_RESULT_ACCEPTED
    finally:
        vehicle.stop()
    assert (tmp_path / "vehicle.parm.signing").read_text().strip() == key.hex()
    vehicle = start_sitl(tmp_path, "--params", str(params), signing=key)
    try:
        assert vehicle.wait("HEARTBEAT").get_signed()
        plain = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.vehicle_port}", source_system=254)
        for _ in range(3):
            plain.mav.command_long_send(1, 0, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        vehicle.link.mav.ping_send(77, 5, 0, 0)
        vehicle.wait("PING", lambda m: m.seq == 5)  # after the unsigned commands: they were dropped
        assert not vehicle.wait("HEARTBEAT").base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
        plain.close()
        vehicle.link.mav.setup_signing_send(1, 0, [0] * 32, 0)
        vehicle.link.mav.signing.secret_key = None  # the vehicle stops signing: read it unsigned from now on
        vehicle.link.mav.signing.sign_outgoing = False
        vehicle.wait("HEARTBEAT", lambda m: not m.get_signed())
    finally:
        vehicle.stop()
    assert not (tmp_path / "vehicle.parm.signing").exists()


@pytest.mark.long
def test_params_file_survives_a_restart(tmp_path: Path) -> None:
    """What a ground station set is back after a restart; SYSID_THISMAV set to 7 takes effect then (the vehicle keeps
    its id until it restarts, as ArduPilot until its next boot)."""
    params = tmp_path / "eeprom.parm"
    vehicle = start_sitl(tmp_path, "--params", str(params))
    try:
        assert vehicle.set_param("LAND_SPEED", 125).param_value == pytest.approx(125)
        assert vehicle.set_param("SYSID_THISMAV", 7).param_value == 7
        assert vehicle.wait("HEARTBEAT").get_srcSystem() == 1
    finally:
        vehicle.stop()
    # what was set, and the boot count the vehicle keeps there itself (AP_Stats')
    assert params.read_text().splitlines() == ["LAND_SPEED 125", "SYSID_THISMAV 7", "STAT_BOOTCNT 1"]
    vehicle = start_sitl(tmp_path, "--params", str(params))
    try:
        assert vehicle.wait("HEARTBEAT").get_srcSystem() == 7
        vehicle.link.mav.param_request_read_send(7, 0, b"LAND_SPEED", -1)
        assert vehicle.wait("PARAM_VALUE", lambda m: m.param_id == "LAND_SPEED").param_value == pytest.approx(125)
    finally:
        vehicle.stop()


def test_tlog_is_readable_by_pymavlink(tmp_path: Path) -> None:
    tlog = tmp_path / "flight.tlog"
    vehicle = start_sitl(tmp_path, "--tlog", str(tlog))
    try:
        vehicle.wait("HEARTBEAT")
        vehicle.command(MAV.MAV_CMD_GET_HOME_POSITION)
    finally:
        assert vehicle.stop() == 0  # SIGTERM: clean stop
    log = mavutil.mavlink_connection(str(tlog))
    kinds = set()
    while (message := log.recv_match()) is not None:
        kinds.add(message.get_type())
    assert {"HEARTBEAT", "ATTITUDE", "COMMAND_LONG", "COMMAND_ACK"} <= kinds


def test_a_bad_command_line_exits_2_as_a_process() -> None:
    run = subprocess.run([sys.executable, "-m", "sitl.mavlink", "--bogus"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and "unrecognized arguments: --bogus" in run.stderr


def test_port_in_use_exits_with_a_reason() -> None:
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("0.0.0.0", 0))
    port = busy.getsockname()[1]
    try:
        run = subprocess.run(
            [sys.executable, "-m", "sitl.mavlink", "--local-port", str(port), "--tcp", "0"],
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        busy.close()
    assert run.returncode == 1 and f"cannot bind UDP port {port}" in run.stderr


def test_command_int_extra_destination_and_lag_report(tmp_path: Path) -> None:
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0")
    extra = listener.port.getsockname()[1]
    vehicle = start_sitl(tmp_path, "--out", f"127.0.0.1:{extra}", speedup=20000.0)
    try:
        assert listener.wait_heartbeat(timeout=30) is not None  # the second destination gets the stream too
        vehicle.statustext("SITL lagging", timeout=30)  # 20000x cannot be kept up: it says so
        vehicle.link.mav.command_int_send(1, 0, 0, MAV.MAV_CMD_DO_SET_MODE, 0, 0, 1, 4, 0, 0, 0, 0, 0)
        assert vehicle.wait("COMMAND_ACK", lambda m: m.command == MAV.MAV_CMD_DO_SET_MODE).result == 0
        vehicle.wait("HEARTBEAT", lambda m: m.custom_mode == 4)
    finally:
        vehicle.stop()
        listener.close()


def _upload_one(vehicle, mission_type: int, command: int, lat_e7: int, lon_e7: int, alt_m: float) -> None:
    """A one-item list of ``mission_type`` (a MISSION gets home first, as ArduPilot's lists have it) over the
    mission protocol; its MISSION_ACK must be ACCEPTED."""
    items = [(MAV.MAV_CMD_NAV_WAYPOINT, lat_e7, lon_e7, 0.0)] if mission_type == MAV.MAV_MISSION_TYPE_MISSION else []
    items.append((command, lat_e7, lon_e7, alt_m))
    vehicle.link.mav.mission_count_send(1, 0, len(items), mission_type)
    for seq, (cmd, lat, lon, alt) in enumerate(items):
        vehicle.wait(["MISSION_REQUEST", "MISSION_REQUEST_INT"], lambda m, seq=seq: m.seq == seq)
        vehicle.link.mav.mission_item_int_send(
            1, 0, seq, MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1, 0, 0, 0, 0, lat, lon, alt, mission_type
        )
    ack = vehicle.wait("MISSION_ACK", lambda m: m.mission_type == mission_type)
    assert ack.type == MAV.MAV_MISSION_ACCEPTED


def _count(vehicle, mission_type: int) -> int:
    vehicle.link.mav.mission_request_list_send(1, 0, mission_type)
    return vehicle.wait("MISSION_COUNT", lambda m: m.mission_type == mission_type).count


def test_a_reboot_restarts_the_vehicle_in_place(tmp_path: Path) -> None:
    """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (param1 1) as ArduPilot SITL reboots: refused while armed; disarmed, the
    ACK goes out, then the vehicle boots again on the same ports (this link keeps talking to it, no reconnect), with
    a new boot time, STAT_BOOTCNT one more, and the parameters, mission, fence and rally points it had."""
    params = tmp_path / "vehicle.parm"
    vehicle = start_sitl(tmp_path, "--params", str(params), "--nav", "truth")
    try:
        vehicle.link.mav.param_request_read_send(1, 0, b"STAT_BOOTCNT", -1)
        assert vehicle.wait("PARAM_VALUE", lambda m: m.param_id == "STAT_BOOTCNT").param_value == 1
        assert vehicle.set_param("WPNAV_SPEED", 700).param_value == pytest.approx(700)
        lat, lon = int(35.7127e7), int(139.7621e7)
        _upload_one(vehicle, MAV.MAV_MISSION_TYPE_MISSION, MAV.MAV_CMD_NAV_WAYPOINT, lat, lon, 10.0)
        _upload_one(vehicle, MAV.MAV_MISSION_TYPE_FENCE, MAV.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, lat, lon, 0.0)
        _upload_one(vehicle, MAV.MAV_MISSION_TYPE_RALLY, MAV.MAV_CMD_NAV_RALLY_POINT, lat, lon, 15.0)
        assert vehicle.mode(4).result == MAV.MAV_RESULT_ACCEPTED
        assert vehicle.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == MAV.MAV_RESULT_ACCEPTED
        refused = vehicle.command(MAV.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
        assert refused.result == MAV.MAV_RESULT_FAILED and "Reboot refused" in vehicle.statustext("Reboot")
        assert vehicle.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == MAV.MAV_RESULT_ACCEPTED
        before = vehicle.wait("SYSTEM_TIME").time_boot_ms
        assert vehicle.command(MAV.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == MAV.MAV_RESULT_ACCEPTED
        wait_for_line(vehicle.process, vehicle.process.stdout, "sitl-tiltrotor ready", vehicle.log, 120.0)  # again
        after = vehicle.wait("SYSTEM_TIME", lambda m: m.time_boot_ms < before, timeout=60)
        assert after.time_boot_ms < before and vehicle.alive()
        heartbeat = vehicle.wait("HEARTBEAT")
        assert heartbeat.custom_mode == 5 and not heartbeat.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED  # as at boot
        vehicle.link.mav.param_request_read_send(1, 0, b"STAT_BOOTCNT", -1)
        assert vehicle.wait("PARAM_VALUE", lambda m: m.param_id == "STAT_BOOTCNT").param_value == 2
        vehicle.link.mav.param_request_read_send(1, 0, b"WPNAV_SPEED", -1)
        assert vehicle.wait("PARAM_VALUE", lambda m: m.param_id == "WPNAV_SPEED").param_value == pytest.approx(700)
        assert _count(vehicle, MAV.MAV_MISSION_TYPE_MISSION) == 2  # home and the waypoint
        assert _count(vehicle, MAV.MAV_MISSION_TYPE_FENCE) == 1 and _count(vehicle, MAV.MAV_MISSION_TYPE_RALLY) == 1
    finally:
        vehicle.stop()
    assert "STAT_BOOTCNT 2" in params.read_text().splitlines()  # kept for the next start, as AP_Stats keeps it
