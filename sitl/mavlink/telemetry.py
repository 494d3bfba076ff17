"""Telemetry: which messages the vehicle streams, at what default rates, and one encoder per message id.

Pure: every encoder takes a :class:`VehicleView` (the vehicle's state in MAVLink frames and units, built once per
telemetry round by the process) and returns the messages to send. No socket, no clock: the view carries the times.
Frames: NED world, FRD body (:mod:`autopilot.frames`); home is the local origin on the ground.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from autopilot import frames
from autopilot.estimator import (
    MEAS_BARO_HEIGHT,
    MEASUREMENT,
)
from autopilot.modes import Mode
from autopilot.navigation_health import NavigationHealth
from sitl.mavlink.conventions import ACTUATOR, ACTUATOR_COUNT, NAMED_DET, NAMED_GAIT_PHASE, NAMED_SPEEDUP
from sitl.mavlink.fields import wire_int
from sitl.mavlink.view import VehicleView

M = mavlink2
GPS_HDOP_CM, GPS_VDOP_CM = 121, 200
VERSION = (0, 1, 0)  # this project's, in AUTOPILOT_VERSION.os_sw_version
#: The ArduPilot Copter release whose MAVLink behaviour the vehicle follows (its GCS_MAVLink, AP_Mission, ModeAuto and
#: ModeRTL code as read for docs/sitl.md), in AUTOPILOT_VERSION.flight_sw_version: what ground stations gate on.
ARDUPILOT_COPTER_VERSION = (4, 6, 0)
_FIRMWARE_VERSION_TYPE_OFFICIAL = 255

# Default intervals [sim s]: what the vehicle sends before a ground station asks for anything. The flight's core
# (attitude, positions) at 10 Hz, the rest at MAVProxy's default stream rate (4 Hz) or slower; a ground station sets
# its own with REQUEST_DATA_STREAM or SET_MESSAGE_INTERVAL. Every streamable message is here, 0 for off by default.
DEFAULT_INTERVALS_S: dict[int, float] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    M.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: 0.2,
    M.MAVLINK_MSG_ID_ATTITUDE: 0.1,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 0.25,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: 0.0,  # streamable, off unless asked for
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 0.1,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 0.1,
    M.MAVLINK_MSG_ID_HOME_POSITION: 5.0,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    M.MAVLINK_MSG_ID_VFR_HUD: 0.25,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: 0.25,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: 0.25,
    M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: 0.5,  # three names each time
    M.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0,
    M.MAVLINK_MSG_ID_FENCE_STATUS: 1.0,  # sent only with FENCE_ENABLE
    M.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: 0.5,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: 0.0,  # on request (and REQUEST_MESSAGE), as ArduPilot
    M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: 1.0,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: 1.0,
    M.MAVLINK_MSG_ID_SIMSTATE: 0.25,
    M.MAVLINK_MSG_ID_SIM_STATE: 0.0,  # streamable (EXTRA1), off unless asked for: gcs-rerun asks
    M.MAVLINK_MSG_ID_SCALED_IMU: 0.25,
    M.MAVLINK_MSG_ID_RAW_IMU: 0.0,  # streamable (RAW_SENSORS), off unless asked for: SCALED_IMU carries the same
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: 0.25,
    M.MAVLINK_MSG_ID_RC_CHANNELS: 0.0,  # streamable (RC_CHANNELS), off unless asked for, as ArduPilot's SR*_RC_CHAN
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: 0.0,
}
# REQUEST_DATA_STREAM groups (MAV_DATA_STREAM) → messages.
DATA_STREAMS: dict[int, tuple[int, ...]] = {
    M.MAV_DATA_STREAM_RAW_SENSORS: (
        M.MAVLINK_MSG_ID_RAW_IMU,
        M.MAVLINK_MSG_ID_SCALED_IMU,
        M.MAVLINK_MSG_ID_SCALED_PRESSURE,
    ),
    M.MAV_DATA_STREAM_EXTENDED_STATUS: (
        M.MAVLINK_MSG_ID_SYS_STATUS,
        M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
        M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED,
        M.MAVLINK_MSG_ID_MISSION_CURRENT,
        M.MAVLINK_MSG_ID_GPS_RAW_INT,
        M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT,
        M.MAVLINK_MSG_ID_FENCE_STATUS,
        M.MAVLINK_MSG_ID_BATTERY_STATUS,
    ),
    M.MAV_DATA_STREAM_RC_CHANNELS: (M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, M.MAVLINK_MSG_ID_RC_CHANNELS),
    M.MAV_DATA_STREAM_POSITION: (M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, M.MAVLINK_MSG_ID_LOCAL_POSITION_NED),
    M.MAV_DATA_STREAM_EXTRA1: (
        M.MAVLINK_MSG_ID_ATTITUDE,
        M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
        M.MAVLINK_MSG_ID_ATTITUDE_TARGET,
        M.MAVLINK_MSG_ID_SIMSTATE,
        M.MAVLINK_MSG_ID_SIM_STATE,
    ),
    M.MAV_DATA_STREAM_EXTRA2: (M.MAVLINK_MSG_ID_VFR_HUD,),
    M.MAV_DATA_STREAM_EXTRA3: (
        M.MAVLINK_MSG_ID_SYSTEM_TIME,
        M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
        M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT,
        M.MAVLINK_MSG_ID_EKF_STATUS_REPORT,
    ),
}
DATA_STREAMS[M.MAV_DATA_STREAM_ALL] = tuple(m for group in DATA_STREAMS.values() for m in group)


Encoder = Callable[[VehicleView], list]

# What a vehicle of ArduPilot's reports as present and enabled: gyro, accelerometer, magnetometer, barometer, GPS,
# AHRS, motor outputs. Healthy: the same, less what the navigation health record says is not (GPS, magnetometer, AHRS).
_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
)


def _sensor_health(health: NavigationHealth) -> int:
    """_SENSORS less the GPS, magnetometer and AHRS bits the navigation health record clears."""
    bits = _SENSORS
    if not health.gps_healthy:
        bits &= ~M.MAV_SYS_STATUS_SENSOR_GPS
    if not health.magnetometer_healthy:
        bits &= ~M.MAV_SYS_STATUS_SENSOR_3D_MAG
    if not health.ahrs_healthy:
        bits &= ~M.MAV_SYS_STATUS_AHRS
    return bits


def ekf_flags(health: NavigationHealth) -> int:
    """EKF_STATUS_REPORT's flags from the health record, dropping as ArduPilot's do: no absolute horizontal position
    (nor its prediction) without a recent GPS fix, constant-position mode once it is lost while aligned."""
    flags = 0
    for valid, bit in (
        (health.attitude_valid, M.EKF_ATTITUDE),
        (health.velocity_horizontal_valid, M.EKF_VELOCITY_HORIZ),
        (health.velocity_vertical_valid, M.EKF_VELOCITY_VERT),
        (health.position_horizontal_relative_valid, M.EKF_POS_HORIZ_REL | M.EKF_PRED_POS_HORIZ_REL),
        (health.position_horizontal_absolute_valid, M.EKF_POS_HORIZ_ABS | M.EKF_PRED_POS_HORIZ_ABS),
        (health.position_vertical_absolute_valid, M.EKF_POS_VERT_ABS),
    ):
        if valid:
            flags |= bit
    if health.constant_position_mode:
        flags |= M.EKF_CONST_POS_MODE
    return flags


def health_flags_from_wire(ekf_status_flags: int, sensors_health: int) -> tuple[bool, ...]:
    """The health record's flags (:data:`~autopilot.navigation_health.HEALTH_FLAGS` order) as a ground station reads
    them back: from EKF_STATUS_REPORT.flags and SYS_STATUS.onboard_control_sensors_health (the inverse of
    :func:`ekf_flags` and :func:`_sensor_health`)."""
    return (
        bool(ekf_status_flags & M.EKF_ATTITUDE),
        bool(ekf_status_flags & M.EKF_VELOCITY_HORIZ),
        bool(ekf_status_flags & M.EKF_POS_HORIZ_ABS),
        bool(ekf_status_flags & M.EKF_POS_VERT_ABS),
        bool(ekf_status_flags & M.EKF_CONST_POS_MODE),
        bool(sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS),
        bool(sensors_health & M.MAV_SYS_STATUS_SENSOR_3D_MAG),
        bool(sensors_health & M.MAV_SYS_STATUS_AHRS),
    )


def heartbeat(v: VehicleView) -> list:
    """HEARTBEAT: a quadrotor with ArduPilot's autopilot id, so clients map mode names as for Copter."""
    base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
    if v.status.armed:
        base |= M.MAV_MODE_FLAG_SAFETY_ARMED
    status = M.MAV_STATE_ACTIVE if v.status.armed else M.MAV_STATE_STANDBY
    return [
        M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_ARDUPILOTMEGA, base, int(v.status.mode), status, 3
        )
    ]


