"""Flight modes, arming and failsafes: what the autopilot should do, given commands and the clock it is handed, as
ArduCopter splits them by concern:

- :mod:`autopilot.modes.common`: mode numbers, the rotor regime, the tick's input and output, :class:`ModeSettings`;
- :mod:`autopilot.modes.logic`: :class:`ModeLogic`, the machine (arming, mode changes, the tick);
- :mod:`autopilot.modes.registry`: the modes flown, one object each: :mod:`~autopilot.modes.guided` (GUIDED),
  :mod:`~autopilot.modes.auto` (AUTO, AUTO_RTL, RTL), :mod:`~autopilot.modes.basic` (LOITER, BRAKE, LAND);
- :mod:`autopilot.modes.monitors`: the crash check, the land detector and the failsafes (GCS, EKF, fence, battery),
  called by the tick in a stated order.

Pure logic, no I/O. Mode numbers are ArduPilot Copter's; positions are in the seed frame (Z up, origin at home).
"""

from autopilot.modes.common import (
    MISSION_MODES,
    NOT_ARMABLE,
    AutoOptions,
    Command,
    FailsafeOptions,
    FlightCheck,
    GcsFailsafe,
    Mode,
    ModeSettings,
    Motors,
    Tick,
)
from autopilot.modes.logic import ModeLogic

__all__ = [
    "MISSION_MODES",
    "NOT_ARMABLE",
    "AutoOptions",
    "Command",
    "FailsafeOptions",
    "FlightCheck",
    "GcsFailsafe",
    "Mode",
    "ModeLogic",
    "ModeSettings",
    "Motors",
    "Tick",
]
