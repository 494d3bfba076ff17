"""A link in memory for the handler tests: the :class:`sitl.mavlink.face.Link` the vehicle process needs, with no
socket. Every message sent is packed (so a field out of its range fails here as on the wire) and kept with its
recipients; ground stations are :class:`Peer` objects the test makes."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.link import Peer

M = mavlink2


@dataclass
class FakeLink:
    system_id: int = 1
    peers: dict = field(default_factory=dict)
    sent: list[tuple[mavlink2.MAVLink_message, list[Peer]]] = field(default_factory=list)
    inbox: list[tuple[Peer, mavlink2.MAVLink_message]] = field(default_factory=list)
    key: bytes | None = None
    flight_log: object = None
    _encoder: mavlink2.MAVLink = field(default_factory=lambda: mavlink2.MAVLink(None, srcSystem=1, srcComponent=1))

    def peer(self, system_id: int = 255, port: int = 14550) -> Peer:
        """A ground station of ``system_id`` on a made-up address."""
        gcs = Peer(("127.0.0.1", port), mavlink2.MAVLink(None), mavlink2.MAVLink(None, srcSystem=1, srcComponent=1))
        gcs.system_id = system_id
        self.peers[gcs.address] = gcs
        return gcs

    def send(self, message: mavlink2.MAVLink_message, peers: Iterable[Peer] | None = None) -> None:
        message.pack(self._encoder)  # raises as the wire would for a value outside its field
        self.sent.append((message, list(self.peers.values()) if peers is None else list(peers)))

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        inbox, self.inbox = self.inbox, []
        return inbox

    def filenos(self) -> list[int]:
        return []

    def forget_silent(self, now_wall_s: float) -> None:
        pass

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        self.key = key

    def close(self) -> None:
        pass

    def take(self, kind: str | None = None) -> list[mavlink2.MAVLink_message]:
        """The messages sent since the last take (of ``kind`` only, when given); all are cleared."""
        sent, self.sent = self.sent, []
        return [m for m, _ in sent if kind is None or m.get_type() == kind]
