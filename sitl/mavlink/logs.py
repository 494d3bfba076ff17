"""Flight logs: every arming starts one, served with MAVLink's log protocol (as ArduPilot serves its DataFlash logs).

A log is a telemetry log (pymavlink's .tlog: each packet sent or received, after an 8-byte big-endian timestamp in
µs) of one flight, from arming to disarming, named ``NNNNNNNN.tlog`` in the log directory; log ids are those numbers
(1, 2, …). The protocol, a pure state machine here (the process sends what it returns):

- LOG_REQUEST_LIST (start, end) → LOG_ENTRY for each id in the range (one LOG_ENTRY with num_logs 0 when there is
  none), with its size and its start time (UTC s);
- LOG_REQUEST_DATA (id, ofs, count) → LOG_DATA of up to 90 bytes each from ofs, ``count`` bytes or to the end
  (0xFFFFFFFF), a batch per call of :meth:`FlightLogs.pending_data` so that a long download does not stall the vehicle;
  a read past the end answers one LOG_DATA with count 0, as ArduPilot;
- LOG_ERASE deletes every finished log; LOG_REQUEST_END stops a download.
"""

from __future__ import annotations

import os
import re
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

LOG_DATA_BYTES = 90  # LOG_DATA's payload
DATA_PER_BATCH = 64  # LOG_DATA messages sent per call of pending_data
_NAME = re.compile(r"^(\d{8})\.tlog$")


@dataclass(frozen=True)
class LogEntry:
    """One log: its id, size [bytes] and start time [UTC s]."""

    log_id: int
    size: int
    time_utc: int


@dataclass(frozen=True)
class LogChunk:
    """A LOG_DATA to send: the log, the offset [bytes] and up to 90 bytes."""

    log_id: int
    offset: int
    data: bytes


class FlightLogs:
    """The log directory, the log being written, and a download in progress."""

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self._writing: BinaryIO | None = None
        self._writing_id = 0
        self._download: tuple[int, int, int] | None = None  # id, next offset, end offset

    # --- writing -----------------------------------------------------------------------------------------------

    @property
    def writing(self) -> bool:
        return self._writing is not None

    def start(self) -> int:
        """Open the next log (at arming); its id."""
        self.stop()
        self._writing_id = max((e.log_id for e in self.entries()), default=0) + 1
        self._writing = open(self._path(self._writing_id), "wb")  # noqa: SIM115 (open until stop())
        return self._writing_id

    def write(self, stamped_packet: bytes) -> None:
        """One packet with its timestamp (the link's tlog format), while a log is open."""
        if self._writing is not None:
            self._writing.write(stamped_packet)

    def stop(self) -> None:
        """Close the log being written (at disarming): it is complete on disk."""
        if self._writing is not None:
            self._writing.close()
            self._writing = None

    # --- the protocol -------------------------------------------------------------------------------------------

    def entries(self) -> list[LogEntry]:
        """Every log on disk, by id."""
        found = []
        for path in self.directory.iterdir():
            match = _NAME.match(path.name)
            if match:
                stat = path.stat()
                found.append(LogEntry(int(match.group(1)), stat.st_size, int(stat.st_mtime)))
        return sorted(found, key=lambda e: e.log_id)

    def listed(self, start: int, end: int) -> list[LogEntry]:
        """LOG_REQUEST_LIST's answer: the logs with ids in [start, end]."""
        return [e for e in self.entries() if start <= e.log_id <= end]

    def request_data(self, log_id: int, offset: int, count: int) -> bool:
        """Begin sending ``count`` bytes of log ``log_id`` from ``offset``; False for an unknown log."""
        path = self._path(log_id)
        if not path.exists():
            return False
        size = path.stat().st_size
        self._download = (log_id, offset, min(size, offset + count))
        return True

    def pending_data(self) -> list[LogChunk]:
        """The next LOG_DATA messages of the download (empty when none is going on)."""
        if self._download is None:
            return []
        log_id, offset, end = self._download
        chunks: list[LogChunk] = []
        with open(self._path(log_id), "rb") as f:
            f.seek(offset)
            while len(chunks) < DATA_PER_BATCH and offset < end:
                data = f.read(min(LOG_DATA_BYTES, end - offset))
                if not data:
                    break
                chunks.append(LogChunk(log_id, offset, data))
                offset += len(data)
        if not chunks:  # at or past the end: one empty chunk says so
            chunks.append(LogChunk(log_id, offset, b""))
        self._download = (log_id, offset, end) if offset < end and chunks[-1].data else None
        return chunks

    def end(self) -> None:
        """LOG_REQUEST_END."""
        self._download = None

    def erase(self) -> None:
        """LOG_ERASE: every finished log goes (the one being written stays)."""
        for entry in self.entries():
            if self._writing is None or entry.log_id != self._writing_id:
                os.remove(self._path(entry.log_id))
        self._download = None

    def _path(self, log_id: int) -> Path:
        return self.directory / f"{log_id:08d}.tlog"


def stamped(buffer: bytes | bytearray) -> bytes:
    """A packet as a tlog stores it: the wall clock [µs, big-endian] first."""
    return struct.pack(">Q", int(time.time() * 1e6)) + bytes(buffer)
