"""A vehicle safe at its edges, in process (the real vehicle process and link on 127.0.0.1, stepped by the test):
nothing a client sends ends the process, every GUIDED target is flown inside the envelope, landings and crashes are
detected, and the fence refuses what lies outside it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from autopilot.modes import Mode
from autopilot.navigation import NAV
from sitl.mavlink.fields import FLOAT32_MAX, INTEGER_RANGES, clamped
from sitl.mavlink.telemetry import ENCODERS, encode
from sitl.mavlink.view import ControlView, NavigationView, Pose, Rotors, StatusView, TargetView, VehicleView
from sitl.physics import ROTATION
from tests.examples import examples
from tests.sitl.inprocess import HOME, InProcessVehicle, M

POSITION_ONLY = 0x0DF8
VELOCITY_ONLY = 0x0DC7
SPEED_M_S = 10.0  # WPNAV_SPEED's default


@pytest.fixture
def vehicle():
    v = InProcessVehicle.start()
    yield v
    v.close()


def _local_target(
    v: InProcessVehicle,
    mask: int,
    north: float = 0.0,
    east: float = 0.0,
    down: float = 0.0,
    vn: float = 0.0,
    ve: float = 0.0,
    vd: float = 0.0,
) -> None:
    v.send(
        M.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, north, east, down, vn, ve, vd, 0, 0, 0, 0, 0
        )
    )


def _lean_rad(v: InProcessVehicle) -> float:
    return math.acos(min(1.0, v.process.vehicle.state[ROTATION].reshape(3, 3)[2, 2]))


def _statustexts(v: InProcessVehicle) -> list[str]:
    v.drain()
    return [m.text for m in v.received if m.get_type() == "STATUSTEXT"]


# --- nothing a client sends ends the process ------------------------------------------------------------------------

_EXTREME = st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.sampled_from([1e7, -1e7, 1e30, -1e30]))


@settings(max_examples=examples(60), deadline=None)
@given(
    position=st.lists(_EXTREME, min_size=3, max_size=3),
    velocity=st.lists(_EXTREME, min_size=3, max_size=3),
    rotor=_EXTREME,
    target=st.lists(_EXTREME, min_size=9, max_size=9),
)
def test_every_encoder_packs_a_vehicle_anywhere(position, velocity, rotor, target) -> None:
    """A vehicle 10⁷ m away at 10³⁰ m/s (an EKF that diverged) still reports: each value saturates to its field."""
    pose = Pose(np.array(position), np.array(velocity), np.eye(3), np.zeros(3))
    target = TargetView(*(np.array(target[k : k + 3]) for k in (0, 3, 6)))  # position, velocity, acceleration
    view = VehicleView(
        time_s=12.0,
        wall_unix_us=1_700_000_000_000_000,
        pose=pose,
        truth=pose,
        rotors=Rotors(np.full(4, rotor), 800.0, np.zeros(4)),
        control=ControlView(np.zeros(3), 0.9, 0.25, target),
        status=StatusView(Mode.GUIDED, armed=True, flying=True, prearm_ok=True, system_id=1, achieved_speedup=10.0),
        home=HOME,
        navigation=NavigationView(measurement=np.zeros(_measurement_size())),
    )
    mav = M.MAVLink(None, srcSystem=1, srcComponent=1)
    for message_id in ENCODERS:
        for message in encode(message_id, view):
            try:
                message.pack(mav)
            except Exception:  # the link saturates and packs again
                clamped(message).pack(mav)
            for name, kind in zip(message.fieldnames, message.fieldtypes):
                value = getattr(message, name)
                for x in value if isinstance(value, (list, tuple)) else [value]:
                    if kind in INTEGER_RANGES:
                        assert INTEGER_RANGES[kind][0] <= x <= INTEGER_RANGES[kind][1]
                    elif kind == "float" and math.isfinite(x):
                        assert abs(x) <= FLOAT32_MAX * (1 + 1e-7)  # packed as float32 (rounded to it)


def _measurement_size() -> int:
    from autopilot.estimator import MEAS_SIZE

    return MEAS_SIZE


def test_a_home_far_away_is_refused_and_the_vehicle_flies_on(vehicle) -> None:
    """DO_SET_HOME at 10⁷ m altitude used to be ACCEPTED and end the process 5 s later (HOME_POSITION's int32)."""
    before = vehicle.process.modes.home_m.copy()
    result = vehicle.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, HOME.lat_deg, HOME.lon_deg, 1e7)
    assert result == M.MAV_RESULT_FAILED
    assert vehicle.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, 91.0, HOME.lon_deg, 40.0) == M.MAV_RESULT_DENIED
    assert vehicle.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, HOME.lat_deg, math.nan, 40.0) == M.MAV_RESULT_DENIED
    np.testing.assert_array_equal(vehicle.process.modes.home_m, before)
    vehicle.run(6.0)
    vehicle.drain()
    homes = [m for m in vehicle.received if m.get_type() == "HOME_POSITION"]
    assert homes and homes[-1].altitude == pytest.approx(HOME.alt_m * 1000, abs=1)
    assert not vehicle.process.outbox.faults_reported
    accepted = vehicle.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, HOME.lat_deg + 0.001, HOME.lon_deg, 45.0)
    assert accepted == M.MAV_RESULT_ACCEPTED and vehicle.process.modes.home_m[2] == pytest.approx(5.0)


