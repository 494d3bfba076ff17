"""The safe edges on a real vehicle process over UDP, where the pacing is the subject: what used to slow it for
good (300 one-shot senders). What used to end it (a far home, a 400 m/s target): tests/vehicle/test_safe_edges.py."""

from __future__ import annotations

import socket
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.e2e.conftest import start_sitl

pytestmark = pytest.mark.subprocess  # a vehicle process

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


@pytest.mark.long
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
