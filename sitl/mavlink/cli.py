"""``sitl-tiltrotor``: the command line of the vehicle process (flags as ArduPilot's SITL where they exist).

Once the compiled code is loaded the process prints one readiness line on stdout and flushes it, for scripts and
tests to wait on instead of sleeping::

    sitl-tiltrotor ready: system 1, udp 127.0.0.1:5760, tcp 127.0.0.1:5760, sending to 127.0.0.1:14550

Before that, on a first run (an empty numba cache), it says on stderr that it compiles (``COMPILING``). SIGINT and
SIGTERM stop it at any moment: in the loop, cleanly (logs closed, exit 0); before the readiness line, at once (exit
0), and within 4 s even in the middle of one long compile step (then with 130 or 143).
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.parameter_table import ParameterError
from sitl.argtypes import positive_float, udp_port
from sitl.lifecycle import SignalDeadline, announce_first_compile
from sitl.mavlink.link import MAX_UDP_PEERS, PEER_TIMEOUT_S, MavlinkLink, signing_key, stored_signing_key
from sitl.mavlink.missions import MissionFileError, load_wpl
from sitl.mavlink.params import (
    ParameterStore,
    check_vehicle_value,
    load_params_file,
    stored_value,
    vehicle_defaults,
)
from sitl.mavlink.process import VehicleProcess
from sitl.mavlink.telemetry import DEFAULT_INTERVALS_S
from sitl.mavlink.view import Home
from sitl.world import WorldError, WorldProfile, builtin_profiles, load_world
from sitl.world.sim_parameters import sim_values

LOCAL_PORT_BASE = 5760  # the vehicle's own UDP port: 5760 + 10·instance (ArduPilot SITL's first port)
READY = "sitl-tiltrotor ready"
COMPILING = "sitl-tiltrotor: compiling the flight loop (first run only) …"
STOP_DEADLINE_S = 4.0  # after SIGINT/SIGTERM the process is gone within this [wall s]


def _address(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    if not host:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, got {text!r}")
    return host, udp_port(port)


def _local_port(text: str) -> int:
    """A UDP port, or 0 for one the system chooses."""
    return 0 if text.strip() == "0" else udp_port(text)


def _home(text: str) -> tuple[float, float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 4 or not all(math.isfinite(v) for v in values) or abs(values[0]) > 90 or abs(values[1]) > 180:
        raise argparse.ArgumentTypeError(f"expected LAT,LON,ALT,YAW (degrees, m, degrees), got {text!r}")
    return values


def _param_assignment(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name.strip(), check_vehicle_value(name.strip(), float(value))
    except (ParameterError, ValueError) as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``sitl-tiltrotor``."""
    parser = argparse.ArgumentParser(prog="sitl-tiltrotor", description="Tilt-rotor SITL vehicle speaking MAVLink 2")
    parser.add_argument("--udp", type=udp_port, default=14550, help="send telemetry to 127.0.0.1:PORT (default 14550)")
    parser.add_argument(
        "--out",
        type=_address,
        action="append",
        default=[],
        metavar="HOST:PORT",
        help="another destination (repeatable)",
    )
    parser.add_argument("--speedup", type=positive_float, default=1.0, help="sim time per wall time (default 1)")
    parser.add_argument(
        "--home",
        type=_home,
        default=(35.7126, 139.7620, 40.0, 0.0),
        metavar="LAT,LON,ALT,YAW",
        help="home position and initial heading (default: University of Tokyo, 40 m, north)",
    )
    parser.add_argument("--instance", type=int, default=0, help="ports +10·N and system id N+1 (default 0)")
    parser.add_argument("--sysid", type=int, help="MAVLink system id (default instance+1)")
    parser.add_argument(
        "--local-port",
        type=_local_port,
        help=f"the vehicle's own UDP port (default {LOCAL_PORT_BASE}+10·N; 0: any free port)",
    )
    parser.add_argument(
        "--tcp",
        type=_local_port,
        help="listen for MAVLink over TCP on this port "
        f"(default {LOCAL_PORT_BASE}+10·N, ArduPilot SITL's first port; 0: any free port)",
    )
    parser.add_argument("--no-tcp", action="store_true", help="do not listen on TCP")
    parser.add_argument("--signing-key", help="MAVLink 2 signing passphrase (SHA-256) or 64 hex digits")
    parser.add_argument("--tlog", type=Path, help="log every packet sent and received (pymavlink .tlog)")
    parser.add_argument("--params", type=Path, help="parameter file: loaded at start, saved on change")
    parser.add_argument(
        "--mission",
        type=Path,
        help="QGC WPL 110 mission file (MAVProxy's wp save): loaded at start "
        "if it exists, saved on every completed upload",
    )
    parser.add_argument(
        "--param",
        type=_param_assignment,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter at start (repeatable)",
    )
    parser.add_argument(
        "--world",
        default="ideal",
        help=f"world profile: {', '.join(builtin_profiles())} or a .toml file (docs/world.md); its "
        "wind, drag and lags start the SIM_* parameters (default ideal)",
    )
    parser.add_argument(
        "--nav",
        choices=("truth", "ekf"),
        default="ekf",
        help="what the autopilot flies on: the EKF fed by the simulated sensors (aligned on the "
        "ground at start; docs/estimation.md; the default, as firmware), or the true state",
    )
    parser.add_argument(
        "--log-dir",
        type=Path,
        help="flight logs (a tlog per arming, served by LOG_REQUEST_*): default beside --tlog, else "
        "~/.cache/tiltrotor-flight-stack/logs/instance-N",
    )
    parser.add_argument("--log-level", choices=("debug", "info", "warning", "error"), default="info")
    parser.add_argument("--duration", type=positive_float, help="stop after this much sim time [s]")
    parser.add_argument(
        "--peer-timeout",
        type=positive_float,
        default=PEER_TIMEOUT_S,
        metavar="SECONDS",
        help="a UDP sender (other than --udp, --out) silent this long [wall s] stops receiving "
        f"telemetry (default {PEER_TIMEOUT_S:g}; at most {MAX_UDP_PEERS} such senders at once)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sitl-tiltrotor``: 0 on a clean stop, 2 on a bad flag or value, 1 on a start-up failure."""
    args = build_parser().parse_args(argv)
    announce_first_compile(COMPILING)
    started: list[VehicleProcess] = []  # the process, once its loop runs

    def stop(_signum: int) -> None:
        if started:
            started[0].running = False  # the loop ends after its batch
        else:  # still starting (compiling, loading): nothing to flush yet. An exception raised here could land in a
            os._exit(0)  # ctypes callback of LLVM's, which would print it and carry on compiling

    with SignalDeadline(stop, STOP_DEADLINE_S):
        return _start_and_run(args, started)


class StartError(Exception):
    """The vehicle cannot start: ``code`` is the exit status (2 a bad value, 1 a resource such as a port), the
    message what was wrong."""

    def __init__(self, code: int, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class Assembly:
    """A vehicle built from a command line and not yet running: the process, its link and where it sends."""

    process: VehicleProcess
    link: MavlinkLink
    destinations: list[tuple[str, int]]

    @property
    def ready_line(self) -> str:
        """The readiness line (the ports are the ones bound, also those the system chose)."""
        sending = ", ".join(f"{host}:{port}" for host, port in self.destinations)
        tcp = f", tcp 127.0.0.1:{self.link.tcp_port}" if self.link.tcp_port is not None else ""
        system = self.link.system_id
        return f"{READY}: system {system}, udp 127.0.0.1:{self.link.local_port}{tcp}, sending to {sending}"


def assemble(args: argparse.Namespace, wall_clock: Callable[[], float] = time.monotonic) -> Assembly:
    """The vehicle ``args`` (parsed by :func:`build_parser`) describe: world, parameters (``--params`` file first,
    then ``--param``), mission file, link and log directory; :class:`StartError` names what was wrong.
    ``wall_clock`` is the process's (see :class:`VehicleProcess`)."""
    if not 0 <= args.instance <= 100:
        raise StartError(2, "--instance must be in 0..100")
    if args.sysid is not None and not 1 <= args.sysid <= 255:
        raise StartError(2, "--sysid must be in 1..255")
    try:
        world = load_world(args.world)
    except WorldError as error:
        raise StartError(2, str(error)) from None
    values = {**vehicle_defaults(), **sim_values(world)}
    stored: dict[str, float] = {}
    try:
        if args.params is not None:
            stored = load_params_file(args.params)  # what ground stations set before: it stays set
            values.update({name: stored_value(name, value) for name, value in stored.items()})
    except ValueError as error:
        raise StartError(2, str(error)) from None
    values.update(dict(args.param))
    # SYSID_THISMAV: --sysid sets it and stores it (as sim_vehicle.py's --sysid does), else the one in force from
    # --param or the --params file, else instance + 1
    if args.sysid is not None:
        stored["SYSID_THISMAV"] = values["SYSID_THISMAV"] = float(args.sysid)
    elif "SYSID_THISMAV" not in stored and "SYSID_THISMAV" not in dict(args.param):
        values["SYSID_THISMAV"] = float(args.instance + 1)
    sysid = int(values["SYSID_THISMAV"])
    mission: tuple = ()
    if args.mission is not None and args.mission.exists():
        try:
            mission = load_wpl(args.mission)
        except (MissionFileError, OSError) as error:
            raise StartError(2, str(error)) from None
    offset = 10 * args.instance
    destinations = [("127.0.0.1", args.udp + offset), *args.out]
    try:
        local_port = args.local_port if args.local_port is not None else LOCAL_PORT_BASE + offset
        tcp_port = None if args.no_tcp else (args.tcp if args.tcp is not None else LOCAL_PORT_BASE + offset)
        key = signing_key(args.signing_key) if args.signing_key else stored_signing_key(args.params)
        link = MavlinkLink(
            local_port=local_port,
            destinations=destinations,
            system_id=sysid,
            default_intervals=DEFAULT_INTERVALS_S,
            key=key,
            tlog=args.tlog,
            tcp_port=tcp_port,
            peer_timeout_s=args.peer_timeout,
        )
    except OSError as error:
        raise StartError(1, str(error)) from None
    parameters = ParameterStore(values, args.params, stored)
    try:
        process = boot(args, link, parameters, mission, args.speedup, world, wall_clock)
    except OSError as error:
        link.close()
        raise StartError(1, f"log directory {_log_dir(args)}: {error.strerror}") from None
    return Assembly(process, link, destinations)


def _log_dir(args: argparse.Namespace) -> Path:
    return args.log_dir or (
        args.tlog.parent / "logs"
        if args.tlog is not None
        else Path.home() / ".cache" / "tiltrotor-flight-stack" / "logs" / f"instance-{args.instance}"
    )


def boot(
    args: argparse.Namespace,
    link: MavlinkLink,
    parameters: ParameterStore,
    mission: tuple,
    speedup: float,
    world: WorldProfile,
    wall_clock: Callable[[], float] = time.monotonic,
) -> VehicleProcess:
    """A vehicle booted on ``link`` with ``parameters`` (one more boot in STAT_BOOTCNT) and ``mission``, at
    ``args``' home, heading, world, navigation source and log directory: at start, and again at each reboot."""
    lat, lon, alt, heading = args.home
    parameters.count_boot()
    return VehicleProcess(
        link=link,
        speedup=speedup,
        home=Home(lat, lon, alt),
        heading_deg=heading,
        parameters=parameters,
        mission_file=args.mission,
        mission=mission,
        world=world,
        nav=args.nav,
        log_dir=_log_dir(args),
        wall_clock=wall_clock,
    )


def reboot(args: argparse.Namespace, old: VehicleProcess, link: MavlinkLink) -> VehicleProcess:
    """The vehicle booted again in place after MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, as ArduPilot SITL restarts: the
    parameters (SIM_SPEEDUP included), the mission, fence and rally lists, the signing key and the link (its ports, its
    peers) carry over; the clock, the EKF, the mode machine, the stream rates and the logs start anew."""
    old.storage.close()
    link.restart_streams()
    lists = {kind: protocol.items for kind, protocol in old.missions.items()}
    world = load_world(args.world)
    mission = lists[mavlink2.MAV_MISSION_TYPE_MISSION]
    process = boot(args, link, old.parameters, mission, old.parameters["SIM_SPEEDUP"], world, old.wall_clock)
    for kind, items in lists.items():
        process.missions[kind].items = items
    process.mission_store.hand_over()
    return process


def _start_and_run(args: argparse.Namespace, started: list) -> int:
    logging.basicConfig(level=args.log_level.upper(), format="%(asctime)s %(name)s %(levelname)s %(message)s")
    try:
        assembly = assemble(args)
    except StartError as error:
        print(f"sitl-tiltrotor: error: {error}", file=sys.stderr)
        return error.code
    process = assembly.process

    def ready() -> None:
        started.append(process)
        print(assembly.ready_line, flush=True)

    try:
        while True:
            process.run(args.duration if args.duration is not None else math.inf, ready)
            if not process.reboot_requested:
                break
            started.clear()  # ready() takes the new one, with the readiness line again, once its loop runs
            process = reboot(args, process, assembly.link)
    finally:
        process.storage.close()
        assembly.link.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
