"""GUIDED and AUTO details as ArduPilot Copter 4.6 flies them (its autotest's DO_CHANGE_SPEED_in_guided, WP_SPEED,
GuidedYawRate), over MAVLink in process: DO_CHANGE_SPEED and a WPNAV_SPEED change act on the leg being flown;
CONDITION_YAW turns at its rate (param2; 0: ATC_SLEW_YAW's 60 °/s); a target 5° away is flown towards within the
envelope (an enabled fence still refuses it); AUTO entered again after an RTL keeps to WPNAV_SPEED."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from sitl.physics import ROTATION
from tests.sitl.inprocess import HOME, InProcessVehicle
from tests.sitl.test_auto_rtl import _upload

M = mavlink2
RELATIVE = M.MAV_FRAME_GLOBAL_RELATIVE_ALT
GUIDED, AUTO, RTL = 4, 3, 6


def _ground_speeds(vehicle: InProcessVehicle, seconds: float) -> np.ndarray:
    """The true horizontal speed [m/s] every 0.1 s for ``seconds``."""
    speeds = []
    for _ in range(round(seconds / 0.1)):
        vehicle.run(0.1)
        speeds.append(float(np.hypot(*vehicle.velocity_m_s[:2])))
    return np.array(speeds)


def _yaw_rad(vehicle: InProcessVehicle) -> float:
    """The true yaw (seed ψ) [rad]."""
    return float(frames.euler_from_rotation(vehicle.process.vehicle.state[ROTATION].reshape(3, 3))[2])


def _fly_auto(vehicle: InProcessVehicle, items: list) -> None:
    """Upload ``items`` (after home), wait for the pre-arm checks, AUTO and arm: the mission flies at once
    (AUTO_OPTIONS 3)."""
    assert _upload(vehicle, items) == M.MAV_MISSION_ACCEPTED
    while vehicle.process.prearm_failures():
        vehicle.run(0.5)
    assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO) == 0
    assert vehicle.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == 0


def test_do_change_speed_changes_the_goto_being_flown() -> None:
    """DO_CHANGE_SPEED_in_guided: a goto 2 km north, then 2, 10 and 4 m/s asked in turn, each held within ±0.2 m/s
    (this vehicle kept flying the leg at WPNAV_SPEED before: 9.94 m/s when 2 were asked)."""
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(5.0)
        lat, lon = frames.global_from_local(HOME.lat_deg, HOME.lon_deg, 2000.0, 0.0)
        assert vehicle.command(M.MAV_CMD_DO_REPOSITION, -1, 0, 0, math.nan, lat, lon, HOME.alt_m + 5.0) == 0
        vehicle.run(5.0)
        for speed in (2.0, 10.0, 4.0):
            assert vehicle.command(M.MAV_CMD_DO_CHANGE_SPEED, 1, speed, -1, 0) == M.MAV_RESULT_ACCEPTED
            vehicle.run(8.0)  # the envelope takes it there at WPNAV_ACCEL
            assert _ground_speeds(vehicle, 4.0) == pytest.approx(speed, abs=0.2)
    finally:
        vehicle.close()


def test_a_wpnav_speed_change_acts_on_the_auto_leg_being_flown() -> None:
    """autotest's WP_SPEED: WPNAV_SPEED set while AUTO flies a long leg changes that leg's speed, as AC_WPNav takes
    it."""
    vehicle = InProcessVehicle.start(AUTO_OPTIONS=3)
    try:
        items = [
            (M.MAV_CMD_NAV_TAKEOFF, RELATIVE, 0.0, 0.0, 10.0),
            (M.MAV_CMD_NAV_WAYPOINT, RELATIVE, 2000.0, 0.0, 10.0),
        ]
        _fly_auto(vehicle, items)
        vehicle.run(20.0)
        assert _ground_speeds(vehicle, 3.0) == pytest.approx(10.0, abs=0.2)  # WPNAV_SPEED's 1000 cm/s
        for speed in (7.0, 11.0):
            vehicle.send(M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", speed * 100.0, M.MAV_PARAM_TYPE_REAL32))
            vehicle.run(8.0)
            assert _ground_speeds(vehicle, 4.0) == pytest.approx(speed, abs=0.2)
        assert vehicle.process.modes.mission_current == 2
    finally:
        vehicle.close()


def test_auto_entered_again_after_rtl_keeps_to_wpnav_speed() -> None:
    """An RTL that flies home at WPNAV_SPEED (RTL_ALT below the mission's altitude), then AUTO again: the resumed leg
    turns the vehicle round within WPNAV_SPEED (an overshoot of 13 % was reported)."""
    vehicle = InProcessVehicle.start(AUTO_OPTIONS=3, RTL_ALT=500)
    try:
        items = [
            (M.MAV_CMD_NAV_TAKEOFF, RELATIVE, 0.0, 0.0, 10.0),
            (M.MAV_CMD_NAV_WAYPOINT, RELATIVE, 300.0, 0.0, 10.0),
            (M.MAV_CMD_NAV_WAYPOINT, RELATIVE, 300.0, 300.0, 10.0),
        ]
        _fly_auto(vehicle, items)
        vehicle.run(25.0)
        assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, RTL) == 0
        assert _ground_speeds(vehicle, 12.0).max() == pytest.approx(10.0, abs=0.2)  # home, at WPNAV_SPEED
        assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, AUTO) == 0
        assert _ground_speeds(vehicle, 30.0).max() <= 10.0 * 1.02
    finally:
        vehicle.close()


def test_condition_yaw_turns_at_its_rate() -> None:
    """CONDITION_YAW's param2 [deg/s]: 90° clockwise at 30 °/s takes 3 s; GuidedYawRate: relative 60° turns sent at
    1 Hz and at 10 Hz (param2 0: ATC_SLEW_YAW's 60 °/s) both turn the vehicle at 60 °/s, not faster when sent faster."""
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(5.0)
        start = _yaw_rad(vehicle)
        assert vehicle.command(M.MAV_CMD_CONDITION_YAW, 90, 30, 1, 0) == M.MAV_RESULT_ACCEPTED
        vehicle.run(1.5)
        assert start - _yaw_rad(vehicle) == pytest.approx(math.radians(45.0), abs=math.radians(4.0))  # clockwise: ψ↓
        vehicle.run(3.0)
        assert start - _yaw_rad(vehicle) == pytest.approx(math.radians(90.0), abs=math.radians(2.0))
        rates = {}
        for every_s in (1.0, 0.1):
            turned, last = 0.0, _yaw_rad(vehicle)
            for step in range(round(10.0 / 0.1)):
                if step % round(every_s / 0.1) == 0:
                    vehicle.command(M.MAV_CMD_CONDITION_YAW, 60, 0, 1, 1)
                vehicle.run(0.1)
                now = _yaw_rad(vehicle)
                turned += frames.wrap_angle(last - now)
                last = now
            rates[every_s] = math.degrees(turned) / 10.0
        assert rates[1.0] == pytest.approx(60.0, rel=0.05) and rates[0.1] == pytest.approx(60.0, rel=0.05)
    finally:
        vehicle.close()


def _global_target(vehicle: InProcessVehicle, lat_deg: float, lon_deg: float, alt_m: float) -> None:
    frame, mask = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b110111111000  # position only
    lat, lon = int(lat_deg * 1e7), int(lon_deg * 1e7)
    zeros = [0] * 8
    vehicle.send(M.MAVLink_set_position_target_global_int_message(0, 1, 1, frame, mask, lat, lon, alt_m, *zeros))


@pytest.mark.parametrize("fenced", [False, True])
def test_a_target_five_degrees_away_is_flown_towards_within_the_envelope(fenced: bool) -> None:
    vehicle = InProcessVehicle.start(FENCE_ENABLE=int(fenced))
    try:
        vehicle.take_off(5.0)
        vehicle.drain()
        first = len(vehicle.received)
        _global_target(vehicle, HOME.lat_deg + 5.0, HOME.lon_deg, 5.0)
        speeds = _ground_speeds(vehicle, 15.0)
        texts = [m.text for m in vehicle.received[first:] if m.get_type() == "STATUSTEXT"]
        if fenced:  # outside FENCE_RADIUS: refused, held where it was
            assert any("outside the fence" in t for t in texts) and speeds.max() < 0.2
        else:
            assert not any("refused" in t for t in texts)
            assert speeds[-30:] == pytest.approx(10.0, abs=0.2) and speeds.max() <= 10.2  # WPNAV_SPEED
            assert vehicle.velocity_m_s[0] > 9.8  # north
    finally:
        vehicle.close()


@pytest.mark.parametrize("hz", [2.0, 0.5, 7.0])
def test_a_message_interval_is_kept_as_autotest_measures_it(hz: float) -> None:
    """vehicle_test_suite's measure_message_rate: messages counted between SYSTEM_TIME instants 10 s of vehicle time
    apart, rounded. A 2 Hz VFR_HUD was reported at 2.55 Hz; 20 or 21 messages per 10 s is what the stream sends."""
    vehicle = InProcessVehicle.start()
    try:
        assert vehicle.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_VFR_HUD, 1e6 / hz) == 0
        vehicle.run(1.0)
        first = len(vehicle.received)
        vehicle.run(12.0)
        window = vehicle.received[first:]
        times = [i for i, m in enumerate(window) if m.get_type() == "SYSTEM_TIME"]
        start = times[0]
        end = next(i for i in times if window[i].time_boot_ms - window[start].time_boot_ms >= 10_000)
        counted = sum(m.get_type() == "VFR_HUD" for m in window[start:end])
        seconds = (window[end].time_boot_ms - window[start].time_boot_ms) / 1000.0
        assert round(counted / seconds) == round(hz) and abs(counted - hz * seconds) <= 1.0
    finally:
        vehicle.close()


def test_a_wpnav_speed_up_change_acts_on_the_climb_being_flown() -> None:
    """autotest's WP_SPEED_UP: AUTO climbing a long leg at WPNAV_SPEED_UP; a new WPNAV_SPEED_UP is the climb rate from
    then on."""
    vehicle = InProcessVehicle.start(AUTO_OPTIONS=3)
    try:
        items = [(M.MAV_CMD_NAV_TAKEOFF, RELATIVE, 0.0, 0.0, 5.0), (M.MAV_CMD_NAV_WAYPOINT, RELATIVE, 0.0, 0.0, 300.0)]
        _fly_auto(vehicle, items)
        vehicle.run(12.0)
        for speed in (2.5, 1.5, 4.0):
            if speed != 2.5:  # WPNAV_SPEED_UP's default first
                vehicle.send(
                    M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED_UP", speed * 100.0, M.MAV_PARAM_TYPE_REAL32)
                )
                vehicle.run(6.0)
            climb = []
            for _ in range(30):
                vehicle.run(0.1)
                climb.append(vehicle.velocity_m_s[2])
            assert np.array(climb) == pytest.approx(speed, abs=0.1)
    finally:
        vehicle.close()


def test_a_wpnav_speed_dn_change_acts_on_the_descent_being_flown() -> None:
    """autotest's WP_SPEED_DN: AUTO descending a long leg at WPNAV_SPEED_DN; a new WPNAV_SPEED_DN is the descent rate
    from then on."""
    vehicle = InProcessVehicle.start(AUTO_OPTIONS=3, WPNAV_SPEED_UP=500)
    try:
        items = [(M.MAV_CMD_NAV_TAKEOFF, RELATIVE, 0.0, 0.0, 120.0), (M.MAV_CMD_NAV_WAYPOINT, RELATIVE, 0.0, 0.0, 5.0)]
        _fly_auto(vehicle, items)
        while vehicle.process.modes.mission_current != 2:  # the climb to 120 m done: the descent's leg
            vehicle.run(0.5)
            assert vehicle.time_s < 120.0
        vehicle.run(6.0)
        for speed in (1.5, 1.0, 2.5):
            if speed != 1.5:  # WPNAV_SPEED_DN's default first
                vehicle.send(
                    M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED_DN", speed * 100.0, M.MAV_PARAM_TYPE_REAL32)
                )
                vehicle.run(5.0)
            sink = []
            for _ in range(20):
                vehicle.run(0.1)
                sink.append(-vehicle.velocity_m_s[2])
            assert np.array(sink) == pytest.approx(speed, abs=0.1)
    finally:
        vehicle.close()
