"""What the vehicle sends of its own accord: the streams the scheduler (:mod:`sitl.mavlink.scheduler`) says are due,
one-shot answers with a message's current value, and STATUSTEXT. Every message of one telemetry round is encoded
(:mod:`sitl.mavlink.telemetry`) from one :class:`~sitl.mavlink.view.VehicleView`; an encoder's or a handler's fault
skips its message and is said once per place, never taking the vehicle down.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.face import Link
from sitl.mavlink.scheduler import TelemetryScheduler
from sitl.mavlink.telemetry import encode
from sitl.mavlink.view import VehicleView

if TYPE_CHECKING:
    from sitl.mavlink.link import Peer

LOG = logging.getLogger("sitl")
M = mavlink2


class Outbox:
    """The sends of one vehicle on ``link``; ``build_view`` computes the vehicle's view now."""

    def __init__(self, link: Link, build_view: Callable[[], VehicleView]) -> None:
        self.link = link
        self.scheduler = TelemetryScheduler()
        self._build_view = build_view
        self._view: VehicleView | None = None
        self.faults_reported: set[str] = set()  # where a fault was said (once per place)

    def view(self) -> VehicleView:
        """The vehicle in MAVLink frames, computed once per telemetry round."""
        if self._view is None:
            self._view = self._build_view()
        return self._view

    def changed(self) -> None:
        """The vehicle changed (a batch was flown, a command acted): the next view is computed afresh."""
        self._view = None

    def statustext(self, text: str, severity: int = M.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT to every recipient (and log it); ArduPilot's 50 characters at most."""
        LOG.info("%s", text)
        self.link.send(M.MAVLink_statustext_message(severity, text.encode("utf-8")[:50], 0, 0))

    def send_now(self, message_id: int, peer: Peer) -> None:
        """The current value of ``message_id`` to ``peer``, from a fresh view (a command that has just changed the
        vehicle, DO_SET_HOME say, answers with the change, not with this round's view)."""
        self._view = None
        for message in encode(message_id, self.view()):
            self.link.send(message, [peer])

    def set_interval(self, peer: Peer, message_id: int, interval_s: float, now_s: float) -> None:
        """Stream ``message_id`` to ``peer`` every ``interval_s`` of sim time (0: off), the first one at ``now_s``."""
        self.scheduler.set_interval(peer, message_id, interval_s, now_s)

    def send_due(self, now_s: float) -> None:
        """Every stream due at sim time ``now_s`` to the peers that asked for it, from one fresh view."""
        due_by_message = self.scheduler.due(now_s, self.link.peers.values())
        self._view = None
        for message_id, peers in due_by_message.items():
            try:
                for message in encode(message_id, self.view()):
                    self.link.send(message, peers)
            except Exception as error:  # one encoder's fault skips its message, never the vehicle
                self.report_fault(f"telemetry {message_id}", error)

    def report_fault(self, where: str, error: Exception) -> None:
        """A fault in a handler or an encoder: logged each time, said by STATUSTEXT once per place."""
        LOG.error("fault in %s: %r", where, error)
        if where not in self.faults_reported:
            self.faults_reported.add(where)
            self.statustext(f"Internal error in {where}: skipped", M.MAV_SEVERITY_ERROR)
