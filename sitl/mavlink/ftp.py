"""MAVLink FTP (FILE_TRANSFER_PROTOCOL payloads) for a vehicle without a file system, as a pure function.

Session resets and ends are acknowledged; opening or listing answers FileNotFound and anything else UnknownCommand, so
that a ground station (MAVProxy fetching @PARAM/param.pck) falls back to the parameter protocol at once instead of
timing out. Payload header (little endian): seq u16, session u8, opcode u8, size u8, req_opcode u8, burst u8, pad u8,
offset u32, then data; 251 bytes in all.
"""

from __future__ import annotations

import struct

TERMINATE_SESSION, RESET_SESSIONS, LIST_DIRECTORY, OPEN_FILE_RO = 1, 2, 3, 4
ACK, NAK = 128, 129
ERR_UNKNOWN_COMMAND, ERR_FILE_NOT_FOUND = 7, 10
PAYLOAD_SIZE = 251
_HEADER = struct.Struct("<HBBBBBBI")


def reply(payload: bytes) -> bytes:
    """The reply payload (251 bytes) to a request payload; a payload too short for a header raises ``ValueError``."""
    if len(payload) < 4:
        raise ValueError(f"FTP payload of {len(payload)} bytes has no header")
    seq, session, opcode = struct.unpack_from("<HBB", payload)
    if opcode in (TERMINATE_SESSION, RESET_SESSIONS):
        reply_opcode, data = ACK, b""
    else:
        reply_opcode = NAK
        data = bytes([ERR_FILE_NOT_FOUND if opcode in (LIST_DIRECTORY, OPEN_FILE_RO) else ERR_UNKNOWN_COMMAND])
    header = _HEADER.pack((seq + 1) % 65536, session, reply_opcode, len(data), opcode, 0, 0, 0)
    return (header + data).ljust(PAYLOAD_SIZE, b"\0")
