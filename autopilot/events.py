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


@dataclass(frozen=True)
class Event:
    """Something the autopilot did or saw (a mode change, a failsafe, an item reached), for the operator."""

    text: str
    severity: Severity = Severity.INFO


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
