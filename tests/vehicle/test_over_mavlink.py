"""The vehicle over MAVLink, in process: the vehicle ``sitl-tiltrotor`` builds from the same command line, stepped by
the waits of a pymavlink ground station over UDP on 127.0.0.1 (:mod:`tests.vehicle.stepped`). The process boundary
(readiness, signals, pacing, restarts, command lines) is tested in ``tests/e2e/test_sitl_process.py``."""

from __future__ import annotations

import math
import random
import socket
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot.controller import ControlChoice
from autopilot.decoupler import SERVO, decoupler_feedforward
from autopilot.gaits import load_gait
from autopilot.metrics import tracking_metrics
from autopilot.parameter_table import build_configuration
from sitl.closed_loop import FlightConfig, fly
from sitl.mavlink import cli
from sitl.world import World, load_world
from tests.vehicle.stepped import start_stepped

MAV = mavutil.mavlink


def test_heartbeat_identity(conversing) -> None:
    sitl = conversing
    heartbeat = sitl.wait("HEARTBEAT")
    assert heartbeat.type == MAV.MAV_TYPE_QUADROTOR and heartbeat.autopilot == MAV.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert heartbeat.get_srcSystem() == 1 and heartbeat.get_srcComponent() == 1
    assert heartbeat.custom_mode == 5 and not heartbeat.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
    assert sitl.link.flightmode == "LOITER"  # pymavlink maps the mode name as for ArduCopter
    version = sitl.command(MAV.MAV_CMD_REQUEST_MESSAGE, MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert version.result == MAV.MAV_RESULT_ACCEPTED
    autopilot = sitl.link.messages["AUTOPILOT_VERSION"]  # sent just before its ACK
    # The parameter encoding as ArduPilot 4.6 declares it (GCS_Common.cpp's capabilities: PARAM_FLOAT, bit 2, the
    # C cast's older name), never both encodings' bits (a client that reads the new ones would find them ambiguous).
    assert autopilot.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    assert not autopilot.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
    assert not autopilot.capabilities & MAV.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    for bit in (MAV.MAV_PROTOCOL_CAPABILITY_FTP, MAV.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION):
        assert autopilot.capabilities & bit  # what we implement of ArduPilot Copter's bits
    assert autopilot.flight_sw_version >> 8 == (4 << 16) | (6 << 8) | 0  # ArduPilot Copter 4.6.0, official
    assert autopilot.os_sw_version >> 8 == (0 << 16) | (1 << 8) | 0  # this project's 0.1.0
    assert sitl.command(MAV.MAV_CMD_GET_HOME_POSITION).result == MAV.MAV_RESULT_ACCEPTED
    assert sitl.link.messages["HOME_POSITION"].latitude == round(35.7126e7)
    assert sitl.command(31337).result == MAV.MAV_RESULT_UNSUPPORTED
    # No fence: the GEOFENCE bit healthy, not present (MAVProxy says "fence breach" when the health bit is missing).
    status = sitl.wait("SYS_STATUS")
    assert status.onboard_control_sensors_health & MAV.MAV_SYS_STATUS_GEOFENCE
    assert not status.onboard_control_sensors_present & MAV.MAV_SYS_STATUS_GEOFENCE


def test_parameters_list_read_set_and_refusal(conversing) -> None:
    sitl = conversing
    sitl.link.mav.param_request_list_send(sitl.link.target_system, 0)
    names = set()
    count = None
    deadline = sitl.clock() + 20
    while (count is None or len(names) < count) and sitl.clock() < deadline:
        message = sitl.wait("PARAM_VALUE")
        names.add(message.param_id)
        count = message.param_count
    assert {
        "GAIT_TYPE",
        "GAIT_PERIOD",
        "GAIT_SCALE",
        "DECOUPLER",
        "FL_LAW",
        "ATT_POLE1",
        "POS_POLE1",
        "FS_GCS_TIMEOUT",
        "ROT_SPD_MAX",
    } <= names and len(names) == count
    sitl.link.mav.param_request_read_send(sitl.link.target_system, 0, b"GAIT_PERIOD", -1)
    assert sitl.wait("PARAM_VALUE", lambda m: m.param_id == "GAIT_PERIOD").param_value == 1.0
    assert sitl.set_param("LAND_SPEED", 80).param_value == pytest.approx(80)  # cm/s, as ArduPilot's
    outside = sitl.set_param("LAND_SPEED", 500)  # ArduPilot's answer: stored and echoed, flown constrained
    assert outside.param_value == pytest.approx(500)
    sitl.statustext("LAND_SPEED 500 out of range: flying 200")
    read_only = sitl.set_param("FRAME_CLASS", 2)
    assert read_only.param_value == 1.0 and read_only.param_type == MAV.MAV_PARAM_TYPE_INT32
    sitl.statustext("Param write denied (FRAME_CLASS)")
    integer = sitl.set_param("GAIT_TYPE", 2.5)
    assert integer.param_value == 1.0 and integer.param_type == MAV.MAV_PARAM_TYPE_INT32
    sitl.link.mav.param_set_send(sitl.link.target_system, 0, b"NO_SUCH_PARAM", 1.0, MAV.MAV_PARAM_TYPE_REAL32)
    sitl.statustext("unknown parameter 'NO_SUCH_PARAM'")


def test_arm_refused_with_a_reason_then_accepted_and_modes(sitl) -> None:
    assert sitl.set_param("GAIT_SCALE", 1).param_value == 1.0  # the walk unscaled is singular at level
    ack = sitl.command(400, 1)
    assert ack.result == MAV.MAV_RESULT_FAILED
    assert "singular at level" in sitl.statustext("PreArm")
    sitl.wait("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & MAV.MAV_SYS_STATUS_PREARM_CHECK)
    sitl.set_param("GAIT_SCALE", 0)
    sitl.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & MAV.MAV_SYS_STATUS_PREARM_CHECK)
    assert sitl.command(400, 1).result == MAV.MAV_RESULT_ACCEPTED
    sitl.wait("HEARTBEAT", lambda m: m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)
    # Locked while armed:
    assert sitl.set_param("GAIT_TYPE", 0).param_value == 1.0
    sitl.statustext("disarm first")
    # Modes by DO_SET_MODE and by SET_MODE.
    assert sitl.mode(4).result == MAV.MAV_RESULT_ACCEPTED
    sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 4)
    sitl.link.set_mode("BRAKE")  # pymavlink sends DO_SET_MODE 1, 17
    sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 17)
    sitl.link.mav.set_mode_send(sitl.link.target_system, MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 5)
    sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 5)
    assert sitl.mode(3).result == MAV.MAV_RESULT_DENIED  # AUTO is not flown
    assert sitl.command(400, 0).result == MAV.MAV_RESULT_ACCEPTED
    sitl.wait("HEARTBEAT", lambda m: not m.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)


