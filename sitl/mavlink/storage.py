"""What the vehicle keeps on disk, as one service: a flight log per arming (:mod:`sitl.mavlink.logs`, downloaded with
the LOG_* protocol) and the signing key SETUP_SIGNING set, beside the --params file (as ArduPilot keeps it in its
storage). No socket: the process sends what :meth:`VehicleStorage.update` returns.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.link import signing_file
from sitl.mavlink.logs import LOG_DATA_BYTES, FlightLogs, LogEntry

if TYPE_CHECKING:
    from sitl.mavlink.link import Peer

M = mavlink2


class VehicleStorage:
    """The log directory (None: no logs kept) and where the signing key is kept (None: nowhere)."""

    def __init__(self, log_dir: Path | None, params_path: Path | None) -> None:
        self.logs = FlightLogs(log_dir) if log_dir is not None else None
        self.signing_path = signing_file(params_path)
        self.download_peer: Peer | None = None  # who asked for LOG_DATA

    def entries(self) -> list[LogEntry]:
        return self.logs.entries() if self.logs is not None else []

    def update(self, armed: bool) -> list[tuple[mavlink2.MAVLink_message, Peer]]:
        """A log opens at arming and closes at disarming; a download in progress gives its next LOG_DATA batch."""
        if self.logs is None:
            return []
        if armed and not self.logs.writing:
            self.logs.start()
        elif not armed and self.logs.writing:
            self.logs.stop()
        if self.download_peer is None:
            return []
        out = []
        for chunk in self.logs.pending_data():
            data = chunk.data + bytes(LOG_DATA_BYTES - len(chunk.data))
            out.append(
                (M.MAVLink_log_data_message(chunk.log_id, chunk.offset, len(chunk.data), data), self.download_peer)
            )
        return out

    def request_data(self, peer: Peer, log_id: int, offset: int, count: int) -> bool:
        """Start a download of ``count`` bytes of log ``log_id`` from ``offset`` to ``peer``; False: no such data."""
        if self.logs is None or not self.logs.request_data(log_id, offset, count):
            return False
        self.download_peer = peer
        return True

    def end_download(self) -> None:
        if self.logs is not None:
            self.logs.end()
        self.download_peer = None

    def erase(self) -> bool:
        """Delete the finished logs; False when no logs are kept."""
        if self.logs is None:
            return False
        self.logs.erase()
        return True

    def save_signing_key(self, key: bytes | None) -> str | None:
        """Keep ``key`` (None: forget it); None, or why it could not be written."""
        if self.signing_path is None:
            return None
        try:
            if key is None:
                self.signing_path.unlink(missing_ok=True)
            else:
                self.signing_path.write_text(key.hex() + "\n")
        except OSError as error:
            return error.strerror or str(error)
        return None

    def close(self) -> None:
        """Close the log being written (at shutdown)."""
        if self.logs is not None:
            self.logs.stop()
