"""The safe edges of the vehicle over UDP, in process: what used to end the process (a far home, a 400 m/s target)."""

from __future__ import annotations

import math
from pathlib import Path

from pymavlink import mavutil

from tests.vehicle.stepped import start_stepped

MAV = mavutil.mavlink
SPEEDUP = 10.0


def test_a_far_home_and_a_400_m_s_target_leave_the_vehicle_flying(tmp_path: Path) -> None:
    """Both used to end the process within seconds (struct.error packing HOME_POSITION.altitude and
    GLOBAL_POSITION_INT.vx); now the home is FAILED, the velocity shaped to WPNAV_SPEED, and the process flies on."""
    sitl = start_stepped(tmp_path, "--nav", "truth", speedup=SPEEDUP)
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
        assert sitl.alive()
        assert math.hypot(sitl.wait("LOCAL_POSITION_NED").vx, 0) < 12.0
        assert sitl.wait("HOME_POSITION").altitude == home.altitude
    finally:
        assert sitl.stop() == 0
