"""Open-loop physics throughput: compiled model derivative + ode3 step, on one core.

Prints, in one run:
- cold compile time (fresh numba cache in a subprocess) and warm load time (cache filled);
- steps per second of the compiled loop (ode3 and RK4, time-varying tilt) and of two baselines: the same step
  driven one tick at a time from Python (``Plant.step``) and the uncompiled step (``NUMBA_DISABLE_JIT=1``);
- the position error of ode3 at 1 ms against DOP853 (rtol 1e-10, atol 1e-12) on the 10 s test manoeuvre.

The last line is ``step_steps_per_s N``: ode3 with a harmonic (time-varying) tilt, median of the repeats.

    python benchmarks/step.py [--steps 2000000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

_COMPILE_SNIPPET = """
import time
t0 = time.perf_counter()
import numpy as np
from autopilot.vehicle_parameters import SEED
from autopilot.tilt import HarmonicTilt
from sitl.open_loop import fly_open_loop
from sitl.physics import FREE_FLIGHT
from sitl.plant import VehicleState
tilt = HarmonicTilt.create([0.0] * 4, [0.1] * 4, [0.0] * 4, 1.0)
for method in ("ode3", "rk4"):
    fly_open_loop(VehicleState.hover(SEED), np.zeros(4), tilt, 0.01, SEED, FREE_FLIGHT, method)
print(time.perf_counter() - t0)
"""

_UNCOMPILED_SNIPPET = """
import time
import numpy as np
from autopilot.vehicle_parameters import SEED
from autopilot.tilt import HarmonicTilt
from sitl.open_loop import fly_open_loop
from sitl.physics import FREE_FLIGHT
from sitl.plant import VehicleState
tilt = HarmonicTilt.create([0.0] * 4, [0.1] * 4, [0.0] * 4, 1.0)
t0 = time.perf_counter()
fly_open_loop(VehicleState.hover(SEED), np.zeros(4), tilt, 2.0, SEED, FREE_FLIGHT, "ode3")
print(2000 / (time.perf_counter() - t0))
"""


def _subprocess_float(snippet: str, env: dict[str, str]) -> float:
    run = subprocess.run([sys.executable, "-c", snippet], capture_output=True, text=True, env=env, check=True)
    return float(run.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=2_000_000, help="steps per timed run (default 2e6)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per case (default 5)")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})  # one core

    with tempfile.TemporaryDirectory() as cache_dir:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
        cold_s = _subprocess_float(_COMPILE_SNIPPET, env)
        warm_s = _subprocess_float(_COMPILE_SNIPPET, env)
    print(f"compile: cold {cold_s:.2f} s (empty cache), warm {warm_s:.2f} s (cache filled), ode3 + rk4 loops")

    import numpy as np

    from autopilot.tilt import HarmonicTilt
    from autopilot.vehicle_parameters import SEED
    from sitl.open_loop import fly_open_loop
    from sitl.physics import FREE_FLIGHT
    from sitl.plant import Plant, VehicleState
    from sitl.reference_solution import CHECK_MANOEUVRE, fly_manoeuvre, solve_reference

    tilt = HarmonicTilt.create([0.0] * 4, [0.1, 0.12, 0.08, 0.11], [0.0, 1.0, 2.0, 3.0], 1.0)
    start = VehicleState.hover(SEED)
    duration_s = args.steps * 1e-3
    rates: dict[str, float] = {}
    for method in ("ode3", "rk4"):
        fly_open_loop(start, np.zeros(4), tilt, 0.01, SEED, FREE_FLIGHT, method)  # warm
        samples = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            fly_open_loop(start, np.zeros(4), tilt, duration_s, SEED, FREE_FLIGHT, method)
            samples.append(args.steps / (time.perf_counter() - t0))
        rates[method] = statistics.median(samples)
        print(
            f"{method:>4} compiled loop, harmonic tilt: {rates[method]:>12,.0f} steps/s "
            f"(min {min(samples):,.0f}, max {max(samples):,.0f})"
        )

    vehicle = Plant(SEED, FREE_FLIGHT, start)
    n_python = 20_000
    zero = np.zeros(4)
    t0 = time.perf_counter()
    for _ in range(n_python):
        vehicle.step(zero, tilt)
    python_rate = n_python / (time.perf_counter() - t0)
    print(f"baseline: Plant.step from Python (compiled step, Python tick): {python_rate:>10,.0f} steps/s")
    uncompiled_rate = _subprocess_float(_UNCOMPILED_SNIPPET, dict(os.environ, NUMBA_DISABLE_JIT="1"))
    print(f"baseline: uncompiled step (NUMBA_DISABLE_JIT=1):                {uncompiled_rate:>10,.0f} steps/s")
    print(
        f"speed-up of the compiled loop: {rates['ode3'] / python_rate:,.0f}x over the Python tick, "
        f"{rates['ode3'] / uncompiled_rate:,.0f}x over uncompiled"
    )

    reference = solve_reference(CHECK_MANOEUVRE, SEED, FREE_FLIGHT)
    flight = fly_manoeuvre(CHECK_MANOEUVRE, SEED, FREE_FLIGHT, "ode3", 1e-3)
    error_m = float(np.linalg.norm(flight.final.position_m - reference[:3]))
    print(
        f"ode3 at 1 ms vs DOP853 (rtol 1e-10, atol 1e-12), 10 s manoeuvre: position error {error_m:.2e} m "
        f"after {np.linalg.norm(reference[:3]):.0f} m of flight"
    )
    print(f"step_steps_per_s {rates['ode3']:.0f}")


if __name__ == "__main__":
    main()
