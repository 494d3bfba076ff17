"""What watches a flying vehicle, each a component the tick calls in this order (:data:`MONITORS`), as ArduCopter's
crash_check, land_detector and failsafe files do:

1. the crash check (FS_CRASH_CHECK, ArduPilot's crash_check): an attitude error above 30° for 2 s while flying and
   not landed, or an impact (ground contact faster than ``IMPACT_SPEED_M_S`` down or leaning past
   ``IMPACT_LEAN_RAD``), disarms with "Crash: Disarming";
2. the land detector: flying, in ground contact, descending under ``LANDED_SPEED_M_S`` with the flown setpoint at the
   ground, for ``LANDED_S`` → landed (EXTENDED_SYS_STATE ON_GROUND); the mode then says what follows (GUIDED idles
   the rotors and DISARM_DELAY disarms; LAND, AUTO and RTL disarm at touchdown themselves);
3. the GCS failsafe: no heartbeat from SYSID_MYGCS for FS_GCS_TIMEOUT wall-clock seconds while flying, once one was
   heard: what FS_GCS_ENABLE says (:class:`GcsFailsafe`), unless FS_OPTIONS lets the flight go on (AUTO with bit 2,
   landing with bit 8, a pilot's mode with bit 16: ArduPilot's order and words);
4. the EKF failsafe: the navigation filter's variance ratio above FS_EKF_THRESH while flying (FS_EKF_ACTION): LAND;
5. the geofence (:mod:`autopilot.fence`, FENCE_*): a new breach while flying acts as FENCE_ACTION says (RTL, LAND or
   BRAKE; report only).

The battery failsafe (:func:`battery_failsafe`) acts on each battery reading, outside the tick. A monitor returns the
rotor regime that ends the tick (the flight ended) or None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from autopilot.battery import BatteryAction, BatteryLevel
from autopilot.events import Event, EventKind, Severity
from autopilot.fence import FenceAction
from autopilot.modes.common import MISSION_MODES, PILOT_MODES, FailsafeOptions, GcsFailsafe, Mode, Motors, Tick
from autopilot.setpoint import SETPOINT_POSITION

if TYPE_CHECKING:
    from autopilot.modes.logic import ModeLogic

#: Crash check (ArduPilot's crash_check.cpp): an attitude error above this for ``CRASH_CHECK_S`` while flying (not
#: landed) disarms.
CRASH_ANGLE_ERROR_RAD = math.radians(30.0)
CRASH_CHECK_S = 2.0
#: An impact: ground contact while flying at a descent faster than this [m/s], or at a lean beyond
#: ``IMPACT_LEAN_RAD``, disarms at once ("Crash: Disarming").
IMPACT_SPEED_M_S = 3.0
IMPACT_LEAN_RAD = math.radians(60.0)
#: Land detector: in contact with the ground and descending no faster than this [m/s] for ``LANDED_S`` [s].
LANDED_SPEED_M_S = 1.0
LANDED_S = 1.0

#: The mode each FS_GCS_ENABLE value switches to.
GCS_FAILSAFE_MODE: dict[GcsFailsafe, Mode] = {
    GcsFailsafe.RTL: Mode.RTL,
    GcsFailsafe.CONTINUE_MISSION: Mode.RTL,
    GcsFailsafe.SMARTRTL_OR_RTL: Mode.RTL,
    GcsFailsafe.SMARTRTL_OR_LAND: Mode.LAND,
    GcsFailsafe.LAND: Mode.LAND,
    GcsFailsafe.AUTO_DO_LAND_START_OR_RTL: Mode.AUTO_RTL,  # RTL without a landing sequence
    GcsFailsafe.BRAKE_OR_LAND: Mode.BRAKE,
}


class Monitor(Protocol):
    """A component the tick calls while flying: None, or the rotor regime that ends the tick."""

    def reset(self) -> None:
        """Forget what it timed (on arming)."""

    def step(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        """Watch one batch; act on ``logic`` (disarm, change mode) when it must."""


@dataclass
class CrashCheck:
    """ArduPilot's crash check; its timer [sim s] is its own state."""

    since_s: float = math.nan

    def reset(self) -> None:
        self.since_s = math.nan

    def step(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        flight = tick.flight
        if flight is None or not logic.settings.crash_check:
            self.since_s = math.nan
            return None
        impact = tick.on_ground and (flight.descent_speed_m_s > IMPACT_SPEED_M_S or flight.lean_rad > IMPACT_LEAN_RAD)
        if flight.attitude_error_rad > CRASH_ANGLE_ERROR_RAD and not logic.landed:
            if math.isnan(self.since_s):
                self.since_s = tick.time_s
        else:
            self.since_s = math.nan
        if not (impact or tick.time_s - self.since_s >= CRASH_CHECK_S):
            return None
        logic.disarm_now(f"Crash: Disarming: AngErr={math.degrees(flight.attitude_error_rad):.0f}>30")
        logic.landed = tick.on_ground
        return Motors.DISARMED


@dataclass
class LandDetector:
    """The land detector; the start of its ground contact [sim s] is its own state, its verdict ``logic.landed``."""

    contact_since_s: float = math.nan

    def reset(self) -> None:
        self.contact_since_s = math.nan

    def step(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        flight = tick.flight
        if flight is None:
            return None
        settled = tick.on_ground and flight.descent_speed_m_s <= LANDED_SPEED_M_S
        if settled and logic.flown[SETPOINT_POSITION][2] <= 0.1:
            if math.isnan(self.contact_since_s):
                self.contact_since_s = tick.time_s
        else:
            self.contact_since_s = math.nan
        logic.landed = tick.time_s - self.contact_since_s >= LANDED_S
        return logic.flight_mode.landed(logic, tick.time_s) if logic.landed else None


class GcsLinkFailsafe:
    """FS_GCS_ENABLE: the ground station's heartbeats stopped."""

    def reset(self) -> None:
        pass

    def step(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        s = logic.settings
        silent = tick.gcs_silent_s
        if s.gcs_failsafe == GcsFailsafe.DISABLED or not (math.isfinite(silent) and silent > s.gcs_timeout_s):
            return None
        if logic.failsafe_active or logic.mode == Mode.LAND:
            return None
        going_on = _continuing(logic)
        if going_on is not None:  # FS_OPTIONS: told once, nothing changes
            logic.failsafe_active = True
            logic.events.append(Event(f"GCS Failsafe - Continuing {going_on}", Severity.WARNING, EventKind.FAILSAFE))
            return None
        action = GCS_FAILSAFE_MODE[GcsFailsafe(s.gcs_failsafe)]
        if action == Mode.AUTO_RTL:
            auto_rtl_or_rtl(logic, tick.time_s, tick.position_m)
            action = logic.mode
        elif logic.mode != action:
            logic.set_mode(action, tick.time_s, tick.position_m)
        logic.failsafe_active = True
        logic.events.append(
            Event(f"GCS Failsafe: link lost for {silent:.1f} s, {action.name}", Severity.WARNING, EventKind.FAILSAFE)
        )
        return None


def _continuing(logic: ModeLogic) -> str | None:
    """What FS_OPTIONS lets a GCS failsafe leave flying, in ArduPilot's order (its words), or None."""
    options, mode = logic.settings.failsafe_options, logic.mode
    if mode == Mode.AUTO and options & FailsafeOptions.GCS_CONTINUE_IF_AUTO:
        return "Auto Mode"
    if options & FailsafeOptions.CONTINUE_IF_LANDING and is_landing(logic):
        return "Landing"
    if mode in PILOT_MODES and options & FailsafeOptions.GCS_CONTINUE_IF_PILOT_CONTROL:
        return "Pilot Control"
    return None


def is_landing(logic: ModeLogic) -> bool:
    """LAND, or AUTO, AUTO_RTL or RTL on their final descent (ArduPilot's is_landing)."""
    runs = logic.mode in MISSION_MODES or logic.mode == Mode.RTL
    return logic.mode == Mode.LAND or (runs and logic.runner is not None and logic.runner.landing)


class EkfFailsafe:
    """FS_EKF_ACTION: the navigation filter no longer trusts itself; LAND."""

    def reset(self) -> None:
        pass

    def step(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        s = logic.settings
        if not s.ekf_failsafe or tick.navigation_ratio <= s.ekf_threshold:
            return None
        if logic.failsafe_active or logic.mode == Mode.LAND:
            return None
        logic.set_mode(Mode.LAND, tick.time_s, tick.position_m)
        logic.failsafe_active = True
        logic.events.append(
            Event(
                f"EKF failsafe: variance {tick.navigation_ratio:.2f} > {s.ekf_threshold:g}, LAND",
                Severity.WARNING,
                EventKind.FAILSAFE,
            )
        )
        return None


class FenceFailsafe:
    """FENCE_ACTION on a new breach; the breach record is the machine's ``fence_monitor`` (SYS_STATUS reads it)."""

    def reset(self) -> None:
        pass

    def step(self, logic: ModeLogic, tick: Tick) -> Motors | None:
        monitor = logic.fence_monitor
        fence = logic.settings.fence
        breached = monitor.update(fence, logic.fence_zones, tick.position_m, logic.home_m, tick.time_s)
        logic.events.extend(monitor.events)
        monitor.events.clear()
        if not breached or logic.mode == Mode.LAND or fence.action == FenceAction.REPORT_ONLY:
            return None
        if fence.action == FenceAction.LAND:
            logic.set_mode(Mode.LAND, tick.time_s, tick.position_m)
        elif fence.action == FenceAction.BRAKE_OR_LAND:
            logic.set_mode(Mode.BRAKE, tick.time_s, tick.position_m)
        elif logic.mode != Mode.RTL:
            logic.set_mode(Mode.RTL, tick.time_s, tick.position_m)
        return None


def monitors() -> tuple[Monitor, ...]:
    """A machine's monitors, new, in the order the tick calls them."""
    return (CrashCheck(), LandDetector(), GcsLinkFailsafe(), EkfFailsafe(), FenceFailsafe())


def battery_failsafe(
    logic: ModeLogic, level: BatteryLevel, voltage_v: float, time_s: float, position_m: np.ndarray
) -> None:
    """A new LOW or CRITICAL battery level: ArduPilot's message and, while flying, what BATT_FS_LOW_ACT /
    BATT_FS_CRT_ACT say."""
    name = "low" if level == BatteryLevel.LOW else "critical"
    consumed = logic.battery_monitor.consumed_mah
    logic.events.append(Event(f"Battery 1 is {name} {voltage_v:.2f}V used {consumed:.0f} mAh", kind=EventKind.BATTERY))
    battery = logic.settings.battery
    action = battery.low_action if level == BatteryLevel.LOW else battery.critical_action
    if not logic.flying or action == BatteryAction.NONE or logic.mode == Mode.LAND:
        return
    if logic.settings.failsafe_options & FailsafeOptions.CONTINUE_IF_LANDING and is_landing(logic):
        logic.set_mode(Mode.LAND, time_s, position_m)  # FS_OPTIONS bit 8: the landing goes on, as LAND
        logic.events.append(Event("Battery Failsafe - Continuing Landing", Severity.WARNING, EventKind.FAILSAFE))
        return
    if action in (BatteryAction.LAND, BatteryAction.TERMINATE):
        logic.set_mode(Mode.LAND, time_s, position_m)
    elif action == BatteryAction.BRAKE_OR_LAND:
        logic.set_mode(Mode.BRAKE, time_s, position_m)
    elif action == BatteryAction.AUTO_DO_LAND_START_OR_RTL:
        auto_rtl_or_rtl(logic, time_s, position_m)
    elif logic.mode != Mode.RTL:
        logic.set_mode(Mode.RTL, time_s, position_m)
    logic.events.append(Event(f"Battery failsafe: {Mode(logic.mode).name}", Severity.WARNING, EventKind.FAILSAFE))


def auto_rtl_or_rtl(logic: ModeLogic, time_s: float, position_m: np.ndarray) -> None:
    """The failsafes' "Auto DO_LAND_START or RTL": the landing sequence when the mission has one, else RTL."""
    if logic.mode in (Mode.AUTO_RTL, Mode.RTL):
        return
    if logic.set_mode(Mode.AUTO_RTL, time_s, position_m) is not None:
        logic.set_mode(Mode.RTL, time_s, position_m)
