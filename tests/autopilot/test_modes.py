"""The mode logic and the parameter table, without a process or a socket."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot.envelope import BRAKING_FRACTION, LIMIT_MODE, SHAPE_VELOCITY
from autopilot.events import EventKind, Refusal, RefusalKind, Severity, invalid, not_now, texts
from autopilot.mission import MissionStep, NavCommand
from autopilot.modes import (
    AutoOptions,
    FailsafeOptions,
    FlightCheck,
    GcsFailsafe,
    Mode,
    ModeLogic,
    ModeSettings,
    Motors,
)
from autopilot.modes.monitors import CrashCheck, EkfFailsafe, FenceFailsafe, GcsLinkFailsafe, LandDetector, monitors
from autopilot.modes.registry import flight_modes
from autopilot.parameter_table import (
    DEFINITIONS,
    ParameterError,
    build_configuration,
    check_value,
    configure_modes,
    default_values,
)
from autopilot.setpoint import SETPOINT_MOTION, SETPOINT_VZ, SETPOINT_X, SETPOINT_YAW, SETPOINT_Z
from autopilot.targets import TargetRequest

HOME = np.zeros(3)


def test_arming_takeoff_and_landing_sequence() -> None:
    logic = ModeLogic()
    assert logic.update(0.0, HOME, True, 0.0).motors == Motors.DISARMED
    assert logic.arm(0.0, ["gait singular"]) == not_now("PreArm: gait singular", Severity.CRITICAL)
    assert logic.arm(0.0, []) is None and logic.armed
    assert logic.update(0.1, HOME, True, 0.0).motors == Motors.IDLE
    assert logic.takeoff(5.0, 0.2, HOME) == not_now("Takeoff: not in GUIDED")
    assert logic.set_mode(Mode.GUIDED, 0.2, HOME) is None
    refusal = logic.takeoff(500.0, 0.2, HOME)
    assert refusal.kind is RefusalKind.INVALID and refusal.text.startswith("Takeoff: altitude")
    assert logic.takeoff(5.0, 0.3, HOME) is None
    command = logic.update(1.3, HOME, False, 0.0)
    climb = np.array([command.target.sample(t) for t in np.arange(0.3, 6.0, 0.01)])
    assert command.motors == Motors.FLYING
    assert climb[:, SETPOINT_VZ].max() == pytest.approx(2.5)  # WPNAV_SPEED_UP, as Copter's takeoff climbs
    assert climb[:, SETPOINT_Z].max() == pytest.approx(5.0) and climb[0, SETPOINT_Z] == 0.0
    command = logic.update(5.4, np.array([0.0, 0.0, 5.0]), False, 0.0)
    assert "Takeoff complete" in texts(logic.events)
    assert command.target.sample(9.0)[2] == 5.0 and command.target.sample(9.0)[5] == 0.0
    assert logic.disarm() == not_now("Disarm: vehicle is flying (use force)", Severity.CRITICAL)
    assert logic.land(6.0, np.array([1.0, 2.0, 5.0])) is None
    command = logic.update(7.0, np.array([1.0, 2.0, 4.5]), False, 0.0)
    assert command.target.sample(7.0)[SETPOINT_VZ] == -0.5 and list(
        command.target.sample(7.0)[SETPOINT_X:SETPOINT_Z]
    ) == [1.0, 2.0]
    assert logic.update(20.0, np.array([1.0, 2.0, 0.0]), True, 0.0).motors == Motors.DISARMED
    assert not logic.armed and "Land complete, disarming" in texts(logic.events)


def test_takeoff_altitudes_are_above_home_where_it_is_now() -> None:
    """ArduPilot Copter's takeoff altitude is above home: after a DO_SET_HOME 4 m up, a takeoff to 3 m climbs to
    7 m above the local origin; an AUTO NAV_TAKEOFF flown above its altitude holds there (Copter's never descends)."""
    logic = ModeLogic()
    logic.home_m = np.array([0.0, 0.0, 4.0])
    assert logic.arm(0.0, []) is None and logic.set_mode(Mode.GUIDED, 0.0, HOME) is None
    assert logic.takeoff(3.0, 0.0, HOME) is None
    top = logic.update(0.1, HOME, True, 0.0).target.sample(30.0)
    assert top[SETPOINT_Z] == pytest.approx(7.0) and top[SETPOINT_VZ] == 0.0
    above = np.array([0.0, 0.0, 20.0])
    logic = ModeLogic(mission=(MissionStep(1, NavCommand.TAKEOFF, (math.nan, math.nan, 5.0)),))
    logic.arm(0.0, [])
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    logic.flying = True
    logic.hold_at(0.0, above)
    assert logic.set_mode(Mode.AUTO, 1.0, above) is None
    targets = [logic.update(t, above, False, 0.0).target.sample(t)[SETPOINT_Z] for t in np.arange(1.0, 12.0, 0.5)]
    assert min(targets) == pytest.approx(20.0)  # never down towards 5 m
    assert "Mission complete" in texts(logic.events)


def test_each_event_says_what_happened_by_its_kind() -> None:
    """The kinds code acts on (gcs-fly's waits, the logs), whatever the wording: arming, the mode, the takeoff and
    its end, the landing that disarms, and a failsafe."""
    logic = ModeLogic()
    kinds: list[EventKind] = []

    def drain() -> list[EventKind]:
        kinds.extend(e.kind for e in logic.events)
        logic.events.clear()
        return kinds

    assert logic.arm(0.0, []) is None and drain() == [EventKind.ARMED]
    assert logic.set_mode(Mode.GUIDED, 0.1, HOME) is None and drain()[-1] == EventKind.MODE_CHANGED
    assert logic.takeoff(5.0, 0.2, HOME) is None and drain()[-1] == EventKind.TAKEOFF_STARTED
    logic.update(5.4, np.array([0.0, 0.0, 5.0]), False, 0.0)
    assert drain()[-1] == EventKind.TAKEOFF_COMPLETE
    assert logic.land(6.0, np.array([0.0, 0.0, 5.0])) is None
    logic.update(20.0, np.array([0.0, 0.0, 0.0]), True, 0.0)
    assert not logic.armed and EventKind.DISARMED in drain()[-2:]
    assert all(isinstance(kind, EventKind) for kind in kinds)
    stale = _flying(target_timeout_s=1.0)
    assert stale.set_target(TargetRequest(velocity_m_s=np.array([1.0, 0.0, 0.0])), 1.0, HOME, np.zeros(3)) is None
    stale.update(1.5, HOME, False, 0.0)
    stale.events.clear()
    stale.update(2.1, HOME, False, 0.0)  # the target not renewed for 1 s: the vehicle holds
    assert [e.kind for e in stale.events] == [EventKind.FAILSAFE]


def _flying(**options) -> ModeLogic:
    logic = ModeLogic(ModeSettings(**options))
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    logic.arm(0.0, [])
    logic.takeoff(2.0, 0.0, HOME)
    return logic


def test_stale_velocity_target_stops_from_the_flown_setpoint_and_holds_in_guided() -> None:
    """ArduPilot's GUIDED timeout: the vehicle stops from where it is (the setpoint it flies, braking within the
    envelope), not where the raw target's propagation has got to; the mode stays GUIDED."""
    logic = _flying(gcs_timeout_s=2.0, target_timeout_s=1.0, gcs_failsafe=GcsFailsafe.LAND)
    request = TargetRequest(velocity_m_s=np.array([400.0, 0.0, 0.0]))
    assert logic.set_target(request, 1.0, np.array([0.0, 0.0, 2.0]), np.zeros(3)) is None
    assert logic.target.shaped and logic.target.envelope[LIMIT_MODE] == SHAPE_VELOCITY
    flown = np.zeros(11)
    flown[0], flown[2], flown[3] = 5.0, 2.0, 10.0  # where the shaped setpoint is: 5 m on, at 10 m/s
    logic.track(flown)
    logic.update(1.5, HOME, False, 0.0)
    command = logic.update(2.1, HOME, False, 0.0)
    assert logic.mode == Mode.GUIDED and any(
        "not renewed" in e.text and e.severity == Severity.WARNING for e in logic.events
    )
    held = command.target.sample(30.0)
    braking = BRAKING_FRACTION * logic.waypoints.accel_m_s2
    assert held[0] == pytest.approx(5.0 + 10.0**2 / (2.0 * braking)) and held[2] == 2.0  # p + v|v|/(2 A_b)
    assert np.all(held[SETPOINT_MOTION] == 0.0) and command.target.shaped  # a shaped hold: the envelope brakes onto it
    logic.update(2.3, HOME, False, gcs_silent_s=2.5)
    assert logic.mode == Mode.LAND and any(
        "GCS Failsafe" in e.text and e.severity == Severity.WARNING for e in logic.events
    )


@pytest.mark.parametrize(
    ("value", "mode"),
    [(1, Mode.RTL), (2, Mode.RTL), (3, Mode.RTL), (4, Mode.LAND), (5, Mode.LAND), (6, Mode.RTL), (7, Mode.BRAKE)],
)
def test_gcs_failsafe_acts_as_fs_gcs_enable_says(value: int, mode: Mode) -> None:
    """FS_GCS_ENABLE 1–7 with ArduPilot's meanings (SmartRTL and DO_LAND_START, which this vehicle lacks, fall back to
    RTL or LAND as ArduPilot's do without them); no heartbeat ever heard (inf) is no failsafe, as ArduPilot's."""
    logic = _flying(gcs_timeout_s=2.0, gcs_failsafe=GcsFailsafe(value))
    logic.update(1.0, HOME, False, gcs_silent_s=math.inf)
    assert logic.mode == Mode.GUIDED
    logic.update(1.1, HOME, False, gcs_silent_s=2.5)
    assert logic.mode == mode and any("GCS Failsafe" in e.text and e.severity == Severity.WARNING for e in logic.events)


@pytest.mark.parametrize(
    ("options", "mode", "after", "said"),
    [
        (FailsafeOptions.GCS_CONTINUE_IF_PILOT_CONTROL, Mode.LOITER, Mode.LOITER, "Continuing Pilot Control"),
        (FailsafeOptions.GCS_CONTINUE_IF_PILOT_CONTROL, Mode.BRAKE, Mode.BRAKE, "Continuing Pilot Control"),
        (FailsafeOptions.NONE, Mode.LOITER, Mode.RTL, "RTL"),
        (FailsafeOptions.GCS_CONTINUE_IF_PILOT_CONTROL, Mode.GUIDED, Mode.RTL, "RTL"),  # GUIDED: the autopilot's
        (FailsafeOptions.GCS_CONTINUE_IF_AUTO, Mode.AUTO, Mode.AUTO, "Continuing Auto Mode"),
        (FailsafeOptions.NONE, Mode.AUTO, Mode.RTL, "RTL"),
    ],
)
def test_fs_options_let_a_gcs_failsafe_leave_the_flight_alone(options, mode, after, said) -> None:
    """FS_OPTIONS as ArduPilot Copter's failsafe_gcs_on_event reads it (default 16: a pilot's mode goes on), each
    continuing said once with ArduPilot's words ("GCS Failsafe - Continuing …")."""
    mission = (MissionStep(1, NavCommand.TAKEOFF, (math.nan, math.nan, 2.0)),)
    logic = ModeLogic(ModeSettings(gcs_timeout_s=2.0, gcs_failsafe=GcsFailsafe.RTL, failsafe_options=options), mission)
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    logic.arm(0.0, [])
    logic.takeoff(2.0, 0.0, HOME)
    assert logic.set_mode(mode, 0.5, HOME) is None
    logic.update(1.1, HOME, False, gcs_silent_s=2.5)
    logic.update(1.2, HOME, False, gcs_silent_s=2.6)
    assert logic.mode == after
    failsafes = [e.text for e in logic.events if e.kind == EventKind.FAILSAFE]
    assert len(failsafes) == 1 and said in failsafes[0] and failsafes[0].startswith("GCS Failsafe")


def _landing_in_rtl(options: FailsafeOptions, gcs: GcsFailsafe) -> tuple[ModeLogic, float, np.ndarray]:
    """A vehicle in RTL on its final descent (a battery low at 10 V asks for RTL), flown on its target."""
    battery = dataclasses.replace(ModeSettings().battery, low_voltage_v=10.0, low_timer_s=0.0, low_action=2)
    logic = ModeLogic(ModeSettings(gcs_timeout_s=2.0, gcs_failsafe=gcs, failsafe_options=options, battery=battery))
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    logic.arm(0.0, [])
    logic.takeoff(2.0, 0.0, HOME)
    t, position = 0.5, np.array([0.0, 0.0, 2.0])
    assert logic.set_mode(Mode.RTL, t, position) is None
    while logic.runner is not None and not logic.runner.landing and t < 60.0:
        position = logic.update(t, position, False, 0.0).target.sample(t)[0:3].copy()
        t += 0.05
    assert logic.runner is not None and logic.runner.landing
    return logic, t, position


@pytest.mark.parametrize("continuing", [True, False])
def test_fs_options_continue_a_landing_through_a_gcs_or_battery_failsafe(continuing: bool) -> None:
    """Bit 8 (CONTINUE_IF_LANDING): RTL on its final descent is left to land by a GCS failsafe (without it: the GCS
    failsafe's LAND); a battery failsafe then makes it LAND ("Battery Failsafe - Continuing Landing"; without the bit
    RTL, already flown, goes on)."""
    options = FailsafeOptions.CONTINUE_IF_LANDING if continuing else FailsafeOptions.NONE
    logic, t, position = _landing_in_rtl(options, GcsFailsafe.LAND)
    logic.update(t, position, False, gcs_silent_s=3.0)
    assert logic.mode == (Mode.RTL if continuing else Mode.LAND)
    assert any("Continuing Landing" in e.text for e in logic.events) == continuing
    logic, t, position = _landing_in_rtl(options, GcsFailsafe.DISABLED)
    logic.battery_reading(9.0, 10.0, 0.1, t, position)
    assert logic.mode == (Mode.LAND if continuing else Mode.RTL)
    assert ("Battery Failsafe - Continuing Landing" in texts(logic.events)) == continuing


def test_gcs_failsafe_disabled_does_nothing() -> None:
    logic = _flying(gcs_timeout_s=2.0, gcs_failsafe=GcsFailsafe.DISABLED)
    logic.update(1.1, HOME, False, gcs_silent_s=100.0)
    assert logic.mode == Mode.GUIDED


def test_targets_are_refused_outside_guided_flight_and_when_not_finite() -> None:
    logic = ModeLogic()
    request = TargetRequest(position_m=np.array([1.0, 2.0, 3.0]))
    assert logic.set_target(request, 0.0, HOME, HOME) == not_now("target ignored: not in GUIDED")
    logic.set_mode(Mode.GUIDED, 0.0, HOME)
    assert logic.set_target(request, 0.0, HOME, HOME).text.startswith("target ignored: not flying")
    logic.arm(0.0, [])
    logic.takeoff(2.0, 0.0, HOME)
    before = logic.target
    bad = TargetRequest(position_m=np.array([1.0, math.nan, 3.0]))
    assert logic.set_target(bad, 0.1, HOME, HOME) == invalid("target refused: position_m not finite")
    for absurd, reason in (
        (TargetRequest(position_m=np.array([3e7, 0.0, 5.0])), "position beyond 20000 km"),  # off the Earth
        (TargetRequest(position_m=np.array([0.0, 0.0, 2e4])), "altitude beyond 10 km"),
        (TargetRequest(velocity_m_s=np.array([0.0, 2e3, 0.0])), "velocity above 1000"),
        (TargetRequest(acceleration_m_s2=np.array([1e5, 0.0, 0.0])), "acceleration above 100"),
    ):
        assert logic.set_target(absurd, 0.1, HOME, HOME) == invalid(f"target refused: {reason}")
    assert logic.target is before
    far = TargetRequest(position_m=np.array([5.55e5, 0.0, 5.0]))  # 5° north: flown towards, as Copter flies it
    assert logic.set_target(far, 0.1, HOME, HOME) is None and logic.target.shaped
    assert logic.set_mode(99, 0.1, HOME) == Refusal(RefusalKind.UNSUPPORTED, "Mode 99 not supported")


def test_jerk_estimate_from_consecutive_acceleration_targets() -> None:
    logic = _flying()
    position = np.array([0.0, 0.0, 2.0])
    logic.set_target(TargetRequest(acceleration_m_s2=np.array([0.10, 0.0, 0.0])), 1.0, position, HOME)
    logic.set_target(TargetRequest(acceleration_m_s2=np.array([0.12, 0.0, 0.0])), 1.05, position, HOME)
    command = logic.update(1.06, HOME, False, 0.0)
    assert command.target.jerk_m_s3[0] == pytest.approx(0.4) and command.target.jerk_duration_s == 1.0
    logic.set_target(TargetRequest(acceleration_m_s2=np.array([3.0, 0.0, 0.0])), 1.10, position, HOME)
    assert np.all(logic.update(1.11, HOME, False, 0.0).target.jerk_m_s3 == 0.0)  # a step is not a jerk


def test_parameter_table() -> None:
    values = default_values()
    assert len(values) == len(DEFINITIONS) and values["GAIT_TYPE"] == 1
    configuration = build_configuration(values)
    assert configuration.gait.name == "walk" and configuration.gait.scale == 3
    assert configuration.law == "exact" and configuration.decoupler == "modified"
    # The vehicle flies with disturbance rejection on, as firmware would: a fourth (integral) pole on each chain.
    assert configuration.spec.attitude_poles_rad_s == (-10.0, -12.0, -14.0, -4.0)
    assert configuration.spec.altitude_poles_rad_s == (-6.0, -8.0, -10.0, -3.0)
    assert configuration.spec.position_poles_rad_s == (-1.0, -1.5, -2.0)
    assert configuration.controller == "fl"
    seed_law = build_configuration({**values, "DIST_REJ": 0, "CTRL_TYPE": 1})
    assert seed_law.spec.attitude_poles_rad_s == (-10.0, -12.0, -14.0) and seed_law.spec.position_poles_rad_s == (
        -1.5,
        -2.0,
    )
    assert seed_law.controller == "cascade"
    assert build_configuration({**values, "GAIT_TYPE": 0, "FL_LAW": 0}).gait.name == "trot"
    for name, value, reason in [
        ("NOPE", 1.0, "unknown parameter"),
        ("GAIT_TYPE", 1.5, "must be an integer"),
        ("LAND_SPEED", 999.0, "must be in"),
        ("GAIT_PERIOD", math.inf, "finite"),
    ]:
        with pytest.raises(ParameterError, match=reason):
            check_value(name, value)
    with pytest.raises(ParameterError, match="IDLE_SPEED must be above"):
        build_configuration({**values, "IDLE_SPEED": 20.0})


def test_the_ekf_failsafe_lands_once_when_the_variance_ratio_passes_its_threshold() -> None:
    logic = ModeLogic()
    logic.set_mode(4, 0.0, HOME)
    logic.arm(0.0, [])
    logic.takeoff(5.0, 0.1, HOME)
    logic.update(1.0, np.array([0.0, 0.0, 5.0]), False, 0.0, navigation_ratio=0.5)
    assert logic.mode != Mode.LAND
    logic.update(2.0, np.array([0.0, 0.0, 5.0]), False, 0.0, navigation_ratio=0.81)
    assert logic.mode == Mode.LAND and any(
        "EKF failsafe" in e.text and e.severity == Severity.WARNING for e in logic.events
    )
    other = ModeLogic(ModeSettings(ekf_failsafe=False))
    other.set_mode(4, 0.0, HOME)
    other.arm(0.0, [])
    other.takeoff(5.0, 0.1, HOME)
    other.update(2.0, np.array([0.0, 0.0, 5.0]), False, 0.0, navigation_ratio=5.0)
    assert other.mode != Mode.LAND  # FS_EKF_ACTION 0: reported, not acted on


def test_the_settings_are_one_frozen_record_and_new_settings_keep_the_machines_state() -> None:
    """configure_modes builds the settings once from the parameters; applying them (a PARAM_SET) changes no state
    but the speeds DO_CHANGE_SPEED had set, which become the new WPNAV_* ones (ArduPilot's parameter write does)."""
    values = default_values()
    settings = configure_modes(values, 9.80665)
    with pytest.raises(dataclasses.FrozenInstanceError):
        settings.disarm_delay_s = 1.0  # type: ignore[misc]
    assert settings.waypoints.speed_m_s == values["WPNAV_SPEED"] / 100.0
    assert (
        settings.fence.radius_m == values["FENCE_RADIUS"] and settings.battery.low_action == values["BATT_FS_LOW_ACT"]
    )
    logic = _flying()
    assert logic.change_speed(1, 3.0, 0.0) is None and logic.waypoints.speed_m_s == 3.0
    target, events = logic.target, list(logic.events)
    logic.configure(configure_modes({**values, "DISARM_DELAY": 2.0}, 9.80665))
    assert (logic.mode, logic.armed, logic.flying, logic.target, logic.events) == (
        Mode.GUIDED,
        True,
        True,
        target,
        events,
    )
    assert logic.settings.disarm_delay_s == 2.0 and logic.waypoints.speed_m_s == values["WPNAV_SPEED"] / 100.0


def test_every_mode_is_one_registered_object() -> None:
    """Each ArduPilot mode number the machine accepts has its own object; a machine owns its objects (a mode's own
    state, GUIDED's takeoff altitude, is never shared between two vehicles)."""
    first, second = flight_modes(), flight_modes()
    assert set(first) == set(Mode) and all(first[m].number == m for m in Mode)
    assert all(first[m] is not second[m] for m in Mode)
    logic = ModeLogic()
    assert logic.set_mode(99, 0.0, HOME) == Refusal(RefusalKind.UNSUPPORTED, "Mode 99 not supported")
    for mode in (Mode.GUIDED, Mode.LOITER, Mode.BRAKE, Mode.LAND, Mode.RTL):
        assert logic.set_mode(mode, 0.0, HOME) is None and isinstance(logic.flight_mode, type(first[mode]))


def test_a_refused_mode_change_changes_nothing() -> None:
    logic = _flying()
    before = (logic.mode, logic.target, list(logic.events), logic.guided.climb_to_m)
    assert logic.set_mode(Mode.AUTO, 0.5, HOME) == not_now("Mode AUTO: no mission")
    assert logic.set_mode(Mode.AUTO_RTL, 0.5, HOME).text.startswith("Mode change to AUTO RTL failed")
    assert (logic.mode, logic.target, logic.events, logic.guided.climb_to_m) == before


def test_the_monitors_run_in_their_stated_order() -> None:
    """The crash check first: a crash while the link is also lost disarms, and no failsafe acts on a disarmed
    vehicle; without the crash, the GCS failsafe acts before the EKF failsafe could (both would LAND here)."""
    assert [type(m) for m in monitors()] == [CrashCheck, LandDetector, GcsLinkFailsafe, EkfFailsafe, FenceFailsafe]
    tumbling = FlightCheck(attitude_error_rad=math.radians(45.0), lean_rad=math.radians(45.0), descent_speed_m_s=0.0)
    crashed = _flying(gcs_failsafe=GcsFailsafe.RTL, gcs_timeout_s=1.0)
    up = np.array([0.0, 0.0, 5.0])
    crashed.update(1.0, up, False, 0.0, flight=tumbling)  # airborne: the land detector clears ON_GROUND
    crashed.update(1.5, up, False, 0.0, flight=tumbling)  # the crash check's 2 s begin
    crashed.events.clear()
    command = crashed.update(3.6, up, False, 10.0, navigation_ratio=5.0, flight=tumbling)
    assert command.motors == Motors.DISARMED and [e.kind for e in crashed.events] == [EventKind.DISARMED]
    assert crashed.mode == Mode.GUIDED
    lost = _flying(gcs_failsafe=GcsFailsafe.RTL, gcs_timeout_s=1.0)
    lost.events.clear()
    assert lost.update(1.0, up, False, 10.0, navigation_ratio=5.0).motors == Motors.FLYING
    assert lost.mode == Mode.RTL and sum(e.kind == EventKind.FAILSAFE for e in lost.events) == 1
    assert "GCS Failsafe" in texts(lost.events)[-1]


def test_auto_options_allow_arming_in_auto_and_starting_the_mission_at_once() -> None:
    """ArduPilot Copter's AUTO_OPTIONS (ArduCopter/mode_auto.cpp, allows_arming and the takeoff's throttle wait):
    by default arming in AUTO is refused; bit 0 allows it and the mission waits
    for MISSION_START (there is no throttle to raise); bits 0 and 1 start it at the arming, with its NAV_TAKEOFF."""
    takeoff = MissionStep.from_params(1, NavCommand.TAKEOFF, (math.nan, math.nan, 5.0), 0.0, 0.0, 0.0, 0.0)
    mission = (takeoff,)
    for options, armable, flying in ((0, False, False), (1, True, False), (3, True, True)):
        logic = ModeLogic(ModeSettings(auto_options=AutoOptions(options)), mission=mission)
        assert logic.set_mode(Mode.AUTO, 0.0, HOME) is None
        refusal = logic.arm(0.0, [], position_m=HOME)
        assert (refusal is None, logic.armed, logic.flying) == (armable, armable, flying), options
        if armable and not flying:
            assert logic.start_mission(0.1, HOME) is None and logic.flying
    assert configure_modes({**default_values(), "AUTO_OPTIONS": 7}, 9.8).auto_options == AutoOptions(3)


def test_a_guided_goto_faces_its_destination_under_wp_yaw_behavior() -> None:
    """ArduPilot's GUIDED position targets take WP_YAW_BEHAVIOR's default yaw: with 1 a goto faces where it goes; a
    yaw given with it (DO_REPOSITION's param4) wins; with 0 the yaw is kept."""
    for behavior, expected in ((1, math.pi / 2), (0, 0.0)):
        waypoints = dataclasses.replace(ModeSettings().waypoints, yaw_behavior=behavior)
        logic = _flying(waypoints=waypoints)
        assert logic.goto(np.array([0.0, 50.0, 2.0]), 1.0) is None
        assert logic.target.sample(1.0)[SETPOINT_YAW] == pytest.approx(expected)
        assert logic.goto(np.array([0.0, 80.0, 2.0]), 2.0, yaw_rad=0.3) is None
        assert logic.target.sample(2.0)[SETPOINT_YAW] == pytest.approx(0.3)
