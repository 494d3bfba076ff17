"""The mission executor (autopilot.mission) and AUTO / RTL in the mode logic, flown by a vehicle that is exactly where
its target says: the sequence of items, the limits of the legs, DO commands, RTL; no physics, no socket."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.events import Severity, not_now, texts
from autopilot.mission import MissionRunner, MissionStep, NavCommand, WaypointSettings
from autopilot.modes import Mode, ModeLogic, Motors
from autopilot.references import Reference
from autopilot.setpoint import SETPOINT_ACCELERATION, SETPOINT_POSITION, SETPOINT_VELOCITY, SETPOINT_YAW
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
    MissionStep(3, NavCommand.WAYPOINT, (40.0, 40.0, 10.0), param1=2.0),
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
        MissionStep(2, NavCommand.DO_CHANGE_SPEED, param2=2.0),
        MissionStep(3, NavCommand.WAYPOINT, (0.0, 0.0, 10.0)),
        MissionStep(4, NavCommand.DO_JUMP, param1=1, param2=2),
        MissionStep(5, NavCommand.LOITER_TIME, (N, N, N), param1=3.0),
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
        MissionStep(1, NavCommand.CONDITION_YAW, param1=90.0),
        MissionStep(2, NavCommand.WAYPOINT, (N, N, 12.0)),
        MissionStep(3, NavCommand.CONDITION_YAW, param1=30.0, param3=-1.0, param4=1.0),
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
    logic = ModeLogic(gcs_failsafe=False, waypoints=SETTINGS)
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
        MissionStep(2, NavCommand.LOITER_TIME, (20.0, 0.0, 10.0), param1=5.0),
        MissionStep(3, NavCommand.WAYPOINT, (20.0, 20.0, 10.0), param1=3.0),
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
    logic = ModeLogic(gcs_failsafe=False, waypoints=SETTINGS)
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
    flies item 3 again and goes on, without flying items 1 and 2 again; with 1 it starts over from item 1. With a
    list uploaded outside AUTO it starts from the list's first item either way."""
    logic = ModeLogic(gcs_failsafe=False, waypoints=SETTINGS, mission=SQUARE, mission_restart=restart)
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
    logic.mission_changed(SQUARE)  # a new list uploaded outside AUTO: from its first item
    assert logic.set_mode(Mode.AUTO, t, position) is None and logic.mission_current == 1


def test_nav_delay_spline_waypoints_roi_and_items_not_acted_on() -> None:
    """NAV_DELAY holds where the vehicle is for param1 s; NAV_SPLINE_WAYPOINT is flown as a straight leg to its
    point; after DO_SET_ROI_LOCATION the legs and holds aim the yaw at the point from where they start, until
    DO_SET_ROI_NONE; a camera item (DO_DIGICAM_CONTROL) is skipped with one STATUSTEXT, even when a DO_JUMP flies
    past it twice."""
    steps = (
        MissionStep(1, NavCommand.TAKEOFF, (N, N, 10.0)),
        MissionStep(2, 203),  # DO_DIGICAM_CONTROL: no camera here
        MissionStep(3, NavCommand.DELAY, param1=4.0),
        MissionStep(4, NavCommand.DO_SET_ROI_LOCATION, (0.0, 40.0, 0.0)),
        MissionStep(5, NavCommand.SPLINE_WAYPOINT, (40.0, 0.0, 10.0)),
        MissionStep(6, NavCommand.DO_SET_ROI_NONE),
        MissionStep(7, NavCommand.WAYPOINT, (40.0, 20.0, 10.0)),
        MissionStep(8, NavCommand.DO_JUMP, param1=2, param2=1),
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
