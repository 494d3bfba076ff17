"""The mission executor (autopilot.mission) and AUTO / RTL in the mode logic, flown by a vehicle that is exactly where
its target says: the sequence of items, the limits of the legs, DO commands, RTL; no physics, no socket."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from autopilot.events import Severity, not_now, texts
from autopilot.mission import (
    COMMANDS,
    NAVIGATION,
    NO_CONTENT,
    Delay,
    Hold,
    Jump,
    MissionRunner,
    MissionStep,
    NavCommand,
    SpeedChange,
    Turns,
    WaypointSettings,
    Within,
    YawTo,
    leg_speed,
)
from autopilot.modes import GcsFailsafe, Mode, ModeLogic, ModeSettings, Motors
from autopilot.references import Reference
from autopilot.setpoint import (
    SETPOINT_ACCELERATION,
    SETPOINT_POSITION,
    SETPOINT_VELOCITY,
    SETPOINT_YAW,
    SETPOINT_YAW_RATE,
)
from autopilot.targets import hold

N = math.nan
SETTINGS = WaypointSettings(
    speed_m_s=5.0,
    accel_m_s2=2.0,
    radius_m=0.5,
    speed_up_m_s=2.0,
    speed_down_m_s=1.0,
    land_speed_m_s=0.5,
    rtl_altitude_m=15.0,
    rtl_loiter_s=2.0,
)
SQUARE = (
    MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
    MissionStep(2, NavCommand.WAYPOINT, (40.0, 0.0, 10.0)),
    MissionStep.from_params(3, NavCommand.WAYPOINT, (40.0, 40.0, 10.0), param1=2.0),
    MissionStep(4, NavCommand.WAYPOINT, (0.0, 40.0, 10.0)),
    MissionStep(5, NavCommand.WAYPOINT, (0.0, 0.0, 10.0)),
    MissionStep(6, NavCommand.RETURN_TO_LAUNCH),
)
STEP_S = 0.02


def _fly(runner: MissionRunner, start_m=(0.0, 0.0, 0.0), until_s: float = 400.0):
    """Fly ``runner`` with a vehicle on its target; (times, setpoints, reached, events) until touchdown or
    ``until_s``."""
    runner.start(0.0, hold(np.array(start_m, dtype=float), 0.0, 0.0))
    times, setpoints, reached, events = [], [], [], []
    position = np.array(start_m, dtype=float)
    t = 0.0
    while t < until_s:
        update = runner.update(t, position, on_ground=position[2] <= 0.0 and t > 1.0)
        reached += update.reached
        events += texts(update.events)
        if update.touched_down:
            break
        setpoint = update.target.sample(t)
        position = setpoint[SETPOINT_POSITION].copy()
        times.append(t)
        setpoints.append(setpoint)
        t += STEP_S
    return np.array(times), np.array(setpoints), reached, events


def test_a_leg_is_a_smooth_trapezoid_of_speed_within_its_limits() -> None:
    leg = Reference.leg([0.0, 0.0, 5.0], [30.0, 40.0, 5.0], 10.0, speed_m_s=5.0, accel_m_s2=2.0)
    t = np.linspace(9.0, 10.0 + leg.duration_s + 1.0, 20001)
    p = np.array([leg.sample(x) for x in t])
    speed = np.linalg.norm(p[:, SETPOINT_VELOCITY], axis=1)
    accel = np.linalg.norm(p[:, SETPOINT_ACCELERATION], axis=1)
    assert leg.duration_s == pytest.approx(50.0 / 5.0 + 2.0 * 5.0 / 2.0)  # D/V + T_a, T_a = 2V/A
    assert speed.max() == pytest.approx(5.0, abs=1e-9) and accel.max() == pytest.approx(2.0, abs=1e-6)
    np.testing.assert_allclose(p[0, 0:3], [0.0, 0.0, 5.0])
    np.testing.assert_allclose(p[-1, 0:3], [30.0, 40.0, 5.0], atol=1e-9)
    # the velocity and acceleration are the derivatives of the position (no step in the acceleration)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(p[:, 0], dt)[1:-1], p[1:-1, 3], atol=2e-4)
    np.testing.assert_allclose(np.gradient(p[:, 3], dt)[1:-1], p[1:-1, 6], atol=2e-3)
    assert np.max(np.abs(np.diff(p[:, 6]))) < 1e-3  # continuous acceleration
    short = Reference.leg([0.0, 0.0, 0.0], [2.0, 0.0, 0.0], 0.0, speed_m_s=5.0, accel_m_s2=2.0)
    peak = max(np.linalg.norm(short.sample(x)[SETPOINT_VELOCITY]) for x in np.linspace(0.0, short.duration_s, 2001))
    assert peak == pytest.approx(math.sqrt(0.5 * 2.0 * 2.0), rel=1e-4)  # V lowered to √(D A / 2)


def test_the_square_is_flown_item_by_item_within_the_waypoint_limits() -> None:
    _, setpoints, reached, events = _fly(MissionRunner(SQUARE, SETTINGS))
    assert reached == [1, 2, 3, 4, 5, 6]
    assert [e for e in events if e.startswith("Reached")] == [f"Reached command #{n}" for n in range(1, 7)]
    positions, velocities = setpoints[:, SETPOINT_POSITION], setpoints[:, SETPOINT_VELOCITY]
    for _, point, *_ in ((s.seq, s.position_m) for s in SQUARE[1:5]):
        assert np.min(np.linalg.norm(positions - np.array(point), axis=1)) < 1e-6
    horizontal = np.linalg.norm(velocities[:, 0:2], axis=1)
    assert horizontal.max() <= 5.0 + 1e-9 and horizontal.max() > 4.9
    assert velocities[:, 2].max() <= 2.0 + 1e-9 and velocities[:, 2].min() >= -1.0 - 1e-9
    assert positions[:, 2].max() == pytest.approx(15.0)  # RTL climbed to RTL_ALT first
    np.testing.assert_allclose(positions[-1], [0.0, 0.0, 0.0], atol=0.05)  # and landed at home
    at_three = np.nonzero(np.linalg.norm(positions - [40.0, 40.0, 10.0], axis=1) < 1e-6)[0]
    assert (at_three.size - 1) * STEP_S >= 2.0  # param1's hold at item 3


def test_do_jump_repeats_and_do_change_speed_sets_the_next_legs_speed() -> None:
    steps = (
        MissionStep(1, NavCommand.WAYPOINT, (40.0, 0.0, 10.0)),
        MissionStep.from_params(2, NavCommand.DO_CHANGE_SPEED, param2=2.0),
        MissionStep(3, NavCommand.WAYPOINT, (0.0, 0.0, 10.0)),
        MissionStep.from_params(4, NavCommand.DO_JUMP, param1=1, param2=2),
        MissionStep.from_params(5, NavCommand.LOITER_TIME, (N, N, N), param1=3.0),
    )
    times, setpoints, reached, events = _fly(MissionRunner(steps, SETTINGS), start_m=(0.0, 0.0, 10.0), until_s=200.0)
    assert reached == [1, 3, 1, 3, 1, 3, 5]
    assert "Mission complete" in events
    speeds = np.linalg.norm(setpoints[:, SETPOINT_VELOCITY], axis=1)
    first_leg = times < 12.0  # 40 m at 5 m/s with 2.5 s ramps
    assert speeds[first_leg].max() == pytest.approx(5.0, abs=1e-6)
    assert speeds[~first_leg].max() == pytest.approx(2.0, abs=1e-6)  # the change holds after the jumps too


def test_condition_yaw_turns_the_heading_and_a_zero_position_means_here() -> None:
    steps = (
        MissionStep.from_params(1, NavCommand.CONDITION_YAW, param1=90.0),
        MissionStep(2, NavCommand.WAYPOINT, (N, N, 12.0)),
        MissionStep.from_params(3, NavCommand.CONDITION_YAW, param1=30.0, param3=-1.0, param4=1.0),
    )
    times, setpoints, reached, _ = _fly(MissionRunner(steps, SETTINGS), start_m=(3.0, 4.0, 10.0), until_s=30.0)
    assert reached == [2]
    np.testing.assert_allclose(setpoints[-1, SETPOINT_POSITION], [3.0, 4.0, 12.0], atol=1e-9)
    # NED heading 90° (east) is seed ψ = −90° while climbing; then 30° to the left (counter-clockwise seen from
    # above, NED) once the waypoint is reached
    assert setpoints[times < 1.0, SETPOINT_YAW] == pytest.approx(-math.pi / 2)
    assert setpoints[-1, SETPOINT_YAW] == pytest.approx(-math.radians(60.0))


def _follow(logic: ModeLogic, t0: float, t1: float, position: np.ndarray) -> tuple[float, np.ndarray]:
    t = t0
    while t < t1 and logic.armed:
        command = logic.update(t, position, position[2] <= 0.0, 0.0)
        if command.motors == Motors.FLYING:
            position = command.target.sample(t)[SETPOINT_POSITION].copy()
        t += STEP_S
    return t, position


def test_auto_and_rtl_in_the_mode_logic() -> None:
    logic = ModeLogic(ModeSettings(waypoints=SETTINGS))
    assert logic.set_mode(Mode.AUTO, 0.0, np.zeros(3)) == not_now("Mode AUTO: no mission")
    logic.mission = SQUARE[1:]
    logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3))
    assert logic.arm(0.0, []) is None
    assert "NAV_TAKEOFF" in logic.set_mode(Mode.AUTO, 0.0, np.zeros(3)).text
    logic.mission = SQUARE
    assert logic.set_mode(Mode.AUTO, 0.0, np.zeros(3)) is None and logic.flying  # takes off on its own
    t, position = _follow(logic, 0.0, 30.0, np.zeros(3))
    assert logic.mission_current >= 2 and logic.reached[:2] == [1, 2]
    assert logic.set_mode(Mode.RTL, t, position) is None
    t, position = _follow(logic, t, 400.0, position)
    assert not logic.armed and "Land complete, disarming" in texts(logic.events)
    np.testing.assert_allclose(position, [0.0, 0.0, 0.0], atol=0.05)
    assert logic.arm(t, []) == not_now("Arm: mode RTL not armable", Severity.CRITICAL)


def test_an_item_is_reported_when_it_completes_after_its_hold() -> None:
    """ArduPilot's ModeAuto sends MISSION_ITEM_REACHED and "Reached command #n" when an item completes: a LOITER_TIME
    of 5 s and a waypoint with a 3 s hold are reported at the end of their holds, not on arrival; a LOITER_UNLIM never
    completes, so it is never reported."""
    steps = (
        MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
        MissionStep.from_params(2, NavCommand.LOITER_TIME, (20.0, 0.0, 10.0), param1=5.0),
        MissionStep.from_params(3, NavCommand.WAYPOINT, (20.0, 20.0, 10.0), param1=3.0),
        MissionStep(4, NavCommand.LOITER_UNLIM, (0.0, 20.0, 10.0)),
    )
    runner = MissionRunner(steps, SETTINGS)
    runner.start(0.0, hold(np.zeros(3), 0.0, 0.0))
    position, t, arrived, reported = np.zeros(3), 0.0, {}, {}
    targets = {2: (20.0, 0.0, 10.0), 3: (20.0, 20.0, 10.0), 4: (0.0, 20.0, 10.0)}
    while t < 200.0:
        update = runner.update(t, position, on_ground=False)
        for seq in update.reached:
            reported[seq] = t
        position = update.target.sample(t)[SETPOINT_POSITION].copy()
        for seq, point in targets.items():
            if seq not in arrived and np.linalg.norm(position - point) <= SETTINGS.radius_m:
                arrived[seq] = t
        t += STEP_S
    assert list(reported) == [1, 2, 3]  # the loiter without end is not reported
    assert reported[2] - arrived[2] >= 5.0 - STEP_S and reported[3] - arrived[3] >= 3.0 - STEP_S
    assert reported[2] - arrived[2] < 5.0 + 2.0 and reported[3] - arrived[3] < 3.0 + 2.0


def test_rtl_announces_no_mission_item() -> None:
    """The RTL mode's return is not a mission: no MISSION_ITEM_REACHED 0, no "Reached command #0", no "Mission
    complete" (main sent all three at touchdown)."""
    logic = ModeLogic(ModeSettings(waypoints=SETTINGS))
    assert logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and logic.arm(0.0, []) is None
    assert logic.takeoff(10.0, 0.0, np.zeros(3)) is None
    t, position = _follow(logic, 0.0, 20.0, np.zeros(3))
    logic.events.clear()
    assert logic.set_mode(Mode.RTL, t, position) is None
    t, position = _follow(logic, t, 400.0, position)
    assert not logic.armed and "Land complete, disarming" in texts(logic.events)
    assert logic.reached == []
    assert not any(text.startswith("Reached command") or text == "Mission complete" for text in texts(logic.events))


