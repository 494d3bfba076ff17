"""What a parameter change rebuilds (sitl.mavlink.parameter_effects), without a process or a socket: decided by the
table a name is in, refused without changing anything, and the world's warning said with the parameter's name."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot.events import RefusalKind
from autopilot.modes import Command, Motors
from autopilot.targets import hold
from sitl.integrators import METHODS
from sitl.mavlink.parameter_effects import LEANING, PACING, Effect, ParameterEffects, effects_of
from sitl.mavlink.params import BY_NAME, DEFINITIONS, ParameterStore, vehicle_defaults
from sitl.physics import POSITION
from sitl.world import IDEAL
from sitl.world.sim_parameters import SIM_BY_NAME


@pytest.fixture(scope="module")
def effects() -> tuple[ParameterEffects, ParameterStore]:
    values = vehicle_defaults()
    built, error = ParameterEffects.assemble(values, IDEAL, 47.0, "truth")
    assert error is None
    built.apply_modes(values)
    return built, ParameterStore(values)


def test_every_parameter_rebuilds_what_its_table_says() -> None:
    for definition in DEFINITIONS:
        effect = effects_of(definition.name)
        assert Effect.MODES in effect
        assert (Effect.CONTROLLER in effect) == definition.locked_when_armed, definition.name
        sim = definition.name in SIM_BY_NAME
        assert (Effect.PACE in effect) == (definition.name in PACING), definition.name
        assert (Effect.WORLD in effect) == (sim and definition.name not in PACING), definition.name
        assert (Effect.LEAN in effect) == (definition.name in LEANING), definition.name


def test_a_refused_change_changes_nothing(effects) -> None:
    built, store = effects
    configuration, values, settings = built.vehicle.configuration, dict(store.values), built.modes.settings
    built.modes.armed = True
    try:
        armed = built.change(store, "GAIT_PERIOD", store["GAIT_PERIOD"] + 1.0)
    finally:
        built.modes.armed = False
    assert armed.refusal is not None and armed.refusal.kind is RefusalKind.NOT_NOW
    unknown = built.change(store, "NO_SUCH_PARAM", 1.0)
    assert unknown.refusal is not None and unknown.refusal.kind is RefusalKind.INVALID
    assert "NO_SUCH_PARAM" in unknown.refusal.text
    not_a_number = built.change(store, "WPNAV_SPEED", math.nan)
    assert not_a_number.refusal is not None and not_a_number.refusal.kind is RefusalKind.INVALID
    assert built.vehicle.configuration is configuration and store.values == values
    assert built.modes.settings == settings


def test_an_accepted_change_rebuilds_only_what_it_affects(effects) -> None:
    built, store = effects
    configuration = built.vehicle.configuration
    speed = built.change(store, "WPNAV_SPEED", 500.0)
    assert speed.refusal is None and not speed.reconfigured and not speed.notices
    assert built.modes.settings.waypoints.speed_m_s == 5.0 and built.vehicle.configuration is configuration
    period = built.change(store, "GAIT_PERIOD", store["GAIT_PERIOD"] + 1.0)
    assert period.refusal is None and period.reconfigured and built.vehicle.configuration is not configuration
    wind = built.change(store, "SIM_WIND_SPD", 5.0)
    assert wind.refusal is None and built.vehicle.world.profile.wind.speed_m_s == 5.0
    assert [n.text for n in wind.notices] == ["SIM_WIND_SPD: no drag, no push: set SIM_DRAG_*"]


def test_sim_integrator_switches_the_plants_integrator_as_tiltrotor_sim_method_does(effects) -> None:
    """SIM_INTEGRATOR = 1 flies RK4 (``tiltrotor-sim fly --method rk4``) from the next batch on, 0 ode3 again; an
    integrator the table does not know is refused by the vehicle itself too."""
    built, store = effects
    assert built.vehicle.method == METHODS["ode3"]
    assert built.change(store, "SIM_INTEGRATOR", 1).refusal is None
    assert built.vehicle.method == METHODS["rk4"]
    assert built.change(store, "SIM_INTEGRATOR", 0).refusal is None and built.vehicle.method == METHODS["ode3"]
    with pytest.raises(ValueError, match="unknown integrator"):
        built.vehicle.set_integrator(7)


def test_the_vehicle_flies_the_integrator_it_is_set_to() -> None:
    """The same climb to a hold at 1 m, 0.3 s of it, with ode3 and with RK4: the two differ (the switch took effect)
    by no more than the integrators' truncation (under a millimetre)."""
    values = vehicle_defaults()
    states = []
    for method in ("ode3", "rk4"):
        built, _ = ParameterEffects.assemble({**values, "SIM_INTEGRATOR": METHODS[method]}, IDEAL, 47.0, "truth")
        built.apply_modes(values)
        built.vehicle.advance(300, Command(Motors.FLYING, hold(np.array([0.0, 0.0, 1.0]), 0.0, 0.0)))
        states.append(built.vehicle.state.copy())
    assert np.all(np.isfinite(states)) and states[0][POSITION][2] > 0.0
    difference = np.abs(states[0] - states[1])
    assert 0.0 < difference[POSITION].max() < 1e-3