def test_takeoff_target_land_and_disarm(sitl) -> None:
    sitl.takeoff(5.0)
    sitl.wait("LOCAL_POSITION_NED", lambda m: abs(m.z + 5.0) < 0.05)
    sitl.wait("EXTENDED_SYS_STATE", lambda m: m.landed_state == MAV.MAV_LANDED_STATE_IN_AIR)
    sitl.goto_ned(4.0, -3.0, -6.0)
    reached = sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (4.0, -3.0, -6.0)) < 0.05, 60)
    assert reached.time_boot_ms > 0
    target = sitl.wait("POSITION_TARGET_LOCAL_NED")
    assert (target.x, target.y, target.z) == pytest.approx((4.0, -3.0, -6.0), abs=1e-3)
    actuators = sitl.wait("ACTUATOR_OUTPUT_STATUS")
    assert actuators.actuator[0] < 0 < actuators.actuator[1] and abs(actuators.actuator[4]) < 0.2
    names = {sitl.wait("NAMED_VALUE_FLOAT").name for _ in range(6)}
    assert {"GAIT_PHASE", "DET_A"} <= names
    # NaN in a used field is refused; the vehicle keeps its target.
    sitl.link.mav.set_position_target_local_ned_send(
        0, 1, 0, 1, 0b110111111000, float("nan"), 0, -6, 0, 0, 0, 0, 0, 0, 0, 0
    )
    sitl.statustext("target refused")
    sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (4.0, -3.0, -6.0)) < 0.05)
    assert sitl.command(MAV.MAV_CMD_NAV_LAND).result == MAV.MAV_RESULT_ACCEPTED
    assert sitl.wait_disarmed(timeout=60).custom_mode == 9
    assert "Land complete" in sitl.statustext("Land complete", timeout=0)  # said by the time it disarmed
    # on the ground: the estimate within its barometer's noise (the truth is at 0 exactly; on --nav truth to 1e-6)
    assert sitl.wait("LOCAL_POSITION_NED").z == pytest.approx(0.0, abs=0.5)


def test_link_loss_triggers_the_failsafe_as_fs_gcs_enable_says(sitl) -> None:
    """FS_GCS_ENABLE = 1 is RTL (ArduPilot's; main landed), and only SYSID_MYGCS's heartbeat keeps it away: another
    system's messages (here: heartbeats from system 200 and parameter reads) do not."""
    assert sitl.set_param("FS_GCS_ENABLE", 1).param_value == 1  # off by default, as ArduPilot's
    sitl.set_param("FS_GCS_TIMEOUT", 1.0)
    sitl.takeoff(3.0)
    other = sitl.link.mav.srcSystem
    sitl.link.mav.srcSystem = 200  # from now on the test speaks as another ground station
    silent_since = sitl.clock()
    failsafe = sitl.wait("STATUSTEXT", lambda m: "Failsafe" in m.text, timeout=20)  # keepalive: system 200's
    # The last heartbeat of system 255 went out up to 0.2 s before `silent_since`; the timeout is 1 s of wall time
    # (here the stepped clock: exactly 1 s after that heartbeat, at the first batch past it).
    assert "GCS Failsafe" in failsafe.text and "RTL" in failsafe.text
    assert 0.8 <= sitl.clock() - silent_since <= 1.05
    sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 6)
    sitl.link.mav.srcSystem = other


def test_stale_velocity_target_stops_and_holds_in_guided(sitl) -> None:
    """ArduPilot's GUIDED timeout (GUID_TIMEOUT, 3 s): velocity and acceleration go to zero, the vehicle stops from
    where it is (its stopping point within the envelope) and holds, and the mode stays GUIDED."""
    sitl.takeoff(3.0)
    sitl.link.mav.set_position_target_local_ned_send(0, 1, 0, 1, 0b110111000111, 0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0)
    sitl.statustext("not renewed", timeout=30)
    # The first zero-velocity target after the text (one sent in the round before it may still be queued): where the
    # 1 m/s target (reached in about 0.6 s through the envelope) had carried it over GUID_TIMEOUT, plus the braking
    # distance v²/(2 A_b) = 0.4 m; not back at the takeoff hold (x = 0).
    stopped = sitl.wait("POSITION_TARGET_LOCAL_NED", lambda m: (m.vx, m.vy, m.vz) == (0.0, 0.0, 0.0), 10)
    assert 2.2 < stopped.x < 3.5
    settled = sitl.wait("LOCAL_POSITION_NED", lambda m: abs(m.vx) < 0.01 and abs(m.x - stopped.x) < 0.05, 30)
    assert abs(settled.z + 3.0) < 0.25  # on the EKF: the barometer's noise (0.11 m seen on a loaded machine)
    assert sitl.wait("HEARTBEAT").custom_mode == 4