def sys_status(v: VehicleView) -> list:
    # GEOFENCE present and enabled with FENCE_ENABLE, healthy unless breached (also when off: a ground station reads a
    # missing health bit as "fence breach"), as ArduPilot reports it. PREARM_CHECK is always present, enabled while the
    # arming checks are on (ARMING_CHECK ≠ 0) and then healthy when armed or passing (ArduPilot's GCS.cpp).
    fence = M.MAV_SYS_STATUS_GEOFENCE if v.fence.enabled else 0
    prearm = M.MAV_SYS_STATUS_PREARM_CHECK if v.status.arming_checks else 0
    health = (
        _sensor_health(v.navigation.health)
        | (M.MAV_SYS_STATUS_GEOFENCE if not v.fence.breached else 0)
        | (prearm if v.status.prearm_ok else 0)
    )
    battery = M.MAV_SYS_STATUS_SENSOR_BATTERY
    health |= battery if v.battery.level == 0 else 0
    return [
        M.MAVLink_sys_status_message(
            _SENSORS | M.MAV_SYS_STATUS_PREARM_CHECK | fence | battery,
            _SENSORS | prearm | fence | battery,
            health,
            0,
            wire_int(v.battery.voltage_v * 1000),
            wire_int(v.battery.current_a * 100),
            v.battery.remaining_pct,
            0,
            0,
            0,
            0,
            0,
            0,
        )
    ]


