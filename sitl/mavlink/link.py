"""The vehicle's MAVLink 2 link over UDP: one socket, the peers it talks to, signing, and the telemetry log.

The socket is bound to a local port (``local_port``; 0: one the system chooses) and sends to configured destinations
(``--udp``,
``--out``), every TCP client, and the UDP peers that sent it a valid packet within the last ``peer_timeout_s`` of wall
time, at most ``MAX_UDP_PEERS`` of them (a new one displaces the one heard from longest ago): one-shot senders cost
nothing once they fall silent. Each peer has its own parser (so that a peer's garbage cannot corrupt another's
stream) and its own telemetry rates. Signing keeps **one** table of stream timestamps for every link, as ArduPilot
does, so a signed packet captured on one link is refused when replayed on any other; a signature is checked before
its timestamp is recorded (the MAVLink C library's order), so a forged packet cannot block a stream. No control law
here: messages go in and out.
"""

from __future__ import annotations

import hashlib
import logging
import socket
import struct
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from sitl.mavlink.fields import clamped
from sitl.mavlink.logs import FlightLogs, stamped

LOG = logging.getLogger("sitl.mavlink")
Address = tuple[str, int] | tuple[str, str, int]  # UDP (host, port); TCP ("tcp", host, port)
MAX_DATAGRAM = 65535
#: UDP peers (not configured destinations, not TCP clients) that receive telemetry at once.
MAX_UDP_PEERS = 8
#: A UDP peer silent for this long [wall s] no longer receives telemetry (``--peer-timeout``).
PEER_TIMEOUT_S = 10.0
#: A new signed stream is accepted when its timestamp is at most this far behind the link's [10 µs units] (1 min).
NEW_STREAM_WINDOW = 6000 * 1000


class Parser(mavlink2.MAVLink):
    """pymavlink's parser with the signature checked before the stream's timestamp is recorded."""

    def check_signature(self, msgbuf: bytearray, srcSystem: int, srcComponent: int) -> bool:
        signing = self.signing
        digest = hashlib.sha256(signing.secret_key + bytes(msgbuf[:-6])).digest()[:6]
        if digest != bytes(msgbuf[-6:]):
            return False
        low, high = self.mav_sign_unpacker.unpack(msgbuf[-12:-6])
        timestamp = low + (high << 32)
        stream = (msgbuf[-13], srcSystem, srcComponent)
        last = signing.stream_timestamps.get(stream)
        if last is None and timestamp + NEW_STREAM_WINDOW < signing.timestamp:
            return False
        if last is not None and timestamp <= last:
            return False
        signing.stream_timestamps[stream] = timestamp
        signing.timestamp = max(signing.timestamp, timestamp)
        return True


def signing_key(passphrase: str) -> bytes:
    """The 32-byte key: a 64-digit hex string is the raw key, anything else is SHA-256 of the passphrase (as
    MAVProxy's ``signing setup PASSPHRASE``)."""
    text = passphrase.strip()
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def signing_file(params_path: Path | None) -> Path | None:
    """Where a key set with SETUP_SIGNING is kept: beside the --params file (``vehicle.parm.signing``), or nowhere."""
    return None if params_path is None else params_path.with_suffix(params_path.suffix + ".signing")


def stored_signing_key(params_path: Path | None) -> bytes | None:
    """The key SETUP_SIGNING stored beside the --params file, if there is one (64 hex digits)."""
    path = signing_file(params_path)
    if path is None or not path.exists():
        return None
    try:
        return bytes.fromhex(path.read_text().strip())
    except ValueError:
        return None


def start_datagram(parser: mavlink2.MAVLink) -> None:
    """Forget any partial frame: over UDP a MAVLink frame never spans datagrams, so a corrupt datagram must not eat
    the start of the next one."""
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = mavlink2.HEADER_LEN_V1 + 2
    parser.have_prefix_error = False