def test_acceleration_targets_then_a_position_target_do_not_run_away(sitl) -> None:
    """Issue 10's runaway: from a hover at (0, 0, −10) NED, four acceleration-only targets (type_mask 0x0C3F, ax = 1
    m/s²) 0.25 s apart, then a position target (0x0DC0) at (0, 0, −10) with zero velocity. The vehicle used to fly
    46 m away at 15 m/s; it must stay within 1.5 m of the hover point."""
    sitl.takeoff(10.0)
    sitl.goto_ned(0.0, 0.0, -10.0)
    first = sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (0.0, 0.0, -10.0)) < 0.05, 60)
    start_ms = first.time_boot_ms + 100
    for k in range(5):  # each target stamped with, and sent at, the vehicle's own clock
        stamp = start_ms + 250 * k
        sitl.wait("LOCAL_POSITION_NED", lambda m, stamp=stamp: m.time_boot_ms >= stamp)
        if k < 4:
            sitl.link.mav.set_position_target_local_ned_send(stamp, 1, 0, 1, 0x0C3F, 0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0)
        else:
            sitl.link.mav.set_position_target_local_ned_send(
                stamp, 1, 0, 1, 0x0DC0, 0, 0, -10.0, 0, 0, 0, 0, 0, 0, 0, 0
            )
    end_ms = start_ms + 1000 + 15000
    farthest = target_farthest = 0.0
    taken_ms = None  # when the echo first shows the position target (the link's latency after its stamp)
    message = first
    while message.time_boot_ms < end_ms:
        message = sitl.wait(["LOCAL_POSITION_NED", "POSITION_TARGET_LOCAL_NED"])
        distance = math.dist((message.x, message.y, message.z), (0.0, 0.0, -10.0))
        if message.get_type() == "LOCAL_POSITION_NED":
            farthest = max(farthest, distance)
        elif taken_ms is None and message.time_boot_ms > start_ms + 1000 and distance < 1e-3:
            taken_ms = message.time_boot_ms
        elif taken_ms is not None:
            target_farthest = max(target_farthest, distance)
    assert farthest < 1.5, f"vehicle went {farthest:.2f} m from the hover point"
    assert taken_ms is not None and taken_ms < start_ms + 3000, "the position target was never echoed"
    assert target_farthest < 1e-3, f"the echoed target drifted {target_farthest:.3f} m once taken"
    assert math.dist((message.x, message.y, message.z), (0.0, 0.0, -10.0)) < 0.05 or sitl.wait(
        "LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (0.0, 0.0, -10.0)) < 0.05
    )


def _fly_circle_over_mavlink(sitl, duration_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Stream the seed's circle (eq. 20, at 5 m) at 20 Hz of vehicle time; return (t, error) samples."""
    sitl.takeoff(5.0)
    sitl.goto_ned(5.0, 0.0, -5.0)
    sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (5.0, 0.0, -5.0)) < 0.05, 60)
    # Start the circle on a whole gait period, as the in-process flight does (t = 0, gait phase 0): the sup error
    # depends on the gait's phase relative to the reference.
    start_ms = math.ceil(sitl.wait("LOCAL_POSITION_NED").time_boot_ms / 1000.0 + 1.0) * 1000
    w, r = 0.1, 5.0
    times, errors = [], []
    next_setpoint = 0.0
    while True:
        message = sitl.wait(["LOCAL_POSITION_NED", "SYSTEM_TIME"])
        t = (message.time_boot_ms - start_ms) / 1000.0
        if t < 0.0:
            sitl.goto_ned(5.0, 0.0, -5.0, message.time_boot_ms)
        elif t >= next_setpoint:
            ts = t
            x, y = r * math.cos(w * ts), r * math.sin(w * ts)
            vx, vy = -r * w * math.sin(w * ts), r * w * math.cos(w * ts)
            ax, ay = -r * w * w * math.cos(w * ts), -r * w * w * math.sin(w * ts)
            sitl.link.mav.set_position_target_local_ned_send(
                message.time_boot_ms, 1, 0, 1, 0b110000000000, x, -y, -5.0, vx, -vy, 0, ax, -ay, 0, 0, 0
            )
            next_setpoint = t + 0.05
        if message.get_type() == "LOCAL_POSITION_NED" and t >= 0.0:
            x, y = r * math.cos(w * t), r * math.sin(w * t)
            times.append(t)
            errors.append(math.dist((message.x, -message.y, -message.z), (x, y, 5.0)))
        if t >= duration_s:
            return np.array(times), np.array(errors)


def test_circle_over_mavlink_matches_the_in_process_error(tmp_path: Path) -> None:
    # Stepped, no setpoint is ever late: on a subprocess at 20x a CI worker sharing the cores once doubled the error
    # (1.66 mm against 0.79 mm), the client, not the vehicle, falling behind. The real client over a real process
    # flies the same comparison in tests/gcs/test_gcs_fly.py.
    vehicle = start_stepped(tmp_path, "--nav", "truth", speedup=5.0)
    try:
        times, errors = _fly_circle_over_mavlink(vehicle, 60.0)
    finally:
        vehicle.stop()
    over_the_wire = tracking_metrics(times, errors, 60.0).sup_error_m
    in_process = fly(load_gait("walk").with_scale(3), "circle", FlightConfig(duration_s=60.0)).metrics.sup_error_m
    print(
        f"sup error: over MAVLink {over_the_wire:.6f} m, in process {in_process:.6f} m; "
        f"largest gap between samples {np.max(np.diff(times)):.3f} s; lag reports: "
        f"{[t for t in vehicle.texts if 'lagging' in t]}"
    )
    # Measured 2026-12-17 (60 s at 5x): 0.767 mm over MAVLink (sampled at 10 Hz) against 0.778 mm in process (every
    # tick): −1.4 %. Without the jerk estimate of the target propagation it was +10 % (the held acceleration lags the
    # rotating one).
    assert over_the_wire == pytest.approx(in_process, rel=0.05)


