"""Pacing drift of the vehicle process at --speedup 1: sim time against wall time over a long run.

A fresh ``sitl-tiltrotor`` is armed and hovering in GUIDED; a pymavlink client reads SYSTEM_TIME for ``--seconds``
of wall time (default 600) and prints the drift of sim time from wall time at the end, in percent.
The last line is ``sitl_pacing_drift_percent D`` (target |D| ≤ 1).

    python benchmarks/sitl_pacing.py [--seconds 600]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.e2e.conftest import start_sitl


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=600.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as work:
        vehicle = start_sitl(Path(work), speedup=1.0)
        try:
            vehicle.takeoff(3.0)
            first = vehicle.wait("SYSTEM_TIME")
            wall0 = time.monotonic()
            while time.monotonic() - wall0 < args.seconds:
                last = vehicle.wait("SYSTEM_TIME")
            wall = time.monotonic() - wall0
        finally:
            vehicle.stop()
    sim = (last.time_boot_ms - first.time_boot_ms) / 1000.0
    drift = 100.0 * (sim - wall) / wall
    print(f"{wall:.1f} s of wall time, {sim:.3f} s of sim time at --speedup 1: drift {drift:+.3f} %")
    print(f"sitl_pacing_drift_percent {drift:.3f}")


if __name__ == "__main__":
    main()
