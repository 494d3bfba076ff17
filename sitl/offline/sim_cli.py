"""``tiltrotor-sim``: in-process simulations of the tilt-rotor.

Subcommands:
    openloop   the model alone, rotors held at the analytic hover speed with α = 0, from the seed's airborne start;
    fly        one closed-loop flight (gait, decoupler, law, reference);
    paper      the seed's experiment grid, in parallel, with its tables and radar charts;
    claims     the seed's claims as numbers, from grid files;
    campaign   thousands of flights over factors and random draws on Dask, and their statistical report.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from autopilot.controller import CONTROLLERS, ControlChoice
from autopilot.decoupler import DECOUPLERS, FEEDFORWARDS
from autopilot.feedback_linearization import LAWS
from autopilot.frames import euler_from_rotation
from autopilot.gains import DISTURBANCE_REJECTION, POSITION_LOOPS, control_spec
from autopilot.gaits import GaitError, load_gait
from autopilot.references import REFERENCES
from autopilot.singularity import flying_scale
from autopilot.tilt import HarmonicTilt
from autopilot.vehicle_parameters import PARAMETER_SETS, vehicle_parameters
from sitl.argtypes import positive_float, positive_int
from sitl.closed_loop import STARTS, FlightConfig, fly
from sitl.integrators import METHODS
from sitl.offline.campaign.cli import add_campaign_parser, campaign_main
from sitl.offline.claims import claims_json, claims_table, load_grid, summarize
from sitl.offline.paper import (
    SCALE_POLICIES,
    default_workers,
    paper_cases,
    results_markdown,
    timed_grid,
    write_outputs,
)
from sitl.offline.servo_sweep import DEFAULT_LAGS_MS, servo_sweep, sweep_json, sweep_markdown
from sitl.open_loop import fly_open_loop
from sitl.physics import FREE_FLIGHT, PhysicsOptions
from sitl.plant import VehicleState
from sitl.world import builtin_profiles, load_world


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tiltrotor-sim", description=__doc__.split("\n")[0])
    commands = parser.add_subparsers(dest="command", required=True)
    openloop = commands.add_parser(
        "openloop",
        help="hold the rotors at the analytic hover speed (α = 0) from the seed's airborne start and print the "
        "final state",
    )
    openloop.add_argument("--duration", type=positive_float, default=10.0, help="flight time [s] (default 10)")
    openloop.add_argument("--step", type=positive_float, default=1e-3, help="integrator step [s] (default 0.001)")
    openloop.add_argument("--method", choices=sorted(METHODS), default="ode3", help="integrator (default ode3)")
    openloop.add_argument("--params", choices=sorted(PARAMETER_SETS), default="seed", help="parameter set")
    openloop.add_argument("--no-gyroscopic", action="store_true", help="drop ω × I_B ω (the seed's eq. 4)")
    openloop.add_argument("--json", action="store_true", help="print one JSON object instead of text")

    fly_cmd = commands.add_parser("fly", help="one closed-loop flight in process")
    fly_cmd.add_argument(
        "--gait", default="walk", help="catalog name, fixed:A1,A2,A3,A4 or a .toml file (default walk)"
    )
    fly_cmd.add_argument("--period", type=positive_float, help="gait period T [s] (default: the gait's)")
    fly_cmd.add_argument(
        "--scale",
        type=_scale,
        default="auto",
        help="gait scale n, or 'auto': the smallest regular n with a hover trim (default auto)",
    )
    fly_cmd.add_argument("--decoupler", choices=sorted(DECOUPLERS), default="modified")
    fly_cmd.add_argument("--law", choices=sorted(LAWS), default="exact")
    fly_cmd.add_argument("--reference", choices=sorted(REFERENCES), default="circle")
    fly_cmd.add_argument("--duration", type=positive_float, default=120.0, help="flight time [s] (default 120)")
    fly_cmd.add_argument(
        "--start",
        choices=STARTS,
        default="seed",
        help="seed: airborne at the origin, 300 rad/s, free flight; ground: at rest on Z = 0, reference raised by 1 m",
    )
    fly_cmd.add_argument("--params", choices=sorted(PARAMETER_SETS), default="seed", help="parameter set")
    _world_arguments(fly_cmd)
    fly_cmd.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    fly_cmd.add_argument("--csv", type=Path, help="write the flight log (100 Hz; 1 kHz with --rrd) as CSV")
    fly_cmd.add_argument("--rrd", type=Path, help="write a Rerun recording at the full physics rate (docs/gcs.md)")

    paper = commands.add_parser(
        "paper", help="the seed's grid: 5 gaits x 3 periods x 2 decouplers x 2 references x 2 laws"
    )
    paper.add_argument(
        "--workers", type=positive_int, default=default_workers(), help="parallel processes (default: one per core)"
    )
    paper.add_argument("--duration", type=positive_float, default=120.0, help="flight time per case [s]")
    paper.add_argument(
        "--scales",
        choices=SCALE_POLICIES,
        default="analysis",
        help="analysis: the scale the gait analysis requires; seed: the seed's (default analysis)",
    )
    _world_arguments(paper)
    paper.add_argument("--json", type=Path, help="write the results as JSON (and the table as Markdown beside it)")
    paper.add_argument("--figures", type=Path, help="directory for the radar charts")
    claims = commands.add_parser(
        "claims", help="the seed's claims as numbers, from grid files of paper --json, side by side"
    )
    claims.add_argument("grids", type=Path, nargs="+", help="grid result files (tiltrotor-sim paper --json)")
    claims.add_argument("--json", action="store_true", help="print a JSON list instead of the Markdown table")
    sweep = commands.add_parser(
        "servo-sweep", help="the modified decoupler's three feed-forwards against a tilt-servo lag (ideal otherwise)"
    )
    sweep.add_argument(
        "--lags",
        type=_lags,
        default=DEFAULT_LAGS_MS,
        help="servo time constants [ms], comma-separated (default " + ",".join(f"{v:g}" for v in DEFAULT_LAGS_MS) + ")",
    )
    sweep.add_argument("--gait", default="walk", help="gait (default walk, scaled as fly --scale auto scales it)")
    sweep.add_argument("--period", type=positive_float, default=1.0, help="gait period T [s] (default 1)")
    sweep.add_argument("--reference", choices=sorted(REFERENCES), default="circle", help="reference (default circle)")
    sweep.add_argument("--duration", type=positive_float, default=60.0, help="flight time [s] (default 60)")
    sweep.add_argument("--json", action="store_true", help="print JSON instead of the Markdown table")
    add_campaign_parser(commands)
    return parser


def _lags(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated milliseconds, got {text!r}") from None
    if not values or any(not (math.isfinite(v) and v > 0.0) for v in values):
        raise argparse.ArgumentTypeError(f"servo lags must be finite and > 0 ms, got {text!r}")
    return values


def _servo_sweep(args: argparse.Namespace) -> int:
    rows = servo_sweep(args.lags, args.gait, args.period, args.reference, args.duration)
    print(sweep_json(rows) if args.json else sweep_markdown(rows), end="")
    return 0


def _claims(args: argparse.Namespace) -> int:
    summaries = [summarize(load_grid(path), str(path)) for path in args.grids]
    print(json.dumps(claims_json(summaries)) if args.json else claims_table(summaries), end="")
    return 0


def _world_arguments(command: argparse.ArgumentParser) -> None:
    command.add_argument(
        "--world",
        default="ideal",
        help=f"world profile: {', '.join(builtin_profiles())} or a .toml file (docs/world.md; default ideal)",
    )
    command.add_argument(
        "--feedforward",
        choices=sorted(FEEDFORWARDS),
        default="preview",
        help="the modified decoupler's gait feed-forward: preview (zero-phase, uses the gait's "
        "future), causal, or servo (the preview of the tilt the world's servos reach) (default preview)",
    )
    command.add_argument(
        "--plant-gyro",
        choices=("on", "off"),
        default="on",
        help="the plant's gyroscopic term ω × I_B ω (the seed's plant has none; default on)",
    )
    command.add_argument(
        "--nav",
        choices=("truth", "ekf"),
        default="truth",
        help="what the autopilot flies on: the true state (the seed's reproduction) or the EKF fed "
        "by simulated sensors (docs/estimation.md; default truth)",
    )
    command.add_argument(
        "--position-loop",
        choices=sorted(POSITION_LOOPS),
        default="pd",
        help="horizontal position loop: pd, or pid (adds an integral: removes steady offsets; default pd)",
    )
    command.add_argument(
        "--disturbance-rejection",
        choices=DISTURBANCE_REJECTION,
        default="off",
        help="integrals on every output channel and the horizontal position (docs/control.md); off is the seed's "
        "law (default off)",
    )
    command.add_argument(
        "--controller",
        choices=tuple(CONTROLLERS),
        default="fl",
        help="fl: feedback linearization with the decoupler (the seed's); cascade: the baseline multirotor "
        "controller (docs/control.md; default fl)",
    )


def _scale(text: str) -> int | str:
    return "auto" if text == "auto" else positive_int(text)


def _fly(args: argparse.Namespace) -> int:
    params = vehicle_parameters(args.params)
    gait = load_gait(args.gait)
    if args.period is not None:
        gait = gait.with_period(args.period)
    if args.scale == "auto":
        try:
            scale = flying_scale(gait, params)
        except ValueError as error:
            print(f"tiltrotor-sim: error: {error}; give --scale", file=sys.stderr)
            return 2
    else:
        scale = args.scale
    gait = gait.with_scale(scale)
    world = load_world(args.world)
    flight = fly(
        gait,
        args.reference,
        FlightConfig(
            choice=ControlChoice(
                controller=args.controller, law=args.law, decoupler=args.decoupler, feedforward=args.feedforward
            ),
            world=world,
            nav=args.nav,
            duration_s=args.duration,
            start=args.start,
            params=params,
            spec=control_spec(args.position_loop, args.disturbance_rejection),
            log_rate_hz=1000.0 if args.rrd is not None else 100.0,
            gyroscopic=args.plant_gyro == "on",
        ),
    )
    if args.rrd is not None:
        from sitl.recording import record_in_process_flight

        record_in_process_flight(
            flight,
            gait.period_s,
            args.rrd,
            f"in-process {gait.label} {args.reference} {args.decoupler} {args.law}",
            on_ekf=args.nav == "ekf",
        )
    final = flight.final
    result = {
        "gait": gait.name,
        "period_s": gait.period_s,
        "scale": gait.scale,
        "decoupler": args.decoupler,
        "law": args.law,
        "reference": args.reference,
        "duration_s": args.duration,
        "start": args.start,
        "world": world.name,
        "feedforward": args.feedforward,
        "plant_gyro": args.plant_gyro == "on",
        "position_loop": args.position_loop,
        "disturbance_rejection": args.disturbance_rejection,
        "controller": args.controller,
        "nav": args.nav,
        **dataclasses.asdict(flight.outcome()),
        "error_window_s": [flight.metrics.window_start_s, flight.metrics.window_end_s],
        "estimation_error": dataclasses.asdict(flight.estimation_error())
        if args.nav == "ekf"
        else {
            "position_rms_m": 0.0,
            "velocity_rms_m_s": 0.0,
            "attitude_rms_rad": 0.0,
            "nees_mean": None,  # no filter, no consistency
            "nees_inside_95": None,
        },
        "final": {
            "position_m": final.position_m.tolist(),
            "attitude_rpy_rad": final.euler_rad().tolist(),
            "rotor_speed_rad_s": final.rotor_speed_rad_s.tolist(),
            "tilt_rad": flight.final_tilt_rad.tolist(),
        },
    }
    if args.csv is not None:
        flight.log.to_csv(str(args.csv))
    if args.json:
        print(json.dumps(result))
    else:
        print(
            f"{gait.label}, {args.reference}, "
            + (
                f"{args.decoupler} decoupler ({args.feedforward} feed-forward), {args.law} law"
                if args.controller == "fl"  # the one controller that flies the law and the decoupler
                else f"{args.controller} controller"
            )
            + f", disturbance rejection {args.disturbance_rejection}, {args.duration:g} s from the {args.start} "
            f"start, world {world.name}"
        )
        print(
            f"  sup error {flight.metrics.sup_error_m:.6g} m, rms {flight.metrics.rms_error_m:.6g} m "
            f"(t in [{flight.metrics.window_start_s:g}, {flight.metrics.window_end_s:g}] s)"
        )
        print(
            f"  guard: {flight.singular_events} damped, {flight.clipped_events} clipped; rotor limit "
            f"{flight.rotor_saturated_steps} steps; tilt limit {flight.tilt_limited_events} ticks"
        )
        print(
            f"  final position {np.array2string(final.position_m, precision=4)} m, attitude "
            f"{np.array2string(final.euler_rad(), precision=4)} rad"
        )
        print(f"  {flight.steps_per_s:,.0f} steps/s")
        if args.csv is not None:
            print(f"  log written to {args.csv}")
        if args.rrd is not None:
            print(f"  recording written to {args.rrd} (open it with: rerun {args.rrd})")
    return 0


def _paper(args: argparse.Namespace) -> int:
    cases = paper_cases(
        args.duration,
        args.scales,
        world=args.world,
        feedforward=args.feedforward,
        plant_gyro=args.plant_gyro == "on",
        position_loop=args.position_loop,
        nav=args.nav,
        disturbance_rejection=args.disturbance_rejection,
        controller=args.controller,
    )
    results, wall_s = timed_grid(cases, args.workers)
    written = write_outputs(results, wall_s, args.scales, args.json, args.figures)
    print(results_markdown(results))
    print(f"{len(cases)} flights of {args.duration:g} s on {args.workers} workers in {wall_s:.1f} s wall")
    for path in written:
        print(f"wrote {path}")
    return 0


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
    handlers = {
        "openloop": _openloop,
        "fly": _fly,
        "paper": _paper,
        "claims": _claims,
        "campaign": campaign_main,
        "servo-sweep": _servo_sweep,
    }
    try:
        return handlers[args.command](args)
    except (GaitError, ValueError) as error:
        print(f"tiltrotor-sim: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
