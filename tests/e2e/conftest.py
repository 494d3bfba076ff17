"""A real ``sitl-tiltrotor`` process on 127.0.0.1 and a pymavlink client, for the end-to-end tests."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs_scripts.vehicle_link import LinkError, VehicleLink

MAV_MODE_FLAG_SAFETY_ARMED = mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED
MAV_LANDED_STATE_ON_GROUND = mavutil.mavlink.MAV_LANDED_STATE_ON_GROUND


@dataclass
class Sitl:
    """A running vehicle process and a ground-station connection to it: the product's VehicleLink, with the raw
    answers (ACKs, echoes) a test asserts on, and AssertionError for a timeout."""

    process: subprocess.Popen
    vehicle: VehicleLink
    port: int  # the ground station's
    log: Path
    vehicle_port: int = 0  # the vehicle's own (from its readiness line)
    tcp_port: int = 0  # where it listens for TCP clients (from its readiness line)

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
        return self.vehicle.param_echo(name, value)

    def mode(self, mode: int):
        return self.command(mavutil.mavlink.MAV_CMD_DO_SET_MODE, 1, mode)

    def wait_aligned(self, timeout: float = 60.0):
        """Until EKF_STATUS_REPORT says the position estimate is valid (on ``--nav ekf``: the filter has aligned)."""
        return self.wait("EKF_STATUS_REPORT", lambda m: m.flags & mavutil.mavlink.EKF_POS_HORIZ_ABS, timeout=timeout)

    def takeoff(self, altitude: float) -> None:
        """GUIDED, arm, NAV_TAKEOFF to ``altitude`` [m]; returns once the takeoff target has reached it (the instant
        the vehicle says "Takeoff complete"), read from POSITION_TARGET_LOCAL_NED."""
        self.wait_aligned()
        assert self.mode(4).result == 0
        assert self.command(400, 1).result == 0
        assert self.command(22, 0, 0, 0, 0, 0, 0, altitude).result == 0
        self.wait("POSITION_TARGET_LOCAL_NED", lambda m: abs(m.z + altitude) < 1e-3 and m.vz == 0.0, timeout=60)

    def wait_disarmed(self, timeout: float = 60.0):
        """Until the vehicle is disarmed and on the ground (HEARTBEAT, then EXTENDED_SYS_STATE): a landing's end."""
        heartbeat = self.wait("HEARTBEAT", lambda m: not m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED, timeout=timeout)
        self.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == MAV_LANDED_STATE_ON_GROUND, timeout=timeout)
        return heartbeat

    def goto_ned(self, north: float, east: float, down: float, time_boot_ms: int = 0) -> None:
        self.vehicle.position_target(time_boot_ms, (north, east, down), use_velocity=False)

    def clock(self) -> float:
        """The clock the waits are measured on [wall s]."""
        return self.vehicle.clock()

    def alive(self) -> bool:
        """The vehicle process still runs."""
        return self.process.poll() is None

    def stop(self) -> int:
        self.process.terminate()
        try:
            return self.process.wait(timeout=20)
        finally:
            self.vehicle.close()


#: How long [wall s] a child may take to print a line a test waits for: the cold numba compile of the vehicle on a
#: loaded 2-core machine is the longest wait (about 60 s, docs/sitl.md "Cold start"), five times over.
LINE_TIMEOUT_S = 300.0


def wait_for_line(
    process: subprocess.Popen, stream, prefix: str, log: Path | None = None, timeout_s: float = LINE_TIMEOUT_S
) -> str:
    """The first line of ``stream`` (a child's stdout or stderr) that starts with ``prefix``: the child's readiness
    line. Fails with the child's log if the child ends first, or if no such line comes within ``timeout_s`` (then the
    child is killed: a blocked read ends only with the stream)."""
    watchdog = threading.Timer(timeout_s, process.kill)
    watchdog.daemon = True
    watchdog.start()
    try:
        for line in stream:
            if line.startswith(prefix):
                return line.strip()
    finally:
        watchdog.cancel()
    process.wait(timeout=30)
    timed_out = f"no line '{prefix}' within {timeout_s:g} s" if process.returncode == -signal.SIGKILL else None
    what = timed_out or f"exited ({process.returncode}) before '{prefix}'"
    raise AssertionError(what + (f"; log:\n{log.read_text()}" if log is not None else ""))


def start_sitl(tmp_path: Path, *extra: str, speedup: float = 10.0, signing: bytes | None = None) -> Sitl:
    """A vehicle process sending to a ground-station link bound to a port the system chose, on a port of its own the
    system chose too (read back from its readiness line): no fixed port, so suites can run side by side."""
    vehicle = VehicleLink("udpin:127.0.0.1:0", source_component=230)
    port = vehicle.local_port
    log = tmp_path / f"sitl-{port}.log"
    command = [
        sys.executable,
        "-m",
        "sitl.mavlink",
        "--udp",
        str(port),
        "--local-port",
        "0",
        "--tcp",
        "0",
        "--speedup",
        str(speedup),
        "--instance",
        "0",
        "--log-level",
        "info",
        "--log-dir",
        str(tmp_path / "logs"),
        *extra,
    ]
    with open(log, "w") as stderr:  # the child has its own descriptor; ours is closed at once
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=stderr, text=True)
    if signing is not None:
        vehicle.link.setup_signing(signing, sign_outgoing=True)
    sitl = Sitl(process, vehicle, port, log)
    try:
        ready = wait_for_line(process, process.stdout, "sitl-tiltrotor ready", log)
        sitl.vehicle_port = int(ready.split("udp 127.0.0.1:")[1].split(",")[0])
        sitl.tcp_port = int(ready.split("tcp 127.0.0.1:")[1].split(",")[0])
        vehicle.wait_heartbeat(120)
    except (LinkError, AssertionError) as error:
        sitl.stop()
        raise AssertionError(f"{error}; log:\n{log.read_text()}") from None
    return sitl


@pytest.fixture
def sitl_process(tmp_path: Path):
    """A vehicle process (:func:`start_sitl`), stopped after the test."""
    vehicle = start_sitl(tmp_path)
    yield vehicle
    vehicle.stop()
