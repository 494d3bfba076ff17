"""A vehicle process driven in process: the real :class:`VehicleProcess` and link (UDP on 127.0.0.1, ports the system
chose), a ground station that is a real UDP socket, and the loop turned by :meth:`VehicleProcess.step` instead of the
wall clock, so that a test controls time exactly and a hypothesis example runs in milliseconds of wall time."""

from __future__ import annotations

import math
import socket
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.link import MavlinkLink
from sitl.mavlink.params import ParameterStore, vehicle_defaults
from sitl.mavlink.process import VehicleProcess
from sitl.mavlink.telemetry import DEFAULT_INTERVALS_S
from sitl.mavlink.view import Home
from sitl.physics import POSITION, VELOCITY
from sitl.world import IDEAL, WorldProfile

M = mavlink2
HOME = Home(35.7126, 139.7620, 40.0)
GCS_SYSTEM = 255


@dataclass
class InProcessVehicle:
    """The vehicle and one ground station at ``gcs`` (its socket), stepped by :meth:`run`."""

    process: VehicleProcess
    gcs: socket.socket
    mav: mavlink2.MAVLink = field(
        default_factory=lambda: mavlink2.MAVLink(None, srcSystem=GCS_SYSTEM, srcComponent=190)
    )
    parser: mavlink2.MAVLink = field(default_factory=lambda: mavlink2.MAVLink(None))
    received: list = field(default_factory=list)

    @classmethod
    def start(cls, nav: str = "truth", world: WorldProfile = IDEAL, **params: float) -> InProcessVehicle:
        """A vehicle on ``nav`` in ``world`` with parameters ``params`` changed from the defaults."""
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        gcs.bind(("127.0.0.1", 0))
        gcs.setblocking(False)
        link = MavlinkLink(0, [gcs.getsockname()], 1, DEFAULT_INTERVALS_S)
        values = {**vehicle_defaults(), **params}
        process = VehicleProcess(link, 1.0, HOME, 0.0, ParameterStore(values, None), world=world, nav=nav)
        return cls(process, gcs)

    def close(self) -> None:
        self.process.link.close()
        self.gcs.close()

    # --- the ground station ------------------------------------------------------------------------------------

    def send(self, message: mavlink2.MAVLink_message) -> None:
        """Send ``message`` from the ground station over UDP (it is handled at the next step)."""
        self.gcs.sendto(message.pack(self.mav), ("127.0.0.1", self.process.link.local_port))

    def drain(self) -> list:
        """Every message the vehicle sent since the last drain (also kept in ``received``)."""
        out = []
        while True:
            try:
                data = self.gcs.recv(65535)
            except BlockingIOError:
                break
            out.extend(self.parser.parse_buffer(data) or [])
        self.received.extend(out)
        return out

    def command(self, command: int, *params: float) -> int:
        """COMMAND_LONG ``command`` with ``params`` (up to 7); its COMMAND_ACK result after one tick."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.drain()
        first = len(self.received)
        self.send(M.MAVLink_command_long_message(1, 1, command, 0, *p))
        self.run(0.001)
        acks = [m for m in self.received[first:] if m.get_type() == "COMMAND_ACK" and m.command == command]
        assert acks, f"no COMMAND_ACK for {command}"
        return acks[-1].result

    # --- the vehicle -------------------------------------------------------------------------------------------

    def run(self, seconds: float, batch_ticks: int = 20) -> None:
        """Fly ``seconds`` of sim time in batches of at most ``batch_ticks`` (ending on telemetry instants)."""
        process = self.process
        end = process.vehicle.time_s + seconds
        while process.vehicle.time_s < end - 1e-9:
            remaining = int(math.ceil((end - process.vehicle.time_s) / process.vehicle.step_s - 1e-6))
            process.step(max(1, min(batch_ticks, remaining)))
            self.drain()  # as a ground station reads: a full socket buffer would drop what comes next

    @property
    def time_s(self) -> float:
        return self.process.vehicle.time_s

    @property
    def position_m(self) -> np.ndarray:
        """The true position (seed frame, Z up) [m]."""
        return self.process.vehicle.state[POSITION].copy()

    @property
    def velocity_m_s(self) -> np.ndarray:
        """The true velocity (seed frame) [m/s]."""
        return self.process.vehicle.state[VELOCITY].copy()

    def take_off(self, altitude_m: float) -> None:
        """GUIDED, arm (on the EKF once it has aligned), take off to ``altitude_m`` and settle there."""
        while self.process.prearm_failures():
            self.run(0.1)
            assert self.time_s < 120.0, f"pre-arm checks never passed: {self.process.prearm_failures()}"
        assert self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4) == M.MAV_RESULT_ACCEPTED
        assert self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
        assert self.command(M.MAV_CMD_NAV_TAKEOFF, *[0.0] * 6, altitude_m) == M.MAV_RESULT_ACCEPTED
        self.run(altitude_m + 5.0)
