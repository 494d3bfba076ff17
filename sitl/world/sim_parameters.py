"""The simulator's SIM_* parameters: the world's effects settable over MAVLink while flying, as ArduPilot SITL's.

ArduPilot's names, units and meanings where it has them (SIM_WIND_SPD [m/s], SIM_WIND_DIR [deg, the direction the
wind comes from], SIM_WIND_DIR_Z [deg, the wind's vertical angle: positive blows downward, as ArduPilot's rotation of
the wind vector], SIM_WIND_TURB [m/s], SIM_ENGINE_MUL [thrust factor], SIM_ENGINE_FAIL [bitmask of the motors
SIM_ENGINE_MUL applies to]); project names for the rest. Their starting values come from the world profile
(``--world``); a change takes effect on the next tick and keeps the turbulence state and applied failures.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from autopilot.parameter_table import ParameterDefinition
from sitl.world.profile import WorldProfile

SIM_DEFINITIONS: tuple[ParameterDefinition, ...] = (
    ParameterDefinition("SIM_WIND_SPD", 0.0, 0.0, 100.0, False, "wind speed [m/s]"),
    ParameterDefinition("SIM_WIND_DIR", 180.0, -360.0, 360.0, False, "direction the wind comes from [deg, NED]"),
    ParameterDefinition("SIM_WIND_DIR_Z", 0.0, -90.0, 90.0, False,
                        "vertical angle of the wind [deg]; positive blows downward"),
    ParameterDefinition("SIM_WIND_TURB", 0.0, 0.0, 20.0, False, "Dryden vertical turbulence intensity σ_w [m/s]"),
    ParameterDefinition("SIM_ENGINE_MUL", 1.0, 0.0, 1.0, False, "thrust factor of the motors in SIM_ENGINE_FAIL"),
    ParameterDefinition("SIM_ENGINE_FAIL", 0, 0, 15, True, "bitmask of the motors SIM_ENGINE_MUL applies to"),
    ParameterDefinition("SIM_GPS_DISABLE", 0, 0, 1, True, "1: the GPS delivers nothing (ArduPilot's)"),
    ParameterDefinition("SIM_DRAG_ROTOR", 0.0, 0.0, 1.0, False, "rotor drag coefficient [N/((rad/s)(m/s))]"),
    ParameterDefinition("SIM_DRAG_BODY", 0.0, 0.0, 10.0, False, "body drag area C_D·A [m²]"),
    ParameterDefinition("SIM_SERVO_TC", 0.0, 0.0, 1.0, False, "tilt servo time constant [s] (0: exact)"),
    ParameterDefinition("SIM_MOTOR_TC", 0.0, 0.0, 1.0, False, "motor time constant [s] (0: ϖ̇ = U)"),
)
SIM_BY_NAME = {d.name: d for d in SIM_DEFINITIONS}


def sim_values(profile: WorldProfile) -> dict[str, float]:
    """SIM_* values that describe ``profile`` (its wind as speed and angles; σ_w of its turbulence)."""
    wind = profile.wind
    speed = math.hypot(wind.speed_m_s, wind.vertical_m_s)
    return {
        "SIM_WIND_SPD": speed,
        "SIM_WIND_DIR": wind.direction_deg,
        "SIM_WIND_DIR_Z": -math.degrees(math.atan2(wind.vertical_m_s, wind.speed_m_s)) if speed > 0 else 0.0,
        "SIM_WIND_TURB": wind.turbulence_sigma_w_m_s(),
        "SIM_ENGINE_MUL": 1.0,
        "SIM_ENGINE_FAIL": 0.0,
        "SIM_GPS_DISABLE": 0.0,
        "SIM_DRAG_ROTOR": profile.aero.rotor_drag_coefficient,
        "SIM_DRAG_BODY": profile.aero.body_drag_area_m2,
        "SIM_SERVO_TC": profile.servo.time_constant_s,
        "SIM_MOTOR_TC": profile.motor.time_constant_s,
    }


def world_from_sim_values(profile: WorldProfile, values: dict[str, float]) -> WorldProfile:
    """``profile`` with the SIM_* values applied (the rest of the profile: servo limits, mismatch, gusts, failures,
    stays)."""
    tilt = math.radians(values["SIM_WIND_DIR_Z"])
    speed = values["SIM_WIND_SPD"]
    servo_tc = values["SIM_SERVO_TC"]
    servo = replace(profile.servo, time_constant_s=servo_tc,
                    rate_limit_rad_s=profile.servo.rate_limit_rad_s if servo_tc > 0 else math.inf)
    return replace(
        profile,
        wind=replace(profile.wind, speed_m_s=speed * math.cos(tilt), direction_deg=values["SIM_WIND_DIR"],
                     vertical_m_s=-speed * math.sin(tilt), turbulence=float(values["SIM_WIND_TURB"])),
        aero=replace(profile.aero, rotor_drag_coefficient=values["SIM_DRAG_ROTOR"],
                     body_drag_area_m2=values["SIM_DRAG_BODY"]),
        servo=servo,
        motor=replace(profile.motor, time_constant_s=values["SIM_MOTOR_TC"]),
    )


def engine_efficiency(values: dict[str, float]) -> np.ndarray:
    """Thrust factor of each rotor (4,): SIM_ENGINE_MUL for the motors in the SIM_ENGINE_FAIL mask, else 1."""
    mask = int(values["SIM_ENGINE_FAIL"])
    return np.array([values["SIM_ENGINE_MUL"] if mask & (1 << i) else 1.0 for i in range(4)])
