"""A ground station's connection to a vehicle: the handful of MAVLink conversations a flight script needs.

Talks only MAVLink (pymavlink). Every wait keeps the link alive with GCS heartbeats and records the STATUSTEXTs it
sees, so that a message that arrives while waiting for something else is not lost.
"""

from __future__ import annotations

import collections
import os
import select
import socket
import time
from collections.abc import Callable, Iterable

from pymavlink import mavutil
from pymavlink.dialects.v20 import (
    ardupilotmega as MAV,  # constants of MAVLink 2 / ArduPilot
)

from sitl.mavlink.link import start_datagram

#: The telemetry the flight scripts read, and the vehicle's other default streams, which they turn off on their own
#: link (at high speedup a Python client should parse only what it uses).
FLIGHT_MESSAGES = (
    MAV.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    MAV.MAVLINK_MSG_ID_ATTITUDE,
    MAV.MAVLINK_MSG_ID_ATTITUDE_TARGET,
    MAV.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
    MAV.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT,
    MAV.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
)
UNUSED_MESSAGES = (
    MAV.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    MAV.MAVLINK_MSG_ID_SYSTEM_TIME,
    MAV.MAVLINK_MSG_ID_VFR_HUD,
)
# The navigation filter beside the truth (recordings): SIM_STATE with the flight messages, home and the EKF's
# ratios once a second.
NAVIGATION_MESSAGES = (MAV.MAVLINK_MSG_ID_SIM_STATE,)
SLOW_MESSAGES = (MAV.MAVLINK_MSG_ID_HOME_POSITION, MAV.MAVLINK_MSG_ID_EKF_STATUS_REPORT)


def flight_streams(interval_s: float) -> dict[int, float]:
    """Message id → interval [vehicle s] for :meth:`VehicleLink.request_streams`: the flight messages (and the
    truth) every ``interval_s`` (0: off), home and the EKF status every second, the unused ones off."""
    return {
        **{message_id: interval_s for message_id in FLIGHT_MESSAGES + NAVIGATION_MESSAGES},
        **{message_id: 1.0 for message_id in SLOW_MESSAGES},
        **{message_id: 0.0 for message_id in UNUSED_MESSAGES},
    }


#: High-rate telemetry that skips pymavlink's per-message bookkeeping (see VehicleLink._drain).
_STREAMED = frozenset(
    {
        "LOCAL_POSITION_NED",
        "ATTITUDE",
        "ATTITUDE_TARGET",
        "POSITION_TARGET_LOCAL_NED",
        "ACTUATOR_OUTPUT_STATUS",
        "NAMED_VALUE_FLOAT",
        "ATTITUDE_QUATERNION",
        "GLOBAL_POSITION_INT",
        "SYSTEM_TIME",
        "VFR_HUD",
        "SIM_STATE",
    }
)


class LinkError(RuntimeError):
    """A step of a flight that failed (no heartbeat, a refused command, a timeout); the message says which."""


class Interrupted(LinkError):
    """The script was asked to stop (SIGINT or SIGTERM): raised by the next :meth:`VehicleLink.receive`."""


