"""The modes this autopilot flies, registered once: a new mode is a new module and one line here."""

from __future__ import annotations

from autopilot.modes.auto import Auto, AutoRtl, Rtl
from autopilot.modes.basic import Brake, Land, Loiter
from autopilot.modes.common import Mode
from autopilot.modes.flight_mode import FlightMode
from autopilot.modes.guided import Guided

#: Each mode's class; a machine builds its own objects from it (a mode may keep state).
MODES: tuple[type[FlightMode], ...] = (Auto, Guided, Loiter, Rtl, Land, Brake, AutoRtl)


def flight_modes() -> dict[Mode, FlightMode]:
    """New mode objects, by mode number."""
    return {cls.number: cls() for cls in MODES}