_CHARGE_STATE = (M.MAV_BATTERY_CHARGE_STATE_OK, M.MAV_BATTERY_CHARGE_STATE_LOW, M.MAV_BATTERY_CHARGE_STATE_CRITICAL)


def battery_status(v: VehicleView) -> list:
    """BATTERY_STATUS: one LiPo pack; its voltage in voltages[0] (cells unknown, as ArduPilot without cell monitoring),
    current [cA], charge [mAh] and energy [hJ] used, remaining %, the failsafe level as charge state."""
    voltages = [min(65534, wire_int(v.battery.voltage_v * 1000))] + [65535] * 9
    return [
        M.MAVLink_battery_status_message(
            0,
            M.MAV_BATTERY_FUNCTION_ALL,
            M.MAV_BATTERY_TYPE_LIPO,
            32767,
            voltages,
            wire_int(v.battery.current_a * 100),
            wire_int(v.battery.consumed_mah),
            wire_int(v.battery.consumed_j / 100.0),
            v.battery.remaining_pct,
            0,
            _CHARGE_STATE[v.battery.level],
        )
    ]


def fence_status(v: VehicleView) -> list:
    """FENCE_STATUS (with FENCE_ENABLE): breached now, breaches so far, the kind (MAXALT or BOUNDARY) and the time of
    the last [ms since boot]; mitigation not reported (UNKNOWN)."""
    if not v.fence.enabled:
        return []
    kind = (
        M.FENCE_BREACH_BOUNDARY
        if v.fence.breached & ~1
        else M.FENCE_BREACH_MAXALT
        if v.fence.breached
        else M.FENCE_BREACH_NONE
    )
    return [
        M.MAVLink_fence_status_message(
            1 if v.fence.breached else 0,
            min(v.fence.breach_count, 65535),
            kind,
            v.fence.breach_time_ms,
            M.FENCE_MITIGATE_UNKNOWN,
        )
    ]


