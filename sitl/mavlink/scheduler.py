"""The telemetry scheduler: which message is due to which peer on the vehicle's clock.

Each peer keeps its intervals (message id → interval [sim s], ≤ 0 off) and next due times; a stream's instants lie on
the grid of its interval (multiples of it on the vehicle clock), so that streams of one rate share their instants
whenever they were asked for: fewer batch ends, aligned samples. No socket and no clock of its own.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sitl.mavlink.link import Peer


class TelemetryScheduler:
    """``next_due_s``: the earliest due time of any stream on any peer [sim s] (inf: nothing streams)."""

    def __init__(self) -> None:
        self.next_due_s = 0.0

    def set_interval(self, peer: Peer, message_id: int, interval_s: float, now_s: float) -> None:
        """Stream ``message_id`` to ``peer`` every ``interval_s`` (0: off), the first one at ``now_s``."""
        peer.intervals_s[message_id] = interval_s
        peer.next_due_s[message_id] = now_s
        self.next_due_s = now_s

    def due(self, now_s: float, peers: Iterable[Peer]) -> dict[int, list[Peer]]:
        """The messages due at ``now_s`` and the peers each goes to; their next instants scheduled."""
        due_by_message: dict[int, list[Peer]] = {}
        next_due = math.inf
        for peer in peers:
            for message_id, interval in peer.intervals_s.items():
                if interval <= 0.0:
                    continue
                due = peer.next_due_s.get(message_id, 0.0)
                if now_s >= due - 1e-9:
                    due_by_message.setdefault(message_id, []).append(peer)
                    due = (math.floor(now_s / interval + 1e-6) + 1) * interval
                    peer.next_due_s[message_id] = due
                next_due = min(next_due, due)
        self.next_due_s = next_due
        return due_by_message
