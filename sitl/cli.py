"""``tiltrotor-sim``: in-process simulations of the tilt-rotor.

Subcommands:
    openloop   the model alone, rotors held at the analytic hover speed with α = 0, from the seed's airborne start.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from autopilot.frames import euler_from_rotation
from autopilot.parameters import PARAMETER_SETS, vehicle_parameters
from autopilot.tilt import HarmonicTilt
from sitl.integrators import METHODS
from sitl.open_loop import fly_open_loop
from sitl.physics import FREE_FLIGHT, PhysicsOptions
from sitl.vehicle import VehicleState


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    return value


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tiltrotor-sim", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    openloop = commands.add_parser(
        "openloop",
        help="hold the rotors at the analytic hover speed (α = 0) from the seed's airborne start and print the "
        "final state",
    )
    openloop.add_argument("--duration", type=_positive_float, default=10.0, help="flight time [s] (default 10)")
    openloop.add_argument("--step", type=_positive_float, default=1e-3, help="integrator step [s] (default 0.001)")
    openloop.add_argument("--method", choices=sorted(METHODS), default="ode3", help="integrator (default ode3)")
    openloop.add_argument("--params", choices=sorted(PARAMETER_SETS), default="seed", help="parameter set")
    openloop.add_argument("--no-gyroscopic", action="store_true", help="drop ω × I_B ω (the seed's eq. 4)")
    openloop.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    return parser


def _openloop(args: argparse.Namespace) -> int:
    params = vehicle_parameters(args.params)
    options = PhysicsOptions(gyroscopic=not args.no_gyroscopic, ground_height_m=FREE_FLIGHT.ground_height_m)
    start = VehicleState.hover(params)
    zero = [0.0, 0.0, 0.0, 0.0]
    tilt = HarmonicTilt.create(zero, zero, zero, 1.0)
    wall_start = time.perf_counter()
    flight = fly_open_loop(start, np.zeros(4), tilt, args.duration, params, options, args.method, args.step)
    wall_s = time.perf_counter() - wall_start
    final = flight.final
    drift_m = float(np.linalg.norm(final.position_m - start.position_m))
    result = {
        "duration_s": args.duration,
        "method": args.method,
        "params": args.params,
        "hover_rotor_speed_rad_s": params.hover_rotor_speed_rad_s(),
        "final": {
            "position_m": final.position_m.tolist(),
            "velocity_m_s": final.velocity_m_s.tolist(),
            "attitude_rpy_rad": euler_from_rotation(np.ascontiguousarray(final.rotation)).tolist(),
            "body_rate_rad_s": final.body_rate_rad_s.tolist(),
            "rotor_speed_rad_s": final.rotor_speed_rad_s.tolist(),
        },
        "drift_m": drift_m,
        "wall_s": wall_s,
    }
    if args.json:
        print(json.dumps(result))
    else:
        print(f"open loop, {args.duration:g} s, {args.method} at {args.step * 1e3:g} ms, parameters {args.params!r}")
        print(f"rotors held at ±{params.hover_rotor_speed_rad_s():.4f} rad/s, α = 0, from the seed's airborne start")
        for key, value in result["final"].items():
            print(f"  final {key:<18} {np.array2string(np.asarray(value), precision=9)}")
        print(f"  drift from start   {drift_m:.3e} m")
        print(f"  wall time          {wall_s:.3f} s (includes compilation on a cold cache)")
    return 0 if drift_m <= 1e-6 else 1


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tiltrotor-sim``; returns the process exit code."""
    args = _build_parser().parse_args(argv)
    if args.command == "openloop":
        return _openloop(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
