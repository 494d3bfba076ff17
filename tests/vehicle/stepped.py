"""The end-to-end tests' vehicle in process: the vehicle ``sitl-tiltrotor`` would build from the same command line
(:func:`sitl.mavlink.cli.assemble`: world, parameters, mission file, real UDP and TCP sockets on ports the system
chose, logs), and the product's ground-station link (:class:`gcs_scripts.vehicle_link.VehicleLink`, pymavlink over
UDP), with one difference: nothing runs on the wall clock. The vehicle advances only while the ground station waits
for something, by :meth:`VehicleProcess.step`, and both read one clock, the vehicle's time over the nominal speedup
(wall seconds as a perfectly paced process at that speedup would have them). A test keeps its timeouts and its
assertions, runs as fast as the machine allows, and cannot flake under load: no message is late, none is dropped by
a full socket (the ground station reads after every batch).

What stays on a subprocess (:func:`tests.e2e.conftest.start_sitl`) is what the process boundary decides: the
readiness line, signals, pacing and speedup, ports in use, command lines, restarts.
"""

from __future__ import annotations

import math
import select
from collections.abc import Callable
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs_scripts.vehicle_link import LinkError, VehicleLink
from sitl.mavlink.cli import assemble, build_parser
from sitl.mavlink.process import VehicleProcess
from tests.e2e.conftest import Sitl

MAV = mavlink2

MAX_BATCH_TICKS = 20  # one step of the driver: at most 20 ms of vehicle time, and never past a telemetry instant


class SteppedGroundStation(VehicleLink):
    """The product's ground-station link whose waits turn the vehicle (``advance``) instead of sleeping on the wall
    clock: a wait for data steps the vehicle until a datagram has come or the wait's time has passed on ``clock``."""

    def __init__(self, url: str, clock: Callable[[], float], advance: Callable[[], None], **kwargs) -> None:
        super().__init__(url, clock=clock, **kwargs)
        self._advance = advance

    def _readable(self, timeout_s: float) -> bool:
        deadline = self.clock() + timeout_s
        while not select.select([self.link.port], [], [], 0.0)[0]:
            if self.clock() >= deadline:
                return False
            self._advance()
        return True


class SteppedSitl(Sitl):
    """:class:`tests.e2e.conftest.Sitl` on a vehicle in this process (see the module docstring). ``process`` is the
    :class:`VehicleProcess`; :meth:`run` flies vehicle time while the ground station keeps reading."""

    def __init__(self, tmp_path: Path, *extra: str, speedup: float = 10.0, signing: bytes | None = None) -> None:
        self.speedup = speedup
        self._process: VehicleProcess | None = None
        vehicle = SteppedGroundStation("udpin:127.0.0.1:0", self.clock, self.advance, source_component=230)
        if signing is not None:
            vehicle.link.setup_signing(signing, sign_outgoing=True)
        port = vehicle.local_port
        argv = ["--udp", str(port), "--local-port", "0", "--tcp", "0", "--speedup", str(speedup)]
        argv += ["--instance", "0", "--log-dir", str(tmp_path / "logs"), *extra]
        assembly = assemble(build_parser().parse_args(argv), wall_clock=self.clock)
        self._process = assembly.process
        super().__init__(assembly.process, vehicle, port, tmp_path / f"stepped-{port}.log")  # type: ignore[arg-type]
        self.vehicle_port = assembly.link.local_port
        self.tcp_port = assembly.link.tcp_port or 0
        self.ready_line = assembly.ready_line
        self._boot_parameters = dict(assembly.process.parameters.values)
        try:
            vehicle.wait_heartbeat(120)
        except LinkError as error:
            self.stop()
            raise AssertionError(str(error)) from None

    def clock(self) -> float:
        """The vehicle's time over the nominal speedup [s]: what the vehicle and the ground station both read."""
        return 0.0 if self._process is None else self._process.vehicle.time_s / self.speedup

    def advance(self) -> None:
        """One batch: to the next telemetry instant, at most :data:`MAX_BATCH_TICKS` ticks."""
        process = self.process
        due_s = process.outbox.scheduler.next_due_s - process.vehicle.time_s
        ticks = math.ceil(due_s / process.vehicle.step_s - 1e-6) if math.isfinite(due_s) else MAX_BATCH_TICKS
        process.step(max(1, min(MAX_BATCH_TICKS, ticks)))

    def run(self, vehicle_s: float) -> None:
        """Fly ``vehicle_s`` of vehicle time, the ground station reading (and sending its heartbeats) meanwhile."""
        end = self.process.vehicle.time_s + vehicle_s
        while self.process.vehicle.time_s < end - 1e-9:
            self.advance()
            while self.vehicle.receive(0.0) is not None:
                pass

    def reset(self) -> None:
        """Back to a vehicle as at boot for a test that only converses (``conversing``): disarmed (forced), LOITER,
        no mission, fence or rally, every parameter as at boot (PARAM_SET, as a ground station restores a
        snapshot), the ground station's stream rates the defaults, nothing left unread."""
        mav = self.link.mav
        for peer in self.process.link.peers.values():  # first the rates a new ground station starts with
            peer.intervals_s = dict(self.process.link.default_intervals)
            peer.next_due_s = {}
        self.process.outbox.scheduler.next_due_s = self.process.vehicle.time_s
        assert self.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196).result == MAV.MAV_RESULT_ACCEPTED
        assert self.mode(5).result == MAV.MAV_RESULT_ACCEPTED
        self.wait("HEARTBEAT", lambda m: m.custom_mode == 5 and not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
        for mission_type in (MAV.MAV_MISSION_TYPE_MISSION, MAV.MAV_MISSION_TYPE_FENCE, MAV.MAV_MISSION_TYPE_RALLY):
            mav.mission_clear_all_send(1, 0, mission_type)
            self.wait("MISSION_ACK", lambda m, kind=mission_type: m.mission_type == kind)
        values = self.process.parameters.values
        for name, value in self._boot_parameters.items():
            if values[name] != value:
                mav.param_set_send(1, 0, name.encode(), value, MAV.MAV_PARAM_TYPE_REAL32)
        self.run(0.1)  # handled at the next step (an echo in the queue may be an older one: the vehicle is asked)
        values = self.process.parameters.values  # a set replaces the store's table: read it again
        changed = {name for name, value in self._boot_parameters.items() if values[name] != value}
        assert not changed, f"parameters not restored: {sorted(changed)}"
        self.vehicle.texts.clear()

    @property
    def vehicle_time_s(self) -> float:
        return self.process.vehicle.time_s

    def alive(self) -> bool:
        """A stepped vehicle that raised would have failed the step that raised: alive while open."""
        return self._process is not None

    def stop(self) -> int:
        """Close the logs and the sockets, as the process does at SIGTERM; 0 as its clean exit."""
        if self._process is not None:
            self._process.storage.close()
            self._process.link.close()
            self._process = None
        self.vehicle.close()
        return 0


def start_stepped(tmp_path: Path, *extra: str, speedup: float = 10.0, signing: bytes | None = None) -> SteppedSitl:
    """A vehicle in process from ``sitl-tiltrotor``'s command line ``extra`` (see :class:`SteppedSitl`)."""
    return SteppedSitl(tmp_path, *extra, speedup=speedup, signing=signing)
