"""What a parameter change rebuilds, decided once by the table its name is in (docs/sitl.md, "Parameters"):

- a name locked while armed (the gait, the controller, the law and its gains, the vehicle's constants) rebuilds the
  flight configuration (:func:`autopilot.parameter_table.build_configuration`) and the vehicle's compiled setup;
  refused while armed, or when the new configuration cannot be built;
- ANGLE_MAX sets the position loop's lean limit in place (with MAX_ACC_XY's), in flight too, as ArduPilot's;
- a SIM_* name (:mod:`sitl.world.sim_parameters`) rebuilds the world under the flying vehicle: wind, failures,
  sensors, the battery's model;
- every change re-derives the mode machine's settings (:func:`autopilot.parameter_table.configure_modes`), the
  navigation health gates and IDLE_SPEED, which cost nothing to rebuild.

:class:`ParameterEffects` owns these rebuilds for one vehicle; the process only says what it is told
(:class:`ParameterChange`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Flag, auto

from autopilot.events import Event, Refusal, Severity, invalid, not_now
from autopilot.gaits import GaitError
from autopilot.modes import ModeLogic
from autopilot.parameter_table import (
    ParameterError,
    build_configuration,
    configure_modes,
    default_values,
    horizontal_accel_limit,
    navigation_gates,
    rc_settings,
)
from autopilot.rc_input import RcInput
from sitl.battery_pack import Battery
from sitl.mavlink.params import BY_NAME, ParameterStore
from sitl.simulated_vehicle import SimulatedVehicle
from sitl.world import WorldProfile
from sitl.world.sim_parameters import SIM_BY_NAME, battery_model, engine_efficiency, world_from_sim_values


class Effect(Flag):
    """What a parameter's change rebuilds."""

    MODES = auto()  # the mode settings, navigation gates, IDLE_SPEED (every change)
    CONTROLLER = auto()  # the flight configuration: locked while armed
    WORLD = auto()  # the simulated world (SIM_*)
    PACE = auto()  # the simulation's speed (the process's pacer)
    LEAN = auto()  # the position loop's lean limit, in flight too


#: The SIM_* names that set the pace, not the world.
PACING = frozenset({"SIM_SPEEDUP"})
#: Names the position loop's lean limit is built from (taken in flight, as ArduPilot takes ANGLE_MAX).
LEANING = frozenset({"ANGLE_MAX"})
#: ArduPilot parameters stored and echoed whose other values this vehicle does not fly (a warning says so).
NOT_FLOWN = {"AVOID_ENABLE": "avoidance is not built here: flying as 0 (docs/sitl.md)"}


def effects_of(name: str) -> Effect:
    """What changing parameter ``name`` (a known one) rebuilds."""
    effect = Effect.MODES
    if BY_NAME[name].locked_when_armed:
        effect |= Effect.CONTROLLER
    if name in LEANING:
        effect |= Effect.LEAN
    if name in PACING:
        effect |= Effect.PACE
    elif name in SIM_BY_NAME:
        effect |= Effect.WORLD
    return effect


@dataclass(frozen=True)
class ParameterChange:
    """The outcome of one PARAM_SET: None or why it was refused (nothing changed then), what the operator is told
    (warnings), whether the flight configuration was rebuilt (the pre-arm checks read it again) and the new speed
    (sim s per wall s) when the simulation's pace changed."""

    refusal: Refusal | None = None
    notices: tuple[Event, ...] = field(default=())
    reconfigured: bool = False
    speedup: float | None = None