@pytest.mark.parametrize("restart", [False, True], ids=["MIS_RESTART=0", "MIS_RESTART=1"])
def test_auto_entered_again_resumes_at_the_item_it_left_unless_mis_restart(restart: bool) -> None:
    """LOITER while AUTO flies item 3 of the square, then AUTO again: with MIS_RESTART 0 (ArduPilot's default) it
    flies item 3 again and goes on, without flying items 1 and 2 again; with 1 it starts over from item 1. A list
    uploaded outside AUTO keeps the index, as AP_Mission does: AUTO resumes at the same sequence number of the new
    list, or at its first item when the list is shorter."""
    logic = ModeLogic(ModeSettings(waypoints=SETTINGS, mission_restart=restart), mission=SQUARE)
    assert logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and logic.arm(0.0, []) is None
    assert logic.set_mode(Mode.AUTO, 0.0, np.zeros(3)) is None
    t, position = 0.0, np.zeros(3)
    while logic.mission_current != 3:
        t, position = _follow(logic, t, t + STEP_S, position)
        assert t < 200.0
    t, position = _follow(logic, t, t + 2.0, position)  # on its way to item 3
    logic.reached.clear()
    assert logic.set_mode(Mode.LOITER, t, position) is None
    t, position = _follow(logic, t, t + 5.0, position)
    assert logic.set_mode(Mode.AUTO, t, position) is None
    assert logic.mission_current == (1 if restart else 3)
    expected_first = [1, 2, 3] if restart else [3, 4]
    while len(logic.reached) < len(expected_first):
        t, position = _follow(logic, t, t + STEP_S, position)
        assert t < 400.0 and logic.armed
    assert logic.reached == expected_first
    assert logic.set_mode(Mode.LOITER, t, position) is None
    left = logic.resume_seq
    logic.mission_changed(SQUARE)  # a new list as long: AUTO resumes at the same item
    assert logic.set_mode(Mode.AUTO, t, position) is None and logic.mission_current == (1 if restart else left)
    assert logic.set_mode(Mode.LOITER, t, position) is None
    logic.mission_changed(SQUARE[:2])  # shorter than where it was: from its first item
    assert logic.set_mode(Mode.AUTO, t, position) is None and logic.mission_current == 1


