"""The seed's controller (``fl``): setpoint → position loop → decoupler → feedback linearization → U.

Stages (PX4-style, each a pure function with small inputs and outputs), after the shared setpoint guard
(:func:`autopilot.controller.accept_setpoint`):

2. position loop (:func:`horizontal_acceleration`): PD (or PID) on the horizontal position error plus the setpoint's
   acceleration feed-forward, limited in norm → desired world acceleration;
3. decoupler (:mod:`autopilot.decoupler`): desired roll and pitch, conventional or modified, with their derivatives
   from the command filter and the gait feed-forward table; limited to ``max_tilt_rad``;
4. feedback linearization (:mod:`autopilot.feedback_linearization`): U = A⁻¹(v − b) with the singularity guard;
   altitude and yaw track the setpoint directly; with disturbance rejection (four poles per chain) v carries
   k_I ∫e and the integrals advance after the solve, frozen by the anti-windup conditions
   (:func:`integrate_output_errors`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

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
from autopilot.decoupler import (
    CAUSAL,
    DECOUPLERS,
    FEEDFORWARDS,
    MODIFIED,
    SERVO,
    CommandFilter,
    Decoupler,
    DecouplerFeedforward,
    Feedforward,
    ServoModel,
    command_filter,
    conventional_attitude,
    decoupler_feedforward,
    feedforward_at,
    filter_advance,
    filter_derivatives,
    raw_feedforward_at,
)
from autopilot.feedback_linearization import (
    CH_PITCH,
    CH_ROLL,
    CH_YAW,
    CH_Z,
    CHANNEL_COUNT,
    GUARD_CLIPPED,
    GUARD_DAMPED,
    GUARD_NON_FINITE,
    LAWS,
    Law,
    linearizing_control,
    nominal_row_scale,
    output_error,
    rotor_speed_limited,
)
from autopilot.frames import yaw_from_rotation_entries
from autopilot.gains import GAIN_D, GAIN_I, GAIN_P, ControlGains, ControlSpec
from autopilot.gaits import Gait
from autopilot.kernel import inner_stage, stage
from autopilot.navigation import NAV_R00, NAV_R10, NAV_VX, NAV_VY, NAV_X, NAV_Y
from autopilot.setpoint import (
    SETPOINT_AX,
    SETPOINT_AY,
    SETPOINT_AZ,
    SETPOINT_VX,
    SETPOINT_VY,
    SETPOINT_VZ,
    SETPOINT_X,
    SETPOINT_Y,
    SETPOINT_YAW,
    SETPOINT_YAW_RATE,
    SETPOINT_Z,
)
from autopilot.vehicle_parameters import VehicleParameters

if TYPE_CHECKING:
    from autopilot.controller import AutopilotConfig, AutopilotMemory, AutopilotWorkspace, ControlChoice


class FlConfig(NamedTuple):
    """What is fixed for an ``fl`` flight: law, decoupler and feed-forward ids, the command filter, the gait
    feed-forward table and the decoupling matrix's nominal row scale (4,) (feedback_linearization.nominal_row_scale)."""

    law: Law
    decoupler: Decoupler
    feedforward_mode: Feedforward
    command_filter: CommandFilter
    feedforward: DecouplerFeedforward
    decoupling_row_scale: np.ndarray


class FlMemory(NamedTuple):
    """What ``fl`` carries between ticks (the output integrals are the shared memory's)."""

    filter_state: np.ndarray  # (2, 3): command filter of φ and θ, (y, ẏ, ÿ)
    position_integral: np.ndarray  # (2,): ∫ horizontal position error [m·s] (PID only)
    started: np.ndarray  # (1,): 0 until the first tick initialised the filter


class FlWorkspace(NamedTuple):
    """Scratch arrays of an ``fl`` tick."""

    desired: np.ndarray  # (4, 4): y_d and three derivatives, columns φ, θ, ψ, Z
    outputs: np.ndarray  # (4, 4): y, ẏ, ÿ, b
    feedforward: np.ndarray  # (2, 4)
    filtered: np.ndarray  # (4,)


def fl_config(
    gait: Gait,
    choice: ControlChoice,
    params: VehicleParameters,
    spec: ControlSpec,
    gains: ControlGains,
    step_s: float,
    servo: ServoModel | None,
) -> FlConfig:
    """The law, decoupler and feed-forward of ``choice`` for ``gait``: the command filter at ``step_s`` [s], the
    modified decoupler's feed-forward table (``servo``: tabulated through that servo model, default ideal)."""
    return FlConfig(
        law=LAWS[choice.law],
        decoupler=DECOUPLERS[choice.decoupler],
        feedforward_mode=FEEDFORWARDS[choice.feedforward],
        command_filter=command_filter(gains.command_filter_bandwidth_rad_s, step_s),
        feedforward=decoupler_feedforward(
            gait,
            params,
            gains.command_filter_bandwidth_rad_s,
            servo=(servo or ServoModel()) if FEEDFORWARDS[choice.feedforward] == SERVO else None,
        ),
        decoupling_row_scale=nominal_row_scale(LAWS[choice.law], params),
    )


