"""The baseline controller (``cascade``): position P → velocity PI → attitude P → rate PI → allocation at the
measured tilt → ESC, with its gains from the same :class:`~autopilot.gains.ControlSpec` (:mod:`autopilot.cascade`,
the law). It ignores the choice's law, decoupler and feed-forward."""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from autopilot.cascade import (
    CASCADE_INTEGRAL,
    CI_RATE,
    CI_VELOCITY,
    CascadeGains,
    CascadeWorkspace,
    allocation_row_scale,
    cascade_control,
    cascade_gains,
    new_cascade_workspace,
)
from autopilot.control_outputs import (
    COUNT_TILT_LIMITED,
    OUT_DESIRED_PITCH,
    OUT_DESIRED_ROLL,
    OUT_DESIRED_YAW,
    OUT_DET,
    OUT_FLAGS,
    OUT_INTEGRAL_START,
    OUT_U1,
    count_guards,
)
from autopilot.controllers.base import Controller
from autopilot.decoupler import ServoModel
from autopilot.gains import ControlGains, ControlSpec
from autopilot.gaits import Gait
from autopilot.kernel import inner_stage
from autopilot.vehicle_parameters import VehicleParameters

if TYPE_CHECKING:
    from autopilot.controller import AutopilotConfig, AutopilotMemory, AutopilotWorkspace, ControlChoice


class CascadeConfig(NamedTuple):
    """What is fixed for a ``cascade`` flight: its gains and the allocation's row scale (4,)
    (cascade.allocation_row_scale)."""

    gains: CascadeGains
    allocation_row_scale: np.ndarray


class CascadeMemory(NamedTuple):
    """What ``cascade`` carries between ticks: its integrators (cascade.CASCADE_INTEGRAL layout)."""

    integral: np.ndarray


def cascade_config(
    gait: Gait,
    choice: ControlChoice,
    params: VehicleParameters,
    spec: ControlSpec,
    gains: ControlGains,
    step_s: float,
    servo: ServoModel | None,
) -> CascadeConfig:
    """The cascade's gains from ``spec`` and the allocation's scale for ``params``; the rest is not used."""
    return CascadeConfig(gains=cascade_gains(spec), allocation_row_scale=allocation_row_scale(params))


def new_cascade_memory() -> CascadeMemory:
    return CascadeMemory(integral=np.zeros(CASCADE_INTEGRAL.size))


@inner_stage
def cascade_step(
    config: AutopilotConfig,
    memory: AutopilotMemory,
    work: AutopilotWorkspace,
    nav: np.ndarray,
    setpoint: np.ndarray,
    time_s: float,
    tilt_rate: np.ndarray,
    out: np.ndarray,
) -> None:
    """One ``cascade`` tick into ``out`` (control_outputs' ``OUT_*``), with the shared counters; sin α, cos α already
    in ``work.trig``; ``time_s`` and ``tilt_rate`` are not used (the allocation reads the measured tilt)."""
    sin_tilt = work.trig[0]
    cos_tilt = work.trig[1]
    integral = memory.control.integral
    scratch: CascadeWorkspace = work.control
    flags, det, tilt_limited = cascade_control(
        config.control.gains,
        config.gains,
        config.params,
        config.control.allocation_row_scale,
        nav,
        setpoint,
        sin_tilt,
        cos_tilt,
        integral,
        config.step_s,
        work.linearization,
        scratch,
        work.rotor_accel,
    )
    count_guards(memory.counters, flags)
    if tilt_limited:
        memory.counters[COUNT_TILT_LIMITED] += 1
    for i in range(4):
        out[OUT_U1 + i] = work.rotor_accel[i]
    desired_rpy = scratch.desired_rpy
    out[OUT_DESIRED_ROLL] = desired_rpy[0]
    out[OUT_DESIRED_PITCH] = desired_rpy[1]
    out[OUT_DESIRED_YAW] = desired_rpy[2]
    out[OUT_DET] = det
    out[OUT_FLAGS] = flags
    for axis in range(3):
        out[OUT_INTEGRAL_START + axis] = integral[CI_RATE + axis]
    out[OUT_INTEGRAL_START + 3] = integral[CI_VELOCITY + 2]


CONTROLLER = Controller(
    name="cascade",
    summary="the baseline cascade (docs/control.md)",
    config_type=CascadeConfig,
    build=cascade_config,
    new_memory=new_cascade_memory,
    new_workspace=new_cascade_workspace,
    step=cascade_step,
)