def test_nav_delay_spline_waypoints_roi_and_items_not_acted_on() -> None:
    """NAV_DELAY holds where the vehicle is for param1 s; NAV_SPLINE_WAYPOINT is flown as a straight leg to its
    point; after DO_SET_ROI_LOCATION the legs and holds aim the yaw at the point from where they start, until
    DO_SET_ROI_NONE; a camera item (DO_DIGICAM_CONTROL) is skipped with one STATUSTEXT, even when a DO_JUMP flies
    past it twice."""
    steps = (
        MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
        MissionStep(2, 203),  # DO_DIGICAM_CONTROL: no camera here
        MissionStep.from_params(3, NavCommand.DELAY, param1=4.0),
        MissionStep(4, NavCommand.DO_SET_ROI_LOCATION, (0.0, 40.0, 0.0)),
        MissionStep(5, NavCommand.SPLINE_WAYPOINT, (40.0, 0.0, 10.0)),
        MissionStep(6, NavCommand.DO_SET_ROI_NONE),
        MissionStep(7, NavCommand.WAYPOINT, (40.0, 20.0, 10.0)),
        MissionStep.from_params(8, NavCommand.DO_JUMP, param1=2, param2=1),
        MissionStep(9, NavCommand.LOITER_UNLIM, (N, N, N)),
    )
    times, setpoints, reached, events = _fly(MissionRunner(steps, SETTINGS), until_s=300.0)
    assert [e for e in events if "not acted on" in e] == ["Mission: command 203 (item 2) not acted on"]
    assert reached[:4] == [1, 3, 5, 7] and reached.count(3) == 2  # the jump flew the delay again
    # the delay: 4 s at the takeoff point, not moving
    position = setpoints[:, SETPOINT_POSITION]
    at_top = np.linalg.norm(position - [0.0, 0.0, 10.0], axis=1) < 1e-9
    assert times[at_top][-1] - times[at_top][0] == pytest.approx(4.0, abs=0.1)  # the takeoff's end, then 4 s
    # the spline waypoint's leg: straight from (0, 0) to (40, 0), yaw at the ROI (0, 40) from its start: +90°
    on_leg = (position[:, 0] > 1.0) & (position[:, 0] < 39.0) & (position[:, 1] < 1.0)
    assert np.any(on_leg) and np.all(np.abs(position[on_leg, 1]) < 1e-6)
    assert np.allclose(setpoints[on_leg, SETPOINT_YAW], math.pi / 2)
    # the hold at the spline waypoint aims from (40, 0): 135°; after DO_SET_ROI_NONE the next leg keeps that yaw
    next_leg = (position[:, 1] > 1.0) & (position[:, 1] < 19.0) & (times < 35.0)  # the first pass
    assert np.any(next_leg) and np.allclose(setpoints[next_leg, SETPOINT_YAW], 3 * math.pi / 4)


