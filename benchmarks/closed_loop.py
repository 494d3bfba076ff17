"""Closed-loop throughput: autopilot + physics at 1 kHz, in process, on one core; and the paper grid's wall time.

Prints, in one run:
- cold compile time of the closed loop (empty numba cache, in a subprocess) and warm load time;
- steps per second of the compiled closed loop (gait walk at 1/3, circle reference, exact law, modified decoupler) in
  the ideal world, the realistic world, and the realistic world flown on the EKF, each the median over ``--rounds``
  fresh processes; with the open-loop physics alone (same machine, same run) as the baseline it cannot beat;
- the same flights with disturbance rejection on (ideal and realistic) and the baseline cascade (realistic), and
  their ratios to rejection off, round by round;
- with ``--baseline DIR``: the same flights from another checkout (e.g. ``git worktree add /tmp/before <commit>``),
  its rounds interleaved with this checkout's, so that both see the same machine (this 2-core machine's speed varies
  by tens of percent from minute to minute: the medians and the best rounds are compared);
- with ``--grid``: the wall time of ``tiltrotor-sim paper`` (120 flights of 120 s, 2 workers), cold and warm.

The last lines are ``closed_loop_steps_per_s N`` (ideal world), ``closed_loop_realistic_steps_per_s N`` (servos,
motors, drag, Dryden turbulence, mismatch) and ``closed_loop_realistic_ekf_steps_per_s N`` (the same flown on the
EKF and the simulated sensors); targets ≥ 1,200,000, ≥ 1,000,000 and ≥ 450,000.

    python benchmarks/closed_loop.py [--seconds 60] [--rounds 5] [--baseline DIR] [--grid]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_COMPILE = """
import time
t0 = time.perf_counter()
from autopilot.gaits import load_gait
try:  # fly(gait, reference, FlightConfig); a baseline checkout from before it took keywords
    from autopilot.controller import ControlChoice
    from sitl.closed_loop import FlightConfig, fly as _fly

    def fly(gait, reference, **options):
        choice = ControlChoice(**{k: options.pop(k) for k in ("controller", "law") if k in options})
        return _fly(gait, reference, FlightConfig(choice=choice, **options))
except ImportError:
    from sitl.closed_loop import fly
for law in ("exact", "paper"):
    fly(load_gait("walk").with_scale(3), "circle", law=law, duration_s=0.01)
print(time.perf_counter() - t0)
"""

#: One round in a fresh process, pinned to one core: each world's flight once, then the physics alone; JSON out.
_ROUND = """
import json, os, sys
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
import time
import numpy as np
from autopilot.gaits import load_gait
from autopilot.tilt import HarmonicTilt
from autopilot.vehicle_parameters import SEED
try:  # fly(gait, reference, FlightConfig); a baseline checkout from before it took keywords
    from autopilot.controller import ControlChoice
    from sitl.closed_loop import FlightConfig, fly as _fly

    def fly(gait, reference, **options):
        choice = ControlChoice(**{k: options.pop(k) for k in ("controller", "law") if k in options})
        return _fly(gait, reference, FlightConfig(choice=choice, **options))
except ImportError:
    from sitl.closed_loop import fly
from sitl.open_loop import fly_open_loop
from sitl.physics import FREE_FLIGHT
from sitl.plant import VehicleState
from sitl.world import IDEAL, load_world

seconds = float(sys.argv[1])
gait = load_gait("walk").with_scale(3)
realistic = load_world("realistic")
rates = {}
flights = [
    ("ideal", IDEAL, "truth", {}),
    ("realistic", realistic, "truth", {}),
    ("realistic+ekf", realistic, "ekf", {}),
]
try:
    from autopilot.gains import control_spec
    on = control_spec("pd", "on")
    flights += [
        ("ideal rejection", IDEAL, "truth", dict(spec=on)),
        ("realistic rejection", realistic, "truth", dict(spec=on)),
        ("realistic cascade", realistic, "truth", dict(spec=on, controller="cascade")),
    ]
except ImportError:  # a baseline checkout from before disturbance rejection
    rates.update({"ideal rejection": 0.0, "realistic rejection": 0.0, "realistic cascade": 0.0})
for name, world, nav, extra in flights:
    kwargs = dict(world=world, nav=nav, **extra)
    fly(gait, "circle", duration_s=0.01, **kwargs)  # compile or load outside the timed flight
    rates[name] = fly(gait, "circle", duration_s=seconds, log_rate_hz=10.0, **kwargs).steps_per_s
