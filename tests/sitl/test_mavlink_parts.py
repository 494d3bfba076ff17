"""The vehicle's MAVLink face, part by part, without a socket: telemetry encoders, the parameter store and file,
MAVLink FTP answers, the command and message tables."""

from __future__ import annotations

import math
import struct
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from autopilot.estimator import MEAS_BARO_HEIGHT, MEAS_SIZE, MEASUREMENT
from autopilot.modes import Mode
from autopilot.parameter_table import ParameterError
from sitl.mavlink import ftp
from sitl.mavlink.commands import COMMANDS
from sitl.mavlink.handlers import HANDLERS
from sitl.mavlink.params import DEFINITIONS, ParameterStore, load_params_file, param_name, vehicle_defaults
from sitl.mavlink.telemetry import DATA_STREAMS, DEFAULT_INTERVALS_S, ENCODERS, encode
from sitl.mavlink.view import (
    BatteryView,
    ControlView,
    FenceView,
    Home,
    NavigationView,
    Pose,
    Rotors,
    StatusView,
    TargetView,
    VehicleView,
)

M = mavlink2
HOME = Home(35.0, 139.0, 40.0)


def _view(**changes) -> VehicleView:
    """A vehicle in GUIDED flight 10 m north, 5 m west, 3 m up; ``changes`` replace sub-views whole (``status=...``)."""
    yaw = 0.5  # seed ψ; NED yaw −0.5
    pose = Pose(
        np.array([10.0, -5.0, -3.0]),
        np.array([3.0, 4.0, -1.0]),
        frames.rotation_from_euler(0.1, -0.2, yaw),
        np.array([0.1, 0.2, 0.3]),
    )
    target = TargetView(np.arange(3.0), np.arange(3.0, 6.0), np.arange(6.0, 9.0), -0.5, 0.0)
    fields = dict(
        time_s=12.3456,
        wall_unix_us=1_700_000_000_000_000,
        pose=pose,
        truth=pose,
        rotors=Rotors(np.array([-400.0, 400, -400, 400]), 800.0, np.array([0.1, -0.1, 0.1, -0.1])),
        control=ControlView(np.zeros(3), 0.9, 0.25, target),
        status=StatusView(Mode.GUIDED, armed=True, flying=True, prearm_ok=True, system_id=1, achieved_speedup=10.0),
        home=HOME,
        navigation=NavigationView(measurement=_MEASUREMENT),
    )
    fields.update(changes)
    return VehicleView(**fields)


_MEASUREMENT = np.zeros(MEAS_SIZE)
_MEASUREMENT[MEASUREMENT.accel.slice] = (0.1, -0.2, 9.8)  # FLU: +g up at rest
_MEASUREMENT[MEASUREMENT.mag.slice] = (0.3, 0.04, -0.35)
_MEASUREMENT[MEAS_BARO_HEIGHT] = 3.0
_MEASUREMENT[MEASUREMENT.gps_position.slice] = (11.0, 4.0, 2.5)  # seed frame: 11 m north, 4 m west


def _roundtrip(message):
    """Pack and parse again, as a ground station would read it."""
    parser = M.MAVLink(None)
    return parser.parse_buffer(message.pack(M.MAVLink(None, srcSystem=1, srcComponent=1)))[0]


