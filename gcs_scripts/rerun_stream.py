"""``gcs-rerun``: stream a vehicle's telemetry to Rerun until stopped (SIGINT/SIGTERM write the file's footer).

Listens to a vehicle (or to the same stream another ground station gets), asks for the telemetry it records at
``--rate`` Hz of vehicle time, and logs, a batch every ``--flush-interval`` wall seconds, the entity layout of
:mod:`sitl.recording`: the vehicle, its rotors with their tilt and thrust, the flown path, the path of the
targets and the current one (POSITION_TARGET_LOCAL_NED), and the time series, desired attitude from ATTITUDE_TARGET.
One row per LOCAL_POSITION_NED (:mod:`gcs_scripts.sampler`). The time axis is the vehicle's clock (time_boot_ms).
Sink: ``--rrd FILE``, ``--rerun-connect URL`` (a running viewer), or ``--spawn`` (start a viewer; needs a display).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

from gcs_scripts.sampler import TelemetrySampler
from gcs_scripts.vehicle_link import Interrupted, LinkError, VehicleLink, flight_streams
from sitl.argtypes import positive_float
from sitl.lifecycle import SignalDeadline
from sitl.recording import FlightRecorder

PROGRESS_INTERVAL_S = 1.0  # wall time between two progress lines


def stream(
    vehicle: VehicleLink,
    recorder: FlightRecorder,
    flush_interval_s: float = 0.1,
    max_samples: int | None = None,
    progress: Callable[[int, float], None] = lambda _n, _t: None,
) -> int:
    """Log until stopped (or ``max_samples`` positions), a batch every ``flush_interval_s`` [wall s]; returns the
    number of position samples logged. ``progress`` gets (samples logged, vehicle time [s] of the last) about once a
    wall second."""
    sampler = TelemetrySampler()
    logged = 0
    last_flush = last_progress = time.monotonic()
    last_time_s = 0.0
    try:
        while max_samples is None or logged < max_samples:
            message = vehicle.receive()
            if message is not None and sampler.add(message):
                logged += 1
                last_time_s = message.time_boot_ms / 1000.0
            now = time.monotonic()
            if now - last_flush >= flush_interval_s:
                sampler.flush(recorder)
                last_flush = now
                if now - last_progress >= PROGRESS_INTERVAL_S:
                    progress(logged, last_time_s)
                    last_progress = now
    except Interrupted:
        pass
    finally:
        sampler.flush(recorder)
    return logged


STOP_DEADLINE_S = 4.0  # after SIGINT/SIGTERM the script is gone within this [wall s]


def _say(text: str) -> None:
    """A progress line on stderr (flushed: scripts and tests wait on these)."""
    print(f"gcs-rerun: {text}", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``gcs-rerun``: 0 when stopped by a signal, 1 when no vehicle was heard, 2 on a bad flag."""
    parser = argparse.ArgumentParser(prog="gcs-rerun", description=__doc__.split("\n")[0])
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550", help="pymavlink URL (default udpin:0.0.0.0:14550)")
    sink = parser.add_mutually_exclusive_group(required=True)
    sink.add_argument("--rrd", type=Path, help="write a recording file")
    sink.add_argument("--rerun-connect", metavar="URL", help="stream to a running viewer (rerun+http://…/proxy)")
    sink.add_argument("--spawn", action="store_true", help="start a viewer (needs a display)")
    parser.add_argument(
        "--rate", type=positive_float, default=50.0, help="telemetry rate to ask for [Hz of vehicle time] (default 50)"
    )
    parser.add_argument(
        "--flush-interval", type=positive_float, default=0.1, help="log a batch this often [wall s] (default 0.1)"
    )
    parser.add_argument("--timeout", type=positive_float, default=60.0, help="wait this long for a heartbeat [s]")
    parser.add_argument("--json", action="store_true", help="print a JSON summary at the end")
    args = parser.parse_args(argv)
    url = args.rerun_connect
    if args.spawn:
        import rerun as rr

        rr.spawn(connect=False)
        url = "rerun+http://127.0.0.1:9876/proxy"
    vehicle = VehicleLink(args.connect)

    def stop(_signum: int) -> None:
        vehicle.interrupted = True

    # Installed before any wait: a signal during start-up ends the script cleanly, and within 4 s whatever it does.
    with SignalDeadline(stop, STOP_DEADLINE_S):
        return _record(args, vehicle, url)


def _record(args: argparse.Namespace, vehicle: VehicleLink, url: str | None) -> int:
    recorder = FlightRecorder("SITL telemetry", rrd_path=args.rrd, connect_url=url, estimation=True)
    listening = f"udpin:127.0.0.1:{vehicle.local_port}" if vehicle.local_port is not None else args.connect
    _say(f"ready: listening on {listening}")
    try:
        vehicle.wait_heartbeat(args.timeout)
        vehicle.request_streams(flight_streams(1.0 / args.rate))
        _say("vehicle heard; recording")
        samples = stream(
            vehicle,
            recorder,
            args.flush_interval,
            progress=lambda n, t: _say(f"logged {n} position samples, vehicle time {t:.3f} s"),
        )
        summary = {"position_samples": samples, "lost_messages": vehicle.lost_messages}
        print(
            json.dumps(summary)
            if args.json
            else f"logged {samples} position samples ({vehicle.lost_messages} messages lost on the link)"
        )
        return 0
    except Interrupted:  # stopped before a vehicle was heard: nothing recorded, a clean stop
        print(json.dumps({"position_samples": 0, "lost_messages": 0}) if args.json else "logged 0 position samples")
        return 0
    except LinkError as error:
        print(f"gcs-rerun: {error}", file=sys.stderr)
        return 1
    finally:
        recorder.close()
        vehicle.close()


if __name__ == "__main__":
    sys.exit(main())
