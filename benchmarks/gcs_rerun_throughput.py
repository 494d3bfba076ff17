"""Does ``gcs-rerun`` keep up with 50 Hz telemetry at ``--speedup 50``?

One ``sitl-tiltrotor --speedup 50`` flies ``gcs-fly circle`` (300 s of vehicle time) on one port while ``gcs-rerun``
listens on a second (``--out``) and asks for its eight messages at ``--rate 50`` Hz of vehicle time: LOCAL_POSITION_NED,
ATTITUDE, ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED, ACTUATOR_OUTPUT_STATUS and three NAMED_VALUE_FLOATs, i.e. 400
messages per vehicle second, 20,000 datagrams per wall second. The recording is read back: over the circle, every
20 ms of vehicle time must have its sample (coverage 100 %, largest gap 20 ms) and pymavlink's sequence check must
count no lost messages. CPU of the recorder: its user+system time over the wall time of the flight (1.0 = one core).

Baseline in the same run: the same recorder reading with pymavlink's ``recv_match`` (one datagram per call), the
ordinary way a pymavlink script reads a link. Also the reader's CPU per message on a socket pre-filled with the same
eight messages, both ways (``reader_us_per_message``).

    python benchmarks/gcs_rerun_throughput.py [--speedup 50] [--rate 50] [--duration 300]

The last lines are ``gcs_rerun_coverage_percent``, ``gcs_rerun_lost_messages`` and ``gcs_rerun_cpu_fraction``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.rrd import times_s as _times_s  # noqa: E402  (reads an .rrd back with the Rerun SDK)


def free_udp_port() -> int:
    """A UDP port the system just gave out (a benchmark may take the tiny race; the tests bind port 0 instead)."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


# The baseline: gcs-rerun's loop, but reading with recv_match (as VehicleLink does for non-UDP links).
BASELINE = """
import signal, sys, json
from gcs_scripts import rerun_stream
from sitl.recording import FlightRecorder
from gcs_scripts.vehicle_link import VehicleLink, flight_streams
vehicle = VehicleLink(sys.argv[1]); vehicle._udp = False
recorder = FlightRecorder("baseline", rrd_path=sys.argv[2])
vehicle.wait_heartbeat(120)
vehicle.request_streams(flight_streams(1.0 / float(sys.argv[3])))
signal.signal(signal.SIGINT, lambda *_: setattr(vehicle, "interrupted", True))
samples = rerun_stream.stream(vehicle, recorder)
recorder.close()
print(json.dumps({"position_samples": samples, "lost_messages": vehicle.lost_messages}))
"""