def new_fl_memory() -> FlMemory:
    return FlMemory(filter_state=np.zeros((2, 3)), position_integral=np.zeros(2), started=np.zeros(1))


def new_fl_workspace() -> FlWorkspace:
    return FlWorkspace(
        desired=np.zeros((4, 4)), outputs=np.zeros((4, 4)), feedforward=np.zeros((2, 4)), filtered=np.zeros(4)
    )


@stage
def horizontal_acceleration(
    gains: ControlGains, memory: FlMemory, nav: np.ndarray, setpoint: np.ndarray, step_s: float
) -> tuple[float, float]:
    """Stage 2, the position loop: desired world horizontal acceleration [m/s²] = setpoint feed-forward + PD (PID) on
    the position error, limited in norm to ``max_horizontal_accel_m_s2`` (the integral is frozen while limited)."""
    ex = setpoint[SETPOINT_X] - nav[NAV_X]
    ey = setpoint[SETPOINT_Y] - nav[NAV_Y]
    evx = setpoint[SETPOINT_VX] - nav[NAV_VX]
    evy = setpoint[SETPOINT_VY] - nav[NAV_VY]
    k = gains.position  # (k_i = 0 in a PD loop, whose integral stays 0)
    ax = setpoint[SETPOINT_AX] + k[GAIN_I] * memory.position_integral[0] + k[GAIN_P] * ex + k[GAIN_D] * evx
    ay = setpoint[SETPOINT_AY] + k[GAIN_I] * memory.position_integral[1] + k[GAIN_P] * ey + k[GAIN_D] * evy
    norm = math.sqrt(ax * ax + ay * ay)
    limit = gains.max_horizontal_accel_m_s2
    if norm > limit:
        ax *= limit / norm
        ay *= limit / norm
    elif gains.position_integral:
        band = gains.position_integral_band_m
        memory.position_integral[0] += min(band, max(-band, ex)) * step_s
        memory.position_integral[1] += min(band, max(-band, ey)) * step_s
    return ax, ay


@stage
def desired_attitude(
    filt: CommandFilter,
    feedforward: DecouplerFeedforward,
    modified: bool,
    max_tilt_rad: float,
    filter_state: np.ndarray,
    counters: np.ndarray,
    roll_cmd: float,
    pitch_cmd: float,
    time_s: float,
    filtered: np.ndarray,
    gait_term: np.ndarray,
    desired: np.ndarray,
) -> int:
    """Stage 3b: φ_d, θ_d and three derivatives into ``desired`` columns 0, 1: the command filter (``filter_state``
    (2, 3)) of the conventional command, plus the gait feed-forward when ``modified``, limited to ``max_tilt_rad``
    (derivatives zeroed and the tick counted when limited). Returns the limited channels as bits (1 << CH_ROLL,
    1 << CH_PITCH). ``filtered`` (4,), ``gait_term`` (2, 4): scratch.
    (Arrays, not the config and memory tuples, as arguments: numba inlines those at a cost of ~300 ns a tick.)"""
    filter_derivatives(filt, filter_state[CH_ROLL], roll_cmd, filtered)
    for order in range(4):
        desired[order, CH_ROLL] = filtered[order]
    filter_derivatives(filt, filter_state[CH_PITCH], pitch_cmd, filtered)
    for order in range(4):
        desired[order, CH_PITCH] = filtered[order]
    if modified:
        feedforward_at(feedforward, time_s, gait_term)
        for order in range(4):
            desired[order, CH_ROLL] += gait_term[CH_ROLL, order]
            desired[order, CH_PITCH] += gait_term[CH_PITCH, order]
    limited = 0
    for axis in range(2):
        if abs(desired[0, axis]) > max_tilt_rad:
            desired[0, axis] = max_tilt_rad if desired[0, axis] > 0.0 else -max_tilt_rad
            for order in range(1, 4):
                desired[order, axis] = 0.0
            counters[COUNT_TILT_LIMITED] += 1
            limited |= 1 << axis
    return limited


@inner_stage
def desired_yaw_and_altitude(setpoint: np.ndarray, desired: np.ndarray) -> None:
    """Stage 3c: ψ_d, ψ̇_d and Z_d, Ż_d, Z̈_d straight from the setpoint into ``desired`` columns 2, 3."""
    desired[0, CH_YAW] = setpoint[SETPOINT_YAW]
    desired[1, CH_YAW] = setpoint[SETPOINT_YAW_RATE]
    desired[2, CH_YAW] = 0.0
    desired[3, CH_YAW] = 0.0
    desired[0, CH_Z] = setpoint[SETPOINT_Z]
    desired[1, CH_Z] = setpoint[SETPOINT_VZ]
    desired[2, CH_Z] = setpoint[SETPOINT_AZ]
    desired[3, CH_Z] = 0.0


