"""The simulator's SIM_* parameters: the world's effects settable over MAVLink while flying, as ArduPilot SITL's.

ArduPilot's names, units and meanings where it has them (SIM_WIND_SPD [m/s], SIM_WIND_DIR [deg, the direction the
wind comes from], SIM_WIND_DIR_Z [deg, the wind's vertical angle: positive blows downward, as ArduPilot's rotation of
the wind vector], SIM_WIND_TURB [m/s], SIM_ENGINE_MUL [thrust factor], SIM_ENGINE_FAIL [bitmask of the motors
SIM_ENGINE_MUL applies to]) and for the sensors (SIM_ACC1_RND [m/s², vibration at full throttle], SIM_GYR1_RND
[deg/s], SIM_GPS1_ENABLE, SIM_GPS1_LAG_MS [ms], SIM_GPS1_HZ [Hz], SIM_GPS1_NUMSATS, SIM_GPS1_GLTCH_X/Y [deg of
latitude/longitude], SIM_GPS1_GLTCH_Z [m], SIM_BARO_RND [m], SIM_MAG_RND [mgauss], SIM_MAG1_OFS_X/Y/Z [mgauss, body
FRD]); project names for the rest. Their starting values come from the world profile (``--world``); a change takes
effect on the next tick and keeps the turbulence state, the sensors' biases and the applied failures.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from autopilot.frames import local_from_global
from autopilot.parameter_table import ParameterDefinition
from sitl.battery_pack import BatteryModel
from sitl.integrators import METHODS
from sitl.world.dryden import TURBULENCE_FROM_WIND
from sitl.world.profile import WorldProfile

SIM_DEFINITIONS: tuple[ParameterDefinition, ...] = (
    ParameterDefinition("SIM_WIND_SPD", 0.0, 0.0, 100.0, False, "wind speed [m/s]"),
    ParameterDefinition("SIM_WIND_DIR", 180.0, -360.0, 360.0, False, "direction the wind comes from [deg, NED]"),
    ParameterDefinition(
        "SIM_WIND_DIR_Z", 0.0, -90.0, 90.0, False, "vertical angle of the wind [deg]; positive blows downward"
    ),
    ParameterDefinition("SIM_WIND_TURB", 0.0, 0.0, 20.0, False, "Dryden vertical turbulence intensity σ_w [m/s]"),
    ParameterDefinition("SIM_ENGINE_MUL", 1.0, 0.0, 1.0, False, "thrust factor of the motors in SIM_ENGINE_FAIL"),
    ParameterDefinition("SIM_ENGINE_FAIL", 0, 0, 15, True, "bitmask of the motors SIM_ENGINE_MUL applies to"),
    ParameterDefinition("SIM_GPS1_ENABLE", 1, 0, 1, True, "0: the GPS delivers nothing (ArduPilot's)"),
    ParameterDefinition(
        "SIM_RC_FAIL", 0, 0, 2, True, "RC receiver failure: 0 none, 1 no pulses, 2 neutral sticks, throttle 950 µs"
    ),
    ParameterDefinition("SIM_GPS1_LAG_MS", 200, 0, 500, True, "GPS latency [ms]"),
    ParameterDefinition("SIM_GPS1_HZ", 10, 1, 20, True, "GPS update rate [Hz]"),
    ParameterDefinition("SIM_GPS1_NUMSATS", 10, 0, 50, True, "satellites the GPS reports"),
    ParameterDefinition("SIM_GPS1_GLTCH_X", 0.0, -1.0, 1.0, False, "GPS glitch: latitude offset [deg]"),
    ParameterDefinition("SIM_GPS1_GLTCH_Y", 0.0, -1.0, 1.0, False, "GPS glitch: longitude offset [deg]"),
    ParameterDefinition("SIM_GPS1_GLTCH_Z", 0.0, -1000.0, 1000.0, False, "GPS glitch: altitude offset [m]"),
    ParameterDefinition("SIM_ACC1_RND", 0.0, 0.0, 100.0, False, "accelerometer vibration at full throttle [m/s²]"),
    ParameterDefinition("SIM_GYR1_RND", 0.0, 0.0, 1000.0, False, "gyro vibration at full throttle [deg/s]"),
    ParameterDefinition("SIM_BARO_RND", 0.3, 0.0, 100.0, False, "barometer noise [m]"),
    ParameterDefinition("SIM_MAG_RND", 5.0, 0.0, 1000.0, False, "magnetometer noise [mgauss]"),
    ParameterDefinition("SIM_MAG1_OFS_X", 0.0, -2000.0, 2000.0, False, "magnetometer hard iron, forward [mgauss]"),
    ParameterDefinition("SIM_MAG1_OFS_Y", 0.0, -2000.0, 2000.0, False, "magnetometer hard iron, right [mgauss]"),
    ParameterDefinition("SIM_MAG1_OFS_Z", 0.0, -2000.0, 2000.0, False, "magnetometer hard iron, down [mgauss]"),
    ParameterDefinition("SIM_BATT_VOLTAGE", 12.6, 1.0, 60.0, False, "battery voltage when full [V] (its cells)"),
    ParameterDefinition("SIM_BATT_CAP_AH", 0.0, 0.0, 100.0, False, "battery capacity [Ah] (0: never depletes)"),
    ParameterDefinition("SIM_DRAG_ROTOR", 0.0, 0.0, 1.0, False, "rotor drag coefficient [N/((rad/s)(m/s))]"),
    ParameterDefinition("SIM_DRAG_BODY", 0.0, 0.0, 10.0, False, "body drag area C_D·A [m²]"),
    ParameterDefinition("SIM_SERVO_TC", 0.0, 0.0, 1.0, False, "tilt servo time constant [s] (0: exact)"),
    ParameterDefinition("SIM_MOTOR_TC", 0.0, 0.0, 1.0, False, "motor time constant [s] (0: ϖ̇ = U)"),
    ParameterDefinition(
        "SIM_SPEEDUP",
        1.0,
        0.01,
        10000.0,
        False,
        "sim time per wall time (ArduPilot SITL's; --speedup sets it at start)",
    ),
    ParameterDefinition(
        "SIM_INTEGRATOR",
        METHODS["ode3"],
        0,
        len(METHODS) - 1,
        True,
        "the plant's integrator: " + ", ".join(f"{i} {n}" for n, i in METHODS.items()) + " (tiltrotor-sim --method)",
    ),
)
SIM_BY_NAME = {d.name: d for d in SIM_DEFINITIONS}


def sim_values(profile: WorldProfile) -> dict[str, float]:
    """SIM_* values that describe ``profile`` (its wind as speed and angles; σ_w of its turbulence; its sensors; no
    glitch: the profile's timed glitch stays in the profile)."""
    wind = profile.wind
    sensors = profile.sensors
    speed = math.hypot(wind.speed_m_s, wind.vertical_m_s)
    return {
        "SIM_WIND_SPD": speed,
        "SIM_WIND_DIR": wind.direction_deg,
        "SIM_WIND_DIR_Z": -math.degrees(math.atan2(wind.vertical_m_s, wind.speed_m_s)) if speed > 0 else 0.0,
        "SIM_WIND_TURB": wind.turbulence_sigma_w_m_s(),
        "SIM_ENGINE_MUL": 1.0,
        "SIM_ENGINE_FAIL": 0.0,
        "SIM_GPS1_ENABLE": 1.0,
        "SIM_RC_FAIL": 0.0,
        "SIM_GPS1_LAG_MS": round(sensors.gps_lag_s * 1000.0),
        "SIM_GPS1_HZ": round(sensors.gps_rate_hz),
        "SIM_GPS1_NUMSATS": sensors.gps_satellites,
        "SIM_GPS1_GLTCH_X": 0.0,
        "SIM_GPS1_GLTCH_Y": 0.0,
        "SIM_GPS1_GLTCH_Z": 0.0,
        "SIM_ACC1_RND": sensors.vibration_accel_m_s2,
        "SIM_GYR1_RND": sensors.vibration_gyro_deg_s,
        "SIM_BARO_RND": sensors.baro_noise_m,
        "SIM_MAG_RND": sensors.mag_noise_gauss * 1000.0,
        "SIM_MAG1_OFS_X": sensors.mag_offset_x_mgauss,
        "SIM_MAG1_OFS_Y": sensors.mag_offset_y_mgauss,
        "SIM_MAG1_OFS_Z": sensors.mag_offset_z_mgauss,
        "SIM_BATT_VOLTAGE": 12.6,
        "SIM_BATT_CAP_AH": 0.0,
        "SIM_DRAG_ROTOR": profile.aero.rotor_drag_coefficient,
        "SIM_DRAG_BODY": profile.aero.body_drag_area_m2,
        "SIM_SERVO_TC": profile.servo.time_constant_s,
        "SIM_MOTOR_TC": profile.motor.time_constant_s,
        "SIM_INTEGRATOR": float(METHODS["ode3"]),  # the world does not choose it: the seed's ode3
    }


def world_from_sim_values(profile: WorldProfile, values: dict[str, float], latitude_deg: float = 0.0) -> WorldProfile:
    """``profile`` with the SIM_* values applied (the rest of the profile: servo limits, mismatch, gusts, failures,
    stays); ``latitude_deg`` of home scales SIM_GPS1_GLTCH_Y to metres. A non-zero SIM_GPS1_GLTCH_* is a glitch from
    now on, in place of the profile's."""
    tilt = math.radians(values["SIM_WIND_DIR_Z"])
    speed = values["SIM_WIND_SPD"]
    servo_tc = values["SIM_SERVO_TC"]
    servo = replace(
        profile.servo,
        time_constant_s=servo_tc,
        rate_limit_rad_s=profile.servo.rate_limit_rad_s if servo_tc > 0 else math.inf,
    )
    return replace(
        profile,
        wind=replace(
            profile.wind,
            speed_m_s=speed * math.cos(tilt),
            direction_deg=values["SIM_WIND_DIR"],
            vertical_m_s=-speed * math.sin(tilt),
            turbulence=_turbulence(profile, values["SIM_WIND_TURB"]),
        ),
        aero=replace(
            profile.aero, rotor_drag_coefficient=values["SIM_DRAG_ROTOR"], body_drag_area_m2=values["SIM_DRAG_BODY"]
        ),
        servo=servo,
        motor=replace(profile.motor, time_constant_s=values["SIM_MOTOR_TC"]),
        sensors=_sensors_from_sim_values(profile, values, latitude_deg),
    )


def _turbulence(profile: WorldProfile, sigma_w_m_s: float) -> str | float:
    """A "from_wind" profile keeps its rule while SIM_WIND_TURB is the σ_w it reported (σ_w then follows
    SIM_WIND_SPD); any other SIM_WIND_TURB is that σ_w [m/s]."""
    rule = profile.wind.turbulence == TURBULENCE_FROM_WIND
    return TURBULENCE_FROM_WIND if rule and sigma_w_m_s == profile.wind.turbulence_sigma_w_m_s() else float(sigma_w_m_s)


def _sensors_from_sim_values(profile: WorldProfile, values: dict[str, float], latitude_deg: float):
    sensors = profile.sensors
    glitch = (values["SIM_GPS1_GLTCH_X"], values["SIM_GPS1_GLTCH_Y"], values["SIM_GPS1_GLTCH_Z"])
    if any(glitch):
        north, east = local_from_global(latitude_deg, 0.0, latitude_deg + glitch[0], glitch[1])
        sensors = replace(
            sensors,
            gps_glitch_start_s=0.0,
            gps_glitch_end_s=math.inf,
            gps_glitch_north_m=north,
            gps_glitch_east_m=east,
            gps_glitch_up_m=glitch[2],
        )
    return replace(
        sensors,
        gps_lag_s=values["SIM_GPS1_LAG_MS"] / 1000.0,
        gps_rate_hz=float(values["SIM_GPS1_HZ"]),
        gps_satellites=int(values["SIM_GPS1_NUMSATS"]),
        vibration_accel_m_s2=values["SIM_ACC1_RND"],
        vibration_gyro_deg_s=values["SIM_GYR1_RND"],
        baro_noise_m=values["SIM_BARO_RND"],
        mag_noise_gauss=values["SIM_MAG_RND"] / 1000.0,
        mag_offset_x_mgauss=values["SIM_MAG1_OFS_X"],
        mag_offset_y_mgauss=values["SIM_MAG1_OFS_Y"],
        mag_offset_z_mgauss=values["SIM_MAG1_OFS_Z"],
    )


def engine_efficiency(values: dict[str, float]) -> np.ndarray:
    """Thrust factor of each rotor (4,): SIM_ENGINE_MUL for the motors in the SIM_ENGINE_FAIL mask, else 1."""
    mask = int(values["SIM_ENGINE_FAIL"])
    return np.array([values["SIM_ENGINE_MUL"] if mask & (1 << i) else 1.0 for i in range(4)])


def battery_model(values: dict[str, float]) -> BatteryModel:
    """The simulated pack of SIM_BATT_VOLTAGE and SIM_BATT_CAP_AH (:mod:`sitl.battery_pack`)."""
    return BatteryModel(full_voltage_v=values["SIM_BATT_VOLTAGE"], capacity_ah=values["SIM_BATT_CAP_AH"])
