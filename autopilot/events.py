"""What the autopilot tells a ground station, as typed values: events (something happened) and refusals (a request
was not carried out, and why). Behaviour depends on their kind and severity, never on their wording; the MAVLink
layer turns them into STATUSTEXT and result codes at the edge.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum, IntEnum


class Severity(IntEnum):
    """How loud a message is: the RFC 5424 (syslog) levels, which MAVLink's MAV_SEVERITY numbers too."""

    CRITICAL = 2
    ERROR = 3
    WARNING = 4
    NOTICE = 5
    INFO = 6


class EventKind(Enum):
    """What happened: what code (tests, the logs, a ground station's adapter) may act on, whatever the wording."""

    NOTICE = "notice"  # anything else the operator is told
    ARMED = "armed"
    DISARMED = "disarmed"  # by command, after landing, or by a failsafe's disarm
    MODE_CHANGED = "mode changed"
    TAKEOFF_STARTED = "takeoff started"
    TAKEOFF_COMPLETE = "takeoff complete"  # the takeoff target holds its altitude
    LANDED = "landed"  # touched down and still armed (GUIDED); a landing that disarms is DISARMED
    MISSION_ITEM_REACHED = "mission item reached"
    MISSION_COMPLETE = "mission complete"
    FAILSAFE = "failsafe"  # GCS, battery, EKF, stale target
    FENCE_BREACHED = "fence breached"
    FENCE_CLEARED = "fence cleared"
    BATTERY = "battery"  # a battery level crossed, not yet a failsafe


@dataclass(frozen=True)
class Event:
    """Something the autopilot did or saw (a mode change, a failsafe, an item reached), for the operator: its
    ``kind`` for code, its ``text`` and ``severity`` for people."""

    text: str
    severity: Severity = Severity.INFO
    kind: EventKind = EventKind.NOTICE


class RefusalKind(Enum):
    """Why a request was not carried out."""

    NOT_NOW = "not now"  # the vehicle's state does not allow it now (mode, armed, flying): ignored, ask again later
    INVALID = "invalid"  # the request itself cannot be carried out (a value out of range, a place outside the fence)
    UNSUPPORTED = "unsupported"  # something this vehicle does not do (a mode it does not fly)


@dataclass(frozen=True)
class Refusal:
    """A request not carried out: its kind, the operator's text and how loud to say it."""

    kind: RefusalKind
    text: str
    severity: Severity = Severity.WARNING


def not_now(text: str, severity: Severity = Severity.WARNING) -> Refusal:
    return Refusal(RefusalKind.NOT_NOW, text, severity)


def invalid(text: str, severity: Severity = Severity.WARNING) -> Refusal:
    return Refusal(RefusalKind.INVALID, text, severity)


def texts(events: list[Event]) -> list[str]:
    """The events' texts, in order."""
    return [event.text for event in events]