def test_the_servo_feedforward_flies_over_mavlink_as_in_process(tmp_path: Path) -> None:
    """FF_TYPE 2 (docs/control.md): the vehicle builds the servo feed-forward from its world's servo model, as the
    in-process flight does, and in the realistic world's servos, motors, drag and model errors it tracks the circle
    as the in-process flight with the servo feed-forward does. Its wind is off: the vehicle's takeoff would put the
    circle at other turbulence draws than the in-process flight's, so the comparison would be of two winds, not of two
    assemblies of one law."""
    configuration = build_configuration({})  # what the vehicle's defaults build: gait, rejection on, limits
    world = load_world("realistic").with_wind(speed_m_s=0.0, turbulence="none")
    vehicle = start_stepped(
        tmp_path,
        "--nav",
        "truth",
        "--world",
        "realistic",
        "--param",
        "SIM_WIND_SPD=0",
        "--param",
        "SIM_WIND_TURB=0",
        "--param",
        "FF_TYPE=2",
        speedup=5.0,
    )
    try:
        assert vehicle.vehicle.get_param("FF_TYPE") == 2.0  # over MAVLink
        flown = vehicle.process.vehicle.autopilot_config
        believed = World(world, 1e-3)
        expected = decoupler_feedforward(
            configuration.gait,
            believed.autopilot_parameters(configuration.params),
            flown.gains.command_filter_bandwidth_rad_s,
            servo=believed.servo_model(),
        )
        flown_fl = flown.control  # the fl controller's own configuration
        assert flown_fl.feedforward_mode == SERVO and np.array_equal(flown_fl.feedforward.table, expected.table)
        times, errors = _fly_circle_over_mavlink(vehicle, 60.0)
    finally:
        vehicle.stop()
    over_the_wire = tracking_metrics(times, errors, 60.0).sup_error_m

    def in_process(feedforward: str) -> float:
        flight = fly(
            configuration.gait,
            "circle",
            FlightConfig(
                choice=ControlChoice(feedforward=feedforward),
                world=world,
                duration_s=60.0,
                params=configuration.params,
                spec=configuration.spec,
            ),
        )
        return flight.metrics.sup_error_m

    servo, preview = in_process("servo"), in_process("preview")
    # Measured 2026-12-22: 45.74 mm over MAVLink, 46.59 mm in process (-1.8 %); the preview flies 45.72 mm: at the
    # walk's T = 1 s the servos' 20 ms cost either feed-forward little (docs/reproduction.md has where it matters).
    print(f"sup error: over MAVLink {over_the_wire:.5f} m; in process servo {servo:.5f} m, preview {preview:.5f} m")
    assert over_the_wire == pytest.approx(servo, rel=0.05)


def test_signing_accepts_signed_and_drops_unsigned(tmp_path: Path) -> None:
    import hashlib

    key = hashlib.sha256(b"cat gaits").digest()
    vehicle = start_stepped(tmp_path, "--signing-key", "cat gaits", signing=key)
    try:
        heartbeat = vehicle.wait("HEARTBEAT")
        assert heartbeat.get_signed()
        assert vehicle.command(MAV.MAV_CMD_GET_HOME_POSITION).result == MAV.MAV_RESULT_ACCEPTED
        # An unsigned client: its command is dropped (no ACK), the vehicle keeps flying its telemetry.
        plain = mavutil.mavlink_connection(f"udpout:127.0.0.1:{vehicle.vehicle_port}", source_system=254)
        for _ in range(5):
            plain.mav.command_long_send(1, 0, MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        # A signed PING after them: once it is answered, the unsigned commands (sent first) have been handled.
        vehicle.link.mav.ping_send(77, 3, 0, 0)
        vehicle.wait("PING", lambda m: m.seq == 3)
        assert not vehicle.wait("HEARTBEAT").base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED
        plain.close()
    finally:
        vehicle.stop()


def test_fuzz_keeps_the_vehicle_flying(sitl) -> None:
    sitl.takeoff(4.0)
    sitl.goto_ned(2.0, 1.0, -4.0)
    sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (2.0, 1.0, -4.0)) < 0.05, 60)
    rng = random.Random(1234)
    valid = [
        sitl.link.mav.command_long_encode(1, 0, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(sitl.link.mav),
        sitl.link.mav.param_set_encode(1, 0, b"LAND_SPEED", 70, 9).pack(sitl.link.mav),
        sitl.link.mav.set_position_target_local_ned_encode(0, 1, 0, 1, 0, 2.0, 1.0, -4.0, 0, 0, 0, 0, 0, 0, 0, 0).pack(
            sitl.link.mav
        ),
    ]
    fuzz = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    port = sitl.vehicle_port
    for k in range(10_000):
        kind = k % 4
        if kind == 0:
            data = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 300)))
        else:
            data = bytearray(rng.choice(valid))
            for _ in range(rng.randint(1, 6)):
                data[rng.randrange(len(data))] = rng.getrandbits(8)
            if kind == 3:
                data = data[: rng.randint(1, len(data))]  # truncated
        fuzz.sendto(bytes(data), ("127.0.0.1", port))
        if k % 50 == 49:  # the vehicle reads every 50 datagrams: all 10 000 reach it, none dropped by its socket
            sitl.run(0.001)
    # Every datagram before it handled: a PING after the flood is answered.
    sitl.link.mav.ping_send(7, 100, 0, 0)
    sitl.wait("PING", lambda m: m.seq == 100, timeout=2.0)
    # A frame cut short must not eat the next datagram: each of these requests is answered (the fuzz socket is a
    # peer now and gets the telemetry stream too).
    request = sitl.link.mav.param_request_read_encode(1, 0, b"LAND_SPEED", -1).pack(sitl.link.mav)
    fuzz.setblocking(False)
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True

    def replies() -> list:
        out = []
        while True:
            try:
                out.extend(parser.parse_buffer(fuzz.recv(65535)) or [])
            except BlockingIOError:
                return out

    for _ in range(3):
        replies()
        fuzz.sendto(bytes(valid[1][:9]), ("127.0.0.1", port))
        fuzz.sendto(bytes(request), ("127.0.0.1", port))
        sitl.run(0.01)
        answered = any(m.get_type() == "PARAM_VALUE" and m.param_id == "LAND_SPEED" for m in replies())
        assert answered, "a request after a truncated frame was never answered"
    fuzz.close()
    assert sitl.alive()
    sitl.goto_ned(2.0, 1.0, -4.0)
    position = sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (2.0, 1.0, -4.0)) < 0.1, 60)
    assert all(math.isfinite(v) for v in (position.x, position.y, position.z))


def test_arming_check_zero_skips_the_ekf_check_as_ardupilot_does(tmp_path: Path) -> None:
    """With no GPS the EKF never aligns: arming is refused ("PreArm: EKF not aligned") while ARMING_CHECK is 1, and
    accepted once it is 0."""
    sitl = start_stepped(tmp_path, "--param", "SIM_GPS1_ENABLE=0")
    try:
        assert sitl.mode(4).result == MAV.MAV_RESULT_ACCEPTED
        assert sitl.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == MAV.MAV_RESULT_FAILED
        sitl.statustext("PreArm: EKF not aligned")
        assert sitl.set_param("ARMING_CHECK", 0).param_value == 0
        assert sitl.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == MAV.MAV_RESULT_ACCEPTED
    finally:
        assert sitl.stop() == 0


