"""``gcs-rerun``: stream a vehicle's telemetry to Rerun until stopped (SIGINT/SIGTERM write the file's footer).

Listens to a vehicle (or to the same stream another ground station gets), and logs, in batches of ``--batch``
LOCAL_POSITION_NED samples, the entity layout of :mod:`gcs_scripts.recording`: the vehicle, its rotors with their
tilt and thrust, the flown path, the current target (POSITION_TARGET_LOCAL_NED) and the time series. The time axis is
the vehicle's clock (time_boot_ms). Sink: ``--rrd FILE``, ``--rerun-connect URL`` (a running viewer), or ``--spawn``
(start a viewer; needs a display).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

import numpy as np

from autopilot import frames
from gcs_scripts.recording import FlightRecorder, FlightSamples
from gcs_scripts.vehicle_link import FLIGHT_STREAMS_S, Interrupted, LinkError, VehicleLink


def stream(vehicle: VehicleLink, recorder: FlightRecorder, batch: int = 50, max_samples: int | None = None) -> int:
    """Log until stopped (or ``max_samples`` positions); returns the number of position samples logged."""
    rows: dict[str, list] = {k: [] for k in ("time", "position", "reference", "rpy", "desired", "tilt", "rotor",
                                             "det", "phase", "mode")}
    latest = {"reference": np.zeros(3), "rpy": np.zeros(3), "tilt": np.zeros(4), "rotor": np.zeros(4), "det": 1.0,
              "phase": 0.0, "mode": 0.0}
    logged = 0
    try:
        while max_samples is None or logged < max_samples:
            message = vehicle.receive()
            if message is None:
                continue
            kind = message.get_type()
            if kind == "ATTITUDE":
                latest["rpy"] = frames.euler_ned_to_seed([message.roll, message.pitch, message.yaw])
            elif kind == "POSITION_TARGET_LOCAL_NED":
                latest["reference"] = frames.vector_ned_to_seed([message.x, message.y, message.z])
            elif kind == "ACTUATOR_OUTPUT_STATUS":
                latest["rotor"] = np.array(message.actuator[0:4])
                latest["tilt"] = np.array(message.actuator[4:8])
            elif kind == "NAMED_VALUE_FLOAT" and message.name in ("DET_A", "GAIT_PHASE"):
                latest["det" if message.name == "DET_A" else "phase"] = message.value
            elif kind == "HEARTBEAT" and message.get_srcComponent() == 1:
                latest["mode"] = float(message.custom_mode)
            elif kind == "LOCAL_POSITION_NED":
                rows["time"].append(message.time_boot_ms / 1000.0)
                rows["position"].append(frames.vector_ned_to_seed([message.x, message.y, message.z]))
                for key, row in (("reference", "reference"), ("rpy", "rpy"), ("tilt", "tilt"), ("rotor", "rotor"),
                                 ("det", "det"), ("phase", "phase"), ("mode", "mode")):
                    rows[row].append(latest[key])
                rows["desired"].append(np.zeros(3))
                logged += 1
                if len(rows["time"]) >= batch:
                    _flush(recorder, rows)
    except Interrupted:
        pass
    finally:
        _flush(recorder, rows)
    return logged


def _flush(recorder: FlightRecorder, rows: dict[str, list]) -> None:
    if not rows["time"]:
        return
    recorder.log(FlightSamples(np.array(rows["time"]), np.array(rows["position"]), np.array(rows["reference"]),
                               np.array(rows["rpy"]), np.array(rows["desired"]), np.array(rows["tilt"]),
                               np.array(rows["rotor"]), np.array(rows["det"], dtype=float),
                               np.array(rows["phase"], dtype=float), np.array(rows["mode"], dtype=float)))
    for values in rows.values():
        values.clear()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``gcs-rerun``: 0 when stopped by a signal, 1 when no vehicle was heard, 2 on a bad flag."""
    parser = argparse.ArgumentParser(prog="gcs-rerun", description=__doc__.split("\n")[0])
    parser.add_argument("--connect", default="udpin:0.0.0.0:14550", help="pymavlink URL (default udpin:0.0.0.0:14550)")
    sink = parser.add_mutually_exclusive_group(required=True)
    sink.add_argument("--rrd", type=Path, help="write a recording file")
    sink.add_argument("--rerun-connect", metavar="URL", help="stream to a running viewer (rerun+http://…/proxy)")
    sink.add_argument("--spawn", action="store_true", help="start a viewer (needs a display)")
    parser.add_argument("--batch", type=int, default=50, help="position samples per logged batch (default 50)")
    parser.add_argument("--timeout", type=float, default=60.0, help="wait this long for a heartbeat [s]")
    args = parser.parse_args(argv)
    if args.batch < 1:
        print("gcs-rerun: error: --batch must be ≥ 1", file=sys.stderr)
        return 2
    url = args.rerun_connect
    if args.spawn:
        import rerun as rr

        rr.spawn(connect=False)
        url = "rerun+http://127.0.0.1:9876/proxy"
    recorder = FlightRecorder("SITL telemetry", rrd_path=args.rrd, connect_url=url)
    vehicle = VehicleLink(args.connect)

    def stop(_signum: int, _frame: object) -> None:
        vehicle.interrupted = True

    try:
        vehicle.wait_heartbeat(args.timeout)
        vehicle.request_streams(FLIGHT_STREAMS_S)
        signal.signal(signal.SIGINT, stop)
        signal.signal(signal.SIGTERM, stop)
        samples = stream(vehicle, recorder, args.batch)
        print(f"logged {samples} position samples")
        return 0
    except LinkError as error:
        print(f"gcs-rerun: {error}", file=sys.stderr)
        return 1
    finally:
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        recorder.close()
        vehicle.close()


if __name__ == "__main__":
    sys.exit(main())
