"""LOITER, BRAKE and LAND: the modes with no commands of their own."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from autopilot.modes.common import Mode, Motors, Tick
from autopilot.modes.flight_mode import FlightMode
from autopilot.targets import moving

if TYPE_CHECKING:
    from autopilot.modes.logic import ModeLogic


class Loiter(FlightMode):
    """Hold the position where the mode was entered."""

    number = Mode.LOITER

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        logic.hold(time_s, position_m)


class Brake(Loiter):
    """As LOITER here: the envelope's shaping brakes the flown setpoint to the hold."""

    number = Mode.BRAKE


class Land(FlightMode):
    """Descend at LAND_SPEED from the current position; touchdown disarms."""

    number = Mode.LAND

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        descent = np.array([0.0, 0.0, -logic.waypoints.land_speed_m_s])
        logic.target = moving(position_m, descent, logic.yaw_rad(time_s), time_s)

    def update(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        if not tick.on_ground:
            return None
        logic.disarm_now("Land complete, disarming")
        return Motors.DISARMED
