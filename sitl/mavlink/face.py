"""The narrow faces the MAVLink handlers and the vehicle process see of each other.

:class:`VehicleFace` is everything a message or command handler (:mod:`sitl.mavlink.handlers`,
:mod:`sitl.mavlink.commands`) may use of the vehicle: its clock, the mode logic, the parameters, the missions, the
storage and a way to answer. :class:`Link` is what the process needs of a link (:class:`sitl.mavlink.link.MavlinkLink`
on sockets; a test's fake in memory). Neither carries control law: the mode logic decides, handlers translate.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING, Protocol

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.events import Refusal
from autopilot.modes import ModeLogic
from autopilot.rc_input import RcInput
from sitl.mavlink.command_request import Datum
from sitl.mavlink.missions import MissionProtocol
from sitl.mavlink.params import ParameterStore
from sitl.mavlink.view import Home, VehicleView

if TYPE_CHECKING:
    from sitl.mavlink.link import Peer
    from sitl.mavlink.logs import FlightLogs
    from sitl.mavlink.storage import VehicleStorage


class Link(Protocol):
    """A MAVLink link: its peers, what came in, and sending to some or all of them."""

    system_id: int
    peers: dict
    flight_log: FlightLogs | None  # the per-arming logs the link writes every message into, when kept

    def send(self, message: mavlink2.MAVLink_message, peers: Iterable[Peer] | None = None) -> None: ...

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]: ...

    def filenos(self) -> list[int]: ...

    def forget_silent(self, now_wall_s: float) -> None: ...

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None: ...

    def close(self) -> None: ...


class VehicleFace(Protocol):
    """What the handlers may use of the vehicle process."""

    modes: ModeLogic
    parameters: ParameterStore
    missions: dict[int, MissionProtocol]
    home: Home
    mission_current: int
    storage: VehicleStorage
    rc: RcInput  # the pilot's input: the receiver and the ground station's overrides

    @property
    def time_s(self) -> float:
        """Sim time since boot [s]."""
        ...

    @property
    def step_s(self) -> float:
        """One tick [s]."""
        ...

    def position_m(self) -> np.ndarray:
        """The position the autopilot knows (seed frame) [m]."""
        ...

    def velocity_m_s(self) -> np.ndarray:
        """The velocity the autopilot knows (seed frame) [m/s]."""
        ...

    def send(self, message: mavlink2.MAVLink_message, peers: Iterable[Peer] | None = None) -> None:
        """To ``peers`` (None: every recipient)."""
        ...

    def statustext(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None: ...

    def store_missions(self) -> None:
        """Act on, write and announce every mission list an upload or a clear changed."""
        ...

    def announce_events(self) -> None:
        """STATUSTEXT for the mode logic's events so far."""
        ...

    def send_now(self, message_id: int, peer: Peer) -> None:
        """The current value of ``message_id`` to ``peer``."""
        ...

    def set_interval(self, peer: Peer, message_id: int, interval_s: float) -> None: ...

    def view(self) -> VehicleView: ...

    def prearm_failures(self) -> list[str]: ...

    def set_parameter(self, name: str, value: float) -> Refusal | None:
        """None, or why it was refused (the old value kept)."""
        ...

    def set_home(self, home_m: np.ndarray) -> None: ...

    def heard_gcs(self) -> None:
        """A heartbeat of SYSID_MYGCS came now."""
        ...

    def wall_clock(self) -> float:
        """The wall clock the protocols' timeouts are measured on [s] (``time.monotonic`` in the real process)."""
        ...

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None: ...

    def request_reboot(self) -> None:
        """Stop the loop after this batch; the command line starts the vehicle again in place."""
        ...


def datum_of(vehicle: VehicleFace) -> Datum:
    """What ``vehicle``'s wire altitudes are measured from: its local origin and home as it is now."""
    return Datum(vehicle.home.alt_m, float(vehicle.modes.home_m[2]))