def test_a_list_uploaded_while_auto_flies_completes_the_item_flown_then_goes_on_from_the_next_index() -> None:
    """AP_Mission keeps its command index: mission A (north) flies item 3 when B (east) replaces it; item 3 of A is
    completed where A put it, then B's items from 4 on are flown (not A's, and not B's 1–3)."""
    north = tuple(MissionStep(i, NavCommand.WAYPOINT, (20.0 * i, 0.0, 10.0)) for i in range(2, 6))
    east = tuple(MissionStep(i, NavCommand.WAYPOINT, (0.0, -20.0 * i, 10.0)) for i in range(2, 6))
    takeoff = (MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),)
    logic = ModeLogic(ModeSettings(waypoints=SETTINGS), mission=takeoff + north)
    assert logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and logic.arm(0.0, []) is None
    assert logic.set_mode(Mode.AUTO, 0.0, np.zeros(3)) is None
    t, position = 0.0, np.zeros(3)
    while logic.mission_current != 3:
        t, position = _follow(logic, t, t + STEP_S, position)
        assert t < 200.0
    logic.mission_changed(takeoff + east + (MissionStep(6, NavCommand.LAND),))
    reached_at: dict[int, np.ndarray] = {}
    while logic.armed and t < 400.0:
        before = len(logic.reached)
        t, position = _follow(logic, t, t + STEP_S, position)
        for seq in logic.reached[before:]:
            reached_at[seq] = position.copy()
    assert logic.reached[-4:] == [3, 4, 5, 6]
    np.testing.assert_allclose(reached_at[3][:2], [60.0, 0.0], atol=SETTINGS.radius_m)  # A's item 3
    np.testing.assert_allclose(reached_at[4][:2], [0.0, -80.0], atol=SETTINGS.radius_m)  # then B's 4 and 5
    np.testing.assert_allclose(reached_at[5][:2], [0.0, -100.0], atol=SETTINGS.radius_m)
    assert not logic.armed and position[2] == pytest.approx(0.0, abs=0.05)  # B's landing


def _yaw_changes(times: np.ndarray, setpoints: np.ndarray) -> np.ndarray:
    return times[1:][np.abs(np.diff(setpoints[:, SETPOINT_YAW])) > 1e-6]


def test_condition_delay_and_distance_gate_the_do_commands_after_them_while_the_next_item_flies() -> None:
    """As AP_Mission: the DO commands after a navigation item run while the next one flies. CONDITION_DELAY 3 s holds
    the CONDITION_YAW after it until 3 s into the next leg; CONDITION_DISTANCE 10 m until the vehicle is within 10 m of
    that leg's end; a condition not met when its item completes drops the commands after it."""
    steps = (
        MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
        MissionStep.from_params(2, NavCommand.CONDITION_DELAY, param1=3.0),
        MissionStep.from_params(3, NavCommand.CONDITION_YAW, param1=90.0),
        MissionStep(4, NavCommand.WAYPOINT, (40.0, 0.0, 10.0)),  # 40 m: 10.5 s
        MissionStep.from_params(5, NavCommand.CONDITION_DISTANCE, param1=10.0),
        MissionStep.from_params(6, NavCommand.CONDITION_YAW, param1=180.0),
        MissionStep(7, NavCommand.WAYPOINT, (40.0, 40.0, 10.0)),
        MissionStep.from_params(8, NavCommand.CONDITION_DELAY, param1=60.0),
        MissionStep.from_params(9, NavCommand.CONDITION_YAW, param1=270.0),  # never: item 10 completes first
        MissionStep(10, NavCommand.WAYPOINT, (0.0, 40.0, 10.0)),
    )
    times, setpoints, reached, events = _fly(MissionRunner(steps, SETTINGS), until_s=120.0)
    assert reached == [1, 4, 7, 10] and "Mission complete" in events
    position = setpoints[:, SETPOINT_POSITION]
    leg_start = times[np.argmax(position[:, 0] > 1e-9)] - STEP_S  # the takeoff complete, the first leg begins
    changes = _yaw_changes(times, setpoints)
    assert len(changes) == 2  # the 270° never came
    assert changes[0] - leg_start == pytest.approx(3.0, abs=2 * STEP_S)
    assert setpoints[times >= changes[0], SETPOINT_YAW][0] == pytest.approx(-math.pi / 2)
    at_second = np.argmax(times >= changes[1])
    distance = np.linalg.norm(position[at_second - 1] - [40.0, 40.0, 10.0])
    assert 9.5 <= distance < 10.0  # within 10 m of item 7's point, not before
    assert setpoints[at_second, SETPOINT_YAW] == pytest.approx(-math.pi)


