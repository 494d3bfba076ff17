"""The battery monitor and its failsafe, as ArduPilot's AP_BattMonitor decides them from voltage and current (pure:
readings and the clock come in as arguments).

It integrates the measured current into the charge used [mAh] and the energy [J], gives the remaining share of
BATT_CAPACITY, and raises LOW when the voltage stays below BATT_LOW_VOLT for BATT_LOW_TIMER seconds or the charge
used passes BATT_CAPACITY − BATT_LOW_MAH (each check off at 0), CRITICAL likewise with BATT_CRT_VOLT and BATT_CRT_MAH.
A level once raised stays for the flight. What a level does (BATT_FS_LOW_ACT, BATT_FS_CRT_ACT) is the mode logic's.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class BatteryLevel(IntEnum):
    """The failsafe level reached (MAV_BATTERY_CHARGE_STATE's order)."""

    OK = 0
    LOW = 1
    CRITICAL = 2


class BatteryAction(IntEnum):
    """BATT_FS_LOW_ACT / BATT_FS_CRT_ACT values (ArduPilot Copter's)."""

    NONE = 0
    LAND = 1
    RTL = 2
    SMART_RTL_OR_RTL = 3  # flown as RTL (no SmartRTL here)
    SMART_RTL_OR_LAND = 4  # flown as RTL
    TERMINATE = 5  # flown as LAND: this vehicle never stops its rotors in flight
    AUTO_DO_LAND_START_OR_RTL = 6  # AUTO_RTL: the mission's landing sequence; RTL without one
    BRAKE_OR_LAND = 7  # BRAKE (the vehicle always has a position)


@dataclass(frozen=True)
class BatterySettings:
    """BATT_CAPACITY [mAh], BATT_LOW_VOLT, BATT_CRT_VOLT [V], BATT_LOW_MAH, BATT_CRT_MAH [mAh], BATT_LOW_TIMER [s],
    BATT_FS_LOW_ACT, BATT_FS_CRT_ACT (ArduPilot's defaults)."""

    capacity_mah: float = 3300.0
    low_voltage_v: float = 10.5
    critical_voltage_v: float = 0.0
    low_mah: float = 0.0
    critical_mah: float = 0.0
    low_timer_s: float = 10.0
    low_action: int = BatteryAction.NONE
    critical_action: int = BatteryAction.NONE


@dataclass
class BatteryMonitor:
    """The monitor's state: charge and energy used, the level reached and since when each voltage has been low."""

    consumed_mah: float = 0.0
    consumed_j: float = 0.0
    level: BatteryLevel = BatteryLevel.OK
    voltage_v: float = 0.0
    current_a: float = 0.0
    _low_since_s: float | None = None
    _critical_since_s: float | None = None

    def remaining_pct(self, settings: BatterySettings) -> int:
        """0..100 of BATT_CAPACITY left."""
        if settings.capacity_mah <= 0.0:
            return 100
        return int(round(max(0.0, min(100.0, 100.0 * (1.0 - self.consumed_mah / settings.capacity_mah)))))

    def update(
        self, settings: BatterySettings, voltage_v: float, current_a: float, dt_s: float, time_s: float
    ) -> BatteryLevel | None:
        """Take a reading held for ``dt_s`` [s] ending at ``time_s``; the level newly reached, or None."""
        self.voltage_v, self.current_a = voltage_v, current_a
        self.consumed_mah += current_a * dt_s / 3.6
        self.consumed_j += voltage_v * current_a * dt_s
        self._low_since_s = self._since(self._low_since_s, voltage_v < settings.low_voltage_v, time_s)
        self._critical_since_s = self._since(self._critical_since_s, voltage_v < settings.critical_voltage_v, time_s)
        level = BatteryLevel.OK
        if self._reached(self._low_since_s, settings.low_mah, settings, time_s):
            level = BatteryLevel.LOW
        if self._reached(self._critical_since_s, settings.critical_mah, settings, time_s):
            level = BatteryLevel.CRITICAL
        if level > self.level:
            self.level = level
            return level
        return None

    @staticmethod
    def _since(since: float | None, below: bool, time_s: float) -> float | None:
        if not below:
            return None
        return time_s if since is None else since

    def _reached(
        self, below_since_s: float | None, reserve_mah: float, settings: BatterySettings, time_s: float
    ) -> bool:
        by_voltage = below_since_s is not None and time_s - below_since_s >= settings.low_timer_s
        by_charge = reserve_mah > 0.0 and self.consumed_mah >= settings.capacity_mah - reserve_mah
        return by_voltage or by_charge