def system_time(v: VehicleView) -> list:
    return [M.MAVLink_system_time_message(v.wall_unix_us, v.time_boot_ms)]


def attitude(v: VehicleView) -> list:
    return [M.MAVLink_attitude_message(v.time_boot_ms, *v.pose.rpy_ned_rad, *v.pose.rates_frd_rad_s)]


def attitude_quaternion(v: VehicleView) -> list:
    return [
        M.MAVLink_attitude_quaternion_message(
            v.time_boot_ms, *v.pose.quaternion_ned, *v.pose.rates_frd_rad_s, [0.0, 0.0, 0.0, 0.0]
        )
    ]


def attitude_target(v: VehicleView) -> list:
    """The decoupler's desired (φ, θ) and the setpoint's ψ; rates not given, thrust as in VFR_HUD (0..1)."""
    q = frames.quaternion_seed_to_ned(frames.quaternion_from_euler(np.asarray(v.control.desired_rpy_seed_rad)))
    ignore_rates = (
        M.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
        | M.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
        | M.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE
    )
    return [
        M.MAVLink_attitude_target_message(
            v.time_boot_ms, ignore_rates, [float(x) for x in q], 0.0, 0.0, 0.0, v.rotors.collective_thrust
        )
    ]


def local_position_ned(v: VehicleView) -> list:
    return [M.MAVLink_local_position_ned_message(v.time_boot_ms, *v.pose.position_ned_m, *v.pose.velocity_ned_m_s)]


def global_position_int(v: VehicleView) -> list:
    north, east, down = v.pose.position_ned_m
    lat, lon = v.home.to_global(north, east)
    heading = wire_int(math.degrees(v.pose.rpy_ned_rad[2]) % 360.0 * 100.0) % 36000
    return [
        M.MAVLink_global_position_int_message(
            v.time_boot_ms,
            wire_int(lat * 1e7),
            wire_int(lon * 1e7),
            wire_int((v.home.alt_m - down) * 1000),
            wire_int(-down * 1000),
            *(wire_int(x * 100) for x in v.pose.velocity_ned_m_s),
            heading,
        )
    ]


def home_position(v: VehicleView) -> list:
    """HOME_POSITION: home (the local origin unless DO_SET_HOME moved it), as latitude, longitude, altitude and as a
    local NED position."""
    north, east, down = (float(x) for x in v.home_ned_m)
    lat, lon = v.home.to_global(north, east)
    return [
        M.MAVLink_home_position_message(
            wire_int(lat * 1e7),
            wire_int(lon * 1e7),
            wire_int((v.home.alt_m - down) * 1000),
            north,
            east,
            down,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            v.wall_unix_us,
        )
    ]


def extended_sys_state(v: VehicleView) -> list:
    if not v.status.armed or not v.status.flying:
        landed = M.MAV_LANDED_STATE_ON_GROUND
    elif v.status.mode == Mode.LAND:
        landed = M.MAV_LANDED_STATE_LANDING
    else:
        landed = M.MAV_LANDED_STATE_IN_AIR
    # vtol_state: a multicopter, as ArduPilot Copter reports itself (its GCS_MAVLINK_Copter::vtol_state)
    return [M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_MC, landed)]