class VehicleLink:
    """pymavlink connection + helpers. ``url`` as pymavlink takes it (``udpin:0.0.0.0:14550``)."""

    def __init__(
        self,
        url: str,
        source_system: int = 255,
        source_component: int = 190,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.url = url
        #: What the waits' timeouts and the heartbeat's rate are measured on [s]: the wall clock, or (a stepped
        #: vehicle in a test) a clock that the vehicle's own steps move.
        self.clock = clock
        if "MAVLINK20" not in os.environ:
            # Speak MAVLink 2 from the first byte: pymavlink otherwise starts in 1 and, at the first MAVLink 2 packet,
            # rebuilds its parser, dropping any signing set up on it (a signed link would then never verify).
            os.environ["MAVLINK20"] = "1"
            mavutil.set_dialect("ardupilotmega")
        self.link = mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component)
        self.texts: list[str] = []
        self._last_beat = 0.0
        self._pending: collections.deque = collections.deque()
        self._last_seq: dict[tuple[int, int], int] = {}
        self._lost = 0
        # A UDP link is drained a socket-full at a time (13 µs per message against 19 µs through recv_match:
        # benchmarks/gcs_rerun_throughput.py); other links (TCP, serial) go through recv_match.
        self._udp = isinstance(self.link, mavutil.mavudp)
        if self._udp:
            try:  # room for a burst at high speedup (the kernel caps it at net.core.rmem_max)
                self.link.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
            except OSError:
                pass
        #: Set by a signal handler; the next receive raises :class:`Interrupted` (a flag, because pymavlink swallows
        #: exceptions raised inside its receive loop).
        self.interrupted = False
        #: Send GCS heartbeats while receiving (False: stay silent, e.g. to exercise the vehicle's link-loss failsafe).
        self.keepalive = True

    @property
    def local_port(self) -> int | None:
        """The UDP port this end is bound to (the one the system chose for ``udpin:HOST:0``); None for other links."""
        return self.link.port.getsockname()[1] if self._udp else None

    def wait_heartbeat(self, timeout_s: float) -> None:
        """Wait for the vehicle's first heartbeat; :class:`LinkError` after ``timeout_s`` [wall s], :class:`Interrupted`
        at once when a signal handler set ``interrupted``."""
        try:
            self.wait("HEARTBEAT", lambda m: m.type != MAV.MAV_TYPE_GCS, timeout_s)
        except Interrupted:
            raise
        except LinkError:
            raise LinkError(f"no heartbeat from a vehicle on {self.url} within {timeout_s:g} s") from None

    def heartbeat(self) -> None:
        """Send a GCS heartbeat (at most every 0.2 s)."""
        now = self.clock()
        if now - self._last_beat > 0.2:
            self.link.mav.heartbeat_send(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._last_beat = now

    def receive(self, timeout_s: float = 0.1):
        """The next message (or None), keeping the link alive and recording STATUSTEXTs."""
        if self.interrupted:
            raise Interrupted("interrupted")
        if self.keepalive:
            self.heartbeat()
        if not self._udp:
            message = self.link.recv_match(blocking=True, timeout=timeout_s)
            if message is not None and message.get_type() == "STATUSTEXT":
                self.texts.append(message.text)
            return message
        if not self._pending:
            self._drain(timeout_s)
        return self._pending.popleft() if self._pending else None

    def _drain(self, timeout_s: float, max_datagrams: int = 2000) -> None:
        """Parse every datagram waiting on the UDP socket (waiting up to ``timeout_s`` for the first) into the queue.

        Sequence gaps are counted here per (system, component); pymavlink's own bookkeeping (post_message: the
        vehicle's id, the last message of each type) runs for everything but the high-rate telemetry, where it would
        cost a quarter of the time per message."""
        link = self.link
        last_seq = self._last_seq
        if not self._readable(timeout_s):
            return
        for _ in range(max_datagrams):
            try:
                data = link.recv()
            except OSError:  # e.g. ICMP port unreachable after the vehicle went away
                continue
            if not data:
                return
            if link.first_byte:
                link.auto_mavlink_version(data)
            start_datagram(link.mav)
            try:
                messages = link.mav.parse_buffer(data) or ()
            except MAV.MAVError:  # a corrupt datagram: dropped
                continue
            for message in messages:
                kind = message.get_type()
                if kind == "BAD_DATA":
                    continue
                source = (message.get_srcSystem(), message.get_srcComponent())
                seq = message.get_seq()
                previous = last_seq.get(source)
                if previous is not None:
                    self._lost += (seq - previous - 1) % 256
                last_seq[source] = seq
                if kind not in _STREAMED:
                    link.post_message(message)
                if kind == "STATUSTEXT":
                    self.texts.append(message.text)
                self._pending.append(message)

    def _readable(self, timeout_s: float) -> bool:
        """Whether a datagram waits on the UDP socket, waiting up to ``timeout_s`` for one."""
        return bool(select.select([self.link.port], [], [], timeout_s)[0])

    @property
    def lost_messages(self) -> int:
        """Messages missing by their sequence numbers since the link opened (UDP links; pymavlink's count on others)."""
        return self._lost if self._udp else int(self.link.mav_loss)

    def wait(
        self,
        types: str | Iterable[str],
        condition: Callable[[object], bool] = lambda m: True,
        timeout_s: float = 20.0,
        what: str = "",
    ):
        """The first message of ``types`` meeting ``condition``; :class:`LinkError` after ``timeout_s``."""
        wanted = {types} if isinstance(types, str) else set(types)
        deadline = self.clock() + timeout_s
        while self.clock() < deadline:
            message = self.receive()
            if message is not None and message.get_type() in wanted and condition(message):
                return message
        raise LinkError(f"timed out after {timeout_s:g} s waiting for {what or ', '.join(sorted(wanted))}")

    def text_seen(self, fragment: str, timeout_s: float) -> str:
        """A STATUSTEXT containing ``fragment``, already seen or within ``timeout_s``."""
        deadline = self.clock() + timeout_s
        while True:
            for text in self.texts:
                if fragment in text:
                    self.texts.remove(text)
                    return text
            if self.clock() > deadline:
                raise LinkError(f"timed out after {timeout_s:g} s waiting for '{fragment}'")
            self.receive()

    def command_ack(self, command: int, *params: float, what: str = "", timeout_s: float = 10.0):
        """COMMAND_LONG (up to 7 params) and the vehicle's COMMAND_ACK, whatever its result."""
        p = list(params) + [0.0] * (7 - len(params))
        self.link.mav.command_long_send(self.link.target_system, 0, command, 0, *p)
        return self.wait("COMMAND_ACK", lambda m: m.command == command, timeout_s, f"the answer to {what or command}")

    def command(self, command: int, *params: float, what: str = "") -> None:
        """COMMAND_LONG; :class:`LinkError` unless ACCEPTED (with the vehicle's last STATUSTEXT as the reason)."""
        ack = self.command_ack(command, *params, what=what)
        if ack.result != MAV.MAV_RESULT_ACCEPTED:
            reason = self.texts[-1] if self.texts else f"result {ack.result}"
            raise LinkError(f"{what or command} refused: {reason}")

    def param_echo(self, name: str, value: float):
        """PARAM_SET and the vehicle's PARAM_VALUE echo, whatever it says (the old value if the vehicle refused);
        :meth:`set_param` checks it."""
        self.link.mav.param_set_send(self.link.target_system, 0, name.encode(), float(value), MAV.MAV_PARAM_TYPE_REAL32)
        return self.wait("PARAM_VALUE", lambda m: m.param_id == name, 10.0, f"PARAM_VALUE {name}")

    def get_param(self, name: str) -> float:
        """PARAM_REQUEST_READ by name and the vehicle's PARAM_VALUE; :class:`LinkError` if none comes."""
        self.link.mav.param_request_read_send(self.link.target_system, 0, name.encode(), -1)
        return float(self.wait("PARAM_VALUE", lambda m: m.param_id == name, 10.0, f"PARAM_VALUE {name}").param_value)

    def set_param(self, name: str, value: float) -> None:
        """PARAM_SET and check the echo; :class:`LinkError` if refused."""
        echo = self.param_echo(name, value)
        if abs(echo.param_value - value) > 1e-6 * max(1.0, abs(value)):
            reason = self.texts[-1] if self.texts else "refused"
            raise LinkError(f"parameter {name} = {value:g} refused: {reason}")

    def set_mode(self, mode: int, name: str) -> None:
        """DO_SET_MODE with an ArduPilot Copter mode number."""
        self.command(MAV.MAV_CMD_DO_SET_MODE, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode, what=f"mode {name}")

    def position_target(
        self,
        time_boot_ms: int,
        position_ned,
        velocity_ned=(0.0, 0.0, 0.0),
        acceleration_ned=(0.0, 0.0, 0.0),
        use_velocity: bool = True,
    ) -> None:
        """SET_POSITION_TARGET_LOCAL_NED (LOCAL_NED), yaw and yaw rate ignored, stamped with the vehicle's clock."""
        mask = 0b110000000000 if use_velocity else 0b110111111000
        self.link.mav.set_position_target_local_ned_send(
            time_boot_ms,
            self.link.target_system,
            0,
            MAV.MAV_FRAME_LOCAL_NED,
            mask,
            *position_ned,
            *velocity_ned,
            *acceleration_ned,
            0.0,
            0.0,
        )

    def request_streams(self, intervals_s: dict[int, float]) -> None:
        """SET_MESSAGE_INTERVAL for each message id (interval in vehicle seconds; 0 turns it off)."""
        for message_id, interval in intervals_s.items():
            self.command(
                MAV.MAV_CMD_SET_MESSAGE_INTERVAL,
                message_id,
                interval * 1e6 if interval > 0 else -1,
                what=f"SET_MESSAGE_INTERVAL {message_id}",
            )

    def close(self) -> None:
        """Close the connection."""
        self.link.close()
