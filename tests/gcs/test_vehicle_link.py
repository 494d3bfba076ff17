"""VehicleLink's UDP path on a real socket: drained datagrams, sequence-gap counting, corrupt input dropped."""

from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as MAV

from gcs_scripts.vehicle_link import VehicleLink


def _vehicle_encoder() -> MAV.MAVLink:
    return MAV.MAVLink(None, srcSystem=1, srcComponent=1)


def _receive_all(link: VehicleLink, count: int) -> list:
    messages = []
    deadline = time.monotonic() + 5.0
    while len(messages) < count and time.monotonic() < deadline:
        message = link.receive(timeout_s=0.05)
        if message is not None:
            messages.append(message)
    return messages


def test_drains_in_order_and_counts_sequence_gaps() -> None:
    link = VehicleLink("udpin:127.0.0.1:0")
    port = link.local_port
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    encoder = _vehicle_encoder()
    try:
        for i in range(300):
            if i in (100, 101, 102, 250):  # never sent: 4 messages lost
                encoder.seq = (encoder.seq + 1) % 256
                continue
            buffer = MAV.MAVLink_local_position_ned_message(i, float(i), 0.0, -5.0, 0.0, 0.0, 0.0).pack(encoder)
            encoder.seq = (encoder.seq + 1) % 256
            sender.sendto(bytes(buffer), ("127.0.0.1", port))
            if i == 200:
                sender.sendto(b"\xfd\x09garbage that is not MAVLink", ("127.0.0.1", port))
        messages = _receive_all(link, 296)
        assert [m.time_boot_ms for m in messages] == [i for i in range(300) if i not in (100, 101, 102, 250)]
        assert link.lost_messages == 4
    finally:
        sender.close()
        link.close()


def test_heartbeat_still_reaches_pymavlink_bookkeeping() -> None:
    link = VehicleLink("udpin:127.0.0.1:0")
    port = link.local_port
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    encoder = MAV.MAVLink(None, srcSystem=7, srcComponent=1)
    try:
        heartbeat = MAV.MAVLink_heartbeat_message(MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 4, 3, 3)
        sender.sendto(bytes(heartbeat.pack(encoder)), ("127.0.0.1", port))
        assert [m.get_type() for m in _receive_all(link, 1)] == ["HEARTBEAT"]
        assert link.link.target_system == 7  # mavutil locked onto the vehicle, as wait_heartbeat relies on
    finally:
        sender.close()
        link.close()
