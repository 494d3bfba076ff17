"""The safe edges on a real vehicle process over UDP: what used to end it (a far home, a 400 m/s target) and what
used to slow it for good (300 one-shot senders)."""

from __future__ import annotations

import math
import socket
import time
from pathlib import Path

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.e2e.conftest import start_sitl

MAV = mavutil.mavlink
SPEEDUP = 10.0


def _achieved_speedup(sitl, wall_s: float = 2.0) -> float:
    """Vehicle seconds per wall second over ``wall_s`` of SYSTEM_TIME."""
    first = sitl.wait("SYSTEM_TIME")
    start = time.monotonic()
    while True:
        last = sitl.wait("SYSTEM_TIME")
        if time.monotonic() - start >= wall_s:
            return (last.time_boot_ms - first.time_boot_ms) / 1000.0 / (time.monotonic() - start)


def test_a_far_home_and_a_400_m_s_target_leave_the_vehicle_flying(tmp_path: Path) -> None:
    """Both used to end the process within seconds (struct.error packing HOME_POSITION.altitude and
    GLOBAL_POSITION_INT.vx); now the home is FAILED, the velocity shaped to WPNAV_SPEED, and the process flies on."""
    sitl = start_sitl(tmp_path, "--nav", "truth", speedup=SPEEDUP)
    try:
        sitl.takeoff(10.0)
        home = sitl.wait("HOME_POSITION")
        far = sitl.command(MAV.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, home.latitude * 1e-7, home.longitude * 1e-7, 1e7)
        assert far.result == MAV.MAV_RESULT_FAILED
        start = sitl.wait("SYSTEM_TIME").time_boot_ms
        peak = 0.0
        while True:  # vx = 400 m/s, streamed every 0.1 s of vehicle time, for 10 s of it
            sitl.link.mav.set_position_target_local_ned_send(
                0, 1, 0, MAV.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, 400.0, 0, 0, 0, 0, 0, 0, 0
            )
            position = sitl.wait("LOCAL_POSITION_NED")
            peak = max(peak, math.hypot(position.vx, position.vy))
            if position.time_boot_ms - start > 10_000:
                break
        assert 9.0 < peak <= 11.0
        sitl.wait("SYSTEM_TIME", lambda m: m.time_boot_ms - start > 16_000)  # past GUID_TIMEOUT: it stops
        assert sitl.process.poll() is None
        assert math.hypot(sitl.wait("LOCAL_POSITION_NED").vx, 0) < 12.0
        assert sitl.wait("HOME_POSITION").altitude == home.altitude
    finally:
        assert sitl.stop() == 0


def test_one_shot_senders_cost_nothing_once_silent(tmp_path: Path) -> None:
    """300 source ports each send one HEARTBEAT and close (main kept every one as a recipient for good: its speedup
    fell from 3.96 to 1.2–1.7). With --peer-timeout 1 they are forgotten a second after, and the achieved speedup is
    back above 90 % of the request."""
    sitl = start_sitl(tmp_path, "--nav", "truth", "--peer-timeout", "1", speedup=SPEEDUP)
    try:
        assert _achieved_speedup(sitl) > 0.9 * SPEEDUP
        mav = mavlink2.MAVLink(None, srcSystem=200, srcComponent=190)
        beat = bytes(mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav))
        for _ in range(300):
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sender:
                sender.bind(("127.0.0.1", 0))
                sender.sendto(beat, ("127.0.0.1", sitl.vehicle_port))
        recovered = 0.0
        deadline = sitl.wait("SYSTEM_TIME").time_boot_ms + 120_000  # bounded in vehicle time, not in wall time
        while recovered <= 0.9 * SPEEDUP:  # the sweep runs every wall second: a window or two
            recovered = _achieved_speedup(sitl)
            assert sitl.wait("SYSTEM_TIME").time_boot_ms < deadline, f"speedup stayed at {recovered:.1f}"
        assert recovered > 0.9 * SPEEDUP
    finally:
        assert sitl.stop() == 0