@dataclass
class Peer:
    """A ground station (or configured destination) and its per-link state."""

    address: Address
    parser: mavlink2.MAVLink
    encoder: mavlink2.MAVLink  # its own sequence numbers (and signing timestamps): MAVLink counts per link
    intervals_s: dict[int, float] = field(default_factory=dict)  # message id -> interval [sim s]; <= 0: off
    next_due_s: dict[int, float] = field(default_factory=dict)
    last_heard_wall_s: float = -1.0
    system_id: int = 0
    configured: bool = False  # a --udp / --out destination: always a recipient
    stream: socket.socket | None = None  # a TCP client's connection (None: a UDP peer)
    pending: bytearray = field(default_factory=bytearray)  # TCP bytes the kernel did not take yet (whole frames)


@dataclass
class LinkStatistics:
    """Counters of what the link received and refused."""

    datagrams: int = 0
    messages: int = 0
    bad_data: int = 0
    unsigned_rejected: int = 0
    sent: int = 0
    dropped: int = 0  # messages not sent to a TCP client whose connection was full


class MavlinkLink:
    """UDP MAVLink 2 endpoint of the vehicle (system ``system_id``, component 1)."""

    def __init__(
        self,
        local_port: int,
        destinations: list[Address],
        system_id: int,
        default_intervals: dict[int, float],
        key: bytes | None = None,
        tlog: Path | None = None,
        tcp_port: int | None = None,
        peer_timeout_s: float = PEER_TIMEOUT_S,
    ) -> None:
        self.system_id = system_id
        self.default_intervals = dict(default_intervals)
        self.key = key
        self.peer_timeout_s = peer_timeout_s
        self._receive_signing = mavlink2.MAVLinkSigning()  # one stream-timestamp table for every link (ArduPilot's)
        self.statistics = LinkStatistics()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(("0.0.0.0", local_port))
        except OSError as error:
            self.sock.close()
            raise OSError(f"cannot bind UDP port {local_port}: {error.strerror}") from None
        self.sock.setblocking(False)
        self.listener: socket.socket | None = None
        if tcp_port is not None:  # ArduPilot SITL's first serial port: TCP, several clients at once
            self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                self.listener.bind(("0.0.0.0", tcp_port))
                self.listener.listen(8)
            except OSError as error:
                self.listener.close()
                self.sock.close()
                raise OSError(f"cannot bind TCP port {tcp_port}: {error.strerror}") from None
            self.listener.setblocking(False)
        self.peers: dict[Address, Peer] = {}
        self._tcp_peers: dict[int, Peer] = {}  # by the connection's descriptor
        for address in destinations:
            self._peer(address).configured = True
        # Open for the link's life; close() closes it.
        self._tlog: BinaryIO | None = open(tlog, "ab") if tlog is not None else None  # noqa: SIM115
        self.flight_log: FlightLogs | None = (
            None  # the per-flight logs (sitl.mavlink.logs), when the process keeps them
        )

    def _new_encoder(self) -> mavlink2.MAVLink:
        mav = mavlink2.MAVLink(None, srcSystem=self.system_id, srcComponent=1)
        self._sign(mav.signing, 0)
        return mav

    def _new_parser(self) -> Parser:
        parser = Parser(None, srcSystem=self.system_id, srcComponent=1)
        parser.robust_parsing = True
        parser.signing = self._receive_signing
        self._sign(parser.signing, 0)
        return parser

    def _sign(self, signing: mavlink2.MAVLinkSigning, initial_timestamp: int) -> None:
        """Signing with the link's key (off without one); the timestamp at least ``initial_timestamp``."""
        if self.key is None:
            signing.secret_key = None
            signing.sign_outgoing = False
            signing.allow_unsigned_callback = None
            return
        signing.secret_key = self.key
        signing.sign_outgoing = True
        signing.link_id = 0
        now = int((time.time() - 1420070400) * 1e5)  # 10 µs since 2015-01-01
        signing.timestamp = max(now, initial_timestamp, signing.timestamp or 0)
        signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id == mavlink2.MAVLINK_MSG_ID_RADIO_STATUS

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """SETUP_SIGNING: sign with ``key`` (32 bytes) from now on on every link, or stop signing (None)."""
        self.key = key
        self._sign(self._receive_signing, initial_timestamp)
        for peer in self.peers.values():
            self._sign(peer.encoder.signing, initial_timestamp)

    def _peer(self, address: Address) -> Peer:
        peer = self.peers.get(address)
        if peer is None:
            peer = self._new_peer(address)
            self.peers[address] = peer
            LOG.info("new peer %s:%d", *address)
        return peer

    def _new_peer(self, address: Address) -> Peer:
        return Peer(address, self._new_parser(), self._new_encoder(), dict(self.default_intervals))

    def _admit(self, peer: Peer) -> None:
        """A new UDP sender becomes a recipient; past ``MAX_UDP_PEERS`` it displaces the one heard from longest ago."""
        transient = [p for p in self.peers.values() if not p.configured and p.stream is None]
        if len(transient) >= MAX_UDP_PEERS:
            oldest = min(transient, key=lambda p: p.last_heard_wall_s)
            del self.peers[oldest.address]
            LOG.info("peer %s:%d displaced (at most %d UDP peers)", *oldest.address, MAX_UDP_PEERS)
        self.peers[peer.address] = peer
        LOG.info("new peer %s:%d", *peer.address)

    def restart_streams(self) -> None:
        """Every peer back to the default stream rates, due from the clock's start (a reboot, as ArduPilot's)."""
        for peer in self.peers.values():
            peer.intervals_s = dict(self.default_intervals)
            peer.next_due_s = {}

    def forget_silent(self, now_wall_s: float) -> None:
        """Stop sending to UDP peers (not configured destinations) silent for longer than ``peer_timeout_s``."""
        for address, peer in list(self.peers.items()):
            if (
                not peer.configured
                and peer.stream is None
                and now_wall_s - peer.last_heard_wall_s > self.peer_timeout_s
            ):
                del self.peers[address]
                LOG.info("peer %s:%d silent for %.0f s: no longer a recipient", *address, self.peer_timeout_s)

    @property
    def local_port(self) -> int:
        """The UDP port the socket is bound to (the one the system chose when asked for port 0)."""
        return self.sock.getsockname()[1]

    @property
    def tcp_port(self) -> int | None:
        """The TCP port clients connect to (None: no TCP)."""
        return self.listener.getsockname()[1] if self.listener is not None else None

    def filenos(self) -> list[int]:
        """Every descriptor to wait on (for select): the UDP socket, the TCP listener and its clients."""
        descriptors = [self.sock.fileno()]
        if self.listener is not None:
            descriptors.append(self.listener.fileno())
        descriptors.extend(self._tcp_peers)
        return descriptors

    def receive(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        """Every message waiting on the sockets, with the peer it came from. Bad data is counted and dropped."""
        received = self._receive_udp()
        if self.listener is not None:
            self._accept(self.listener)
            for peer in list(self._tcp_peers.values()):
                received.extend(self._receive_tcp(peer))
        return received

    def _accept(self, listener: socket.socket) -> None:
        while True:
            try:
                stream, address = listener.accept()
            except (BlockingIOError, OSError):
                return
            stream.setblocking(False)
            stream.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            peer = Peer(
                ("tcp", address[0], address[1]),
                self._new_parser(),
                self._new_encoder(),
                dict(self.default_intervals),
                stream=stream,
            )
            self._tcp_peers[stream.fileno()] = peer
            self.peers[peer.address] = peer
            LOG.info("new TCP client %s:%d", *address)

    def _receive_tcp(self, peer: Peer) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        """A TCP client's bytes are a stream: frames may span reads, so its parser keeps what it has."""
        received: list[tuple[Peer, mavlink2.MAVLink_message]] = []
        stream = peer.stream
        assert stream is not None  # every peer of _tcp_peers has its connection
        while True:
            try:
                data = stream.recv(MAX_DATAGRAM)
            except BlockingIOError:
                return received
            except OSError:
                data = b""
            if not data:  # the client went away
                self._drop(peer)
                return received
            rejected_before = peer.parser.signing.reject_count
            try:
                messages = peer.parser.parse_buffer(data) or []
            except Exception as error:  # pymavlink raises on some malformed frames even when robust
                LOG.debug("parse error from %s: %s", peer.address, error)
                self.statistics.bad_data += 1
                continue
            self.statistics.unsigned_rejected += peer.parser.signing.reject_count - rejected_before
            received.extend(self._accepted(peer, messages))

    def _drop(self, peer: Peer) -> None:
        self.peers.pop(peer.address, None)
        if peer.stream is not None:
            self._tcp_peers.pop(peer.stream.fileno(), None)
            peer.stream.close()
        LOG.info("TCP client %s:%d left", *peer.address[1:])

    def _accepted(self, peer: Peer, messages: list) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        good = []
        for message in messages:
            if message.get_type() == "BAD_DATA" or isinstance(message, mavlink2.MAVLink_unknown):
                self.statistics.bad_data += 1
                continue
            self.statistics.messages += 1
            peer.system_id = message.get_srcSystem()
            peer.last_heard_wall_s = time.monotonic()
            self._log(message.get_msgbuf())
            good.append((peer, message))
        return good

    def _receive_udp(self) -> list[tuple[Peer, mavlink2.MAVLink_message]]:
        received: list[tuple[Peer, mavlink2.MAVLink_message]] = []
        while True:
            try:
                data, address = self.sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                return received
            except OSError as error:  # e.g. ICMP port unreachable from a destination that is not listening
                LOG.debug("recv error %s", error)
                continue
            self.statistics.datagrams += 1
            known = address in self.peers
            peer = self.peers.get(address) or self._new_peer(address)
            rejected_before = peer.parser.signing.reject_count
            start_datagram(peer.parser)
            try:
                messages = peer.parser.parse_buffer(data) or []
            except Exception as error:  # pymavlink raises on some malformed frames even when robust
                LOG.debug("parse error from %s: %s", address, error)
                self.statistics.bad_data += 1
                continue
            self.statistics.unsigned_rejected += peer.parser.signing.reject_count - rejected_before
            good = self._accepted(peer, messages)
            if good and not known:
                self._admit(peer)
            received.extend(good)

    def send(self, message: mavlink2.MAVLink_message, peers: Iterable[Peer] | None = None) -> None:
        """Send ``message`` to ``peers`` (default: all), packed for each with that link's own sequence number (so a
        ground station's loss count is right); the telemetry log gets it once."""
        logged = False
        for peer in self.peers.values() if peers is None else peers:
            try:
                buffer = message.pack(peer.encoder)
            except (struct.error, OverflowError, ValueError):  # a value outside its field: saturate, once
                buffer = clamped(message).pack(peer.encoder)
            peer.encoder.seq = (peer.encoder.seq + 1) % 256
            if not logged:
                self._log(buffer)
                logged = True
            if peer.stream is not None:
                self._send_tcp(peer, peer.stream, bytes(buffer))
                continue
            try:
                self.sock.sendto(buffer, peer.address)
                self.statistics.sent += 1
            except OSError as error:
                LOG.debug("send to %s failed: %s", peer.address, error)

    def _send_tcp(self, peer: Peer, stream: socket.socket, frame: bytes) -> None:
        """Whole frames only: what the kernel did not take waits in ``pending`` and goes first next time; while some
        is still waiting, a new frame is dropped (counted), as a full serial port drops in ArduPilot."""
        try:
            if peer.pending:
                sent = stream.send(peer.pending)
                del peer.pending[:sent]
                if peer.pending:
                    self.statistics.dropped += 1
                    return
            sent = stream.send(frame)
        except BlockingIOError:
            self.statistics.dropped += 1
            return
        except OSError:
            self._drop(peer)
            return
        peer.pending.extend(frame[sent:])
        self.statistics.sent += 1

    def _log(self, buffer: bytes | bytearray) -> None:
        if self._tlog is None and (self.flight_log is None or not self.flight_log.writing):
            return
        record = stamped(buffer)
        if self._tlog is not None:
            self._tlog.write(record)
        if self.flight_log is not None:
            self.flight_log.write(record)

    def close(self) -> None:
        """Flush the telemetry log and close the socket."""
        if self._tlog is not None:
            self._tlog.flush()
            self._tlog.close()
            self._tlog = None
        for peer in list(self._tcp_peers.values()):
            self._drop(peer)
        if self.listener is not None:
            self.listener.close()
        self.sock.close()