def vfr_hud(v: VehicleView) -> list:
    ground_speed = math.hypot(float(v.pose.velocity_ned_m_s[0]), float(v.pose.velocity_ned_m_s[1]))
    return [
        M.MAVLink_vfr_hud_message(
            ground_speed,
            ground_speed,
            wire_int(math.degrees(v.pose.rpy_ned_rad[2]) // 1 % 360),
            wire_int(100 * v.rotors.collective_thrust),
            float(v.home.alt_m - v.pose.position_ned_m[2]),
            float(-v.pose.velocity_ned_m_s[2]),
        )
    ]


def position_target_local_ned(v: VehicleView) -> list:
    """The propagated target the autopilot is flying."""
    return [
        M.MAVLink_position_target_local_ned_message(
            v.time_boot_ms,
            M.MAV_FRAME_LOCAL_NED,
            0,
            *v.control.target.position_ned_m,
            *v.control.target.velocity_ned_m_s,
            *v.control.target.accel_ned_m_s2,
            v.control.target.yaw_ned_rad,
            v.control.target.yaw_rate_ned_rad_s,
        )
    ]


def actuator_output_status(v: VehicleView) -> list:
    """The rotor speeds and tilts in the layout of ``conventions.ACTUATOR``."""
    actuators = [0.0] * ACTUATOR_COUNT
    actuators[ACTUATOR.rotor_speed.slice] = (float(x) for x in v.rotors.speed_rad_s)
    actuators[ACTUATOR.tilt.slice] = (float(a) for a in v.rotors.tilt_rad)
    return [M.MAVLink_actuator_output_status_message(wire_int(v.time_s * 1e6), 0xFF, actuators)]


def named_value_float(v: VehicleView) -> list:
    t = v.time_boot_ms
    return [
        M.MAVLink_named_value_float_message(t, NAMED_GAIT_PHASE.encode(), float(v.control.gait_phase)),
        M.MAVLink_named_value_float_message(t, NAMED_DET.encode(), float(v.control.decoupling_det)),
        M.MAVLink_named_value_float_message(t, NAMED_SPEEDUP.encode(), float(v.status.achieved_speedup)),
    ]


def mission_current(v: VehicleView) -> list:
    """MISSION_CURRENT: the current item and the mission's size (home included, as ArduPilot counts it)."""
    if v.mission.count <= 1:
        state = M.MISSION_STATE_NO_MISSION
    else:
        state = (
            M.MISSION_STATE_COMPLETE
            if v.mission.finished
            else M.MISSION_STATE_ACTIVE
            if v.mission.active
            else M.MISSION_STATE_NOT_STARTED
        )
    return [M.MAVLink_mission_current_message(v.mission.current, v.mission.count, state)]


def gps_raw_int(v: VehicleView) -> list:
    """GPS_RAW_INT: the receiver's last fix on the EKF (the simulated GPS, with its error and latency; no fix once the
    health record says it is lost, ``HealthGates.gps_timeout_s`` old); on truth a 3-D fix at the position the
    autopilot flies on."""
    fix, satellites = M.GPS_FIX_TYPE_3D_FIX, v.navigation.gps_satellites
    if not v.navigation.health.gps_fix:
        fix, satellites = M.GPS_FIX_TYPE_NO_FIX, 0
    if v.navigation.measurement is not None:
        position = frames.vector_seed_to_ned(v.navigation.measurement[MEASUREMENT.gps_position.slice])
        velocity = frames.vector_seed_to_ned(v.navigation.measurement[MEASUREMENT.gps_velocity.slice])
    else:
        position, velocity = v.pose.position_ned_m, v.pose.velocity_ned_m_s
    north, east, down = (float(x) for x in position)
    lat, lon = v.home.to_global(north, east)
    vn, ve = float(velocity[0]), float(velocity[1])
    course = wire_int(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0) % 36000 if math.hypot(vn, ve) > 0.1 else 0
    return [
        M.MAVLink_gps_raw_int_message(
            wire_int(v.time_s * 1e6),
            fix,
            wire_int(lat * 1e7),
            wire_int(lon * 1e7),
            wire_int((v.home.alt_m - down) * 1000),
            GPS_HDOP_CM,
            GPS_VDOP_CM,
            wire_int(math.hypot(vn, ve) * 100),
            course,
            satellites,
        )
    ]


def _imu_fields(m: np.ndarray) -> list[int]:
    """The IMU and magnetometer readings as SCALED_IMU/RAW_IMU carry them: body FRD, mG, mrad/s, mgauss (int16)."""
    accel = frames.body_vector_flu_to_frd(m[MEASUREMENT.accel.slice]) / 9.80665 * 1000.0
    gyro = frames.body_vector_flu_to_frd(m[MEASUREMENT.gyro.slice]) * 1000.0
    mag = frames.body_vector_flu_to_frd(m[MEASUREMENT.mag.slice]) * 1000.0
    return [max(-32768, min(32767, wire_int(float(x)))) for x in (*accel, *gyro, *mag)]


def scaled_imu(v: VehicleView) -> list:
    """SCALED_IMU: the simulated IMU and magnetometer (body FRD; mG, mrad/s, mgauss), on the EKF only."""
    if v.navigation.measurement is None:
        return []
    return [M.MAVLink_scaled_imu_message(v.time_boot_ms, *_imu_fields(v.navigation.measurement))]


def raw_imu(v: VehicleView) -> list:
    """RAW_IMU: the same readings in the same units as SCALED_IMU (ArduPilot sends calibrated values in both), with a
    µs timestamp; on the EKF only."""
    if v.navigation.measurement is None:
        return []
    return [M.MAVLink_raw_imu_message(wire_int(v.time_s * 1e6), *_imu_fields(v.navigation.measurement))]


def scaled_pressure(v: VehicleView) -> list:
    """SCALED_PRESSURE: the barometer's height as pressure (ISA: p = 1013.25 (1 − 2.25577e-5 h)^5.25588 hPa, h above
    mean sea level), 20 °C; on the EKF only."""
    if v.navigation.measurement is None:
        return []
    height = v.home.alt_m + float(v.navigation.measurement[MEAS_BARO_HEIGHT])
    pressure = 1013.25 * (1.0 - 2.25577e-5 * height) ** 5.25588
    return [M.MAVLink_scaled_pressure_message(v.time_boot_ms, pressure, 0.0, 2000)]


def gps_global_origin(v: VehicleView) -> list:
    """GPS_GLOBAL_ORIGIN: the local frame's origin, home on the ground."""
    return [
        M.MAVLink_gps_global_origin_message(
            wire_int(v.home.lat_deg * 1e7),
            wire_int(v.home.lon_deg * 1e7),
            wire_int(v.home.alt_m * 1000),
            wire_int(v.time_s * 1e6),
        )
    ]


def ekf_status_report(v: VehicleView) -> list:
    """EKF_STATUS_REPORT: the health record's flags (:func:`ekf_flags`) and, as ArduPilot's, the innovation test
    ratios √NIS / gate of the last GPS velocity, GPS position, height and heading corrections (1 at the gate; on truth:
    healthy, 0)."""
    h = v.navigation.health
    return [
        M.MAVLink_ekf_status_report_message(
            ekf_flags(h), h.velocity_test_ratio, h.position_test_ratio, h.height_test_ratio, h.heading_test_ratio, 0.0
        )
    ]


def simstate(v: VehicleView) -> list:
    """SIMSTATE (ardupilotmega): the simulator's truth, as ArduPilot SITL sends it: attitude [rad, NED], body rates
    [rad/s, FRD], position [degE7]; the accelerations are not reported (0)."""
    position, rpy, frd = v.truth.position_ned_m, v.truth.rpy_ned_rad, v.truth.rates_frd_rad_s
    lat, lon = v.home.to_global(float(position[0]), float(position[1]))
    return [
        M.MAVLink_simstate_message(
            float(rpy[0]),
            float(rpy[1]),
            float(rpy[2]),
            0.0,
            0.0,
            0.0,
            float(frd[0]),
            float(frd[1]),
            float(frd[2]),
            wire_int(lat * 1e7),
            wire_int(lon * 1e7),
        )
    ]


def sim_state(v: VehicleView) -> list:
    """SIM_STATE (common): the simulator's truth as ArduPilot SITL sends it: attitude quaternion and angles [rad,
    NED], body rates [rad/s, FRD], position [deg, m AMSL], velocity [m/s, NED]; accelerations and standard deviations
    not reported (0)."""
    truth = v.truth
    position, velocity, q = truth.position_ned_m, truth.velocity_ned_m_s, truth.quaternion_ned
    rpy, frd = truth.rpy_ned_rad, truth.rates_frd_rad_s
    lat, lon = v.home.to_global(float(position[0]), float(position[1]))
    return [
        M.MAVLink_sim_state_message(
            *(float(x) for x in q),
            *(float(x) for x in rpy),
            0.0,
            0.0,
            0.0,
            *(float(x) for x in frd),
            lat,
            lon,
            v.home.alt_m - float(position[2]),
            0.0,
            0.0,
            *(float(x) for x in velocity),
            wire_int(lat * 1e7),
            wire_int(lon * 1e7),
        )
    ]


def nav_controller_output(v: VehicleView) -> list:
    """NAV_CONTROLLER_OUTPUT: the desired roll and pitch [deg], the bearing to the target and its horizontal distance,
    the altitude error [m] (target minus vehicle, up positive)."""
    offset = v.control.target.position_ned_m - v.pose.position_ned_m
    dn, de = float(offset[0]), float(offset[1])
    bearing = wire_int(math.degrees(math.atan2(de, dn))) % 360 if math.hypot(dn, de) > 0.01 else 0
    rpy = frames.euler_seed_to_ned(np.asarray(v.control.desired_rpy_seed_rad))
    return [
        M.MAVLink_nav_controller_output_message(
            float(math.degrees(rpy[0])),
            float(math.degrees(rpy[1])),
            bearing,
            bearing,
            min(65535, wire_int(math.hypot(dn, de))),
            float(-offset[2]),
            0.0,
            0.0,
        )
    ]


def autopilot_version(v: VehicleView) -> list:
    """AUTOPILOT_VERSION: ArduPilot Copter's capability bits (GCS_MAVLINK_Copter::capabilities and the common ones)
    for what this vehicle implements, the parameter encoding as ArduPilot 4.6 declares it (PARAM_FLOAT, bit 2, the C
    cast's older name; not the newer PARAM_ENCODE_C_CAST, which ArduPilot does not set); the ArduPilot Copter version
    it follows as flight_sw_version, this project's version as os_sw_version (each major << 24 | minor << 16 | patch
    << 8 | type, ArduPilot's layout)."""
    capabilities = (
        M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
        | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
        | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
        | M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
        | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
        | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
        | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
        | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
        | M.MAV_PROTOCOL_CAPABILITY_FTP
        | M.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
    )
    return [
        M.MAVLink_autopilot_version_message(
            capabilities,
            _version_word(ARDUPILOT_COPTER_VERSION),
            0,
            _version_word(VERSION),
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            v.status.system_id,
            [0] * 18,
        )
    ]


def _version_word(version: tuple[int, int, int]) -> int:
    major, minor, patch = version
    return (major << 24) | (minor << 16) | (patch << 8) | _FIRMWARE_VERSION_TYPE_OFFICIAL


#: PWM of the outputs in SERVO_OUTPUT_RAW [µs]: a rotor from 1000 (stopped) to 2000 (ϖ_max), linear in |ϖ| (MOT_PWM_MIN
#: and MOT_PWM_MAX's defaults); a tilt servo 1500 at α = 0, ±500 at ±90°, clipped to 1000–2000.
PWM_MIN_US, PWM_MAX_US, PWM_TRIM_US = 1000, 2000, 1500
_UNUSED_RC = 65535  # UINT16_MAX: channel unused
_RSSI_UNKNOWN = 255


def rc_channels(v: VehicleView) -> list:
    """RC_CHANNELS: the 16 channels the autopilot reads (the simulated receiver with the ground station's overrides
    over it, :mod:`autopilot.rc_input`), 17 and 18 unused; chancount 0 and every channel unused without RC input
    (SIM_RC_FAIL 1, no override)."""
    if v.rc_us is None:
        return [M.MAVLink_rc_channels_message(v.time_boot_ms, 0, *[_UNUSED_RC] * 18, _RSSI_UNKNOWN)]
    channels = [min(_UNUSED_RC, wire_int(us)) for us in v.rc_us]
    unused = [_UNUSED_RC] * (18 - len(channels))
    return [M.MAVLink_rc_channels_message(v.time_boot_ms, len(channels), *channels, *unused, _RSSI_UNKNOWN)]


def servo_output_raw(v: VehicleView) -> list:
    """SERVO_OUTPUT_RAW: servo1–4 the rotors, servo5–8 the tilt servos, as PWM (``PWM_*``: docs/sitl.md)."""
    rotors = v.rotors
    motors = [
        wire_int(PWM_MIN_US + (PWM_MAX_US - PWM_MIN_US) * min(1.0, abs(float(w)) / rotors.speed_max_rad_s))
        for w in rotors.speed_rad_s
    ]
    half_range = (PWM_MAX_US - PWM_MIN_US) / 2.0
    tilts = [
        wire_int(min(PWM_MAX_US, max(PWM_MIN_US, PWM_TRIM_US + half_range * float(a) / (math.pi / 2.0))))
        for a in rotors.tilt_rad
    ]
    return [M.MAVLink_servo_output_raw_message(wire_int(v.time_s * 1e6), 0, *motors, *tilts)]


def vibration(v: VehicleView) -> list:
    """VIBRATION: the accelerometer's motor vibration (the sensor model's 1σ per axis, m/s²; 0 on an ideal IMU),
    no clipping counted."""
    level = float(v.navigation.vibration_m_s2)
    return [M.MAVLink_vibration_message(wire_int(v.time_s * 1e6), level, level, level, 0, 0, 0)]


def power_status(v: VehicleView) -> list:
    """POWER_STATUS: a 5 V board supply from a valid brick (ArduPilot SITL's 5000 mV), no servo rail measured."""
    return [M.MAVLink_power_status_message(5000, 0, M.MAV_POWER_STATUS_BRICK_VALID)]


def meminfo(v: VehicleView) -> list:
    """MEMINFO: free memory as a flight controller reports it; a simulated one has no shortage (64 KiB and 1 MiB)."""
    return [M.MAVLink_meminfo_message(0, 65535, 1 << 20)]


#: Message id → encoder: every message the vehicle can send on request (REQUEST_MESSAGE) or stream.
ENCODERS: dict[int, Encoder] = {
    M.MAVLINK_MSG_ID_HEARTBEAT: heartbeat,
    M.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    M.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
    M.MAVLINK_MSG_ID_ATTITUDE: attitude,
    M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    M.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    M.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    M.MAVLINK_MSG_ID_VFR_HUD: vfr_hud,
    M.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: position_target_local_ned,
    M.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: actuator_output_status,
    M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: named_value_float,
    M.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    M.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    M.MAVLINK_MSG_ID_FENCE_STATUS: fence_status,
    M.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    M.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int,
    M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN: gps_global_origin,
    M.MAVLINK_MSG_ID_EKF_STATUS_REPORT: ekf_status_report,
    M.MAVLINK_MSG_ID_SIMSTATE: simstate,
    M.MAVLINK_MSG_ID_SIM_STATE: sim_state,
    M.MAVLINK_MSG_ID_SCALED_IMU: scaled_imu,
    M.MAVLINK_MSG_ID_RAW_IMU: raw_imu,
    M.MAVLINK_MSG_ID_SCALED_PRESSURE: scaled_pressure,
    M.MAVLINK_MSG_ID_NAV_CONTROLLER_OUTPUT: nav_controller_output,
    M.MAVLINK_MSG_ID_RC_CHANNELS: rc_channels,
    M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: servo_output_raw,
    M.MAVLINK_MSG_ID_VIBRATION: vibration,
    M.MAVLINK_MSG_ID_POWER_STATUS: power_status,
    M.MAVLINK_MSG_ID_MEMINFO: meminfo,
}
assert set(DEFAULT_INTERVALS_S) <= set(ENCODERS)


def encode(message_id: int, view: VehicleView) -> list:
    """The messages of ``message_id`` for ``view`` (empty if the vehicle does not send it)."""
    encoder = ENCODERS.get(message_id)
    return encoder(view) if encoder is not None else []
