"""The autopilot's control loop, one tick: setpoint → position loop → decoupler → feedback linearization → U.

Stages (PX4-style, each a pure function with small inputs and outputs):

1. setpoint guard: a non-finite setpoint is refused (counted) and the last valid one is kept;
2. position loop (:func:`horizontal_acceleration`): PD (or PID) on the horizontal position error plus the setpoint's
   acceleration feed-forward, limited in norm → desired world acceleration;
3. decoupler (:mod:`autopilot.decoupler`): desired roll and pitch, conventional or modified, with their derivatives
   from the command filter and the gait feed-forward table; limited to ``max_tilt_rad``;
4. feedback linearization (:mod:`autopilot.feedback_linearization`): U = A⁻¹(v − b) with the singularity guard;
   altitude and yaw track the setpoint directly; with disturbance rejection (four poles per chain) v carries
   k_I ∫e and the integrals advance after the solve, frozen by the anti-windup conditions
   (:func:`integrate_output_errors`).

With ``config.controller == CASCADE`` the baseline cascaded controller (:mod:`autopilot.cascade`) replaces stages 2–4.

:class:`Autopilot` is the object front door for code that ticks one step at a time (tests, notebooks); the compiled
loops
(the in-process flights and the vehicle process) call :func:`autopilot_step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from autopilot.airframe import tilt_trig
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
from autopilot.decoupler import (
    CAUSAL,
    DECOUPLERS,
    FEEDFORWARDS,
    MODIFIED,
    SERVO,
    CommandFilter,
    DecouplerFeedforward,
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
    LinearizationWorkspace,
    linearizing_control,
    new_linearization_workspace,
    nominal_row_scale,
    output_error,
    rotor_speed_limited,
)
from autopilot.frames import yaw_from_rotation_entries
from autopilot.gains import GAIN_D, GAIN_I, GAIN_P, SEED_CONTROL, ControlGains, ControlSpec, design_gains
from autopilot.gaits import Gait, GaitTable, gait_tilt
from autopilot.kernel import inner_stage, stage
from autopilot.layout import Layout
from autopilot.navigation import NAV_R00, NAV_R10, NAV_SIZE, NAV_VX, NAV_VY, NAV_X, NAV_Y, NavigationState
from autopilot.setpoint import (
    SETPOINT_AX,
    SETPOINT_AY,
    SETPOINT_AZ,
    SETPOINT_SIZE,
    SETPOINT_VX,
    SETPOINT_VY,
    SETPOINT_VZ,
    SETPOINT_X,
    SETPOINT_Y,
    SETPOINT_YAW,
    SETPOINT_YAW_RATE,
    SETPOINT_Z,
)
from autopilot.vehicle_parameters import SEED, VehicleParameters

# Counters (AutopilotMemory.counters, int64).
COUNTERS = Layout(
    "autopilot counters",
    singular=1,  # ticks on which the damped inverse was used
    clipped=1,  # ticks on which some |Uᵢ| was clipped
    non_finite=1,  # ticks on which the law produced a non-finite U (replaced by 0)
    refused_setpoint=1,  # non-finite setpoints refused
    tilt_limited=1,  # ticks on which the desired roll or pitch hit max_tilt_rad
)
COUNT_SINGULAR, COUNT_CLIPPED, COUNT_NON_FINITE = (
    COUNTERS.singular.start,
    COUNTERS.clipped.start,
    COUNTERS.non_finite.start,
)
COUNT_REFUSED_SETPOINT, COUNT_TILT_LIMITED = COUNTERS.refused_setpoint.start, COUNTERS.tilt_limited.start

# Output layout (flat, AUTOPILOT_OUTPUT_SIZE).
OUTPUT = Layout(
    "autopilot output",
    rotor_accel=4,  # U [rad/s²]
    desired_rpy=3,  # φ_d, θ_d, ψ_d [rad]
    det=1,  # signed det of the row-scaled decoupling matrix (1 at the nominal hover, 0 singular)
    flags=1,  # guard flags of this tick
    integral=4,  # the integrators after this tick: FL ∫e of φ, θ, ψ, Z; cascade ∫ rate error p, q, r, ∫ climb error
)
OUT_ROTOR_ACCEL, OUT_DESIRED_RPY = OUTPUT.rotor_accel.slice, OUTPUT.desired_rpy.slice
OUT_U1 = OUTPUT.rotor_accel.start  # U₁; U₂..U₄ follow
OUT_DESIRED_ROLL, OUT_DESIRED_PITCH, OUT_DESIRED_YAW = (OUTPUT.desired_rpy.at(i) for i in range(3))
OUT_DET, OUT_FLAGS = OUTPUT.det.start, OUTPUT.flags.start
OUT_INTEGRAL, OUT_INTEGRAL_START = OUTPUT.integral.slice, OUTPUT.integral.start
AUTOPILOT_OUTPUT_SIZE = OUTPUT.size


#: ``--controller`` names: the feedback-linearization law with its decoupler (the seed's), or the baseline cascade
#: (:mod:`autopilot.cascade`).
FL = 0
CASCADE = 1
CONTROLLERS: dict[str, int] = {"fl": FL, "cascade": CASCADE}


@dataclass(frozen=True)
class ControlChoice:
    """Which control law a flight flies, by name: the controller (:data:`CONTROLLERS`), the feedback-linearization
    law (``exact``, ``paper``), the decoupler (``modified``, ``conventional``) and the modified decoupler's
    feed-forward (``preview``, ``causal``, ``servo``; :mod:`autopilot.decoupler`). The same record for the
    in-process flight and the vehicle (whose FF_TYPE, FL_LAW, DECOUPLER and CTRL_TYPE build it). Unknown names raise
    ``ValueError`` naming the known ones."""

    controller: str = "fl"
    law: str = "exact"
    decoupler: str = "modified"
    feedforward: str = "preview"

    def __post_init__(self) -> None:
        for what, name, known in (
            ("controller", self.controller, CONTROLLERS),
            ("feed-forward", self.feedforward, FEEDFORWARDS),
            ("control law", self.law, LAWS),
            ("decoupler", self.decoupler, DECOUPLERS),
        ):
            if name not in known:
                raise ValueError(f"unknown {what} {name!r}; known: {', '.join(known)}")


class AutopilotConfig(NamedTuple):
    """Everything fixed for a flight: controller, law, decoupler and feed-forward ids, gains, command filter, gait
    feed-forward, parameters (the autopilot's model of the vehicle), and the cascade's gains (read only when it
    flies)."""

    controller: int
    law: int
    decoupler: int
    feedforward_mode: int
    gains: ControlGains
    command_filter: CommandFilter
    feedforward: DecouplerFeedforward
    params: VehicleParameters
    step_s: float
    decoupling_row_scale: np.ndarray  # (4,): see feedback_linearization.nominal_row_scale
    cascade: CascadeGains
    allocation_row_scale: np.ndarray  # (4,): see cascade.allocation_row_scale
    motor_time_constant_s: float  # τ̂ of the ESC and motor the commands are shaped for (autopilot.motor_lag; 0: none)


class AutopilotMemory(NamedTuple):
    """State the autopilot carries between ticks."""

    filter_state: np.ndarray  # (2, 3): command filter of φ and θ, (y, ẏ, ÿ)
    position_integral: np.ndarray  # (2,): ∫ horizontal position error [m·s] (PID only)
    output_integral: np.ndarray  # (CHANNEL_COUNT,): ∫ (y_d − y) of φ, θ, ψ [rad·s] and Z [m·s] (rejection on only)
    cascade_integral: np.ndarray  # (CASCADE_INTEGRAL.size,): the cascade's integrators
    last_setpoint: np.ndarray  # (SETPOINT_SIZE,): last valid setpoint
    started: np.ndarray  # (1,): 0 until the first tick initialised the filter
    counters: np.ndarray  # int64 (COUNTERS.size,): see COUNT_*


class AutopilotWorkspace(NamedTuple):
    """Scratch arrays of a tick."""

    linearization: LinearizationWorkspace
    desired: np.ndarray  # (4, 4): y_d and three derivatives, columns φ, θ, ψ, Z
    outputs: np.ndarray  # (4, 4): y, ẏ, ÿ, b
    feedforward: np.ndarray  # (2, 4)
    filtered: np.ndarray  # (4,)
    trig: np.ndarray  # (2, 4): sin α, cos α
    rotor_accel: np.ndarray  # (4,)
    cascade: CascadeWorkspace


def new_memory(initial_setpoint: np.ndarray) -> AutopilotMemory:
    """Fresh memory holding ``initial_setpoint`` (flat, finite) as the last valid setpoint."""
    setpoint = np.array(initial_setpoint, dtype=np.float64).reshape(SETPOINT_SIZE)
    if not np.all(np.isfinite(setpoint)):
        raise ValueError(f"initial setpoint must be finite, got {setpoint.tolist()}")
    return AutopilotMemory(
        np.zeros((2, 3)),
        np.zeros(2),
        np.zeros(CHANNEL_COUNT),
        np.zeros(CASCADE_INTEGRAL.size),
        setpoint,
        np.zeros(1),
        np.zeros(COUNTERS.size, dtype=np.int64),
    )


def new_workspace() -> AutopilotWorkspace:
    """Fresh scratch space for :func:`autopilot_step`."""
    return AutopilotWorkspace(
        linearization=new_linearization_workspace(),
        desired=np.zeros((4, 4)),
        outputs=np.zeros((4, 4)),
        feedforward=np.zeros((2, 4)),
        filtered=np.zeros(4),
        trig=np.zeros((2, 4)),
        rotor_accel=np.zeros(4),
        cascade=new_cascade_workspace(),
    )


@stage
def accept_setpoint(memory: AutopilotMemory, setpoint: np.ndarray) -> bool:
    """Stage 1, the setpoint guard: a finite setpoint replaces the last valid one, a non-finite one is refused and
    counted. Returns whether it was accepted; either way the setpoint to fly is ``memory.last_setpoint``."""
    for i in range(SETPOINT_SIZE):
        if not math.isfinite(setpoint[i]):
            memory.counters[COUNT_REFUSED_SETPOINT] += 1
            return False
    for i in range(SETPOINT_SIZE):
        memory.last_setpoint[i] = setpoint[i]
    return True


@stage
def horizontal_acceleration(
    gains: ControlGains, memory: AutopilotMemory, nav: np.ndarray, setpoint: np.ndarray, step_s: float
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
def count_guards(counters: np.ndarray, flags: int) -> None:
    """Stage 4b: the guard events of the law into the counters."""
    if flags & GUARD_DAMPED:
        counters[COUNT_SINGULAR] += 1
    if flags & GUARD_CLIPPED:
        counters[COUNT_CLIPPED] += 1
    if flags & GUARD_NON_FINITE:
        counters[COUNT_NON_FINITE] += 1


@stage
def autopilot_step(
    config: AutopilotConfig,
    memory: AutopilotMemory,
    work: AutopilotWorkspace,
    nav: np.ndarray,
    setpoint: np.ndarray,
    time_s: float,
    tilt: np.ndarray,
    tilt_rate: np.ndarray,
    out: np.ndarray,
) -> None:
    """One tick of the autopilot: writes U, desired attitude, det and flags into ``out`` (AUTOPILOT_OUTPUT_SIZE,).

    ``nav``: the navigation state (:mod:`autopilot.navigation`, seed frames); ``setpoint``: flat setpoint;
    ``time_s``: the gait clock [s]; ``tilt``, ``tilt_rate``: α(t) [rad], α̇(t) [rad/s].
    """
    gains = config.gains
    accept_setpoint(memory, setpoint)
    sp = memory.last_setpoint
    sin_tilt = work.trig[0]
    cos_tilt = work.trig[1]
    tilt_trig(tilt, sin_tilt, cos_tilt)
    if config.controller == CASCADE:
        _cascade_step(config, memory, work, nav, sp, out)
        return
    filt = config.command_filter
    filter_state = memory.filter_state
    desired = work.desired
    rotor_accel = work.rotor_accel
    ax, ay = horizontal_acceleration(gains, memory, nav, sp, config.step_s)
    yaw = yaw_from_rotation_entries(nav[NAV_R00], nav[NAV_R10])
    roll_cmd, pitch_cmd = conventional_attitude(ax, ay, yaw, config.params.gravity_m_s2)
    preview = config.decoupler == MODIFIED
    if preview and config.feedforward_mode == CAUSAL:
        roll_ff, pitch_ff = raw_feedforward_at(config.feedforward, time_s)
        roll_cmd += roll_ff
        pitch_cmd += pitch_ff
        preview = False
    if memory.started[0] == 0.0:  # the command filter starts at the first command
        filter_state[CH_ROLL, 0] = roll_cmd
        filter_state[CH_PITCH, 0] = pitch_cmd
        memory.started[0] = 1.0
    tilt_limited = desired_attitude(
        filt,
        config.feedforward,
        preview,
        gains.max_tilt_rad,
        filter_state,
        memory.counters,
        roll_cmd,
        pitch_cmd,
        time_s,
        work.filtered,
        work.feedforward,
        desired,
    )
    desired_yaw_and_altitude(sp, desired)

    flags, det = linearizing_control(
        config.law,
        nav,
        sin_tilt,
        cos_tilt,
        tilt_rate,
        desired,
        gains,
        config.params,
        config.decoupling_row_scale,
        work.linearization,
        work.outputs,
        memory.output_integral,
        rotor_accel,
    )
    count_guards(memory.counters, flags)
    if gains.output_integral_on:
        integrate_output_errors(
            gains,
            memory.output_integral,
            desired,
            work.outputs,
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


@inner_stage
def _cascade_step(
    config: AutopilotConfig,
    memory: AutopilotMemory,
    work: AutopilotWorkspace,
    nav: np.ndarray,
    setpoint: np.ndarray,
    out: np.ndarray,
) -> None:
    """The baseline controller's tick (:mod:`autopilot.cascade`) into ``out``, with the same counters; sin α, cos α
    already in ``work.trig``."""
    sin_tilt = work.trig[0]
    cos_tilt = work.trig[1]
    flags, det, tilt_limited = cascade_control(
        config.cascade,
        config.gains,
        config.params,
        config.allocation_row_scale,
        nav,
        setpoint,
        sin_tilt,
        cos_tilt,
        memory.cascade_integral,
        config.step_s,
        work.linearization,
        work.cascade,
        work.rotor_accel,
    )
    count_guards(memory.counters, flags)
    if tilt_limited:
        memory.counters[COUNT_TILT_LIMITED] += 1
    for i in range(4):
        out[OUT_U1 + i] = work.rotor_accel[i]
    desired_rpy = work.cascade.desired_rpy
    out[OUT_DESIRED_ROLL] = desired_rpy[0]
    out[OUT_DESIRED_PITCH] = desired_rpy[1]
    out[OUT_DESIRED_YAW] = desired_rpy[2]
    out[OUT_DET] = det
    out[OUT_FLAGS] = flags
    for axis in range(3):
        out[OUT_INTEGRAL_START + axis] = memory.cascade_integral[CI_RATE + axis]
    out[OUT_INTEGRAL_START + 3] = memory.cascade_integral[CI_VELOCITY + 2]


def autopilot_config(
    gait: Gait,
    law: str = "exact",
    decoupler: str = "modified",
    params: VehicleParameters = SEED,
    spec: ControlSpec = SEED_CONTROL,
    step_s: float = 1e-3,
    feedforward: str = "preview",
    controller: str = "fl",
    servo: ServoModel | None = None,
    motor_time_constant_s: float = 0.0,
) -> AutopilotConfig:
    """Build the fixed part of the autopilot: gains from ``spec`` (python-control), the command filter at ``step_s``,
    and the modified decoupler's feed-forward table for ``gait`` (``feedforward``: ``preview``, ``causal`` or
    ``servo``, see :mod:`autopilot.decoupler`; ``servo`` tabulates it through the servo model ``servo``, default
    ideal); ``controller``: ``fl`` or ``cascade`` (:data:`CONTROLLERS`; the cascade ignores law, decoupler and
    feed-forward); ``motor_time_constant_s``: the lag τ̂ [s] of the ESCs and motors the rotor commands are shaped for
    (:mod:`autopilot.motor_lag`; 0: none, the seed's). Unknown names raise ``ValueError``."""
    ControlChoice(controller, law, decoupler, feedforward)  # names checked once, there
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise ValueError(f"step_s must be finite and > 0, got {step_s!r}")
    if not (math.isfinite(motor_time_constant_s) and motor_time_constant_s >= 0.0):
        raise ValueError(f"motor_time_constant_s must be finite and >= 0, got {motor_time_constant_s!r}")
    params.validate()
    gains = design_gains(spec)
    return AutopilotConfig(
        controller=CONTROLLERS[controller],
        law=LAWS[law],
        decoupler=DECOUPLERS[decoupler],
        feedforward_mode=FEEDFORWARDS[feedforward],
        gains=gains,
        command_filter=command_filter(gains.command_filter_bandwidth_rad_s, step_s),
        feedforward=decoupler_feedforward(
            gait,
            params,
            gains.command_filter_bandwidth_rad_s,
            servo=(servo or ServoModel()) if FEEDFORWARDS[feedforward] == SERVO else None,
        ),
        params=params,
        step_s=float(step_s),
        decoupling_row_scale=nominal_row_scale(LAWS[law], params),
        cascade=cascade_gains(spec),
        allocation_row_scale=allocation_row_scale(params),
        motor_time_constant_s=float(motor_time_constant_s),
    )


@dataclass(frozen=True)
class AutopilotOutput:
    """One tick's result: U [rad/s²], desired (φ, θ, ψ) [rad], signed scaled det of A (1 at the nominal hover),
    guard flags."""

    rotor_accel_rad_s2: np.ndarray
    desired_rpy_rad: np.ndarray
    decoupling_det: float
    guard_flags: int


class Autopilot:
    """The autopilot for one gait: evaluates the gait at the clock it is given and runs :func:`autopilot_step`.

    ``update`` takes the navigation state (:class:`NavigationState` or its flat form) and a flat setpoint (seed frames)
    and returns U. Counters of guard events
    and refused setpoints are properties.
    """

    def __init__(
        self,
        gait: Gait,
        law: str = "exact",
        decoupler: str = "modified",
        params: VehicleParameters = SEED,
        spec: ControlSpec = SEED_CONTROL,
        step_s: float = 1e-3,
        initial_setpoint: np.ndarray | None = None,
        feedforward: str = "preview",
        controller: str = "fl",
    ) -> None:
        self.gait = gait
        self.config = autopilot_config(gait, law, decoupler, params, spec, step_s, feedforward, controller)
        self._gait_table: GaitTable = gait.table()
        self.memory = new_memory(np.zeros(SETPOINT_SIZE) if initial_setpoint is None else initial_setpoint)
        self._work = new_workspace()
        self._tilt = np.zeros((3, 4))
        self._out = np.zeros(AUTOPILOT_OUTPUT_SIZE)

    def update(self, navigation: NavigationState | np.ndarray, setpoint: np.ndarray, time_s: float) -> AutopilotOutput:
        """One tick at gait time ``time_s`` [s]; a non-finite setpoint is refused and the last valid one used."""
        nav = navigation.to_array() if isinstance(navigation, NavigationState) else navigation
        gait_tilt(self._gait_table, float(time_s), self._tilt[0], self._tilt[1], self._tilt[2])
        autopilot_step(
            self.config,
            self.memory,
            self._work,
            np.ascontiguousarray(nav, dtype=np.float64).reshape(NAV_SIZE),
            np.ascontiguousarray(setpoint, dtype=np.float64),
            float(time_s),
            self._tilt[0],
            self._tilt[1],
            self._out,
        )
        return AutopilotOutput(
            self._out[OUT_ROTOR_ACCEL].copy(),
            self._out[OUT_DESIRED_RPY].copy(),
            float(self._out[OUT_DET]),
            int(self._out[OUT_FLAGS]),
        )

    @property
    def singular_events(self) -> int:
        """Ticks on which the damped least-squares inverse was used."""
        return int(self.memory.counters[COUNT_SINGULAR])

    @property
    def clipped_events(self) -> int:
        """Ticks on which some |Uᵢ| was clipped to ``max_rotor_accel_rad_s2``."""
        return int(self.memory.counters[COUNT_CLIPPED])

    @property
    def refused_setpoints(self) -> int:
        """Non-finite setpoints refused (the last valid one was kept)."""
        return int(self.memory.counters[COUNT_REFUSED_SETPOINT])