def run(recorder_command: list[str], rrd: Path, speedup: float, duration_s: float, work: Path) -> dict:
    fly_port, listen_port = free_udp_port(), free_udp_port()
    vehicle = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "sitl.mavlink",
            "--udp",
            str(fly_port),
            "--out",
            f"127.0.0.1:{listen_port}",
            "--speedup",
            f"{speedup:g}",
            "--local-port",
            str(free_udp_port()),
            "--tcp",
            "0",
            "--log-level",
            "warning",
        ],
        stdout=subprocess.DEVNULL,
    )
    recorder = subprocess.Popen(
        [*recorder_command, f"udpin:127.0.0.1:{listen_port}", str(rrd)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    cpu_window = []  # (recorder CPU [s], wall [s]) when the reference flight begins and ends
    try:
        flight = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "gcs_scripts.fly",
                "circle",
                "--connect",
                f"udpin:127.0.0.1:{fly_port}",
                "--period",
                "2",
                "--duration",
                f"{duration_s:g}",
                "--json",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=work,
        )
        for line in flight.stderr:
            if "flying for" in line or "reference flown" in line:
                cpu_window.append((_cpu_s(recorder.pid), time.monotonic(), _cpu_s(vehicle.pid)))
        flown_stdout = flight.stdout.read()
        if flight.wait(timeout=600) != 0 or len(cpu_window) != 2:
            raise RuntimeError("gcs-fly failed")
    finally:
        stopped = time.monotonic()
        recorder.send_signal(signal.SIGINT)
        stdout, stderr = recorder.communicate(timeout=120)
        drained = time.monotonic() - stopped
        vehicle.terminate()
        vehicle.wait(timeout=30)
    (cpu0, wall0, vehicle_cpu0), (cpu1, wall1, vehicle_cpu1) = cpu_window
    if recorder.returncode != 0:
        raise RuntimeError(f"recorder failed: {stderr}")
    summary = json.loads(stdout.strip().splitlines()[-1])
    flown = json.loads(flown_stdout)
    times = _times_s(rrd, "/plots/position/x")
    # The circle's span on the recording's clock: its last duration_s seconds before landing, less the edges.
    steady = times[(times > times.max() - duration_s - 5.0) & (times < times.max() - 20.0)]
    steps = np.diff(steady)
    expected = round((steady[-1] - steady[0]) * RATE_HZ) + 1
    distinct = np.unique(np.round((steady - steady[0]) * RATE_HZ)).size  # instants of the 50 Hz grid with a sample
    return {
        "position_samples": summary["position_samples"],
        "lost_messages": summary["lost_messages"],
        "coverage_percent": 100.0 * distinct / expected,
        "samples_in_window": steady.size,
        "expected_in_window": expected,
        "largest_gap_ms": 1000.0 * float(steps.max()),
        "gaps_over_30_ms": int(np.sum(steps > 0.030)),
        "vehicle_achieved_speedup": flown["achieved_speedup"],
        "sup_error_m": flown["sup_error_m"],
        "recorder_cpu_fraction": (cpu1 - cpu0) / (wall1 - wall0),
        "vehicle_cpu_fraction": (vehicle_cpu1 - vehicle_cpu0) / (wall1 - wall0),
        "flight_wall_s": wall1 - wall0,
        "exit_after_sigint_s": drained,
    }


def reader_cost_us(mode: str, rounds: int = 20, per_round: int = 2000) -> float:
    """CPU per message [µs] of VehicleLink reading a socket pre-filled with the eight recorded messages, through its
    bulk UDP drain (``mode="drain"``) or pymavlink's recv_match (``"recv_match"``); the sampler included."""
    import socket

    from pymavlink.dialects.v20 import ardupilotmega as MAV

    from gcs_scripts.sampler import TelemetrySampler
    from gcs_scripts.vehicle_link import VehicleLink

    port = free_udp_port()
    link = VehicleLink(f"udpin:127.0.0.1:{port}")
    link.keepalive = False
    link._udp = mode == "drain"
    encoder = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
    messages = [
        MAV.MAVLink_local_position_ned_message(1000, 1.0, 2.0, 3.0, 0.1, 0.2, 0.3),
        MAV.MAVLink_attitude_message(1000, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0),
        MAV.MAVLink_attitude_target_message(1000, 7, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, 0.5),
        MAV.MAVLink_position_target_local_ned_message(1000, 1, 0, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0),
        MAV.MAVLink_actuator_output_status_message(1000, 0xFF, [1.0] * 32),
        MAV.MAVLink_named_value_float_message(1000, b"DET_A", 1.0),
        MAV.MAVLink_named_value_float_message(1000, b"GAIT_PHASE", 0.5),
        MAV.MAVLink_named_value_float_message(1000, b"SPEEDUP", 50.0),
    ]
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sampler = TelemetrySampler()
    cpu = 0.0
    for _ in range(rounds):
        for i in range(per_round):
            sender.sendto(bytes(messages[i % 8].pack(encoder)), ("127.0.0.1", port))
            encoder.seq = (encoder.seq + 1) % 256
        start, got = time.process_time(), 0
        while got < per_round:
            message = link.receive(timeout_s=0.1)
            if message is not None:
                sampler.add(message)
                got += 1
        sampler.take()
        cpu += time.process_time() - start
    sender.close()
    link.close()
    return cpu / (rounds * per_round) * 1e6


def _cpu_s(pid: int) -> float:
    """User + system CPU time of a running process [s] (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


RATE_HZ = 50.0


def main() -> None:
    global RATE_HZ
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--speedup", type=float, default=50.0)
    parser.add_argument("--rate", type=float, default=50.0)
    parser.add_argument("--duration", type=float, default=300.0)
    args = parser.parse_args()
    RATE_HZ = args.rate
    # First, in a quiet process (reading .rrd files back later leaves the SDK's threads behind).
    drain_us, recv_match_us = reader_cost_us("drain"), reader_cost_us("recv_match")
    product = [
        sys.executable,
        "-c",
        "import sys; from gcs_scripts.rerun_stream import main; "
        f"sys.exit(main(['--connect', sys.argv[1], '--rrd', sys.argv[2], '--rate', '{args.rate:g}', "
        "'--timeout', '120', '--json']))",
    ]
    baseline = [sys.executable, "-c", BASELINE.replace("sys.argv[3]", repr(str(args.rate)))]
    with tempfile.TemporaryDirectory() as work:
        results = {}
        for name, command in (("gcs_rerun", product), ("baseline_recv_match", baseline)):
            results[name] = run(command, Path(work) / f"{name}.rrd", args.speedup, args.duration, Path(work))
            print(name, json.dumps(results[name]))
    product_result = results["gcs_rerun"]
    print(f"reader_us_per_message drain {drain_us:.1f} recv_match {recv_match_us:.1f}")
    print(f"telemetry_messages_per_wall_s {8 * args.rate * args.speedup:.0f}")
    print(f"baseline_recv_match_coverage_percent {results['baseline_recv_match']['coverage_percent']:.2f}")
    print(f"gcs_rerun_coverage_percent {product_result['coverage_percent']:.2f}")
    print(f"gcs_rerun_largest_gap_ms {product_result['largest_gap_ms']:.1f}")
    print(f"gcs_rerun_lost_messages {product_result['lost_messages']}")
    print(f"gcs_rerun_vehicle_achieved_speedup {product_result['vehicle_achieved_speedup']:.1f}")
    print(f"gcs_rerun_cpu_fraction {product_result['recorder_cpu_fraction']:.2f}")


if __name__ == "__main__":
    main()