# --- the envelope ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("north_m", "down_m"), [(60.0, 0.0), (120.0, 5.0), (300.0, 0.0)])
def test_position_steps_are_flown_at_wpnav_speed_without_overshoot(vehicle, north_m: float, down_m: float) -> None:
    """A position-only target far away: peak speed within 10 % of WPNAV_SPEED and at most 1 m past the target
    (main flew 60 m at 21.9 m/s with 6.6–10.5 m of overshoot; 300 m at 54.5 m/s; 120 m and 5 m down flipped it)."""
    vehicle.take_off(15.0)
    start = vehicle.position_m
    _local_target(vehicle, POSITION_ONLY, start[0] + north_m, -start[1], -(start[2] - down_m))
    peak_speed = furthest = peak_lean = 0.0
    for _ in range(int(10 * (north_m / SPEED_M_S + 30.0))):
        vehicle.run(0.1)
        peak_speed = max(peak_speed, float(np.hypot(*vehicle.velocity_m_s[0:2])))
        furthest = max(furthest, vehicle.position_m[0] - start[0])
        peak_lean = max(peak_lean, _lean_rad(vehicle))
    assert 0.9 * SPEED_M_S <= peak_speed <= 1.1 * SPEED_M_S
    assert furthest - north_m <= 1.0
    np.testing.assert_allclose(vehicle.position_m - start, [north_m, 0.0, -down_m], atol=0.05)
    assert peak_lean < math.radians(30.0)


def test_a_far_target_right_after_rtl_to_guided_is_flown_level(vehicle) -> None:
    """Main flipped (roll 136–156°) on a 150 m target sent right after RTL → GUIDED: entered in flight, GUIDED brakes
    within the envelope from the setpoint being flown, and the target is then flown inside it."""
    vehicle.take_off(10.0)
    _local_target(vehicle, VELOCITY_ONLY, vn=8.0)
    vehicle.run(6.0)
    assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6) == M.MAV_RESULT_ACCEPTED
    vehicle.run(3.0)
    assert vehicle.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4) == M.MAV_RESULT_ACCEPTED
    here = vehicle.position_m
    _local_target(vehicle, POSITION_ONLY, here[0] + 150.0, -here[1], -here[2])
    peak_lean = peak_speed = 0.0
    for _ in range(400):
        vehicle.run(0.1)
        peak_lean = max(peak_lean, _lean_rad(vehicle))
        peak_speed = max(peak_speed, float(np.hypot(*vehicle.velocity_m_s[0:2])))
    assert peak_lean < math.radians(30.0) and peak_speed <= 1.1 * SPEED_M_S
    np.testing.assert_allclose(vehicle.position_m[0], here[0] + 150.0, atol=0.05)


