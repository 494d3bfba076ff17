"""What every flight mode is: checks before it is entered, what entering and leaving it do, what it does each tick
and on touching down. A mode object may keep state of its own (GUIDED's takeoff altitude); the machine's shared
state (arming, the target, the mission) is :class:`autopilot.modes.logic.ModeLogic`'s."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from autopilot.events import Refusal, not_now
from autopilot.modes.common import Mode, Motors, Tick

if TYPE_CHECKING:
    from autopilot.modes.logic import ModeLogic


class FlightMode:
    """A mode's behaviour; the defaults do nothing. ``number`` is its ArduPilot Copter mode number."""

    number: Mode

    def refuse(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> Refusal | None:
        """Why the mode cannot be entered now (None: it can). Nothing changes either way."""
        return None

    def enter(self, logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
        """Entered at ``time_s`` [sim s] at ``position_m`` (seed frame) [m]: set the target."""

    def exit(self, logic: ModeLogic) -> None:
        """Left, for another mode."""

    def update(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        """One batch while flying, after the monitors: None keeps flying; a regime ends the tick with it."""
        return None

    def landed(self, logic: ModeLogic, time_s: float) -> Motors | None:
        """The land detector says landed: None keeps flying (the mode disarms itself at touchdown)."""
        return None

    def pause(self, logic: ModeLogic, time_s: float) -> Refusal | None:
        """DO_PAUSE_CONTINUE 0: brake to a hold, ready to resume (None), or why not (modes without a pause)."""
        return not_now(f"Pause: not available in {self.number.name}")

    def resume(self, logic: ModeLogic, time_s: float) -> Refusal | None:
        """DO_PAUSE_CONTINUE 1: fly on from the pause (None; nothing paused: nothing to do), or why not."""
        return not_now(f"Resume: not available in {self.number.name}")

    def speed_changed(self, logic: ModeLogic, time_s: float) -> None:
        """DO_CHANGE_SPEED changed the speeds (``logic.waypoints``): what is being flown takes them, if it can."""
