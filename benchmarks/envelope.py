"""The flight envelope's figures over MAVLink, in process (the vehicle process and link stepped by the script, ideal
world, truth navigation): for position-only GUIDED targets 60 m, 120 m (and 5 m down) and 300 m north of a 15 m
hover, the peak horizontal speed, the overshoot past the target and the largest lean; for a 400 m/s velocity target
streamed for 8 s, the peak speed and how far the vehicle goes after the stream stops (GUID_TIMEOUT). Issue 23's
figures of main are printed beside them.

    python benchmarks/envelope.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from sitl.physics import ROTATION
from tests.sitl.inprocess import InProcessVehicle, M

MAIN = {
    60.0: "21.9 m/s, overshoot 6.6-10.5 m",
    120.0: "flipped (roll 157 deg) in one of two runs",
    300.0: "54.5 m/s at 35 deg of tilt, overshoot about 170 m",
}


def _lean_deg(vehicle: InProcessVehicle) -> float:
    return math.degrees(math.acos(min(1.0, vehicle.process.vehicle.state[ROTATION].reshape(3, 3)[2, 2])))


def position_step(north_m: float, down_m: float) -> tuple[float, float, float]:
    """(peak horizontal speed [m/s], overshoot [m], peak lean [deg]) of a position-only target."""
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(15.0)
        start = vehicle.position_m
        vehicle.send(
            M.MAVLink_set_position_target_local_ned_message(
                0,
                1,
                1,
                M.MAV_FRAME_LOCAL_NED,
                0x0DF8,
                start[0] + north_m,
                -start[1],
                -(start[2] - down_m),
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
            )
        )
        peak = furthest = lean = 0.0
        for _ in range(int(10 * (north_m / 10.0 + 30.0))):
            vehicle.run(0.1)
            peak = max(peak, float(np.hypot(*vehicle.velocity_m_s[0:2])))
            furthest = max(furthest, vehicle.position_m[0] - start[0])
            lean = max(lean, _lean_deg(vehicle))
        return peak, furthest - north_m, lean
    finally:
        vehicle.close()


def velocity_stream() -> tuple[float, float]:
    """(peak speed [m/s], distance flown after the stream stopped [m]) of vx = 400 m/s streamed for 8 s."""
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(10.0)
        peak = 0.0
        for _ in range(80):
            vehicle.send(
                M.MAVLink_set_position_target_local_ned_message(
                    0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0DC7, 0, 0, 0, 400.0, 0, 0, 0, 0, 0, 0, 0
                )
            )
            vehicle.run(0.1)
            peak = max(peak, float(np.hypot(*vehicle.velocity_m_s[0:2])))
        silent_at = vehicle.position_m[0]
        vehicle.run(20.0)
        return peak, vehicle.position_m[0] - silent_at
    finally:
        vehicle.close()


def main() -> None:
    for north, down in ((60.0, 0.0), (120.0, 5.0), (300.0, 0.0)):
        peak, overshoot, lean = position_step(north, down)
        print(
            f"position {north:5.0f} m north, {down:g} m down: peak {peak:5.2f} m/s (WPNAV_SPEED 10), overshoot "
            f"{overshoot:5.3f} m, peak lean {lean:4.1f} deg; main: {MAIN[north]}"
        )
    peak, after = velocity_stream()
    print(
        f"velocity 400 m/s for 8 s: peak {peak:5.2f} m/s; {after:4.1f} m flown after the stream stopped "
        "(3 s to GUID_TIMEOUT, then braking); main: flown to 328 m/s, and the process died"
    )


if __name__ == "__main__":
    main()
