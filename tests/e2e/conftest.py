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

from gcs_scripts.vehicle_link import LinkError, VehicleLink


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@dataclass
class Sitl:
    """A running vehicle process and a ground-station connection to it: the product's VehicleLink, with the raw
    answers (ACKs, echoes) a test asserts on, and AssertionError for a timeout."""

    process: subprocess.Popen
    vehicle: VehicleLink
    port: int
    log: Path

    @property
    def link(self) -> mavutil.mavfile:
        return self.vehicle.link

    @property
    def texts(self) -> list[str]:
        """Every STATUSTEXT seen and not yet claimed by :meth:`statustext`."""
        return self.vehicle.texts

    def heartbeat(self) -> None:
        self.vehicle.heartbeat()

    def wait(self, types, condition=lambda m: True, timeout: float = 20.0, keepalive: bool = True):
        """The first message of ``types`` meeting ``condition``, sending GCS heartbeats meanwhile (unless not)."""
        self.vehicle.keepalive = keepalive
        try:
            return self.vehicle.wait(types, condition, timeout)
        except LinkError as error:
            raise AssertionError(str(error)) from None
        finally:
            self.vehicle.keepalive = True

    def command(self, command: int, *params: float, timeout: float = 10.0):
        """COMMAND_LONG and its COMMAND_ACK."""
        try:
            return self.vehicle.command_ack(command, *params, timeout_s=timeout)
        except LinkError as error:
            raise AssertionError(str(error)) from None

    def statustext(self, fragment: str, timeout: float = 10.0) -> str:
        """A STATUSTEXT containing ``fragment``, already seen or still to come."""
        try:
            return self.vehicle.text_seen(fragment, timeout)
        except LinkError as error:
            raise AssertionError(str(error)) from None

    def set_param(self, name: str, value: float):
        """PARAM_SET and the PARAM_VALUE echo."""
        return self.vehicle.param_set(name, value)

    def mode(self, mode: int):
        return self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, mode)

    def takeoff(self, altitude: float) -> None:
        assert self.mode(4).result == 0
        assert self.command(400, 1).result == 0
        assert self.command(22, 0, 0, 0, 0, 0, 0, altitude).result == 0
        self.statustext("Takeoff complete", timeout=60)

    def goto_ned(self, north: float, east: float, down: float, time_boot_ms: int = 0) -> None:
        self.vehicle.position_target(time_boot_ms, (north, east, down), use_velocity=False)

    def stop(self) -> int:
        self.process.terminate()
        try:
            return self.process.wait(timeout=20)
        finally:
            self.vehicle.close()


def start_sitl(tmp_path: Path, *extra: str, speedup: float = 10.0, signing: bytes | None = None) -> Sitl:
    port = free_udp_port()
    instance_port = free_udp_port()
    log = tmp_path / f"sitl-{port}.log"
    command = [sys.executable, "-m", "sitl.vehicle_process", "--udp", str(port), "--speedup", str(speedup),
               "--instance", "0", "--log-level", "info", *extra]
    command += ["--local-port", str(instance_port)]  # each test its own vehicle port
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=open(log, "w"))
    vehicle = VehicleLink(f"udpin:127.0.0.1:{port}", source_component=230)
    if signing is not None:
        vehicle.link.setup_signing(signing, sign_outgoing=True)
    sitl = Sitl(process, vehicle, port, log)
    try:
        vehicle.wait_heartbeat(120)
    except LinkError:
        sitl.stop()
        raise AssertionError(f"no heartbeat; log:\n{log.read_text()}") from None
    return sitl


@pytest.fixture
def sitl(tmp_path: Path):
    vehicle = start_sitl(tmp_path)
    yield vehicle
    vehicle.stop()
