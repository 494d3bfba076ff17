"""A designed gait is flown before it is written (``tiltrotor-gaits design``; docs/gaits.md "Designed gaits").

The shape analysis (:mod:`autopilot.gait_design`) bounds what it can see at the hover trim; whether the law flies the
shape is the closed loop's to say. Each design is therefore flown: the seed's circle, in the ideal world, with the
modified decoupler and the exact law, at the gait's own scale and period. It passes with no tick of a rotor at a
speed limit and a sup error within the tolerance (``FLIGHT_TOLERANCE_M`` by default). A design that fails is
designed again with a floor on the singularity margin above the margin it had (``MARGIN_STEP_DEG`` higher), until
one flies or the margin's ceiling is reached: the capacity is traded for a shape the law can fly, and the floor used
is in the gait's provenance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from autopilot.controller import ControlChoice
from autopilot.gait_design import DesignResult, DesignSpec, design_gait
from autopilot.gaits import Gait
from sitl.closed_loop import FlightConfig, fly

FLIGHT_REFERENCE = "circle"
FLIGHT_DURATION_S = 30.0
FLIGHT_TOLERANCE_M = 0.05
MARGIN_STEP_DEG = 5.0
MARGIN_CEILING_DEG = 89.0


@dataclass(frozen=True)
class FlightCheck:
    """The check flight of a design: its sup error [m] over the last half, the ticks with a rotor at a speed limit,
    and whether it passed."""

    sup_error_m: float
    saturated_ticks: int
    ticks: int

    def passed(self, tolerance_m: float = FLIGHT_TOLERANCE_M) -> bool:
        """No rotor at a speed limit and the sup error within ``tolerance_m`` [m]."""
        return self.saturated_ticks == 0 and self.sup_error_m <= tolerance_m


@dataclass(frozen=True)
class FlownDesign:
    """A design that flew: the result, its check flight, the margin floor it needed (None: none beyond the
    request's) and every attempt (margin floor, capacity, check) on the way."""

    result: DesignResult
    flight: FlightCheck
    margin_floor_deg: float | None
    attempts: tuple[tuple[float | None, float, FlightCheck], ...]


def check_flight(gait: Gait) -> FlightCheck:
    """Fly ``gait`` (at its scale and period) on the circle, ideal world, modified decoupler, exact law."""
    flight = fly(
        gait,
        FLIGHT_REFERENCE,
        FlightConfig(choice=ControlChoice(law="exact", decoupler="modified"), duration_s=FLIGHT_DURATION_S),
    )
    return FlightCheck(float(flight.metrics.sup_error_m), int(flight.rotor_saturated_steps), int(flight.ticks))


def design_that_flies(
    base: Gait,
    spec: DesignSpec,
    name: str,
    waveforms: tuple[str, ...] = (),
    tolerance_m: float = FLIGHT_TOLERANCE_M,
    attempts_max: int = 12,
) -> FlownDesign:
    """Design from ``base`` under ``spec`` and fly the result; raise the margin floor until a design flies within
    ``tolerance_m`` [m]. Raises ``ValueError`` (naming the last check flight) when none does."""
    floor: float | None = None
    tried: list[tuple[float | None, float, FlightCheck]] = []
    for _ in range(attempts_max):
        limits = spec.limits + ((("margin_deg", ">=", floor),) if floor is not None else ())
        result = design_gait(base, replace(spec, limits=limits), name, waveforms=waveforms)
        flight = check_flight(result.gait)
        tried.append((floor, result.score.lateral_capacity_n, flight))
        if flight.passed(tolerance_m):
            return FlownDesign(result, flight, floor, tuple(tried))
        floor = max(floor or 0.0, result.score.margin_deg) + MARGIN_STEP_DEG
        if floor > MARGIN_CEILING_DEG:
            break
    last = tried[-1][2]
    raise ValueError(
        f"no design from {base.name!r} flies the {FLIGHT_REFERENCE} within {tolerance_m:g} m with no rotor at a "
        f"speed limit (the last: sup error {last.sup_error_m:.3g} m, a rotor at a limit on {last.saturated_ticks} of "
        f"{last.ticks} ticks); a larger --flight-tolerance accepts it"
    )
