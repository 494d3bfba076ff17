"""``gcs-fly``: fly one of the seed's references over MAVLink, measure it, and (optionally) record it for Rerun.

Waits for the vehicle, sets the gait parameters, arms, takes off in GUIDED to the altitude, goes to the reference's
start, and from a whole gait period on streams SET_POSITION_TARGET_LOCAL_NED (position, velocity, acceleration) at
20 Hz of the **vehicle's** clock (time_boot_ms), so the flight is the same at any ``--speedup``. Then BRAKE and LAND.
The error is ‖P − P_ref‖ from LOCAL_POSITION_NED against the reference at the same vehicle time, summarised by the one
metric of :mod:`autopilot.metrics`. Any step that fails ends the flight safely (LAND) with a message and exit code 1.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autopilot import frames
from autopilot.controller import CONTROLLERS
from autopilot.decoupler import DECOUPLERS, FEEDFORWARDS
from autopilot.feedback_linearization import LAWS
from autopilot.gains import DISTURBANCE_REJECTION
from autopilot.metrics import tracking_metrics
from autopilot.modes import Mode
from autopilot.parameter_table import GAIT_TYPES
from autopilot.references import REFERENCES, Reference
from autopilot.setpoint import SETPOINT_ACCELERATION, SETPOINT_POSITION, SETPOINT_VELOCITY
from gcs_scripts.sampler import TelemetrySampler
from gcs_scripts.vehicle_link import MAV, Interrupted, LinkError, VehicleLink, flight_streams
from sitl.lifecycle import EXIT_SIGNALLED, ChildProcess, SignalDeadline

_CONTROLLER_NAMES = {number: name for name, number in CONTROLLERS.items()}
_FEEDFORWARD_NAMES = {number: name for name, number in FEEDFORWARDS.items()}
VEHICLE_READY = "sitl-tiltrotor ready"  # the vehicle's readiness line (sitl.mavlink.cli.READY)
READY_PROGRESS_INTERVAL_S = 10.0  # wall time between two lines while waiting for a spawned vehicle
STOP_DEADLINE_S = 4.0  # after SIGINT/SIGTERM, gcs-fly and its vehicle are gone within this [wall s]

SETPOINT_INTERVAL_S = 0.05  # 20 Hz of vehicle time: one setpoint per LOCAL_POSITION_NED
STATE_INTERVAL_S = 0.5  # [vehicle s] the takeoff target and the landed state, read by the takeoff and landing waits
PROGRESS_INTERVAL_S = 10.0  # vehicle time between two progress lines while flying the reference
RECORD_FLUSH_INTERVAL_S = 0.2  # wall time between two batches logged to Rerun


def _vehicle_argv(command: str, port: int, speedup: float, nav: str) -> list[str]:
    """The vehicle process to start: ``command`` (shell words; empty: this Python's ``-m sitl.mavlink``) flying on
    ``nav`` (truth or ekf), sending to 127.0.0.1:``port``, on a UDP and a TCP port the system chooses."""
    program = shlex.split(command) if command.strip() else [sys.executable, "-m", "sitl.mavlink"]
    return [
        *program,
        "--udp",
        str(port),
        "--local-port",
        "0",
        "--tcp",
        "0",
        "--speedup",
        f"{speedup:g}",
        "--nav",
        nav,
        "--log-level",
        "warning",
    ]


def _start_vehicle(
    argv: list[str], stop: SignalDeadline, vehicle: VehicleLink, say: Callable[[str], None]
) -> ChildProcess | None:
    """Start the vehicle process and wait for its readiness line as long as it lives (it compiles its flight loop on
    a first run), saying what is awaited every 10 s. None when it exited first (its last stderr lines are told)."""
    child = ChildProcess(argv, VEHICLE_READY)
    stop.children.append(child)
    say(f"started the vehicle process (pid {child.pid}); waiting for its readiness line")
    if child.wait_ready(
        "the vehicle process's readiness line (a first run compiles the flight loop)",
        say,
        READY_PROGRESS_INTERVAL_S,
        stopped=lambda: vehicle.interrupted,
    ):
        say(f"vehicle process ready after {child.ready_after_s:.1f} s")
        return child
    if vehicle.interrupted:
        return child
    code = child.stop()
    lines = child.last_stderr()
    say(
        f"the vehicle process exited with code {code} before it was ready"
        + (";\n" + "\n".join(f"  | {line}" for line in lines) if lines else " (nothing on its stderr)")
    )
    return None


def fly_reference(
    vehicle: VehicleLink,
    reference: Reference,
    duration_s: float,
    recorder=None,
    gait_period_s: float = 1.0,
    progress: Callable[[str], None] = lambda _text: None,
) -> dict[str, float]:
    """Take off to the reference's altitude, fly ``reference`` for ``duration_s`` [vehicle s], brake and land.

    Setpoints go out on every LOCAL_POSITION_NED (asked for at 20 Hz of vehicle time), stamped with its
    time_boot_ms. ``progress`` is told each step. Returns the metrics, the number of samples and the achieved
    speedup."""
    altitude_m = float(reference.origin_m[2])
    _take_off(vehicle, altitude_m, progress)
    start_point = frames.vector_seed_to_ned(reference.sample(0.0)[SETPOINT_POSITION])
    _go_to(vehicle, start_point)
    # Start on a gait-cycle boundary, one whole cycle ahead, as the in-process flights do.
    period_ms = int(round(gait_period_s * 1000))
    start_ms = (vehicle.wait("LOCAL_POSITION_NED").time_boot_ms // period_ms + 2) * period_ms
    progress(f"at the start; flying for {duration_s:g} s from vehicle time {start_ms / 1000:g} s")
    flown = _stream_reference(vehicle, reference, duration_s, start_ms, start_point, recorder, progress)
    progress("reference flown; braking and landing")
    vehicle.set_mode(Mode.BRAKE, "BRAKE")
    vehicle.command(MAV.MAV_CMD_NAV_LAND, what="land")
    _wait_landed(vehicle, 120.0 + altitude_m * 4.0)
    progress("landed")
    metrics = tracking_metrics(flown.times_s, flown.errors_m, duration_s)
    return {
        "sup_error_m": metrics.sup_error_m,
        "rms_error_m": metrics.rms_error_m,
        "error_window_s": [metrics.window_start_s, metrics.window_end_s],
        "achieved_speedup": flown.achieved_speedup,
        "reference_wall_s": flown.wall_s,
        "samples": len(flown.times_s),
        "reference_start_time_boot_ms": start_ms,
    }


def _take_off(vehicle: VehicleLink, altitude_m: float, progress: Callable[[str], None]) -> None:
    """Wait for the navigation filter (EKF_STATUS_REPORT: horizontal position valid), GUIDED, arm, take off to
    ``altitude_m`` [m above home] and wait until the takeoff target holds that altitude (POSITION_TARGET_LOCAL_NED: the
    instant ArduPilot and this vehicle end the takeoff; its wording is not waited for)."""
    vehicle.wait(
        "EKF_STATUS_REPORT",
        lambda m: m.flags & MAV.EKF_POS_HORIZ_ABS,
        120.0,
        "the navigation filter aligned (EKF_STATUS_REPORT)",
    )
    vehicle.set_mode(Mode.GUIDED, "GUIDED")
    vehicle.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, what="arm")
    progress("armed")
    vehicle.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude_m, what="takeoff")
    vehicle.wait(
        "POSITION_TARGET_LOCAL_NED",
        lambda m: abs(m.z + altitude_m) < 1e-3 and m.vz == 0.0,  # NED: z is down
        120.0,
        f"the takeoff target at {altitude_m:g} m (POSITION_TARGET_LOCAL_NED)",
    )
    progress(f"took off to {altitude_m:g} m")


def _wait_landed(vehicle: VehicleLink, timeout_s: float) -> None:
    """Until the vehicle has disarmed (HEARTBEAT) and says it is on the ground (EXTENDED_SYS_STATE): a landing's
    end, read from its state rather than from "Land complete"."""
    vehicle.wait(
        "HEARTBEAT",
        lambda m: m.get_srcComponent() == 1 and not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED,
        timeout_s,
        "the vehicle disarmed after landing (HEARTBEAT)",
    )
    vehicle.wait(
        "EXTENDED_SYS_STATE",
        lambda m: m.landed_state == MAV.MAV_LANDED_STATE_ON_GROUND,
        timeout_s,
        "the vehicle on the ground (EXTENDED_SYS_STATE)",
    )


def _go_to(vehicle: VehicleLink, point_ned_m: np.ndarray) -> None:
    """A position target at ``point_ned_m`` and the wait until the vehicle is within 5 cm of it."""
    now = vehicle.wait("LOCAL_POSITION_NED").time_boot_ms
    vehicle.position_target(now, point_ned_m, use_velocity=False)
    vehicle.wait(
        "LOCAL_POSITION_NED",
        lambda m: math.dist((m.x, m.y, m.z), point_ned_m) < 0.05,
        120.0,
        "the vehicle at the reference's start",
    )


@dataclass
class _Flown:
    """What :func:`_stream_reference` measured: error samples [s, m], the achieved speedup (vehicle s per wall s)
    and the wall time it was measured over [s]."""

    times_s: np.ndarray
    errors_m: np.ndarray
    achieved_speedup: float
    wall_s: float


def _stream_reference(
    vehicle: VehicleLink,
    reference: Reference,
    duration_s: float,
    start_ms: int,
    start_point: np.ndarray,
    recorder,
    progress: Callable[[str], None],
) -> _Flown:
    """One setpoint per LOCAL_POSITION_NED (the hold at ``start_point`` until ``start_ms``, then the reference at the
    message's own time) and its error; everything else goes to the recording. What was flown is recorded even when
    interrupted."""
    sampler = TelemetrySampler(time_origin_ms=start_ms) if recorder is not None else None
    if recorder is not None:
        recorder.log_reference_path(
            np.array([reference.sample(t)[SETPOINT_POSITION] for t in np.linspace(0.0, duration_s, 2001)])
        )
    times, errors = [], []
    wall_start, boot_start = time.monotonic(), None
    last_flush = wall_start
    next_progress_s = PROGRESS_INTERVAL_S
    try:
        while True:
            message = vehicle.receive()
            if message is None:
                continue
            if message.get_type() != "LOCAL_POSITION_NED":
                if sampler is not None:
                    sampler.add(message)
                continue
            if boot_start is None:
                boot_start = message.time_boot_ms
            t = (message.time_boot_ms - start_ms) / 1000.0
            if t < 0.0:
                vehicle.position_target(message.time_boot_ms, start_point, use_velocity=False)
                continue
            sp = reference.sample(t)
            vehicle.position_target(
                message.time_boot_ms,
                frames.vector_seed_to_ned(sp[SETPOINT_POSITION]),
                frames.vector_seed_to_ned(sp[SETPOINT_VELOCITY]),
                frames.vector_seed_to_ned(sp[SETPOINT_ACCELERATION]),
            )
            times.append(t)
            errors.append(
                float(
                    np.linalg.norm(frames.vector_ned_to_seed([message.x, message.y, message.z]) - sp[SETPOINT_POSITION])
                )
            )
            if t >= next_progress_s:
                progress(f"flown {t:.0f} s of {duration_s:g} s")
                next_progress_s += PROGRESS_INTERVAL_S
            if sampler is not None:
                sampler.add(message, tuple(frames.vector_seed_to_ned(sp[SETPOINT_POSITION])))
                if time.monotonic() - last_flush > RECORD_FLUSH_INTERVAL_S:
                    sampler.flush(recorder)
                    last_flush = time.monotonic()
            if t >= duration_s:
                break
    finally:  # also when interrupted or failed: what was flown is recorded
        if sampler is not None:
            sampler.flush(recorder)
    elapsed = time.monotonic() - wall_start
    achieved = (message.time_boot_ms - boot_start) / 1000.0 / elapsed if elapsed > 0 else math.nan
    return _Flown(np.array(times), np.array(errors), achieved, elapsed)


def fly_streams(recording: bool) -> dict[int, float]:
    """What gcs-fly asks for on its link: LOCAL_POSITION_NED at the setpoint rate (it clocks the setpoints), the
    takeoff target and the landed state its waits read (POSITION_TARGET_LOCAL_NED, EXTENDED_SYS_STATE: at least at
    STATE_INTERVAL_S), and when recording every flight message at the setpoint rate too; everything else off (the
    vehicle pays for each message)."""
    streams = flight_streams(SETPOINT_INTERVAL_S if recording else 0.0)
    streams[MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED] = SETPOINT_INTERVAL_S
    for state in (MAV.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, MAV.MAVLINK_MSG_ID_EXTENDED_SYS_STATE):
        streams[state] = min(streams.get(state, 0.0) or STATE_INTERVAL_S, STATE_INTERVAL_S)
    return streams


def reference_from_start(name: str, start_north_east_m: tuple[float, float], altitude_m: float) -> Reference:
    """The reference ``name`` that begins (t = 0) at ``start_north_east_m`` [m, local NED] and ``altitude_m`` [m up]:
    eqs. (19)–(20) with their origin (X₀, Y₀) moved so that P_ref(0) is the start."""
    at_zero = Reference.named(name).sample(0.0)[0:2]
    start_seed = frames.vector_ned_to_seed([start_north_east_m[0], start_north_east_m[1], 0.0])[0:2]
    return Reference.named(name, (*(start_seed - at_zero), altitude_m))


def _north_east(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        north, east = (float(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected NORTH,EAST in metres, got {text!r}") from None
    if not (math.isfinite(north) and math.isfinite(east)):
        raise argparse.ArgumentTypeError(f"expected finite NORTH,EAST, got {text!r}")
    return north, east


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``gcs-fly``."""
    parser = argparse.ArgumentParser(prog="gcs-fly", description=__doc__.split("\n")[0])
    parser.add_argument("reference", choices=sorted(REFERENCES))
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550", help="pymavlink URL (default udpin:0.0.0.0:14550)")
    parser.add_argument("--gait", default="walk", choices=[g for g in GAIT_TYPES if not g.startswith("fixed")])
    parser.add_argument("--period", type=float, default=1.0, help="gait period [s]")
    parser.add_argument("--scale", type=int, default=0, help="gait scale n (0: the analysis picks it)")
    parser.add_argument("--decoupler", choices=tuple(DECOUPLERS), default="modified")
    parser.add_argument("--law", choices=tuple(LAWS), default="exact")
    parser.add_argument(
        "--disturbance-rejection",
        choices=DISTURBANCE_REJECTION,
        default=None,
        help="set the vehicle's DIST_REJ (default: leave it; the vehicle's own default is on)",
    )
    parser.add_argument(
        "--controller",
        choices=tuple(CONTROLLERS),
        default=None,
        help="set the vehicle's CTRL_TYPE: fl or the baseline cascade (default: leave it; the vehicle's is fl)",
    )
    parser.add_argument(
        "--feedforward",
        choices=tuple(FEEDFORWARDS),
        default=None,
        help="set the vehicle's FF_TYPE: the modified decoupler's gait feed-forward, preview, causal or servo "
        "(default: leave it; the vehicle's is preview)",
    )
    parser.add_argument("--duration", type=float, default=120.0, help="reference duration [vehicle s]")
    parser.add_argument("--altitude", type=float, default=5.0, help="flight altitude above home [m]")
    parser.add_argument(
        "--start",
        type=_north_east,
        default=None,
        metavar="NORTH,EAST",
        help="where the reference begins [m from home, NED] (default: eqs. 19-20 with X0 = Y0 = 0 "
        "at home, so the circle begins 5 m north)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    sink = parser.add_mutually_exclusive_group()
    sink.add_argument("--rrd", type=Path, help="record the flight to a Rerun file")
    sink.add_argument("--rerun-connect", metavar="URL", help="stream the flight to a running Rerun viewer")
    parser.add_argument("--spawn-sitl", action="store_true", help="start a sitl-tiltrotor for this flight")
    parser.add_argument("--speedup", type=float, default=1.0, help="with --spawn-sitl: its speedup")
    parser.add_argument(
        "--nav",
        choices=("truth", "ekf"),
        default="truth",
        help="with --spawn-sitl: what the vehicle flies on (default truth, the seed's reproduction; "
        "the vehicle's own default is its EKF)",
    )
    parser.add_argument(
        "--sitl-command",
        default="",
        metavar="COMMAND",
        help="with --spawn-sitl: the program to start (shell words; the vehicle flags are appended; "
        "default: this Python's -m sitl.mavlink)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        help="wait this long for a heartbeat [s] (with --spawn-sitl: from the vehicle's readiness line)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``gcs-fly``: 0 after a completed flight, 1 when a step failed (or a spawned vehicle exited
    before it was ready), 2 on a bad flag, 130 after SIGINT and 143 after SIGTERM."""
    args = build_parser().parse_args(argv)
    for name in ("period", "duration", "altitude", "speedup", "timeout"):
        value = getattr(args, name)
        if not (math.isfinite(value) and value > 0):
            print(f"gcs-fly: error: --{name} must be a finite number > 0", file=sys.stderr)
            return 2
    vehicle = VehicleLink(args.connect)  # bound first, so that a spawned vehicle has someone to send to
    if args.spawn_sitl and vehicle.local_port is None:
        vehicle.close()
        print(f"gcs-fly: error: --spawn-sitl needs a udpin: --connect URL, got {args.connect!r}", file=sys.stderr)
        return 2

    def interrupt(_signum: int) -> None:
        vehicle.interrupted = True

    with SignalDeadline(interrupt, STOP_DEADLINE_S) as stop:
        return _run(args, vehicle, stop)


def _say(text: str) -> None:
    print(f"gcs-fly: {text}", file=sys.stderr, flush=True)


def _run(args: argparse.Namespace, vehicle: VehicleLink, stop: SignalDeadline) -> int:
    """Everything after the link is bound, under ``stop`` (SIGINT/SIGTERM end it within ``STOP_DEADLINE_S``)."""
    listening = f"udpin:127.0.0.1:{vehicle.local_port}" if vehicle.local_port is not None else args.connect
    print(f"gcs-fly: listening on {listening}", file=sys.stderr, flush=True)  # the readiness line
    sitl: ChildProcess | None = None
    recorder = None
    code = 0
    try:
        if args.spawn_sitl:
            sitl = _start_vehicle(
                _vehicle_argv(args.sitl_command, vehicle.local_port, args.speedup, args.nav), stop, vehicle, _say
            )
            if sitl is None:
                return 1
        if args.rrd is not None or args.rerun_connect:
            from sitl.recording import FlightRecorder

            recorder = FlightRecorder(
                f"SITL {args.gait} {args.reference}", rrd_path=args.rrd, connect_url=args.rerun_connect, estimation=True
            )
        vehicle.wait_heartbeat(args.timeout)
        vehicle.request_streams(fly_streams(recording=recorder is not None))
        vehicle.set_param("GAIT_TYPE", GAIT_TYPES.index(args.gait))
        vehicle.set_param("GAIT_PERIOD", args.period)
        vehicle.set_param("GAIT_SCALE", args.scale)
        vehicle.set_param("DECOUPLER", DECOUPLERS[args.decoupler])
        vehicle.set_param("FL_LAW", LAWS[args.law])
        if args.disturbance_rejection is not None:
            vehicle.set_param("DIST_REJ", DISTURBANCE_REJECTION.index(args.disturbance_rejection))
        if args.controller is not None:
            vehicle.set_param("CTRL_TYPE", CONTROLLERS[args.controller])
        if args.feedforward is not None:
            vehicle.set_param("FF_TYPE", FEEDFORWARDS[args.feedforward])
        rejection = DISTURBANCE_REJECTION[int(vehicle.get_param("DIST_REJ"))]
        controller = _CONTROLLER_NAMES[int(vehicle.get_param("CTRL_TYPE"))]
        feedforward = _FEEDFORWARD_NAMES[int(vehicle.get_param("FF_TYPE"))]
        _say(
            f"the vehicle flies the {controller} controller with disturbance rejection {rejection} "
            f"and the {feedforward} feed-forward"
        )
        reference = (
            Reference.named(args.reference, (0.0, 0.0, args.altitude))
            if args.start is None
            else reference_from_start(args.reference, args.start, args.altitude)
        )
        result = fly_reference(vehicle, reference, args.duration, recorder, args.period, _say)
        start_ned = (
            frames.vector_seed_to_ned(reference.sample(0.0)[SETPOINT_POSITION]) + 0.0
        )  # (+0.0: no "-0.0" in the JSON)
        result.update(
            {
                "reference": args.reference,
                "start_ned_m": start_ned.tolist(),
                "gait": args.gait,
                "period_s": args.period,
                "decoupler": args.decoupler,
                "law": args.law,
                "controller": controller,
                "disturbance_rejection": rejection,
                "feedforward": feedforward,
                "duration_s": args.duration,
            }
        )
        if args.json:
            print(json.dumps(result))
        else:
            print(
                f"{args.reference} with {args.gait} (T = {args.period:g} s), {args.decoupler}, {args.law}: "
                f"sup error {result['sup_error_m']:.6g} m, rms {result['rms_error_m']:.6g} m, "
                f"achieved speedup {result['achieved_speedup']:.1f}x"
            )
    except Interrupted:
        _say(f"interrupted by {signal.Signals(stop.signum or signal.SIGINT).name}; ending the flight")
        code = EXIT_SIGNALLED.get(stop.signum or signal.SIGINT, 1)
    except LinkError as error:
        _say(f"{error}; ending the flight")
        code = 1
    finally:
        if code != 0 and sitl is None:  # someone else's vehicle is left landing (a spawned one is stopped)
            _command_land(vehicle)
        if recorder is not None:
            recorder.close()
        vehicle.close()
        if sitl is not None:
            sitl.stop(timeout_s=2.0)
    return code


def _command_land(vehicle: VehicleLink) -> None:
    """LAND, best effort and briefly (a second signal, or no answer within 1 s, gives up)."""
    vehicle.interrupted = False
    try:
        vehicle.command_ack(
            MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, Mode.LAND, what="LAND", timeout_s=1.0
        )
    except LinkError:
        pass


if __name__ == "__main__":
    sys.exit(main())