def test_loiter_turns_circles_its_point_the_given_turns_facing_the_centre() -> None:
    """NAV_LOITER_TURNS: a leg to the nearest point of the circle, param1 turns at the CIRCLE_RATE (lowered to keep
    R ω² within WPNAV_ACCEL), clockwise seen from above for a positive radius (counter-clockwise negative), the yaw
    facing the centre, then the next item."""
    for radius, sense in ((8.0, -1.0), (-8.0, 1.0)):
        steps = (
            MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
            MissionStep.from_params(2, NavCommand.LOITER_TURNS, (20.0, 0.0, 10.0), param1=2.0, param3=radius),
            MissionStep(3, NavCommand.WAYPOINT, (0.0, 0.0, 10.0)),
        )
        _, setpoints, reached, _ = _fly(MissionRunner(steps, SETTINGS), until_s=300.0)
        assert reached == [1, 2, 3]
        offset = setpoints[:, SETPOINT_POSITION] - [20.0, 0.0, 10.0]
        on_circle = np.abs(np.hypot(offset[:, 0], offset[:, 1]) - 8.0) < 1e-6
        angle = np.unwrap(np.arctan2(offset[on_circle, 1], offset[on_circle, 0]))
        assert sense * (angle[-1] - angle[0]) == pytest.approx(4.0 * math.pi, abs=1e-3)  # two turns, that way
        rate = np.abs(setpoints[on_circle, SETPOINT_YAW_RATE])
        expected = min(SETTINGS_CIRCLE_RATE, math.sqrt(SETTINGS.accel_m_s2 / 8.0))
        assert rate.max() == pytest.approx(expected, rel=1e-6)
        facing = np.arctan2(-offset[on_circle, 1], -offset[on_circle, 0])
        yaw = setpoints[on_circle, SETPOINT_YAW]
        assert np.allclose(np.cos(yaw - facing), 1.0, atol=1e-9)
        acceleration = np.linalg.norm(setpoints[on_circle][:, SETPOINT_ACCELERATION], axis=1)
        assert acceleration.max() <= SETTINGS.accel_m_s2 * 1.5  # centripetal and tangential together


SETTINGS_CIRCLE_RATE = WaypointSettings().circle_rate_rad_s


def test_auto_rtl_flies_the_landing_sequence_from_the_nearest_do_land_start_and_the_gcs_failsafe_uses_it() -> None:
    """Mode AUTO_RTL (27) jumps to the DO_LAND_START nearest the vehicle and flies on from there to its landing
    ("Landing sequence start"); without one it is refused with ArduPilot's words. FS_GCS_ENABLE 6 (Auto DO_LAND_START
    or RTL) takes AUTO_RTL when the mission has a landing sequence."""
    steps = (
        MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
        MissionStep(2, NavCommand.WAYPOINT, (60.0, 0.0, 10.0)),
        MissionStep(3, NavCommand.DO_LAND_START, (0.0, 0.0, 0.0)),
        MissionStep(4, NavCommand.WAYPOINT, (0.0, 5.0, 10.0)),
        MissionStep(5, NavCommand.LAND, (0.0, 5.0, 0.0)),
        MissionStep(6, NavCommand.DO_LAND_START, (60.0, 0.0, 0.0)),
        MissionStep(7, NavCommand.WAYPOINT, (60.0, 5.0, 10.0)),
        MissionStep(8, NavCommand.LAND, (60.0, 5.0, 0.0)),
    )
    logic = ModeLogic(ModeSettings(waypoints=SETTINGS), mission=SQUARE)
    assert logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and logic.arm(0.0, []) is None
    assert logic.takeoff(10.0, 0.0, np.zeros(3)) is None
    t, position = _follow(logic, 0.0, 15.0, np.zeros(3))
    refusal = logic.set_mode(Mode.AUTO_RTL, t, position)
    assert refusal is not None and refusal.text == "Mode change to AUTO RTL failed: No landing sequence found"
    logic.mission_changed(steps)
    assert logic.goto(np.array([50.0, 0.0, 10.0]), t) is None
    t, position = _follow(logic, t, t + 30.0, position)
    assert logic.set_mode(Mode.AUTO_RTL, t, position) is None and logic.mode == Mode.AUTO_RTL
    assert "Landing sequence start" in texts(logic.events) and logic.mission_current == 7
    t, position = _follow(logic, t, t + 200.0, position)
    assert not logic.armed and logic.reached[-2:] == [7, 8]
    np.testing.assert_allclose(position, [60.0, 5.0, 0.0], atol=0.05)

    failsafe = ModeLogic(
        ModeSettings(gcs_failsafe=GcsFailsafe.AUTO_DO_LAND_START_OR_RTL, waypoints=SETTINGS), mission=steps
    )
    assert failsafe.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and failsafe.arm(0.0, []) is None
    assert failsafe.takeoff(10.0, 0.0, np.zeros(3)) is None
    failsafe.update(5.0, np.array([0.0, 0.0, 5.0]), False, gcs_silent_s=10.0)
    assert failsafe.mode == Mode.AUTO_RTL and failsafe.mission_current == 4  # the start nearer home