def test_a_400_m_s_velocity_target_is_shaped_and_stops_from_where_it_is(vehicle) -> None:
    """vx = 400 m/s streamed at 10 Hz for 8 s, then silence: flown at WPNAV_SPEED, and at GUID_TIMEOUT the vehicle
    stops from where it is (main flew on to where the propagated target had got, 300 m away)."""
    vehicle.take_off(10.0)
    start = vehicle.position_m
    peak = 0.0
    for _ in range(80):
        _local_target(vehicle, VELOCITY_ONLY, vn=400.0)
        vehicle.run(0.1)
        peak = max(peak, float(np.hypot(*vehicle.velocity_m_s[0:2])))
    at_silence = vehicle.position_m
    vehicle.run(20.0)
    assert peak <= 1.1 * SPEED_M_S
    assert "GUIDED: target not renewed for 3 s, holding" in _statustexts(vehicle)
    travelled = vehicle.position_m[0] - at_silence[0]
    # 3 s more at 10 m/s, then braking at A_b = 1.25 m/s² (40 m): the stop is where the flown setpoint could stop
    assert 30.0 < travelled < 80.0 and np.linalg.norm(vehicle.velocity_m_s) < 0.05
    assert vehicle.position_m[0] - start[0] < 200.0
    assert not vehicle.process.outbox.faults_reported


def test_a_force_target_with_an_acceleration_stops_the_vehicle(vehicle) -> None:
    """ArduPilot: "Force inputs are not supported": the vehicle stops and holds."""
    vehicle.take_off(10.0)
    _local_target(vehicle, VELOCITY_ONLY, vn=5.0)
    vehicle.run(4.0)
    assert vehicle.velocity_m_s[0] > 4.0
    vehicle.send(
        M.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0x0E00, 0, 0, 0, 0, 0, 0, 5.0, 0, 0, 0, 0
        )
    )
    vehicle.run(15.0)
    assert np.linalg.norm(vehicle.velocity_m_s) < 0.05


# --- land detector and crash check ----------------------------------------------------------------------------------


def test_a_guided_target_on_the_ground_lands_and_disarms_after_disarm_delay() -> None:
    """A target at z = 0 from a 5 m hover: the descent is WPNAV_SPEED_DN, touchdown is detected (ON_GROUND, rotors
    at idle) and the vehicle disarms DISARM_DELAY later (main sat armed in GUIDED, IN_AIR, for more than 180 s)."""
    vehicle = InProcessVehicle.start(DISARM_DELAY=5.0)
    try:
        vehicle.take_off(5.0)
        _local_target(vehicle, POSITION_ONLY, 0.0, 0.0, 0.0)
        descent = 0.0
        while not vehicle.process.modes.landed:
            vehicle.run(0.1)
            descent = max(descent, -vehicle.velocity_m_s[2])
            assert vehicle.time_s < 60.0, "no touchdown"
        landed_at = vehicle.time_s
        assert descent <= 1.5 * 1.05 and vehicle.process.modes.armed
        first = len(vehicle.received)
        vehicle.run(1.5)
        states = [m.landed_state for m in vehicle.received[first:] if m.get_type() == "EXTENDED_SYS_STATE"]
        assert states and states[-1] == M.MAV_LANDED_STATE_ON_GROUND
        while vehicle.process.modes.armed:
            vehicle.run(0.1)
            assert vehicle.time_s - landed_at < 10.0
        assert vehicle.time_s - landed_at == pytest.approx(5.0, abs=0.2)
        assert "Disarming: landed" in _statustexts(vehicle)
    finally:
        vehicle.close()


def test_a_failed_motor_is_a_crash_that_disarms() -> None:
    """Rotor 1 at 10 % thrust in a hover: the vehicle cannot hold its attitude and the crash check disarms it
    ("Crash: Disarming", ArduPilot's: attitude error above 30° for 2 s, or the impact)."""
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(20.0)
        assert vehicle.process.set_parameter("SIM_ENGINE_FAIL", 1) is None
        assert vehicle.process.set_parameter("SIM_ENGINE_MUL", 0.1) is None
        while vehicle.process.modes.armed:
            vehicle.run(0.1)
            assert vehicle.time_s < 120.0, "the crash check never fired"
        assert any(text.startswith("Crash: Disarming") for text in _statustexts(vehicle))
    finally:
        vehicle.close()