def test_other_systems_missions_timesync_ping_global_targets_and_rates(sitl) -> None:
    # A command for another system is ignored (no ACK); target_component 0 and 1 are ours.
    sitl.link.mav.command_long_send(7, 0, MAV.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
    sitl.link.mav.ping_send(1, 5, 0, 0)  # answered after the command was handled (or ignored)
    assert (
        sitl.wait(["COMMAND_ACK", "PING"], lambda m: m.get_type() == "COMMAND_ACK" or m.seq == 5).get_type() == "PING"
    )
    sitl.link.mav.command_long_send(1, 1, MAV.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
    assert sitl.wait("COMMAND_ACK").result == MAV.MAV_RESULT_ACCEPTED
    # Empty lists of every type: the mission holds home only (as ArduPilot's), fence and rally nothing.
    for mission_type, expected in (
        (MAV.MAV_MISSION_TYPE_MISSION, 1),
        (MAV.MAV_MISSION_TYPE_FENCE, 0),
        (MAV.MAV_MISSION_TYPE_RALLY, 0),
    ):
        sitl.link.mav.mission_request_list_send(1, 0, mission_type)
        count = sitl.wait("MISSION_COUNT", lambda m, kind=mission_type: m.mission_type == kind)
        assert count.count == expected
    # TIMESYNC and PING answers.
    sitl.link.mav.timesync_send(0, 123456789)
    assert sitl.wait("TIMESYNC", lambda m: m.ts1 == 123456789).tc1 > 0
    sitl.link.mav.ping_send(42, 7, 0, 0)
    assert sitl.wait("PING", lambda m: m.seq == 7).target_system == 255
    # Per-link message rates: ATTITUDE off, then at 50 Hz of sim time.
    assert sitl.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_ATTITUDE, -1).result == 0
    off_since = sitl.wait("SYSTEM_TIME").time_boot_ms  # sent after the ACK: no ATTITUDE from then on
    message = sitl.wait(["SYSTEM_TIME", "ATTITUDE"])
    while message.get_type() == "ATTITUDE" or message.time_boot_ms < off_since + 1000:  # 1 s of vehicle time
        assert message.get_type() != "ATTITUDE" or message.time_boot_ms < off_since, "ATTITUDE still streamed"
        message = sitl.wait(["SYSTEM_TIME", "ATTITUDE"])
    assert sitl.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_ATTITUDE, 20_000).result == 0
    first = sitl.wait("ATTITUDE")
    for _ in range(10):
        last = sitl.wait("ATTITUDE")
    assert (last.time_boot_ms - first.time_boot_ms) / 10 == pytest.approx(20.0, abs=2.0)
    # A global target (relative altitude) flies to the same place as the local one.
    sitl.takeoff(3.0)
    lat, lon = 35.7126 + math.degrees(2.0 / 6378137.0), 139.7620
    sitl.link.mav.set_position_target_global_int_send(
        0,
        1,
        0,
        MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        0b110111111000,
        int(lat * 1e7),
        int(lon * 1e7),
        4.0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
        0,
    )
    sitl.wait("LOCAL_POSITION_NED", lambda m: math.dist((m.x, m.y, m.z), (2.0, 0.0, -4.0)) < 0.05, 60)


def test_every_stream_off_keeps_the_vehicle_running(conversing) -> None:
    sitl = conversing
    from sitl.mavlink.telemetry import DEFAULT_INTERVALS_S

    for message_id in DEFAULT_INTERVALS_S:
        assert sitl.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, -1).result == MAV.MAV_RESULT_ACCEPTED
    for seq in range(10, 20):  # nothing is due on any link now: the loop still answers
        sitl.link.mav.ping_send(42, seq, 0, 0)
        assert sitl.wait("PING", lambda m, seq=seq: m.seq == seq).target_system == 255
    assert sitl.alive()
    assert sitl.command(MAV.MAV_CMD_SET_MESSAGE_INTERVAL, MAV.MAVLINK_MSG_ID_SYSTEM_TIME, 100_000).result == 0
    sitl.wait("SYSTEM_TIME")  # the first, at the next tick after the request
    times = [sitl.wait("SYSTEM_TIME").time_boot_ms for _ in range(5)]
    assert np.diff(times).tolist() == [100] * 4  # then exactly on its 10 Hz instants


def test_mavlink_ftp_is_answered_not_left_to_time_out(conversing) -> None:
    sitl = conversing
    import struct

    def request(seq: int, opcode: int, data: bytes = b"") -> tuple:
        header = struct.pack("<HBBBBBBI", seq, 0, opcode, len(data), 0, 0, 0, 0)
        sitl.link.mav.file_transfer_protocol_send(0, 1, 1, list((header + data).ljust(251, b"\0")))
        reply = sitl.wait("FILE_TRANSFER_PROTOCOL", timeout=5.0)
        return struct.unpack_from("<HBBBBBBI", bytes(reply.payload)) + (bytes(reply.payload)[12],)

    seq, _, opcode, size, req_opcode, _, _, _, _ = request(7, 2)  # ResetSessions: nothing to reset, ACK
    assert (seq, opcode, size, req_opcode) == (8, 128, 0, 2)
    _, _, opcode, size, req_opcode, _, _, _, error = request(8, 4, b"@PARAM/param.pck\0")  # OpenFileRO
    assert (opcode, size, req_opcode, error) == (129, 1, 4, 10)  # NAK FileNotFound: fall back to PARAM_REQUEST_LIST
    _, _, opcode, _, req_opcode, _, _, _, error = request(9, 6, b"x\0")  # CreateFile: not supported
    assert (opcode, req_opcode, error) == (129, 6, 7)


WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t35.7126000\t139.7620000\t40.000000\t1
1\t0\t3\t22\t0\t0\t0\t0\t0.0000000\t0.0000000\t10.000000\t1
2\t0\t3\t16\t2\t0\t0\t0\t35.7127000\t139.7620000\t10.000000\t1
3\t0\t3\t16\t0\t0\t0\t0\t35.7127000\t139.7621000\t10.000000\t1
4\t0\t3\t16\t0\t0\t0\t0\t35.7126000\t139.7621000\t10.000000\t1
5\t0\t3\t20\t0\t0\t0\t0\t0.0000000\t0.0000000\t0.000000\t1
"""


def _upload_wpl(sitl, loader) -> int:
    """Upload a pymavlink mavwp mission as a ground station does: MISSION_COUNT, then each MISSION_ITEM_INT the
    vehicle asks for. Returns the MISSION_ACK type."""
    sitl.link.mav.mission_count_send(1, 0, loader.count(), MAV.MAV_MISSION_TYPE_MISSION)
    while True:
        message = sitl.wait(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"])
        if message.get_type() == "MISSION_ACK":
            return message.type
        wp = loader.wp(message.seq)
        sitl.link.mav.mission_item_int_send(
            1,
            0,
            wp.seq,
            wp.frame,
            wp.command,
            wp.current,
            wp.autocontinue,
            wp.param1,
            wp.param2,
            wp.param3,
            wp.param4,
            int(round(wp.x * 1e7)),
            int(round(wp.y * 1e7)),
            wp.z,
            MAV.MAV_MISSION_TYPE_MISSION,
        )


def _download(sitl) -> list:
    sitl.link.mav.mission_request_list_send(1, 0, MAV.MAV_MISSION_TYPE_MISSION)
    count = sitl.wait("MISSION_COUNT").count
    items = []
    for seq in range(count):
        sitl.link.mav.mission_request_int_send(1, 0, seq, MAV.MAV_MISSION_TYPE_MISSION)
        items.append(sitl.wait("MISSION_ITEM_INT", lambda m, seq=seq: m.seq == seq))
    sitl.link.mav.mission_ack_send(1, 0, MAV.MAV_MISSION_ACCEPTED, MAV.MAV_MISSION_TYPE_MISSION)
    return items


def test_mission_upload_download_and_refusals_with_a_mavwp_file(conversing, tmp_path: Path) -> None:
    sitl = conversing
    from pymavlink import mavwp

    path = tmp_path / "square.waypoints"
    path.write_text(WPL)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == 6
    assert _upload_wpl(sitl, loader) == MAV.MAV_MISSION_ACCEPTED
    sitl.statustext("Mission: 6 items stored")
    items = _download(sitl)
    assert [m.command for m in items] == [16, 22, 16, 16, 16, 20]
    assert (items[2].x, items[2].y, items[2].z, items[2].param1) == (357127000, 1397620000, 10.0, 2.0)
    assert items[0].x == 357126000  # home
    # MISSION_CURRENT streams; the current item is set by message and by command, past the end is refused.
    sitl.link.mav.mission_set_current_send(1, 0, 3)
    assert sitl.wait("MISSION_CURRENT", lambda m: m.seq == 3).total == 6
    assert sitl.command(MAV.MAV_CMD_DO_SET_MISSION_CURRENT, 2).result == MAV.MAV_RESULT_ACCEPTED
    # past the end: FAILED, as ArduPilot's MissionIndexValidity asks (AP_Mission's set_current_cmd fails)
    assert sitl.command(MAV.MAV_CMD_DO_SET_MISSION_CURRENT, 9).result == MAV.MAV_RESULT_FAILED
    # A bad item ends an upload with its result, and the stored mission stays as it was.
    bad = mavwp.MAVWPLoader()
    bad.load(str(path))
    bad.wp(3).x = 95.0  # latitude out of range
    assert _upload_wpl(sitl, bad) == MAV.MAV_MISSION_INVALID_PARAM5_X
    assert [m.x for m in _download(sitl)] == [m.x for m in items]
    # Too many items, and an upload abandoned half way, keep it too.
    sitl.link.mav.mission_count_send(1, 0, 5000, MAV.MAV_MISSION_TYPE_MISSION)
    assert sitl.wait("MISSION_ACK").type == MAV.MAV_MISSION_NO_SPACE
    sitl.link.mav.mission_count_send(1, 0, 3, MAV.MAV_MISSION_TYPE_MISSION)
    sitl.wait("MISSION_REQUEST", lambda m: m.seq == 0)
    cancelled = sitl.wait("MISSION_ACK", timeout=30)  # no item sent: cancelled after 8 s of wall time
    assert cancelled.type == MAV.MAV_MISSION_OPERATION_CANCELLED
    assert len(_download(sitl)) == 6
    # MISSION_CLEAR_ALL leaves home.
    sitl.link.mav.mission_clear_all_send(1, 0, MAV.MAV_MISSION_TYPE_MISSION)
    assert sitl.wait("MISSION_ACK").type == MAV.MAV_MISSION_ACCEPTED
    assert len(_download(sitl)) == 1


def test_mission_file_is_loaded_at_start_and_saved_on_upload(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    from pymavlink import mavwp

    path = tmp_path / "mission.waypoints"
    path.write_text(WPL)
    vehicle = start_stepped(tmp_path, "--mission", str(path))
    try:
        assert [m.command for m in _download(vehicle)] == [16, 22, 16, 16, 16, 20]
        shorter = mavwp.MAVWPLoader()
        shorter.load(str(path))
        shorter.remove(shorter.wp(4))
        assert _upload_wpl(vehicle, shorter) == MAV.MAV_MISSION_ACCEPTED
        # written before the ACK was sent: read at once, without waiting for the announcement
        assert [line.split("\t")[3] for line in path.read_text().splitlines()[1:]] == ["16", "22", "16", "16", "20"]
        vehicle.statustext("Mission: 5 items stored")
    finally:
        vehicle.stop()
    bad = tmp_path / "bad.waypoints"
    bad.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t95\t139\t40\t1\n")
    code = cli.main(["--mission", str(bad), "--local-port", "0", "--tcp", "0"])
    assert code == 2 and "bad.waypoints:2: item 0 refused (MAV_MISSION_INVALID_PARAM5_X)" in capsys.readouterr().err


@pytest.mark.parametrize("rejection", [0, 1])
def test_sim_wind_parameters_blow_the_vehicle_downwind_while_flying(tmp_path: Path, rejection: int) -> None:
    """SIM_WIND_SPD / SIM_WIND_DIR set over MAVLink while hovering. The seed's law (DIST_REJ 0) settles downwind at
    the PD loop's offset F / (m k_p) (0.51 m for 4 m/s with this drag; docs/world.md); with disturbance rejection
    (DIST_REJ 1, the default) the gust pushes it, and the position integral brings it back over home while the wind
    still blows."""
    world = tmp_path / "air.toml"
    world.write_text("[aero]\nrotor_drag_coefficient = 1.0e-4\nbody_drag_area_m2 = 0.008\n")
    sitl = start_stepped(tmp_path, "--world", str(world), "--nav", "truth", speedup=20.0)
    try:
        assert sitl.set_param("DIST_REJ", rejection).param_value == rejection
        assert sitl.set_param("SIM_WIND_SPD", 0.0).param_value == 0.0
        sitl.takeoff(5.0)
        start = sitl.wait("LOCAL_POSITION_NED", lambda m: abs(m.z + 5.0) < 0.05)
        assert abs(start.x) < 0.05
        assert sitl.set_param("SIM_WIND_DIR", 0.0).param_value == 0.0  # from the north: blows south
        assert sitl.set_param("SIM_WIND_SPD", 4.0).param_value == pytest.approx(4.0)
        if rejection:
            blown = sitl.wait("LOCAL_POSITION_NED", lambda m: m.x < -0.1, timeout=60)
            assert abs(blown.y) < 0.15
            back = sitl.wait("LOCAL_POSITION_NED", lambda m: abs(m.x) < 0.02, timeout=60)  # the wind still blows
            assert abs(back.y) < 0.05
        else:
            blown = sitl.wait("LOCAL_POSITION_NED", lambda m: m.x < -0.45, timeout=60)
            # downwind, not sideways: across the wind only the gait's own sway and the transient (a few cm)
            assert abs(blown.y) < 0.15 and blown.x > -0.6
        sitl.set_param("SIM_WIND_SPD", 0.0)
        sitl.wait("LOCAL_POSITION_NED", lambda m: abs(m.x) < 0.05, timeout=60)  # calm again: back over home
    finally:
        assert sitl.stop() == 0


@pytest.mark.parametrize("rejection", [0, 1])
def test_the_vehicle_holds_its_hover_against_a_centre_of_gravity_offset(tmp_path: Path, rejection: int) -> None:
    """A plant whose centre of gravity sits 5.8 mm off the rotors' centre (``--world``), the untilted quadrotor
    (GAIT_TYPE 7) hovering at 5 m: with disturbance rejection (the default) it holds over home within 2 cm, level;
    the seed's law (DIST_REJ 0) settles 0.63 m away (docs/reproduction.md, "Disturbance rejection")."""
    world = tmp_path / "cog.toml"
    world.write_text("[mismatch]\ncog_offset_m = [0.005, -0.003, 0.0]\n")
    sitl = start_stepped(tmp_path, "--world", str(world), "--nav", "truth", speedup=20.0)
    try:
        assert sitl.set_param("DIST_REJ", rejection).param_value == rejection
        assert sitl.set_param("GAIT_TYPE", 7).param_value == 7
        sitl.takeoff(5.0)
        sitl.wait("LOCAL_POSITION_NED", lambda m: abs(m.z + 5.0) < 0.05, timeout=60)
        if rejection:  # it settles over home, at its altitude and level, and stays there
            sitl.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x, m.y) < 0.02 and abs(m.z + 5.0) < 0.02, timeout=60)
            sitl.wait("ATTITUDE", lambda m: abs(m.roll) < 0.005 and abs(m.pitch) < 0.005, timeout=60)
            for _ in range(20):  # a second of vehicle time at 20 Hz
                held = sitl.wait("LOCAL_POSITION_NED")
                assert math.hypot(held.x, held.y) < 0.02 and abs(held.z + 5.0) < 0.02
        else:
            sitl.wait("LOCAL_POSITION_NED", lambda m: math.hypot(m.x, m.y) > 0.6, timeout=60)
    finally:
        assert sitl.stop() == 0