def test_every_streamed_message_and_every_group_member_has_an_encoder() -> None:
    assert set(DEFAULT_INTERVALS_S) <= set(ENCODERS)
    assert {m for group in DATA_STREAMS.values() for m in group} <= set(ENCODERS)
    view = _view(fence=FenceView(enabled=True, breached=4, breach_count=2), battery=BatteryView(level=1))
    for message_id in ENCODERS:
        messages = encode(message_id, view)
        assert messages and all(m.get_msgId() == message_id for m in messages)
        for message in messages:
            _roundtrip(message)  # packs: every field in range of its wire type
    assert encode(M.MAVLINK_MSG_ID_FENCE_STATUS, _view()) == []  # no fence enabled: nothing, not a crash
    fence = _roundtrip(encode(M.MAVLINK_MSG_ID_FENCE_STATUS, view)[0])
    assert (fence.breach_status, fence.breach_count, fence.breach_type) == (1, 2, M.FENCE_BREACH_BOUNDARY)
    battery = _roundtrip(encode(M.MAVLINK_MSG_ID_BATTERY_STATUS, view)[0])
    assert battery.voltages[0] == 12600 and battery.voltages[1] == 65535
    assert battery.charge_state == M.MAV_BATTERY_CHARGE_STATE_LOW
    on_truth = _view(navigation=NavigationView())  # no simulated sensors on truth: no sensor messages
    assert encode(M.MAVLINK_MSG_ID_SCALED_IMU, on_truth) == encode(M.MAVLINK_MSG_ID_SCALED_PRESSURE, on_truth) == []
    imu = _roundtrip(encode(M.MAVLINK_MSG_ID_SCALED_IMU, view)[0])
    assert (imu.xacc, imu.yacc, imu.zacc) == (10, 20, -999)  # FRD, mG
    fix = _roundtrip(encode(M.MAVLINK_MSG_ID_GPS_RAW_INT, view)[0])  # on the EKF: the receiver's own fix
    assert (fix.lat, fix.lon) == tuple(int(round(x * 1e7)) for x in HOME.to_global(11.0, -4.0))
    assert fix.alt == int(round((HOME.alt_m + 2.5) * 1000))
    pressure = _roundtrip(encode(M.MAVLINK_MSG_ID_SCALED_PRESSURE, view)[0])
    assert pressure.press_abs == pytest.approx(1013.25 * (1 - 2.25577e-5 * (HOME.alt_m + 3.0)) ** 5.25588, rel=1e-6)


def test_encoders_carry_frames_units_and_state() -> None:
    view = _view()
    heartbeat = _roundtrip(encode(M.MAVLINK_MSG_ID_HEARTBEAT, view)[0])
    assert heartbeat.custom_mode == 4 and heartbeat.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert (
        not encode(M.MAVLINK_MSG_ID_HEARTBEAT, _view(status=replace(_view().status, armed=False)))[0].base_mode
        & M.MAV_MODE_FLAG_SAFETY_ARMED
    )
    status = encode(M.MAVLINK_MSG_ID_SYS_STATUS, _view(status=replace(_view().status, prearm_ok=False)))[0]
    assert not status.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    attitude = encode(M.MAVLINK_MSG_ID_ATTITUDE, view)[0]
    assert (attitude.roll, attitude.pitch, attitude.yaw) == pytest.approx((0.1, 0.2, -0.5))  # pitch, yaw flip
    assert (attitude.rollspeed, attitude.pitchspeed, attitude.yawspeed) == pytest.approx((0.1, -0.2, -0.3))
    assert attitude.time_boot_ms == 12346
    position = encode(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, view)[0]
    assert position.relative_alt == 3000 and position.alt == 43000 and (position.vx, position.vy) == (300, 400)
    north, east = HOME.to_local(position.lat * 1e-7, position.lon * 1e-7)
    assert (north, east) == pytest.approx((10.0, -5.0), abs=0.02)
    assert position.hdg == round(math.degrees(-0.5) % 360 * 100)
    hud = encode(M.MAVLINK_MSG_ID_VFR_HUD, view)[0]
    assert hud.groundspeed == pytest.approx(5.0) and hud.climb == pytest.approx(1.0) and hud.throttle == 25
    target = encode(M.MAVLINK_MSG_ID_ATTITUDE_TARGET, view)[0]
    assert list(target.q) == pytest.approx([1.0, 0.0, 0.0, 0.0])  # zero desired attitude: identity
    names = {m.name: m.value for m in encode(M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, view)}
    assert names == pytest.approx({"GAIT_PHASE": 0.25, "DET_A": 0.9, "SPEEDUP": 10.0})
    gps = encode(M.MAVLINK_MSG_ID_GPS_RAW_INT, _view(navigation=NavigationView()))[0]  # on truth: the flown position
    assert gps.fix_type == M.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible >= 6 and gps.eph < 200
    assert (gps.lat, gps.lon, gps.alt) == (position.lat, position.lon, position.alt) and gps.vel == 500
    assert gps.cog == round(math.degrees(math.atan2(4.0, 3.0)) * 100)
    assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_3D_MAG  # MAVSDK's health needs it
    ekf = encode(M.MAVLINK_MSG_ID_EKF_STATUS_REPORT, view)[0]
    assert ekf.flags & M.EKF_POS_HORIZ_ABS and not ekf.flags & M.EKF_CONST_POS_MODE
    nav = encode(M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT, view)[0]
    # target (0, 1, 2) NED against the vehicle at (10, −5, −3): 11.7 m away, bearing 151°, 5 m below the vehicle
    assert nav.wp_dist == 12 and nav.target_bearing == round(math.degrees(math.atan2(6.0, -10.0))) % 360
    assert nav.alt_error == pytest.approx(-5.0)
    origin = encode(M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, view)[0]
    assert (origin.latitude, origin.altitude) == (350000000, 40000)
    landed = encode(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, _view(status=replace(_view().status, mode=Mode.LAND)))[0]
    assert landed.landed_state == M.MAV_LANDED_STATE_LANDING


