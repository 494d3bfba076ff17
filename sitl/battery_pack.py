"""The simulated battery: a LiPo pack whose voltage follows its state of charge and sags under the rotors' electrical
power (ArduPilot SITL's SIM_BATT_VOLTAGE and SIM_BATT_CAP_AH).

Electrical power P = Σ K_m |ϖᵢ|³ / η + P_avionics: each rotor's shaft power is its drag torque K_m ϖ|ϖ| (model.md
§3, eq. 5's torque) times its speed, η the motors' and ESCs' efficiency. The pack's open-circuit voltage E(SoC) is
``cells`` × a LiPo cell curve (4.2 V full, 3.27 V empty); the current solves P = I (E − I R), so the terminal voltage
is V = E − I R. With a capacity of 0 the pack never depletes (ArduPilot SITL's default): only the sag remains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: A LiPo cell's open-circuit voltage [V] against its state of charge (typical discharge curve at low rate).
CELL_SOC = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
CELL_OPEN_CIRCUIT_V = np.array([3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 3.98, 4.06, 4.20])
CELL_FULL_V = 4.2


@dataclass(frozen=True)
class BatteryModel:
    """The pack: full voltage [V] (SIM_BATT_VOLTAGE; sets the cell count), capacity [Ah] (SIM_BATT_CAP_AH; 0: never
    depletes), internal resistance [Ω], drive efficiency η and the avionics' constant draw [W]."""

    full_voltage_v: float = 12.6
    capacity_ah: float = 0.0
    internal_resistance_ohm: float = 0.03
    efficiency: float = 0.7
    avionics_w: float = 2.0

    @property
    def cells(self) -> int:
        return max(1, round(self.full_voltage_v / CELL_FULL_V))


def rotor_electrical_power_w(
    rotor_speed_rad_s: np.ndarray, drag_coefficient_nm_s2: float, model: BatteryModel
) -> float:
    """P [W] drawn for the rotors at ``rotor_speed_rad_s`` (4,) and the avionics."""
    shaft = drag_coefficient_nm_s2 * float(np.sum(np.abs(np.asarray(rotor_speed_rad_s)) ** 3))
    return shaft / model.efficiency + model.avionics_w


class Battery:
    """The pack's state: charge drawn [Ah] and the last current [A] and terminal voltage [V]."""

    def __init__(self, model: BatteryModel) -> None:
        self.model = model
        self.drawn_ah = 0.0
        self.current_a = 0.0
        self.voltage_v = self.open_circuit_v()

    def state_of_charge(self) -> float:
        """0..1 (1 for a pack that never depletes)."""
        if self.model.capacity_ah <= 0.0:
            return 1.0
        return max(0.0, 1.0 - self.drawn_ah / self.model.capacity_ah)

    def open_circuit_v(self) -> float:
        """E [V] at the present state of charge."""
        scale = self.model.full_voltage_v / (self.model.cells * CELL_FULL_V)
        return self.model.cells * scale * float(np.interp(self.state_of_charge(), CELL_SOC, CELL_OPEN_CIRCUIT_V))

    def power_rotors(self, rotor_speed_rad_s: np.ndarray, drag_coefficient_nm_s2: float, dt_s: float) -> None:
        """Draw for ``dt_s`` [s] what the rotors at ``rotor_speed_rad_s`` (4,) and the avionics take
        (:func:`rotor_electrical_power_w`)."""
        self.step(rotor_electrical_power_w(rotor_speed_rad_s, drag_coefficient_nm_s2, self.model), dt_s)

    def step(self, power_w: float, dt_s: float) -> None:
        """Draw ``power_w`` [W] for ``dt_s`` [s]: current, terminal voltage and charge drawn. A demand beyond what the
        pack can deliver (P > E²/4R) takes the largest current it can."""
        e, r = self.open_circuit_v(), self.model.internal_resistance_ohm
        power = max(0.0, power_w)
        disc = e * e - 4.0 * r * power
        current = (e - math.sqrt(disc)) / (2.0 * r) if disc > 0.0 else e / (2.0 * r)
        self.current_a = current
        self.voltage_v = e - current * r
        self.drawn_ah += current * dt_s / 3600.0