def test_the_vehicle_flies_on_its_ekf_and_reports_the_truth_in_simstate(tmp_path: Path) -> None:
    """``--nav ekf``: aligned on the ground, armed once the filter has converged, takes off and holds on the
    estimate; LOCAL_POSITION_NED is the estimate, SIMSTATE the truth, EKF_STATUS_REPORT the filter's sigmas."""
    sitl = start_stepped(tmp_path, "--nav", "ekf", speedup=10.0)
    try:
        status = sitl.wait_aligned()
        assert 0.0 < status.pos_horiz_variance < 1.0
        sitl.takeoff(5.0)
        hover = sitl.wait("LOCAL_POSITION_NED", lambda m: abs(m.z + 5.0) < 0.5, timeout=60)
        truth = sitl.wait("SIMSTATE")
        home = sitl.wait("HOME_POSITION")
        north = (truth.lat - home.latitude) * 1e-7 * math.pi / 180 * 6378137.0
        assert abs(north - hover.x) < 2.0  # estimate and truth agree to the GPS's metres
        # The gait rocks the vehicle by a few degrees: compare the estimate and the truth over a second, not one
        # message of each from different instants.
        estimated = [sitl.wait("ATTITUDE") for _ in range(10)]
        true = [sitl.wait("SIMSTATE") for _ in range(10)]
        for axis in ("roll", "pitch"):
            assert (
                abs(np.mean([getattr(m, axis) for m in estimated]) - np.mean([getattr(m, axis) for m in true])) < 0.05
            )
        # FRD: a hovering accelerometer reads about −1 g on z (mG); one sample carries ~100 mG of noise (0.03 m/s²/√Hz
        # at 1 kHz), ten of them ~30 mG
        zacc = np.mean([sitl.wait("SCALED_IMU").zacc for _ in range(10)])
        assert 850 < -zacc < 1150
        # RAW_IMU and SIM_STATE are off unless asked for
        sitl.vehicle.request_streams(
            {mavutil.mavlink.MAVLINK_MSG_ID_SIM_STATE: 0.1, mavutil.mavlink.MAVLINK_MSG_ID_RAW_IMU: 0.1}
        )
        assert 850 < -np.mean([sitl.wait("RAW_IMU").zacc for _ in range(10)]) < 1150  # same units as ArduPilot's
        # SIM_STATE (common) carries the truth with altitude: 5 m over home (40 m AMSL) within the loop's error
        assert sitl.wait("SIM_STATE").alt == pytest.approx(45.0, abs=0.5)
        pressure = sitl.wait("SCALED_PRESSURE")
        assert 1000.0 < pressure.press_abs < 1013.25  # home at 40 m AMSL plus 5 m
    finally:
        assert sitl.stop() == 0