def test_home_conversions_are_inverse() -> None:
    for north, east in ((0.0, 0.0), (120.0, -45.5), (-3000.0, 2500.0)):
        assert HOME.to_local(*HOME.to_global(north, east)) == pytest.approx((north, east), abs=1e-6)


def test_parameter_store_refuses_without_changing_and_saves_atomically(tmp_path: Path) -> None:
    path = tmp_path / "vehicle.parm"
    store = ParameterStore(vehicle_defaults(), path)
    for name, value, reason in [
        ("NOPE", 1.0, "unknown parameter"),
        ("GAIT_TYPE", 1.5, "must be an integer"),
        ("GAIT_PERIOD", math.nan, "finite"),
        ("FRAME_CLASS", 2.0, r"Param write denied \(FRAME_CLASS\)"),
    ]:
        with pytest.raises(ParameterError, match=reason):
            store.candidate(name, value)
    assert store.values == vehicle_defaults() and not path.exists()
    candidate, _ = store.candidate("LAND_SPEED", 80)
    store.commit(candidate, "LAND_SPEED")
    assert path.read_text() == "LAND_SPEED 80\n" and not path.with_suffix(".parm.tmp").exists()
    assert load_params_file(path) == {"LAND_SPEED": 80.0}
    message = _roundtrip(store.param_value(store.index_of("LAND_SPEED")))
    assert message.param_id == "LAND_SPEED" and message.param_value == pytest.approx(80)
    assert message.param_count == len(DEFINITIONS)
    assert store.index_of("NOPE") is None and store.index_of("", len(DEFINITIONS)) is None
    # out of range: stored and echoed as sent (ArduPilot's answer), flown constrained into the range
    candidate, used = store.candidate("LAND_SPEED", 999.0)
    assert used == 200.0 and candidate["LAND_SPEED"] == 200.0
    store.commit(candidate, "LAND_SPEED", 999.0)
    assert store["LAND_SPEED"] == 200.0 and path.read_text() == "LAND_SPEED 999\n"
    assert _roundtrip(store.param_value(store.index_of("LAND_SPEED"))).param_value == pytest.approx(999.0)
    assert load_params_file(path) == {"LAND_SPEED": 999.0}
    assert param_name(b"GAIT_TYPE\x00\x00\x00") == "GAIT_TYPE"


def test_a_bad_params_file_is_named_by_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.parm"
    path.write_text("# comment\nLAND_SPEED 70\nGAIT_PERIOD 1 2\n")
    with pytest.raises(ValueError, match=r"bad.parm:3: expected 'NAME VALUE'"):
        load_params_file(path)
    path.write_text("LAND_SPEED 70\nGAIT_TYPE 1.5\n")
    with pytest.raises(ValueError, match=r"bad.parm:2: GAIT_TYPE must be an integer"):
        load_params_file(path)
    # out of range is kept as set (the vehicle flies it constrained); read-only lines of a `param save` are skipped
    path.write_text("LAND_SPEED 700\nFRAME_CLASS 1\n")
    assert load_params_file(path) == {"LAND_SPEED": 700.0}


def _ftp(opcode: int, seq: int = 41) -> tuple[int, int, int, int, bytes]:
    reply = ftp.reply(struct.pack("<HBB", seq, 3, opcode) + bytes(8))
    assert len(reply) == ftp.PAYLOAD_SIZE
    seq_out, session, reply_opcode, size, request = struct.unpack_from("<HBBBB", reply)
    assert session == 3 and request == opcode
    return seq_out, reply_opcode, size, request, reply[12 : 12 + size]


def test_ftp_answers_without_a_file_system() -> None:
    assert _ftp(ftp.RESET_SESSIONS)[:3] == (42, ftp.ACK, 0)
    assert _ftp(ftp.TERMINATE_SESSION, seq=65535)[0] == 0  # sequence wraps
    assert _ftp(ftp.OPEN_FILE_RO)[1] == ftp.NAK and _ftp(ftp.OPEN_FILE_RO)[4] == bytes([ftp.ERR_FILE_NOT_FOUND])
    assert _ftp(ftp.LIST_DIRECTORY)[4] == bytes([ftp.ERR_FILE_NOT_FOUND])
    assert _ftp(30)[4] == bytes([ftp.ERR_UNKNOWN_COMMAND])
    with pytest.raises(ValueError, match="no header"):
        ftp.reply(b"\x01\x02")