def test_after_a_crash_the_filter_holds_the_ground() -> None:
    """On the EKF, a motor cut at 20 m: the tumble wrecks the filter's attitude and every correction is then gated
    out (main's estimate ran away to tens of km under the ground). Disarmed at rest on the ground, the filter is
    re-aligned: zero velocity, the ground height, within its sigmas of the truth."""
    vehicle = InProcessVehicle.start(nav="ekf")
    try:
        vehicle.take_off(20.0)
        assert vehicle.process.set_parameter("SIM_ENGINE_FAIL", 1) is None
        assert vehicle.process.set_parameter("SIM_ENGINE_MUL", 0.0) is None
        while vehicle.process.modes.armed or not vehicle.process.on_ground:
            vehicle.run(0.1)
            assert vehicle.time_s < 120.0
        vehicle.run(30.0)
        nav = vehicle.process.vehicle.navigation
        position, velocity = nav[NAV.position.slice], nav[NAV.velocity.slice]
        assert np.linalg.norm(velocity) < 0.2
        assert abs(position[2]) < 0.5 and np.linalg.norm(position - vehicle.position_m) < 1.5
        assert "EKF: re-aligned at rest on the ground" in _statustexts(vehicle)
    finally:
        vehicle.close()


# --- the fence ------------------------------------------------------------------------------------------------------


def test_targets_outside_an_enabled_fence_are_refused() -> None:
    """With a 30 m circular fence: a position target and a DO_REPOSITION 60 m away are refused (ArduPilot's
    set_destination), the vehicle holds; a velocity target that crosses it is bounded by the stopping distance."""
    vehicle = InProcessVehicle.start(FENCE_ENABLE=1, FENCE_TYPE=2, FENCE_RADIUS=30.0, FENCE_ACTION=1)
    try:
        vehicle.take_off(10.0)
        _local_target(vehicle, POSITION_ONLY, 60.0, 0.0, -10.0)
        vehicle.run(10.0)
        assert "target refused: outside the fence" in _statustexts(vehicle)
        assert np.hypot(*vehicle.position_m[0:2]) < 0.5
        lat, lon = HOME.to_global(60.0, 0.0)
        assert (
            vehicle.command(
                M.MAV_CMD_DO_REPOSITION,
                -1,
                M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
                0,
                math.nan,
                lat,
                lon,
                HOME.alt_m + 10.0,
            )
            == M.MAV_RESULT_FAILED
        )
        furthest = 0.0
        for _ in range(300):
            _local_target(vehicle, VELOCITY_ONLY, vn=SPEED_M_S * 2)
            vehicle.run(0.1)
            furthest = max(furthest, float(np.hypot(*vehicle.position_m[0:2])))
        stopping = SPEED_M_S**2 / (2 * 0.5 * 2.5)  # at the shaped speed, braking at A_b (the RTL hold)
        assert furthest <= 30.0 + stopping + 2.0
        assert vehicle.process.modes.mode == Mode.RTL
    finally:
        vehicle.close()


# --- property: no message can kill the vehicle ----------------------------------------------------------------------


def _field_values(message_type) -> st.SearchStrategy:
    """Every field of ``message_type`` over its whole range (NaN and infinities in floats)."""
    fields = []
    lengths = dict(zip(message_type.ordered_fieldnames, message_type.array_lengths))  # in wire order
    for name, kind in zip(message_type.fieldnames, message_type.fieldtypes):
        length = lengths[name]
        if kind in INTEGER_RANGES:
            value = st.integers(*INTEGER_RANGES[kind])
        elif kind == "char":
            value = st.binary(max_size=length or 1)
        else:
            value = st.floats(width=32) if kind == "float" else st.floats()
        if length and kind != "char":
            value = st.lists(value, min_size=length, max_size=length)
        fields.append(st.tuples(st.just(name), value))
    return st.tuples(*fields).map(dict)