_COMMANDS = [
    NavCommand.WAYPOINT,
    NavCommand.SPLINE_WAYPOINT,
    NavCommand.DELAY,
    NavCommand.LOITER_TIME,
    NavCommand.LOITER_TURNS,
    NavCommand.LAND,
    NavCommand.RETURN_TO_LAUNCH,
    NavCommand.CONDITION_DELAY,
    NavCommand.CONDITION_DISTANCE,
    NavCommand.CONDITION_YAW,
    NavCommand.DO_JUMP,
    NavCommand.DO_CHANGE_SPEED,
    NavCommand.DO_SET_ROI_LOCATION,
    NavCommand.DO_SET_ROI_NONE,
    NavCommand.DO_LAND_START,
    203,  # DO_DIGICAM_CONTROL: not acted on
]


def _mission_steps(draw) -> tuple[MissionStep, ...]:
    from hypothesis import strategies as st

    value = st.one_of(
        st.floats(allow_nan=True, allow_infinity=False, width=32),
        st.sampled_from([0.0, -1.0, 1.0, 1e6, -1e6, math.nan]),
    )
    coordinate = st.one_of(st.floats(-500.0, 500.0), st.just(math.nan))
    steps = [MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0))]
    for seq in range(2, draw(st.integers(2, 9))):
        command = draw(st.sampled_from(_COMMANDS))
        position = (draw(coordinate), draw(coordinate), draw(st.one_of(st.floats(0.0, 100.0), st.just(math.nan))))
        params = [draw(value) for _ in range(4)]
        if command == NavCommand.DO_JUMP:
            params[0] = float(draw(st.integers(0, 10)))
        steps.append(MissionStep.from_params(seq, command, position, *params))
    return tuple(steps)