class ParameterEffects:
    """The rebuilds of one vehicle: its simulated vehicle, battery and mode machine, in the world profile ``world``
    (SIM_* values start from it) at latitude ``latitude_deg`` (the world's gravity and magnetic field)."""

    def __init__(
        self,
        vehicle: SimulatedVehicle,
        battery: Battery,
        modes: ModeLogic,
        world: WorldProfile,
        latitude_deg: float,
    ) -> None:
        self.vehicle = vehicle
        self.battery = battery
        self.modes = modes
        self.rc = RcInput()  # the pilot's input: RCn_*, RCMAP_*, RC_OVERRIDE_TIME, SIM_RC_FAIL
        self.world = world
        self.latitude_deg = latitude_deg

    @classmethod
    def assemble(
        cls, values: dict[str, float], world: WorldProfile, latitude_deg: float, nav: str
    ) -> tuple[ParameterEffects, str | None]:
        """The vehicle (navigating on ``nav``), battery and mode machine that parameter ``values`` build in ``world``,
        and None or why the values' flight configuration cannot be built (the table's defaults are flown then, and
        the pre-arm checks say why). The mode settings are applied by :meth:`apply_modes`, after the alignment."""
        try:
            configuration, error = build_configuration(values), None
        except (ParameterError, GaitError) as fault:
            configuration, error = build_configuration(default_values()), str(fault)
        sim_world = world_from_sim_values(world, values, latitude_deg)
        vehicle = SimulatedVehicle(configuration, values["IDLE_SPEED"], world=sim_world, nav=nav)
        effects = cls(vehicle, Battery(battery_model(values)), ModeLogic(), world, latitude_deg)
        effects.apply_sim_sides(values)
        return effects, error

    def apply_sim_sides(self, values: dict[str, float]) -> None:
        """The SIM_* values the world profile does not carry: the battery's model, the motors' efficiency, the GPS,
        the plant's integrator."""
        self.battery.model = battery_model(values)
        self.vehicle.set_integrator(int(values["SIM_INTEGRATOR"]))
        self.vehicle.set_engine_efficiency(engine_efficiency(values))
        self.vehicle.set_gps_disabled(not values["SIM_GPS1_ENABLE"])

    def apply_world(self, values: dict[str, float]) -> bool:
        """The SIM_* values into the flying vehicle's world and the rest (:meth:`apply_sim_sides`); True when the
        wind blows on a vehicle without drag (it cannot push it: docs/sitl.md)."""
        world = world_from_sim_values(self.world, values, self.latitude_deg)
        self.vehicle.set_world(world)
        self.apply_sim_sides(values)
        return world.wind.blows and not world.aero.drags

    def apply_modes(self, values: dict[str, float]) -> None:
        """The values into the mode machine's settings, the RC input's, the navigation gates and the idle speed."""
        self.modes.configure(configure_modes(values, self.vehicle.params.gravity_m_s2), self.vehicle.time_s)
        self.rc.settings = rc_settings(values)
        self.vehicle.set_navigation_gates(navigation_gates(values))
        self.vehicle.idle_speed_rad_s = values["IDLE_SPEED"]

    def change(self, parameters: ParameterStore, name: str, value: float) -> ParameterChange:
        """Set ``name`` to ``value`` in ``parameters`` and rebuild what it affects; nothing changes when refused."""
        sent = value
        try:
            candidate, value = parameters.candidate(name, value)
        except ParameterError as error:
            return ParameterChange(invalid(f"{error}"))
        effects = effects_of(name)
        new_controller: str | None = None
        if Effect.CONTROLLER in effects:
            if self.modes.armed and value != parameters[name]:
                return ParameterChange(not_now(f"{name} refused: disarm first (changes the controller)"))
            try:
                configuration = build_configuration(candidate)
            except (ParameterError, GaitError, ValueError) as error:
                return ParameterChange(invalid(f"{name} refused: {error}"))
            if configuration.controller != self.vehicle.configuration.controller:
                new_controller = configuration.controller
            self.vehicle.configure(configuration)
        parameters.commit(candidate, name, sent)
        notices: tuple[Event, ...] = ()
        if new_controller is not None:
            # the loop is compiled per controller: load (or compile) the new one now, on the ground, not in flight
            self.vehicle.warm_up()
            notices += (Event(f"{name}: controller {new_controller} loaded"),)
        if value != sent:  # ArduPilot stores what was sent and constrains what it flies
            notices += (Event(f"{name} {sent:g} out of range: flying {value:g}", Severity.WARNING),)
        if name in NOT_FLOWN and value != BY_NAME[name].default:
            notices += (Event(f"{name} {value:g}: {NOT_FLOWN[name]}", Severity.WARNING),)
        if Effect.WORLD in effects and self.apply_world(candidate):
            notices += (Event(f"{name}: no drag, no push: set SIM_DRAG_*", Severity.WARNING),)
        if Effect.LEAN in effects:
            self.vehicle.set_horizontal_accel_limit(horizontal_accel_limit(candidate, self.vehicle.params.gravity_m_s2))
        self.apply_modes(candidate)
        speedup = value if Effect.PACE in effects else None
        return ParameterChange(None, notices, Effect.CONTROLLER in effects, speedup)
