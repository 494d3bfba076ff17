"""A real ``sitl-tiltrotor`` process on 127.0.0.1 and a pymavlink client, for the end-to-end tests."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink import mavutil


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@dataclass
class Sitl:
    """A running vehicle process and a ground-station connection to it."""

    process: subprocess.Popen
    link: mavutil.mavfile
    port: int
    log: Path
    texts: list = None  # every STATUSTEXT seen, whatever was being waited for

    def __post_init__(self) -> None:
        self.texts = []

    def heartbeat(self) -> None:
        self.link.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def wait(self, types, condition=lambda m: True, timeout: float = 20.0, keepalive: bool = True):
        """The first message of ``types`` meeting ``condition``, sending GCS heartbeats meanwhile."""
        wanted = {types} if isinstance(types, str) else set(types)
        deadline = time.monotonic() + timeout
        last_beat = 0.0
        while time.monotonic() < deadline:
            if keepalive and time.monotonic() - last_beat > 0.2:
                self.heartbeat()
                last_beat = time.monotonic()
            message = self.link.recv_match(blocking=True, timeout=0.1)
            if message is None:
                continue
            if message.get_type() == "STATUSTEXT":
                self.texts.append(message)
            if message.get_type() in wanted and condition(message):
                return message
        raise AssertionError(f"no {types} meeting the condition within {timeout} s")

    def command(self, command: int, *params: float, timeout: float = 10.0):
        p = list(params) + [0.0] * (7 - len(params))
        self.link.mav.command_long_send(self.link.target_system, self.link.target_component, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout)

    def statustext(self, fragment: str, timeout: float = 10.0):
        """A STATUSTEXT containing ``fragment``, already seen or still to come."""
        for message in self.texts:
            if fragment in message.text:
                self.texts.remove(message)
                return message
        message = self.wait("STATUSTEXT", lambda m: fragment in m.text, timeout)
        self.texts.remove(message)
        return message

    def set_param(self, name: str, value: float):
        self.link.mav.param_set_send(self.link.target_system, self.link.target_component, name.encode(), value,
                                     mavutil.mavlink.MAV_PARAM_TYPE_REAL32)
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name)

    def mode(self, mode: int):
        return self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, mode)

    def takeoff(self, altitude: float) -> None:
        assert self.mode(4).result == 0
        assert self.command(400, 1).result == 0
        assert self.command(22, 0, 0, 0, 0, 0, 0, altitude).result == 0
        self.statustext("Takeoff complete", timeout=60)

    def goto_ned(self, north: float, east: float, down: float, time_boot_ms: int = 0) -> None:
        self.link.mav.set_position_target_local_ned_send(time_boot_ms, self.link.target_system,
                                                         self.link.target_component, 1, 0b110111111000, north, east,
                                                         down, 0, 0, 0, 0, 0, 0, 0, 0)

    def stop(self) -> int:
        self.process.terminate()
        try:
            return self.process.wait(timeout=20)
        finally:
            self.link.close()


def start_sitl(tmp_path: Path, *extra: str, speedup: float = 10.0, signing: bytes | None = None) -> Sitl:
    port = free_udp_port()
    instance_port = free_udp_port()
    log = tmp_path / f"sitl-{port}.log"
    command = [sys.executable, "-m", "sitl.vehicle_process", "--udp", str(port), "--speedup", str(speedup),
               "--instance", "0", "--log-level", "info", *extra]
    command += ["--local-port", str(instance_port)]  # each test its own vehicle port
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=open(log, "w"))
    link = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=230)
    if signing is not None:
        link.setup_signing(signing, sign_outgoing=True)
    sitl = Sitl(process, link, port, log)
    if link.wait_heartbeat(timeout=120) is None:
        sitl.stop()
        raise AssertionError(f"no heartbeat; log:\n{log.read_text()}")
    return sitl


@pytest.fixture
def sitl(tmp_path: Path):
    vehicle = start_sitl(tmp_path)
    yield vehicle
    vehicle.stop()