def test_any_mission_flies_without_an_exception_or_a_non_finite_target() -> None:
    """Whatever items and params a ground station uploads (NaN, ±1e6, negative, any DO_JUMP target, in any order),
    the executor never raises and never hands the closed loop a non-finite target; with a hold or a leg it stays
    within reach of the items' points."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from tests.examples import examples

    @settings(max_examples=examples(100), deadline=None)
    @given(st.data())
    def check(data) -> None:
        steps = _mission_steps(data.draw)
        runner = MissionRunner(steps, SETTINGS)
        runner.start(0.0, hold(np.zeros(3), 0.0, 0.0))
        position = np.zeros(3)
        t = 0.0
        for _ in range(600):
            update = runner.update(t, position, on_ground=position[2] <= 0.0 and t > 1.0)
            setpoint = update.target.sample(t)
            assert np.all(np.isfinite(setpoint)), (steps, setpoint)
            if update.touched_down:
                break
            position = setpoint[SETPOINT_POSITION].copy()
            t += 0.5

    check()


def test_an_items_params_are_read_once_into_its_typed_content() -> None:
    """MissionStep.from_params is the one place param1..param4 are read: each not-set (NaN) param takes its
    default, and the executor reads only the typed content."""
    assert MissionStep.from_params(1, NavCommand.DO_JUMP, param1=N, param2=N).content == Jump(target_seq=-1, repeats=0)
    assert MissionStep.from_params(1, NavCommand.DO_JUMP, param1=4, param2=-1).content == Jump(4, -1)
    assert MissionStep.from_params(1, NavCommand.CONDITION_DISTANCE, param1=N).content == Within(metres=math.inf)
    assert MissionStep.from_params(1, NavCommand.CONDITION_DISTANCE, param1=-3.0).content == Within(metres=0.0)
    assert MissionStep.from_params(1, NavCommand.LOITER_TURNS, param1=2, param3=-15).content == Turns(2.0, 15.0, True)
    assert MissionStep.from_params(1, NavCommand.DELAY, param1=-1).content == Delay(seconds=0.0, time_of_day=True)
    assert MissionStep.from_params(1, NavCommand.WAYPOINT, param1=N).content == Hold(seconds=0.0)
    assert MissionStep.from_params(1, NavCommand.DO_CHANGE_SPEED, param1=N, param2=3.0).content == SpeedChange(0, 3.0)
    yaw = MissionStep.from_params(1, NavCommand.CONDITION_YAW, param1=30.0, param3=N, param4=1.0).content
    assert yaw == YawTo(heading_deg=30.0, direction=0.0, relative=True)
    assert MissionStep.from_params(1, 203, param1=5.0).content == NO_CONTENT  # a camera item: stored, not read
    # Without params, a step's content is what all-zero params say; a content of another command's type is refused.
    assert MissionStep(1, NavCommand.LOITER_TIME).content == Hold(seconds=0.0)
    with pytest.raises(ValueError, match="carries Jump"):
        MissionStep(1, NavCommand.DO_JUMP, content=Hold(seconds=1.0))


def test_the_registry_says_which_commands_are_flown() -> None:
    assert {c for c, spec in COMMANDS.items() if spec.navigation} == NAVIGATION
    assert NavCommand.WAYPOINT in NAVIGATION and NavCommand.DO_JUMP not in NAVIGATION
    assert set(COMMANDS) == set(NavCommand)  # every command the executor names has its entry


def test_a_leg_whose_climb_underflows_against_its_length_is_flown_at_its_speed() -> None:
    """Found by the property test above: a climb of 2e-309 m over a 9e14 m leg has a vertical share that underflows
    to 0; the leg is flown at its own speed, not divided by zero."""
    end = np.array([9.007199388958720e14, 0.0, 2.225073858507203e-309])
    assert leg_speed(np.zeros(3), end, 10.0, SETTINGS) == 10.0
    assert leg_speed(np.zeros(3), np.array([3.0, 0.0, 4.0]), 10.0, SETTINGS) == pytest.approx(
        SETTINGS.speed_up_m_s / 0.8
    )


def test_jump_tag_items_jump_to_the_first_tag_of_their_name_as_do_jump() -> None:
    """AP_Mission's jump tags (libraries/AP_Mission/AP_Mission.cpp, get_index_of_jump_tag): JUMP_TAG marks a
    place (done at once, never reported); DO_JUMP_TAG goes back to it param2 times, as DO_JUMP; a tag the mission
    does not have ends the mission there (AP_Mission finds no command to fly)."""
    steps = (
        MissionStep(1, NavCommand.WAYPOINT, (40.0, 0.0, 10.0)),
        MissionStep.from_params(2, NavCommand.JUMP_TAG, param1=7),
        MissionStep(3, NavCommand.WAYPOINT, (0.0, 0.0, 10.0)),
        MissionStep.from_params(4, NavCommand.DO_JUMP_TAG, param1=7, param2=1),
        MissionStep(5, NavCommand.WAYPOINT, (0.0, 40.0, 10.0)),
    )
    _, _, reached, events = _fly(MissionRunner(steps, SETTINGS), start_m=(0.0, 0.0, 10.0), until_s=200.0)
    assert reached == [1, 3, 3, 5] and "Mission complete" in events
    assert not any("not acted on" in e for e in events)
    untagged = (steps[0], MissionStep.from_params(2, NavCommand.DO_JUMP_TAG, param1=9, param2=1), steps[2])
    _, _, reached, events = _fly(MissionRunner(untagged, SETTINGS), start_m=(0.0, 0.0, 10.0), until_s=100.0)
    assert reached == [1] and "Mission complete" in events


def _track(logic: ModeLogic, t0: float, t1: float, position: np.ndarray) -> tuple[float, np.ndarray]:
    """As :func:`_follow`, the flown setpoint handed back to the logic (a stop brakes from it)."""
    t = t0
    while t < t1 and logic.armed:
        command = logic.update(t, position, position[2] <= 0.0, 0.0)
        if command.motors == Motors.FLYING:
            setpoint = command.target.sample(t)
            logic.track(setpoint)
            position = setpoint[SETPOINT_POSITION].copy()
        t += STEP_S
    return t, position


def test_pause_and_continue_brake_to_a_hold_and_fly_on_in_guided_and_auto() -> None:
    """DO_PAUSE_CONTINUE as ArduPilot Copter's handle_command_pause_continue (ArduCopter/GCS_Mavlink.cpp, ModeGuided
    and ModeAuto's pause/resume): GUIDED pauses its goto and resumes it to the same destination; AUTO
    pauses a leg (the item stays current) and resumes it from where it stopped; LOITER has no pause."""
    logic = ModeLogic(ModeSettings(waypoints=SETTINGS))
    refusal = logic.pause(False, 0.0)
    assert refusal is not None and refusal.text == "Pause: not available in LOITER"
    assert logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and logic.arm(0.0, []) is None
    assert logic.takeoff(10.0, 0.0, np.zeros(3)) is None
    t, position = _track(logic, 0.0, 10.0, np.zeros(3))
    assert logic.goto(np.array([80.0, 0.0, 10.0]), t) is None
    t, position = _track(logic, t, t + 6.0, position)
    assert logic.pause(False, t) is None
    t, stopped = _track(logic, t, t + 10.0, position)
    assert 10.0 < stopped[0] < 60.0  # braked well short of 80 m, then held
    t, again = _track(logic, t, t + 5.0, stopped)
    np.testing.assert_allclose(again, stopped)
    assert logic.pause(True, t) is None
    t, position = _track(logic, t, t + 40.0, again)
    np.testing.assert_allclose(position, [80.0, 0.0, 10.0], atol=1e-6)

    mission = (
        MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
        MissionStep(2, NavCommand.WAYPOINT, (60.0, 0.0, 10.0)),
        MissionStep(3, NavCommand.WAYPOINT, (60.0, 30.0, 10.0)),
    )
    auto = ModeLogic(ModeSettings(waypoints=SETTINGS), mission=mission)
    assert auto.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and auto.arm(0.0, []) is None
    assert auto.set_mode(Mode.AUTO, 0.0, np.zeros(3)) is None
    t, position = _track(auto, 0.0, 12.0, np.zeros(3))
    assert auto.mission_current == 2 and auto.pause(False, t) is None
    t, stopped = _track(auto, t, t + 20.0, position)
    assert stopped[0] < 55.0 and auto.mission_current == 2 and auto.reached == [1]
    assert auto.pause(True, t) is None
    t, position = _track(auto, t, t + 60.0, stopped)
    assert auto.reached == [1, 2, 3]
    np.testing.assert_allclose(position, [60.0, 30.0, 10.0], atol=1e-6)


def test_return_path_start_rejoins_the_path_after_its_marker_at_the_nearest_item() -> None:
    steps = (
        MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
        MissionStep(2, NavCommand.WAYPOINT, (60.0, 0.0, 10.0)),
        MissionStep(3, NavCommand.DO_RETURN_PATH_START),
        MissionStep(4, NavCommand.WAYPOINT, (10.0, 10.0, 10.0)),
        MissionStep(5, NavCommand.WAYPOINT, (50.0, 10.0, 10.0)),
        MissionStep(6, NavCommand.LAND, (0.0, 10.0, 0.0)),
    )
    logic = ModeLogic(ModeSettings(waypoints=SETTINGS), mission=steps[:2])
    assert logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and logic.arm(0.0, []) is None
    assert logic.takeoff(10.0, 0.0, np.zeros(3)) is None
    t, position = _track(logic, 0.0, 10.0, np.zeros(3))
    refusal = logic.return_path_start(t, position)
    assert refusal is not None and refusal.text == "Mode change to AUTO RTL failed: No return path found"
    logic.mission_changed(steps)
    assert logic.goto(np.array([55.0, 0.0, 10.0]), t) is None
    t, position = _track(logic, t, t + 30.0, position)
    assert logic.return_path_start(t, position) is None and logic.mode == Mode.AUTO_RTL
    assert logic.mission_current == 5 and "Return path start" in texts(logic.events)  # (50, 10) is the nearest
    t, position = _track(logic, t, t + 200.0, position)
    assert not logic.armed and logic.reached[-2:] == [5, 6]
    np.testing.assert_allclose(position, [0.0, 10.0, 0.0], atol=0.05)
    assert logic.set_mode(Mode.LOITER, t, position) is None
    refusal = logic.set_mode(Mode.AUTO_RTL, t, position)  # the mode itself still asks for a DO_LAND_START
    assert refusal is not None and refusal.text == "Mode change to AUTO RTL failed: No landing sequence found"


@pytest.mark.parametrize(
    ("start", "include_home", "limit_m", "lands_at"),
    [
        ((90.0, 0.0), True, 300.0, (100.0, 0.0)),  # the rally point is nearer
        ((10.0, 0.0), True, 300.0, (0.0, 0.0)),  # home is nearer and counts (RALLY_INCL_HOME 1, the default)
        ((10.0, 0.0), False, 300.0, (100.0, 0.0)),  # home does not count: the rally point, within the limit
        ((10.0, 0.0), False, 50.0, (0.0, 0.0)),  # beyond RALLY_LIMIT_KM while home is nearer: home
    ],
)
def test_rtl_returns_to_the_rally_point_ap_rally_would_choose(start, include_home, limit_m, lands_at) -> None:
    """AP_Rally's calc_best_rally_or_home_location (libraries/AP_Rally/AP_Rally.cpp) and autotest's RTL_TO_RALLY:
    the nearest rally point, home when nearer under RALLY_INCL_HOME or RALLY_LIMIT_KM."""
    logic = ModeLogic(ModeSettings(waypoints=SETTINGS, rally_include_home=include_home, rally_limit_m=limit_m))
    logic.rally_points_m = ((100.0, 0.0, 10.0), (-200.0, 0.0, 10.0))
    assert logic.set_mode(Mode.GUIDED, 0.0, np.zeros(3)) is None and logic.arm(0.0, []) is None
    assert logic.takeoff(10.0, 0.0, np.zeros(3)) is None
    t, position = _track(logic, 0.0, 10.0, np.zeros(3))
    assert logic.goto(np.array([*start, 10.0]), t) is None
    t, position = _track(logic, t, t + 40.0, position)
    assert logic.set_mode(Mode.RTL, t, position) is None
    t, position = _track(logic, t, t + 200.0, position)
    assert not logic.armed
    np.testing.assert_allclose(position, [*lands_at, 0.0], atol=0.05)


@pytest.mark.parametrize("behavior", [0, 1, 2, 3])
def test_wp_yaw_behavior_faces_the_next_waypoint_except_home_under_2(behavior: int) -> None:
    """WP_YAW_BEHAVIOR as ArduPilot's (ArduCopter/autoyaw.cpp; autotest's WPYawBehaviour1RTL, MissionRTLYawBehaviour):
    0 keeps the yaw; 1 and 3 face each leg's destination (a straight leg's course
    is its direction), the way home included; 2 the same except on the way home. A climb (no horizontal leg) keeps
    it."""
    steps = (
        MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
        MissionStep(2, NavCommand.WAYPOINT, (40.0, 0.0, 10.0)),
        MissionStep(3, NavCommand.WAYPOINT, (40.0, 40.0, 10.0)),
        MissionStep(4, NavCommand.RETURN_TO_LAUNCH),
    )
    settings = dataclasses.replace(SETTINGS, yaw_behavior=behavior)
    times, setpoints, reached, _ = _fly(MissionRunner(steps, settings), until_s=300.0)
    assert reached == [1, 2, 3, 4]
    yaw, positions = setpoints[:, SETPOINT_YAW], setpoints[:, SETPOINT_POSITION]
    on_leg_3 = np.linalg.norm(positions - [40.0, 20.0, 10.0], axis=1) < 0.5  # towards +Y: ψ = π/2
    going_home = np.linalg.norm(positions - [20.0, 20.0, 15.0], axis=1) < 0.5  # towards (0, 0): ψ = −3π/4
    assert on_leg_3.any() and going_home.any()
    assert yaw[on_leg_3] == pytest.approx(0.0 if behavior == 0 else math.pi / 2)
    home = {0: 0.0, 1: -0.75 * math.pi, 2: math.pi / 2, 3: -0.75 * math.pi}[behavior]
    assert yaw[going_home] == pytest.approx(home)
    assert yaw[times < 4.0] == pytest.approx(0.0)  # the takeoff's climb keeps it