def test_sim_speedup_sets_the_pace_not_the_world(effects) -> None:
    """SIM_SPEEDUP (ArduPilot SITL's, settable while running) changes the pacer's speed only."""
    built, store = effects
    world = built.vehicle.world
    assert effects_of("SIM_SPEEDUP") == Effect.MODES | Effect.PACE
    change = built.change(store, "SIM_SPEEDUP", 25.0)
    assert change.refusal is None and change.speedup == 25.0 and built.vehicle.world is world
    assert built.change(store, "SIM_SPEEDUP", -1.0).speedup == 0.01  # constrained into its range, as ArduPilot


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    name=st.sampled_from(
        [
            "SIM_SPEEDUP",
            "SIM_INTEGRATOR",
            "AUTO_OPTIONS",
            "FF_TYPE",
            "CTRL_TYPE",
            "FS_OPTIONS",
            "RALLY_INCL_HOME",
            "RALLY_LIMIT_KM",
            "AVOID_ENABLE",
            "WP_YAW_BEHAVIOR",
            "ANGLE_MAX",
            "RC_OVERRIDE_TIME",
            "SIM_RC_FAIL",
            "RCMAP_YAW",
            "RC3_MIN",
        ]
    ),
    value=st.one_of(st.floats(), st.sampled_from([0.0, -1.0, 1e300, -1e300, 2.0**31, 0.5])),
)
def test_the_new_parameters_at_any_value_are_refused_or_flown_inside_their_range(effects, name, value) -> None:
    """Any value of the parameters this round added or made effective: a NaN, an infinity or a fraction for an
    integer one is refused with the old value kept; anything else is flown constrained into the range (ArduPilot's
    rule), and what it rebuilds follows (the pace, the integrator, the mode settings)."""
    built, store = effects
    definition = BY_NAME[name]
    before = store[name]
    change = built.change(store, name, value)
    if change.refusal is not None:
        assert change.refusal.kind is RefusalKind.INVALID and store[name] == before
        return
    flown = store[name]
    assert definition.minimum <= flown <= definition.maximum
    if name == "SIM_SPEEDUP":
        assert change.speedup == flown
    if name == "SIM_INTEGRATOR":
        assert built.vehicle.method == int(flown)
    modes = built.modes.settings
    if name == "AUTO_OPTIONS":
        assert int(modes.auto_options) == int(flown) & 3
    if name == "FS_OPTIONS":
        assert int(modes.failsafe_options) == int(flown)
    if name == "RALLY_LIMIT_KM":
        assert modes.rally_limit_m == pytest.approx(1000.0 * flown)
    if name == "WP_YAW_BEHAVIOR":
        assert built.modes.waypoints.yaw_behavior == int(flown)
    rc = built.rc.settings
    if name == "RC_OVERRIDE_TIME":
        assert rc.override_time_s == flown
    if name == "SIM_RC_FAIL":
        assert rc.failure == int(flown)
    if name == "RCMAP_YAW":
        assert rc.yaw == int(flown)
    if name == "RC3_MIN":
        assert rc.channels[2].min_us == flown
    sticks = built.rc.sticks(0.0)  # whatever the settings, the sticks stay in their ranges
    assert all(-1.0 <= v <= 1.0 for v in (sticks.roll, sticks.pitch, sticks.yaw)) and 0.0 <= sticks.throttle <= 1.0
    if name == "ANGLE_MAX":  # the position loop's bound, in place: g tan θ_max under MAX_ACC_XY's 6 m/s²
        limit = min(store["MAX_ACC_XY"], 9.80665 * math.tan(math.radians(flown / 100.0)))
        assert built.vehicle.autopilot_config.gains.max_horizontal_accel_m_s2 == pytest.approx(limit, rel=1e-3)
    built.change(store, name, definition.default)  # the next example starts from the default


def test_angle_max_is_taken_in_flight_and_avoid_enable_says_it_is_not_flown(effects) -> None:
    """ANGLE_MAX while armed (ArduPilot takes it in flight; this vehicle refused it "disarm first"): the envelope's and
    the position loop's limits change in place, the loop's memory carries on. AVOID_ENABLE is stored, and a value
    this vehicle does not fly is said."""
    built, store = effects
    memory = built.vehicle._memory
    built.modes.armed = True
    try:
        change = built.change(store, "ANGLE_MAX", 1500)
    finally:
        built.modes.armed = False
    assert change.refusal is None and store["ANGLE_MAX"] == 1500
    assert built.modes.settings.angle_max_rad == pytest.approx(math.radians(15.0))
    expected = 9.80665 * math.tan(math.radians(15.0))
    assert built.vehicle.autopilot_config.gains.max_horizontal_accel_m_s2 == pytest.approx(expected, rel=1e-3)
    assert built.vehicle._memory is memory  # nothing rebuilt
    built.change(store, "ANGLE_MAX", BY_NAME["ANGLE_MAX"].default)
    avoid = built.change(store, "AVOID_ENABLE", 3)
    assert avoid.refusal is None and store["AVOID_ENABLE"] == 3
    said = "AVOID_ENABLE 3: avoidance is not built here: flying as 0 (docs/sitl.md)"
    assert [n.text for n in avoid.notices] == [said]
    built.change(store, "AVOID_ENABLE", 0)
