"""The pre-arm checks (ArduPilot's AP_Arming): why the vehicle may not arm now, empty when it may.

ARMING_CHECK's bits 1 (all) and 8 (GPS lock) ask for the EKF's alignment; the controller's (a vehicle without a valid
controller cannot fly), the state's and the fence's are mandatory, as ArduPilot's mandatory checks are. The checks
of the configuration (the parameters, the gait) are cached until it is rebuilt.
"""

from __future__ import annotations

import math

from autopilot.modes import ModeLogic
from autopilot.navigation import NAV
from autopilot.navigation_health import NavigationHealth
from autopilot.singularity import level_singular
from sitl.simulated_vehicle import SimulatedVehicle

ARMING_CHECK_ALL = 1  # ARMING_CHECK's bits (ArduPilot's AP_Arming::ArmingChecks)
ARMING_CHECK_GPS = 8


class PrearmChecks:
    """The checks of one vehicle; ``configuration_error``: why the parameters it started with could not be flown (it
    flies the defaults then, and may not arm until a parameter change builds a configuration)."""

    def __init__(self, configuration_error: str | None = None) -> None:
        self.configuration_error = configuration_error
        self._cached: list[str] | None = None

    def reconfigured(self) -> None:
        """A new flight configuration was built from the parameters: its checks run again."""
        self.configuration_error = None
        self._cached = None

    def failures(
        self, vehicle: SimulatedVehicle, arming_check: int, health: NavigationHealth, modes: ModeLogic
    ) -> list[str]:
        """Why ``vehicle`` may not arm (empty: it may), with ARMING_CHECK = ``arming_check``."""
        if self._cached is None:
            cached = []
            if self.configuration_error:
                cached.append(f"invalid parameters: {self.configuration_error}")
            if level_singular(vehicle.gait):
                cached.append(f"gait {vehicle.gait.label} is singular at level (raise GAIT_SCALE)")
            self._cached = cached
        failures = list(self._cached)
        if not math.isfinite(vehicle.state.sum()):  # one reduction: a NaN or inf anywhere makes the sum so
            failures.append("state not finite")
        if arming_check & (ARMING_CHECK_ALL | ARMING_CHECK_GPS) and not health.aligned:
            failures.append("EKF not aligned")
        failures += modes.fence_failures(vehicle.navigation[NAV.position.slice])
        return failures
