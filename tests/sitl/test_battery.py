"""The simulated battery (sitl.battery_pack) against its equations, and the monitor and failsafe (autopilot.battery,
the mode logic); no socket."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.battery import BatteryAction, BatteryLevel, BatteryMonitor, BatterySettings
from autopilot.events import texts
from autopilot.modes import Mode, ModeLogic, ModeSettings
from autopilot.vehicle_parameters import SEED
from sitl.battery_pack import Battery, BatteryModel, rotor_electrical_power_w

HOVER_RAD_S = math.sqrt(SEED.mass_kg * SEED.gravity_m_s2 / (4.0 * SEED.thrust_coefficient_n_s2))


def test_hover_power_current_and_sag() -> None:
    model = BatteryModel()
    power = rotor_electrical_power_w(np.full(4, HOVER_RAD_S) * [1, -1, 1, -1], SEED.drag_coefficient_nm_s2, model)
    assert power == pytest.approx(4 * SEED.drag_coefficient_nm_s2 * HOVER_RAD_S**3 / 0.7 + 2.0)
    assert 60.0 < power < 70.0  # 45.6 W at the shafts
    battery = Battery(model)
    assert battery.open_circuit_v() == pytest.approx(12.6) and model.cells == 3
    battery.step(power, 1.0)
    assert battery.voltage_v * battery.current_a == pytest.approx(power)  # P = V I
    assert 12.6 - battery.voltage_v == pytest.approx(battery.current_a * 0.03)  # V = E − I R
    assert battery.state_of_charge() == 1.0  # SIM_BATT_CAP_AH 0: never depletes (ArduPilot SITL's default)


def test_a_finite_pack_runs_down_its_discharge_curve() -> None:
    battery = Battery(BatteryModel(capacity_ah=0.1))
    voltages = []
    for _ in range(36):  # ~10 A for 36 s: 0.1 Ah
        battery.step(120.0, 1.0)
        voltages.append(battery.open_circuit_v())
    assert np.all(np.diff(voltages) <= 0.0)
    assert battery.state_of_charge() < 0.05 and battery.open_circuit_v() < 3 * 3.65


def test_the_monitor_counts_charge_and_raises_low_after_its_timer() -> None:
    settings = BatterySettings(capacity_mah=1000.0, low_voltage_v=11.0, low_timer_s=2.0, critical_mah=100.0)
    monitor = BatteryMonitor()
    assert monitor.update(settings, 12.0, 3.6, 1.0, 1.0) is None
    assert monitor.consumed_mah == pytest.approx(1.0) and monitor.remaining_pct(settings) == 100
    assert monitor.update(settings, 10.9, 3.6, 1.0, 2.0) is None  # below since 2 s
    assert monitor.update(settings, 10.9, 3.6, 1.0, 3.0) is None
    assert monitor.update(settings, 10.9, 3.6, 1.0, 4.0) == BatteryLevel.LOW  # 2 s below
    assert monitor.update(settings, 10.9, 3.6, 1.0, 5.0) is None  # raised once
    assert monitor.update(settings, 10.9, 3600.0 * 0.9, 1.0, 6.0) == BatteryLevel.CRITICAL  # 900 mAh more: 100 left
    assert monitor.remaining_pct(settings) == 9  # 905 mAh of 1000 used


def test_the_failsafe_lands_or_returns_as_batt_fs_low_act_says() -> None:
    for action, mode in (
        (BatteryAction.LAND, Mode.LAND),
        (BatteryAction.RTL, Mode.RTL),
        (BatteryAction.NONE, Mode.GUIDED),
    ):
        logic = ModeLogic(ModeSettings(battery=BatterySettings(low_voltage_v=11.0, low_timer_s=0.0, low_action=action)))
        logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3))
        logic.arm(0.0, [])
        logic.takeoff(5.0, 0.0, np.zeros(3))
        logic.battery_reading(10.8, 5.0, 0.1, 1.0, np.array([0.0, 0.0, 5.0]))
        assert logic.mode == mode
        assert "Battery 1 is low 10.80V used 0 mAh" in texts(logic.events)