@inner_stage
def integrate_output_errors(
    gains: ControlGains,
    integral: np.ndarray,
    desired: np.ndarray,
    outputs: np.ndarray,
    flags: int,
    tilt_limited: int,
    rotor_limited: bool,
    step_s: float,
) -> None:
    """Stage 4c, the output integrals (disturbance rejection): ∫e dt += sat(e)·h per channel (e = y_d − y clipped
    to ``gains.output_integral_band``), bounded by ``gains.output_integral_limit``. Anti-windup by conditional
    integration: nothing integrates on a tick whose U was clipped or damped or while a rotor is held at a speed limit
    (``rotor_limited``), nor roll or pitch while its desired angle is tilt-limited (``tilt_limited`` bits)."""
    if rotor_limited or flags & (GUARD_CLIPPED | GUARD_DAMPED | GUARD_NON_FINITE):
        return
    for c in range(CHANNEL_COUNT):
        if tilt_limited & (1 << c):
            continue
        band = gains.output_integral_band[c]
        value = integral[c] + min(band, max(-band, output_error(desired, outputs, c))) * step_s
        limit = gains.output_integral_limit[c]
        integral[c] = min(limit, max(-limit, value))


@inner_stage
def fl_step(
    config: AutopilotConfig,
    memory: AutopilotMemory,
    work: AutopilotWorkspace,
    nav: np.ndarray,
    sp: np.ndarray,
    time_s: float,
    tilt_rate: np.ndarray,
    out: np.ndarray,
) -> None:
    """One ``fl`` tick into ``out`` (control_outputs' ``OUT_*``): stages 2–4 on the accepted setpoint ``sp``; sin α,
    cos α already in ``work.trig``; ``time_s``: the gait clock [s]; ``tilt_rate``: α̇(t) [rad/s]."""
    control, own, scratch = config.control, memory.control, work.control
    gains = config.gains
    sin_tilt = work.trig[0]
    cos_tilt = work.trig[1]
    filt = control.command_filter
    filter_state = own.filter_state
    desired = scratch.desired
    rotor_accel = work.rotor_accel
    ax, ay = horizontal_acceleration(gains, own, nav, sp, config.step_s)
    yaw = yaw_from_rotation_entries(nav[NAV_R00], nav[NAV_R10])
    roll_cmd, pitch_cmd = conventional_attitude(ax, ay, yaw, config.params.gravity_m_s2)
    preview = control.decoupler == MODIFIED
    if preview and control.feedforward_mode == CAUSAL:
        roll_ff, pitch_ff = raw_feedforward_at(control.feedforward, time_s)
        roll_cmd += roll_ff
        pitch_cmd += pitch_ff
        preview = False
    if own.started[0] == 0.0:  # the command filter starts at the first command
        filter_state[CH_ROLL, 0] = roll_cmd
        filter_state[CH_PITCH, 0] = pitch_cmd
        own.started[0] = 1.0
    tilt_limited = desired_attitude(
        filt,
        control.feedforward,
        preview,
        gains.max_tilt_rad,
        filter_state,
        memory.counters,
        roll_cmd,
        pitch_cmd,
        time_s,
        scratch.filtered,
        scratch.feedforward,
        desired,
    )
    desired_yaw_and_altitude(sp, desired)

    flags, det = linearizing_control(
        control.law,
        nav,
        sin_tilt,
        cos_tilt,
        tilt_rate,
        desired,
        gains,
        config.params,
        control.decoupling_row_scale,
        work.linearization,
        scratch.outputs,
        memory.output_integral,
        rotor_accel,
    )
    count_guards(memory.counters, flags)
    if gains.output_integral_on:
        integrate_output_errors(
            gains,
            memory.output_integral,
            desired,
            scratch.outputs,
            flags,
            tilt_limited,
            rotor_speed_limited(nav, config.params),
            config.step_s,
        )
    filter_advance(filt, filter_state[CH_ROLL], roll_cmd)
    filter_advance(filt, filter_state[CH_PITCH], pitch_cmd)

    for i in range(4):
        out[OUT_U1 + i] = rotor_accel[i]
    out[OUT_DESIRED_ROLL] = desired[0, CH_ROLL]
    out[OUT_DESIRED_PITCH] = desired[0, CH_PITCH]
    out[OUT_DESIRED_YAW] = desired[0, CH_YAW]
    out[OUT_DET] = det
    out[OUT_FLAGS] = flags
    for c in range(CHANNEL_COUNT):
        out[OUT_INTEGRAL_START + c] = memory.output_integral[c]


CONTROLLER = Controller(
    name="fl",
    summary="the feedback linearization with its decoupler (the seed's)",
    config_type=FlConfig,
    build=fl_config,
    new_memory=new_fl_memory,
    new_workspace=new_fl_workspace,
    step=fl_step,
)