def test_dispatch_tables_are_explicit() -> None:
    assert {
        M.MAV_CMD_COMPONENT_ARM_DISARM,
        M.MAV_CMD_DO_SET_MODE,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_NAV_LAND,
        M.MAV_CMD_SET_MESSAGE_INTERVAL,
        M.MAV_CMD_REQUEST_MESSAGE,
    } <= set(COMMANDS)
    assert {
        M.MAVLINK_MSG_ID_COMMAND_LONG,
        M.MAVLINK_MSG_ID_COMMAND_INT,
        M.MAVLINK_MSG_ID_PARAM_SET,
        M.MAVLINK_MSG_ID_SET_POSITION_TARGET_LOCAL_NED,
        M.MAVLINK_MSG_ID_HEARTBEAT,
    } <= set(HANDLERS)
    assert all(message_id in M.mavlink_map for message_id in HANDLERS)


def test_the_params_file_keeps_what_a_ground_station_set_and_nothing_else(tmp_path: Path) -> None:
    """A world's SIM_* values (here SIM_WIND_DIR 0, the table's default 180) are not written to the --params file,
    which would freeze them for the next start with another world; what a client set is, even a value equal to the
    table's default, and what the file held at start stays in it."""
    path = tmp_path / "vehicle.parm"
    values = {**vehicle_defaults(), "SIM_WIND_DIR": 0.0, "SIM_WIND_SPD": 3.0}  # as --world realistic gives them
    store = ParameterStore(values, path, stored={"WPNAV_SPEED": 500.0})
    candidate, _ = store.candidate("LAND_SPEED", 80)
    store.commit(candidate, "LAND_SPEED")
    assert load_params_file(path) == {"WPNAV_SPEED": 500.0, "LAND_SPEED": 80.0}
    candidate, _ = store.candidate("SIM_WIND_DIR", 180)
    store.commit(candidate, "SIM_WIND_DIR")
    assert load_params_file(path) == {"WPNAV_SPEED": 500.0, "LAND_SPEED": 80.0, "SIM_WIND_DIR": 180.0}
    assert store.values["SIM_WIND_SPD"] == 3.0 and "SIM_WIND_SPD" not in load_params_file(path)


def test_the_prearm_bit_is_enabled_while_the_arming_checks_are_on_as_ardupilots_gcs_reports_it() -> None:
    """ArduPilot's SYS_STATUS: PREARM_CHECK always present; enabled while ARMING_CHECK ≠ 0, and then healthy when
    the checks pass (or armed); with the checks off neither enabled nor healthy (no verdict to read). Autotest's
    wait_ready_to_arm reads the bit in all three."""
    bit = M.MAV_SYS_STATUS_PREARM_CHECK
    for checks, ok, enabled, healthy in (
        (True, True, True, True),
        (True, False, True, False),
        (False, True, False, False),
        (False, False, False, False),
    ):
        status = _view(status=replace(_view().status, arming_checks=checks, prearm_ok=ok)).status
        message = _roundtrip(encode(M.MAVLINK_MSG_ID_SYS_STATUS, _view(status=status))[0])
        assert message.onboard_control_sensors_present & bit
        assert bool(message.onboard_control_sensors_enabled & bit) == enabled, (checks, ok)
        assert bool(message.onboard_control_sensors_health & bit) == healthy, (checks, ok)


def test_extended_sys_state_says_multicopter_as_ardupilot_copter() -> None:
    """ArduPilot Copter's EXTENDED_SYS_STATE.vtol_state is MAV_VTOL_STATE_MC whatever it does; the landed state
    follows the vehicle (ON_GROUND disarmed, IN_AIR flying, LANDING in LAND)."""
    for armed, flying, mode, landed in (
        (False, False, Mode.LOITER, M.MAV_LANDED_STATE_ON_GROUND),
        (True, True, Mode.GUIDED, M.MAV_LANDED_STATE_IN_AIR),
        (True, True, Mode.LAND, M.MAV_LANDED_STATE_LANDING),
    ):
        status = replace(_view().status, armed=armed, flying=flying, mode=mode)
        message = _roundtrip(encode(M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, _view(status=status))[0])
        assert (message.vtol_state, message.landed_state) == (M.MAV_VTOL_STATE_MC, landed)
