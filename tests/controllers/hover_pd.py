"""A test-only controller: a hover-only PD on altitude, every rotor at the same speed, no attitude control (it holds
its height over a gait that does not tilt, and nothing more). It shows the controller seam: this one module, named in
``TILTROTOR_CONTROLLERS``, is seen by ``tiltrotor-sim fly --controller``, the vehicle's CTRL_TYPE and a campaign's
``controller`` factor without an edit anywhere else."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.control_outputs import OUT_DESIRED_RPY, OUT_DET, OUT_FLAGS, OUT_INTEGRAL, OUT_U1
from autopilot.controllers import Controller, register
from autopilot.kernel import inner_stage
from autopilot.navigation import NAV_ROTOR_SPEED, NAV_VZ, NAV_Z
from autopilot.setpoint import SETPOINT_VZ, SETPOINT_Z

NAME = "hover_pd"


class HoverPdConfig(NamedTuple):
    """Altitude PD gains [1/s², 1/s], the rotor-speed loop's gain [1/s], the hover speed [rad/s] and K_f·4/m."""

    kp: float
    kd: float
    speed_gain: float
    hover_speed_rad_s: float
    thrust_per_speed2: float  # 4 K_f / m [N·s²/(rad²·kg)]


class HoverPdMemory(NamedTuple):
    ticks: np.ndarray  # (1,): ticks flown (something of its own to carry)


class HoverPdWorkspace(NamedTuple):
    speed: np.ndarray  # (1,)


def build(gait, choice, params, spec, gains, step_s, servo) -> HoverPdConfig:  # type: ignore[no-untyped-def]
    return HoverPdConfig(
        kp=4.0,
        kd=4.0,
        speed_gain=20.0,
        hover_speed_rad_s=params.hover_rotor_speed_rad_s(),
        thrust_per_speed2=4.0 * params.thrust_coefficient_n_s2 / params.mass_kg,
    )


@inner_stage
def step(config, memory, work, nav, setpoint, time_s, tilt_rate, out):  # type: ignore[no-untyped-def]
    c = config.control
    # the collective thrust per unit mass that the altitude PD asks for, as one rotor speed for all four
    accel = (
        config.params.gravity_m_s2
        + c.kp * (setpoint[SETPOINT_Z] - nav[NAV_Z])
        + c.kd * (setpoint[SETPOINT_VZ] - nav[NAV_VZ])
    )
    speed = math.sqrt(max(accel, 0.0) / c.thrust_per_speed2)
    work.control.speed[0] = speed
    for i in range(4):
        error = ROTOR_SPIN_SIGN[i] * speed - nav[NAV_ROTOR_SPEED + i]
        out[OUT_U1 + i] = c.speed_gain * error
    for k in range(OUT_DESIRED_RPY.start, OUT_DESIRED_RPY.stop):
        out[k] = 0.0
    out[OUT_DET] = 1.0
    out[OUT_FLAGS] = 0.0
    for k in range(OUT_INTEGRAL.start, OUT_INTEGRAL.stop):
        out[k] = 0.0
    memory.control.ticks[0] += 1.0


register(
    Controller(
        name=NAME,
        summary="a test-only hover PD",
        config_type=HoverPdConfig,
        build=build,
        new_memory=lambda: HoverPdMemory(np.zeros(1)),
        new_workspace=lambda: HoverPdWorkspace(np.zeros(1)),
        step=step,
    )
)