def _commands() -> st.SearchStrategy:
    from sitl.mavlink.commands import COMMANDS

    params = st.lists(st.one_of(st.floats(width=32), st.sampled_from([0.0, 1.0, -1.0, 1e7])), min_size=7, max_size=7)
    return st.tuples(st.sampled_from(sorted(COMMANDS)), params).map(
        lambda c: M.MAVLink_command_long_message(1, 1, c[0], 0, *c[1])
    )


def _messages() -> st.SearchStrategy:
    from sitl.mavlink.handlers import HANDLERS

    types = [M.mavlink_map[i] for i in sorted(HANDLERS) if i not in (M.MAVLINK_MSG_ID_SETUP_SIGNING,)]
    generic = st.sampled_from(types).flatmap(lambda t: _field_values(t).map(lambda f: _build(t, f)))
    return st.one_of(generic, _commands())


def _build(message_type, fields: dict):
    message = message_type(**{k: fields[k] for k in message_type.fieldnames})
    for name in ("target_system", "target_component"):  # half to us, half broadcast or elsewhere
        if hasattr(message, name) and getattr(message, name) not in (0, 1):
            setattr(message, name, 1)
    return message


@pytest.mark.long
@settings(
    max_examples=examples(40), deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large]
)
@given(stream=st.lists(st.tuples(_messages(), st.integers(1, 400)), min_size=5, max_size=25))
def test_no_stream_of_messages_ends_or_corrupts_the_vehicle(stream) -> None:
    """Random streams of every message and command the vehicle handles, over their whole field ranges, to a vehicle
    in a GUIDED hover: no handler or encoder faults, every state stays finite, and a home it ACCEPTED is within its
    stated bounds."""
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(8.0)
        for message, ticks in stream:
            try:
                vehicle.send(message)
            except Exception:  # pymavlink itself cannot pack it (e.g. a value outside its field): not sent
                continue
            vehicle.process.step(ticks)
            state = vehicle.process.vehicle.state
            assert np.all(np.isfinite(state)) and np.all(np.isfinite(vehicle.process.vehicle.navigation))
        vehicle.run(1.0)
        assert not vehicle.process.outbox.faults_reported, vehicle.process.outbox.faults_reported
        home = vehicle.process.modes.home_m
        assert np.hypot(*home[0:2]) <= 50_000.0 and abs(home[2]) <= 10_000.0
    finally:
        vehicle.close()


# --- property: the envelope holds whatever the targets ------------------------------------------------------------

ANGLE_MAX_RAD = math.radians(30.0)  # ANGLE_MAX's default
LEAN_MARGIN_RAD = math.radians(5.0)  # the position loop's feedback and the gait's own attitude pattern
SPEED_MARGIN = 0.1  # of WPNAV_SPEED
DESCENT_M_S = 1.5  # WPNAV_SPEED_DN's default

_TARGETS = st.tuples(
    st.sampled_from([POSITION_ONLY, VELOCITY_ONLY, 0x0C3F, 0x0DC0, 0x0C00]),  # pos, vel, acc, pos+vel, pos+vel+acc
    st.lists(st.floats(-300.0, 300.0), min_size=2, max_size=2),
    st.floats(-100.0, 10.0),  # north, east; down
    st.lists(st.floats(-400.0, 400.0), min_size=3, max_size=3),
    st.lists(st.floats(-50.0, 50.0), min_size=3, max_size=3),
    st.floats(0.05, 8.0),
    st.booleans(),
)  # how long; streamed at 10 Hz or sent once