def test_a_gps_outage_clears_the_health_bits_within_a_second_and_they_return(tmp_path: Path) -> None:
    """SIM_GPS1_ENABLE = 0 while hovering on the EKF (its failsafe off, FS_EKF_ACTION 0): within 1 s of vehicle time
    SYS_STATUS clears its GPS health bit and EKF_STATUS_REPORT drops the absolute horizontal position (constant-position
    mode), as the one health record says; GPS_RAW_INT has no fix. Re-enabled, all return. docs/estimation.md,
    "Health"."""
    sitl = start_stepped(tmp_path, speedup=10.0)  # the vehicle's default: its EKF
    gps = mavutil.mavlink.MAV_SYS_STATUS_SENSOR_GPS
    absolute = mavutil.mavlink.EKF_POS_HORIZ_ABS
    try:
        for message in (mavutil.mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavutil.mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT):
            sitl.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message, 50_000)  # 20 Hz: the bits, not the rate
        assert sitl.set_param("FS_EKF_ACTION", 0).param_value == 0
        sitl.takeoff(3.0)
        healthy = sitl.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & gps)
        assert healthy.onboard_control_sensors_present & gps
        assert sitl.set_param("SIM_GPS1_ENABLE", 0).param_value == 0
        start = sitl.wait("ATTITUDE").time_boot_ms
        sitl.wait("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & gps, timeout=30)
        cleared = sitl.wait("ATTITUDE").time_boot_ms
        assert cleared - start <= 1000, cleared - start
        report = sitl.wait("EKF_STATUS_REPORT", lambda m: not m.flags & absolute)
        assert report.flags & mavutil.mavlink.EKF_CONST_POS_MODE and report.flags & mavutil.mavlink.EKF_ATTITUDE
        assert sitl.wait("GPS_RAW_INT").fix_type == mavutil.mavlink.GPS_FIX_TYPE_NO_FIX
        assert sitl.wait("HEARTBEAT").custom_mode == 4  # still GUIDED: the failsafe is off
        assert sitl.set_param("SIM_GPS1_ENABLE", 1).param_value == 1
        sitl.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & gps, timeout=30)
        back = sitl.wait("EKF_STATUS_REPORT", lambda m: m.flags & absolute, timeout=30)
        assert not back.flags & mavutil.mavlink.EKF_CONST_POS_MODE
        assert sitl.wait("GPS_RAW_INT").fix_type == mavutil.mavlink.GPS_FIX_TYPE_3D_FIX
    finally:
        assert sitl.stop() == 0


def test_a_gps_glitch_is_refused_and_reported_and_the_health_returns(tmp_path: Path) -> None:
    """SIM_GPS1_GLTCH_X = 0.0002° (22 m north) while hovering on the EKF: the filter refuses the glitched fixes, so
    EKF_STATUS_REPORT's horizontal position test ratio passes 1 and SYS_STATUS clears its GPS health bit within 1 s
    of vehicle time, while the receiver still has its fix and the estimate stays where the vehicle is. With the
    glitch cleared the bit and the ratio return."""
    sitl = start_stepped(tmp_path, speedup=10.0)
    gps = mavutil.mavlink.MAV_SYS_STATUS_SENSOR_GPS
    try:
        for message in (mavutil.mavlink.MAVLINK_MSG_ID_SYS_STATUS, mavutil.mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT):
            sitl.command(mavutil.mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message, 50_000)
        assert sitl.set_param("FS_EKF_ACTION", 0).param_value == 0
        sitl.takeoff(3.0)
        sitl.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & gps)
        before = sitl.wait("LOCAL_POSITION_NED")
        assert sitl.set_param("SIM_GPS1_GLTCH_X", 0.0002).param_value == pytest.approx(0.0002)
        start = sitl.wait("ATTITUDE").time_boot_ms
        sitl.wait("SYS_STATUS", lambda m: not m.onboard_control_sensors_health & gps, timeout=30)
        assert sitl.wait("ATTITUDE").time_boot_ms - start <= 1000
        report = sitl.wait("EKF_STATUS_REPORT", lambda m: m.pos_horiz_variance > 1.0)
        assert report.flags & mavutil.mavlink.EKF_ATTITUDE
        assert sitl.wait("GPS_RAW_INT").fix_type == mavutil.mavlink.GPS_FIX_TYPE_3D_FIX  # a fix, a wrong one
        held = sitl.wait("LOCAL_POSITION_NED")
        assert abs(held.x - before.x) < 2.0  # not dragged 22 m north
        assert sitl.set_param("SIM_GPS1_GLTCH_X", 0.0).param_value == 0.0
        sitl.wait("SYS_STATUS", lambda m: m.onboard_control_sensors_health & gps, timeout=30)
        sitl.wait("EKF_STATUS_REPORT", lambda m: m.pos_horiz_variance < 1.0, timeout=30)
    finally:
        assert sitl.stop() == 0


def test_losing_the_gps_on_the_ekf_triggers_the_ekf_failsafe_and_lands(tmp_path: Path) -> None:
    """SIM_GPS1_ENABLE = 0 while hovering on the EKF: GPS_RAW_INT reports no fix, the filter's position variance grows
    past FS_EKF_THRESH, the EKF failsafe switches to LAND (STATUSTEXT, as ArduPilot), and the vehicle lands and
    disarms."""
    sitl = start_stepped(tmp_path, speedup=20.0)  # the vehicle's default: its EKF
    try:
        sitl.wait_aligned()
        sitl.takeoff(3.0)
        assert sitl.set_param("SIM_GPS1_ENABLE", 0).param_value == 0
        lost = sitl.wait("GPS_RAW_INT", lambda m: m.fix_type == mavutil.mavlink.GPS_FIX_TYPE_NO_FIX, timeout=30)
        assert lost.satellites_visible == 0
        text = sitl.statustext("EKF failsafe", timeout=120)
        assert "LAND" in text
        sitl.wait("HEARTBEAT", lambda m: m.custom_mode == 9)  # LAND
        assert sitl.wait_disarmed(timeout=120).custom_mode == 9  # landed and disarmed in LAND
    finally:
        assert sitl.stop() == 0