tilt = HarmonicTilt.create([0.0] * 4, [0.1] * 4, [0.0, 1.0, 2.0, 3.0], 1.0)
fly_open_loop(VehicleState.hover(SEED), np.zeros(4), tilt, 0.01, SEED, FREE_FLIGHT)
t0 = time.perf_counter()
fly_open_loop(VehicleState.hover(SEED), np.zeros(4), tilt, seconds, SEED, FREE_FLIGHT)
rates["physics"] = seconds * 1000 / (time.perf_counter() - t0)
print(json.dumps(rates))
"""
NAMES = (
    "ideal",
    "realistic",
    "realistic+ekf",
    "ideal rejection",
    "realistic rejection",
    "realistic cascade",
    "physics",
)


def _subprocess_seconds(code: str, env: dict[str, str]) -> float:
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return float(run.stdout.strip().splitlines()[-1])


def _command_seconds(args: list[str], env: dict[str, str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(args, capture_output=True, text=True, env=env, check=True)
    return time.perf_counter() - t0


def _round(checkout: Path | None, seconds: float) -> dict[str, float]:
    """One round of flights in a fresh process from ``checkout`` (None: this one), with that checkout's own cache
    (its sources' digest names it: two checkouts never share compiled code)."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    if checkout is not None:
        env["PYTHONPATH"] = str(checkout)
    run = subprocess.run(
        [sys.executable, "-c", _ROUND, str(seconds)], capture_output=True, text=True, env=env, cwd=checkout, check=True
    )
    return json.loads(run.stdout.strip().splitlines()[-1])


def _report(label: str, rounds: list[dict[str, float]]) -> dict[str, float]:
    medians = {name: statistics.median(r[name] for r in rounds) for name in NAMES}
    for name in NAMES:
        values = [r[name] for r in rounds]
        what = "physics alone (open loop, ode3)" if name == "physics" else f"closed loop, {name} world"
        print(f"{label:9s} {what:40s} {medians[name]:>11,.0f} steps/s (min {min(values):,.0f}, max {max(values):,.0f})")
    return medians


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="simulated seconds per timed flight")
    parser.add_argument("--rounds", type=int, default=5, help="fresh processes per checkout (medians are reported)")
    parser.add_argument("--baseline", type=Path, help="another checkout, measured in the same run, interleaved")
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
            print(
                f"tiltrotor-sim paper (120 flights x 120 s, 2 workers, whole command): cold {grid_cold:.1f} s, "
                f"warm {grid_warm:.1f} s (median of 3)"
            )

    checkouts = [None] if args.baseline is None else [args.baseline.resolve(), None]
    for checkout in checkouts:  # fill each checkout's cache before anything is timed
        _round(checkout, 0.01)
    rounds: dict[Path | None, list[dict[str, float]]] = {c: [] for c in checkouts}
    for _ in range(args.rounds):
        for checkout in checkouts:
            rounds[checkout].append(_round(checkout, args.seconds))
    if args.baseline is not None:
        before = _report("baseline", rounds[args.baseline.resolve()])
    medians = _report("this", rounds[None])
    if args.baseline is not None:
        compared = [name for name in NAMES if before[name] > 0.0]
        print(
            "this / baseline, medians: " + ", ".join(f"{name} {medians[name] / before[name]:.2f}x" for name in compared)
        )
        best = {c: {name: max(r[name] for r in rounds[c]) for name in NAMES} for c in checkouts}
        print(
            "this / baseline, best rounds (least disturbed by the machine's neighbours): "
            + ", ".join(f"{name} {best[None][name] / best[args.baseline.resolve()][name]:.2f}x" for name in compared)
        )
    closed = medians["ideal"]
    print(
        f"the autopilot and the loop take {(1 / closed - 1 / medians['physics']) * 1e9:.0f} ns of each "
        f"{1e9 / closed:.0f} ns tick (ideal world)"
    )
    # Disturbance rejection on against off, round by round (the same process flew both, one after the other).
    for world in ("ideal", "realistic"):
        ratios = [r[f"{world} rejection"] / r[world] for r in rounds[None]]
        print(
            f"disturbance rejection on / off, {world} world: median {statistics.median(ratios):.3f}x "
            f"(rounds {', '.join(f'{x:.3f}' for x in ratios)})"
        )
    ratios = [r["realistic cascade"] / r["realistic rejection"] for r in rounds[None]]
    print(f"cascade / feedback linearization (rejection on, realistic world): median {statistics.median(ratios):.3f}x")
    print(f"closed_loop_steps_per_s {closed:.0f}")
    print(f"closed_loop_realistic_steps_per_s {medians['realistic']:.0f}")
    print(f"closed_loop_realistic_ekf_steps_per_s {medians['realistic+ekf']:.0f}")


if __name__ == "__main__":
    main()
