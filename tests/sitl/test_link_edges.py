"""The link at its edges, over real sockets on 127.0.0.1: a captured signed packet replayed on any link is refused
(one timestamp table, as ArduPilot's), a forged packet cannot block a stream, and one-shot senders stop being
telemetry recipients once they fall silent."""

from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.link import MAX_UDP_PEERS, MavlinkLink
from sitl.mavlink.telemetry import DEFAULT_INTERVALS_S

M = mavlink2
KEY = bytes(range(32))


def _client(key: bytes | None = KEY) -> tuple[socket.socket, mavlink2.MAVLink]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)  # 10 µs units since 2015, as clients sign
    return sock, mav


def _receive_all(link: MavlinkLink, expected: int) -> list:
    """What the link has parsed once ``expected`` datagrams have arrived (waits on the socket, not on a clock)."""
    import select

    got = []
    while link.statistics.datagrams < expected:
        select.select([link.sock], [], [])
        got.extend(link.receive())
    return got


@pytest.fixture
def link():
    link = MavlinkLink(0, [], 1, DEFAULT_INTERVALS_S, key=KEY, tcp_port=0)
    yield link
    link.close()


def _set_mode_guided(mav: mavlink2.MAVLink) -> bytes:
    return bytes(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0).pack(mav))


def test_a_signed_packet_replayed_from_a_new_udp_port_is_refused(link) -> None:
    sock, mav = _client()
    captured = _set_mode_guided(mav)
    sock.sendto(captured, ("127.0.0.1", link.local_port))
    assert [m.get_type() for _, m in _receive_all(link, 1)] == ["COMMAND_LONG"]
    other, _ = _client()
    other.sendto(captured, ("127.0.0.1", link.local_port))  # the same datagram from another port
    assert _receive_all(link, 2) == []
    sock.sendto(captured, ("127.0.0.1", link.local_port))  # and from the first port again
    assert _receive_all(link, 3) == []
    assert link.statistics.unsigned_rejected == 2
    fresh = _set_mode_guided(mav)  # a new packet of the same stream is accepted
    other.sendto(fresh, ("127.0.0.1", link.local_port))
    assert len(_receive_all(link, 4)) == 1
    sock.close()
    other.close()


def test_a_signed_packet_replayed_on_a_new_tcp_connection_is_refused(link) -> None:
    import select

    sock, mav = _client()
    captured = _set_mode_guided(mav)
    sock.sendto(captured, ("127.0.0.1", link.local_port))
    assert len(_receive_all(link, 1)) == 1
    stream = socket.create_connection(("127.0.0.1", link.tcp_port))
    stream.sendall(captured)
    messages = []
    while link.statistics.unsigned_rejected == 0:  # until the link has read the connection and judged the packet
        select.select(link.filenos(), [], [])
        messages.extend(link.receive())
    assert messages == [] and link.statistics.unsigned_rejected == 1
    stream.close()
    sock.close()


def test_a_forged_packet_cannot_block_a_stream(link) -> None:
    """pymavlink records a stream's timestamp before it checks the signature: a forged packet with a huge timestamp
    would then refuse every genuine one after it. The link checks the signature first (the C library's order)."""
    sock, mav = _client()
    forger, forged_mav = _client(key=bytes(32))  # the wrong key
    forged_mav.signing.timestamp = 2**47
    forger.sendto(_set_mode_guided(forged_mav), ("127.0.0.1", link.local_port))
    assert _receive_all(link, 1) == []
    sock.sendto(_set_mode_guided(mav), ("127.0.0.1", link.local_port))
    assert len(_receive_all(link, 2)) == 1
    sock.close()
    forger.close()


def test_one_shot_senders_are_bounded_and_forgotten() -> None:
    """300 senders of one HEARTBEAT each: at most MAX_UDP_PEERS of them receive telemetry, the configured
    destination always does, and once silent for the peer timeout none is left."""
    destination = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    destination.bind(("127.0.0.1", 0))
    link = MavlinkLink(0, [destination.getsockname()], 1, DEFAULT_INTERVALS_S, peer_timeout_s=5.0)
    try:
        senders = []
        for _ in range(300):
            sock, mav = _client(key=None)
            sock.sendto(bytes(M.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mav)), ("127.0.0.1", link.local_port))
            senders.append(sock)
            _receive_all(link, len(senders))
        assert len(link.peers) == 1 + MAX_UDP_PEERS
        assert destination.getsockname() in link.peers
        newest = {s.getsockname() for s in senders[-MAX_UDP_PEERS:]}
        assert newest <= set(link.peers)  # the ones heard from last
        heard = max(p.last_heard_wall_s for p in link.peers.values())
        link.forget_silent(heard + 4.9)
        assert len(link.peers) == 1 + MAX_UDP_PEERS
        link.forget_silent(heard + 5.1)
        assert list(link.peers) == [destination.getsockname()]
        for sock in senders:
            sock.close()
    finally:
        link.close()
        destination.close()
