"""How fast the vehicle process runs: achieved speedup with default telemetry and one listening client.

For each requested speedup (50, 100, 200, 400, 800, 1600) a fresh ``sitl-tiltrotor`` is started, armed and flown in
GUIDED at 5 m (so the autopilot, not just the spool, runs), and a pymavlink client on 127.0.0.1 reads everything it
sends for 3 s of wall time; the achieved speedup is Δ(time_boot_ms) / Δ(wall) of SYSTEM_TIME. Also: the wall time of
a 120 s circle at --speedup 50 streamed at 20 Hz of vehicle time (target ≤ 3 s).

The requests go up until asking for more no longer raises the achieved speedup (a vehicle asked for more than it can
do runs flat out, without pacing). Then ``sitl_max_speedup N``: the highest achieved speedup over the runs with the
vehicle on the truth (``--nav
truth``, target ≥ 200); the last line, ``sitl_max_speedup_ekf N``, the same on its EKF (the vehicle's default,
target ≥ 150).

    python benchmarks/sitl_speedup.py
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.e2e.conftest import start_sitl


def achieved_speedup(requested: float, work: Path, *extra: str) -> float:
    vehicle = start_sitl(work, *extra, speedup=requested)
    try:
        vehicle.wait_aligned()
        vehicle.takeoff(5.0)
        samples = []
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            message = vehicle.wait("SYSTEM_TIME")
            samples.append((time.monotonic(), message.time_boot_ms))
        (wall0, boot0), (wall1, boot1) = samples[len(samples) // 3], samples[-1]
        return (boot1 - boot0) / 1000.0 / (wall1 - wall0)
    finally:
        vehicle.stop()


def circle_wall_time(work: Path) -> tuple[float, float]:
    vehicle = start_sitl(work, "--nav", "truth", speedup=50.0)
    try:
        vehicle.takeoff(5.0)
        start = vehicle.wait("SYSTEM_TIME")
        wall = time.monotonic()
        next_setpoint = 0.0
        while True:
            message = vehicle.wait(["SYSTEM_TIME", "LOCAL_POSITION_NED"])
            t = (message.time_boot_ms - start.time_boot_ms) / 1000.0
            if t >= next_setpoint:
                x, y = 5.0 * math.cos(0.1 * t), 5.0 * math.sin(0.1 * t)
                vehicle.link.mav.set_position_target_local_ned_send(
                    message.time_boot_ms,
                    1,
                    0,
                    1,
                    0b110111000000,
                    x,
                    -y,
                    -5.0,
                    -0.5 * math.sin(0.1 * t),
                    -0.5 * math.cos(0.1 * t),
                    0,
                    0,
                    0,
                    0,
                    0,
                    0,
                )
                next_setpoint = t + 0.05
            if t >= 120.0:
                elapsed = time.monotonic() - wall
                return elapsed, 120.0 / elapsed
    finally:
        vehicle.stop()


def main() -> None:
    with tempfile.TemporaryDirectory() as work:
        elapsed, speedup = circle_wall_time(Path(work))
        print(f"120 s circle at --speedup 50, 20 Hz setpoints: {elapsed:.2f} s wall (achieved {speedup:.1f}x)")
        best = 0.0
        for requested in (50, 100, 200, 400, 800, 1600):
            achieved = achieved_speedup(requested, Path(work), "--nav", "truth")
            saturated = achieved < 0.8 * requested and achieved <= 1.05 * best  # asking for more no longer helps
            best = max(best, achieved)
            print(f"requested {requested:>5}x: achieved {achieved:7.1f}x")
            if saturated:
                break
    print(f"sitl_max_speedup {best:.0f}")
    with tempfile.TemporaryDirectory() as work:  # the same on the EKF and the simulated sensors
        best_ekf = 0.0
        for requested in (50, 100, 200, 400, 800):
            achieved = achieved_speedup(requested, Path(work), "--nav", "ekf")
            saturated = achieved < 0.8 * requested and achieved <= 1.05 * best_ekf
            best_ekf = max(best_ekf, achieved)
            print(f"--nav ekf: requested {requested:>5}x: achieved {achieved:7.1f}x")
            if saturated:
                break
    print(f"sitl_max_speedup_ekf {best_ekf:.0f}")


if __name__ == "__main__":
    main()