@pytest.mark.long
@settings(max_examples=examples(25), deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(targets=st.lists(_TARGETS, min_size=1, max_size=6))
def test_no_sequence_of_targets_leaves_the_envelope(targets) -> None:
    """Any sequence of GUIDED targets (every sub-mode, speeds to 400 m/s, accelerations to 50 m/s², positions 300 m
    away or under the ground), each held or streamed for a while, from the states the previous ones left: the lean
    stays within ANGLE_MAX + 5°, the horizontal speed within WPNAV_SPEED + 10 % (ideal world), and every contact with
    the ground while armed is a touchdown (at most WPNAV_SPEED_DN + 10 % down, within ANGLE_MAX)."""
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(10.0)
        for mask, (north, east), down, velocity, acceleration, duration, streamed in targets:
            message = M.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, north, east, down, *velocity, *acceleration, 0, 0
            )
            end = vehicle.time_s + duration
            vehicle.send(message)
            while vehicle.time_s < end:
                vehicle.run(0.05)
                if streamed and vehicle.time_s % 0.1 < 0.05:
                    vehicle.send(message)
                lean = _lean_rad(vehicle)
                assert lean <= ANGLE_MAX_RAD + LEAN_MARGIN_RAD
                assert np.hypot(*vehicle.velocity_m_s[0:2]) <= SPEED_M_S * (1 + SPEED_MARGIN)
                if vehicle.process.on_ground and vehicle.process.modes.armed:
                    assert -vehicle.velocity_m_s[2] <= DESCENT_M_S * (1 + SPEED_MARGIN) and lean <= ANGLE_MAX_RAD
        assert not vehicle.process.outbox.faults_reported
    finally:
        vehicle.close()


def test_the_home_position_sent_after_do_set_home_is_the_new_home() -> None:
    """DO_SET_HOME with a new location, on four consecutive ticks: each HOME_POSITION the vehicle sends with its
    answer carries the home just set (main sent the telemetry round's cached view, with the old home, whenever a
    stream was due on the tick the command came in)."""
    vehicle = InProcessVehicle.start()
    try:
        # ATTITUDE as often as it may go (3 ms): a step that sends it builds and caches its view before the commands
        assert vehicle.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1) == 0
        vehicle.run(0.5)
        for k in range(1, 5):  # one command per tick: one of any three consecutive ticks sends ATTITUDE
            new_lat = HOME.lat_deg + 0.001 * k
            first = len(vehicle.received)
            assert vehicle.command(M.MAV_CMD_DO_SET_HOME, 0, 0, 0, 0, new_lat, HOME.lon_deg, HOME.alt_m) == 0
            homes = [m for m in vehicle.received[first:] if m.get_type() == "HOME_POSITION"]
            assert homes and homes[0].latitude == pytest.approx(new_lat * 1e7, abs=50), k  # 5 cm; stale: 10⁴
            assert homes[0].x == pytest.approx(111.2 * k, abs=0.5 * k)  # 0.001° of latitude north, in metres
    finally:
        vehicle.close()


def test_a_message_interval_is_capped_at_ardupilots_rate() -> None:
    """SET_MESSAGE_INTERVAL of 1 µs is accepted and capped at 3 ms, ArduPilot Copter's cap (80 % of its 400 Hz loop,
    in whole ms): over 0.3 s of vehicle time ATTITUDE comes about 100 times (main sent it every tick and more)."""
    vehicle = InProcessVehicle.start()
    try:
        assert vehicle.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1) == 0
        vehicle.run(0.1)
        first = len(vehicle.received)
        start = vehicle.time_s
        vehicle.run(0.3, batch_ticks=1)
        boot = [m.time_boot_ms for m in vehicle.received[first:] if m.get_type() == "ATTITUDE"]
        assert 95 <= len(boot) <= 101, len(boot)
        assert min(b - a for a, b in zip(boot, boot[1:])) >= 3
        assert vehicle.time_s - start == pytest.approx(0.3, abs=1e-6)
    finally:
        vehicle.close()


def test_flight_termination_stops_the_motors_in_flight() -> None:
    """MAV_CMD_DO_FLIGHTTERMINATION with param1 = 1 at 10 m: disarmed at once, in flight (ArduPilot Copter's), with a
    STATUSTEXT; the vehicle falls."""
    vehicle = InProcessVehicle.start()
    try:
        vehicle.take_off(10.0)
        assert vehicle.command(M.MAV_CMD_DO_FLIGHTTERMINATION, 1) == M.MAV_RESULT_ACCEPTED
        assert not vehicle.process.modes.armed
        assert "Flight terminated: motors stopped" in _statustexts(vehicle)
        height = vehicle.position_m[2]
        vehicle.run(0.5)
        assert vehicle.position_m[2] < height - 0.5  # falling
    finally:
        vehicle.close()
