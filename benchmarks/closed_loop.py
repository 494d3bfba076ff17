"""Closed-loop throughput: autopilot + physics at 1 kHz, in process, on one core; and the paper grid's wall time.

Prints, in one run:
- cold compile time of the closed loop (empty numba cache, in a subprocess) and warm load time;
- steps per second of the compiled closed loop (gait walk at 1/3, circle reference, exact law, modified decoupler),
  with the open-loop physics alone (same machine, same run) as the baseline it cannot beat;
- with ``--grid``: the wall time of ``tiltrotor-sim paper`` (120 flights of 120 s, 2 workers), cold and warm.

The last lines are ``closed_loop_steps_per_s N`` (ideal world) and ``closed_loop_realistic_steps_per_s N`` (the
realistic world: servos, motors, drag, Dryden turbulence, mismatch), medians of the repeats; targets ≥ 1,000,000 and
≥ 500,000; ``closed_loop_realistic_ekf_steps_per_s N`` (the realistic world flown on the EKF and the simulated
sensors), target ≥ 300,000; with ``--grid`` the warm paper grid, target ≤ 10 s.

    python benchmarks/closed_loop.py [--seconds 120] [--repeats 5] [--grid]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

_COMPILE = """
import time
t0 = time.perf_counter()
from autopilot.gaits import load_gait
from sitl.closed_loop import fly
for law in ("exact", "paper"):
    fly(load_gait("walk").with_scale(3), "circle", law=law, duration_s=0.01)
print(time.perf_counter() - t0)
"""


def _subprocess_seconds(code: str, env: dict[str, str]) -> float:
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return float(run.stdout.strip().splitlines()[-1])


def _command_seconds(args: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, capture_output=True, text=True, env=env, check=True)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=120.0, help="simulated seconds per timed flight")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--grid", action="store_true", help="also time the whole paper grid (cold and warm)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        cold = _subprocess_seconds(_COMPILE, env)
        warm = _subprocess_seconds(_COMPILE, env)
        print(f"compile: cold {cold:.1f} s (empty cache), warm {warm:.1f} s (both laws)")
        if args.grid:
            grid = [sys.executable, "-m", "sitl.offline.sim_cli", "paper", "--workers", "2"]
            grid_cold = _command_seconds(grid, dict(os.environ, NUMBA_CACHE_DIR=tempfile.mkdtemp()))
            grid_warm = statistics.median(_command_seconds(grid, dict(os.environ)) for _ in range(3))
            print(f"tiltrotor-sim paper (120 flights x 120 s, 2 workers, whole command): cold {grid_cold:.1f} s, "
                  f"warm {grid_warm:.1f} s (median of 3)")

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core

    import numpy as np

    from autopilot.gaits import load_gait
    from autopilot.tilt import HarmonicTilt
    from autopilot.vehicle_parameters import SEED
    from sitl.closed_loop import fly
    from sitl.open_loop import fly_open_loop
    from sitl.physics import FREE_FLIGHT
    from sitl.plant import VehicleState
    from sitl.world import IDEAL, load_world

    gait = load_gait("walk").with_scale(3)
    fly(gait, "circle", duration_s=0.01)
    realistic = load_world("realistic")
    fly(gait, "circle", duration_s=0.01, world=realistic)
    measured = {}
    fly(gait, "circle", duration_s=0.01, world=realistic, nav="ekf")
    for name, world, nav in (("ideal", IDEAL, "truth"), ("realistic", realistic, "truth"),
                             ("realistic+ekf", realistic, "ekf")):
        rates = []
        for _ in range(args.repeats):
            flight = fly(gait, "circle", duration_s=args.seconds, log_rate_hz=10.0, world=world, nav=nav)
            rates.append(flight.steps_per_s)
        measured[name] = statistics.median(rates)
        print(f"closed loop, {name} world (walk 1/3, circle, exact, modified): {measured[name]:,.0f} steps/s "
              f"(min {min(rates):,.0f}, max {max(rates):,.0f}), {measured[name] / 1000:.0f}x real time at 1 kHz")
    closed = measured["ideal"]

    tilt = HarmonicTilt.create([0.0] * 4, [0.1] * 4, [0.0, 1.0, 2.0, 3.0], 1.0)
    fly_open_loop(VehicleState.hover(SEED), np.zeros(4), tilt, 0.01, SEED, FREE_FLIGHT)
    t0 = time.perf_counter()
    fly_open_loop(VehicleState.hover(SEED), np.zeros(4), tilt, args.seconds, SEED, FREE_FLIGHT)
    physics = args.seconds * 1000 / (time.perf_counter() - t0)
    print(f"baseline: physics alone (open loop, ode3): {physics:,.0f} steps/s; the autopilot takes "
          f"{(1 / closed - 1 / physics) * 1e9:.0f} ns of each {1e9 / closed:.0f} ns tick")
    print(f"closed_loop_steps_per_s {closed:.0f}")
    print(f"closed_loop_realistic_steps_per_s {measured['realistic']:.0f}")
    print(f"closed_loop_realistic_ekf_steps_per_s {measured['realistic+ekf']:.0f}")


if __name__ == "__main__":
    main()
