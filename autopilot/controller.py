"""The autopilot's control loop, one tick: setpoint → position loop → decoupler → feedback linearization → U.

Stages (PX4-style, each a pure function with small inputs and outputs):

1. setpoint guard: a non-finite setpoint is refused (counted) and the last valid one is kept;
2. position loop (:func:`horizontal_acceleration`): PD (or PID) on the horizontal position error plus the setpoint's
   acceleration feed-forward, limited in norm → desired world acceleration;
3. decoupler (:mod:`autopilot.decoupler`): desired roll and pitch, conventional or modified, with their derivatives
   from the command filter and the gait feed-forward table; limited to ``max_tilt_rad``;
4. feedback linearization (:mod:`autopilot.feedback_linearization`): U = A⁻¹(v − b) with the singularity guard;
   altitude and yaw track the setpoint directly.

:class:`Autopilot` is the object front door (the vehicle process, tests); compiled loops call :func:`autopilot_step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from autopilot.decoupler import (
    CONVENTIONAL,
    DECOUPLERS,
    MODIFIED,
    CommandFilter,
    DecouplerFeedforward,
    command_filter,
    conventional_attitude,
    decoupler_feedforward,
    feedforward_at,
    filter_advance,
    filter_derivatives,
)
from autopilot.feedback_linearization import (
    GUARD_CLIPPED,
    GUARD_DAMPED,
    GUARD_NON_FINITE,
    LAWS,
    LinearizationWorkspace,
    linearizing_control,
    new_linearization_workspace,
    nominal_row_scale,
)
from autopilot.gaits import Gait, GaitTable, gait_tilt
from autopilot.gains import ControlGains, design_gains
from autopilot.parameters import SEED, SEED_CONTROL, ControlSpec, VehicleParameters
from autopilot.setpoint import SETPOINT_SIZE

# Counters (AutopilotMemory.counters).
COUNT_SINGULAR = 0  # ticks on which the damped inverse was used
COUNT_CLIPPED = 1  # ticks on which some |Uᵢ| was clipped
COUNT_NON_FINITE = 2  # ticks on which the law produced a non-finite U (replaced by 0)
COUNT_REFUSED_SETPOINT = 3  # non-finite setpoints refused
COUNT_TILT_LIMITED = 4  # ticks on which the desired roll or pitch hit max_tilt_rad

# Output layout (flat, AUTOPILOT_OUTPUT_SIZE).
OUT_ROTOR_ACCEL = slice(0, 4)  # U [rad/s²]
OUT_DESIRED_RPY = slice(4, 7)  # φ_d, θ_d, ψ_d [rad]
OUT_DET = 7  # signed det of the row-scaled decoupling matrix (1 at the nominal hover, 0 singular)
OUT_FLAGS = 8  # guard flags of this tick
AUTOPILOT_OUTPUT_SIZE = 9


class AutopilotConfig(NamedTuple):
    """Everything fixed for a flight: law and decoupler ids, gains, command filter, gait feed-forward, parameters."""

    law: int
    decoupler: int
    gains: ControlGains
    command_filter: CommandFilter
    feedforward: DecouplerFeedforward
    params: VehicleParameters
    step_s: float
    decoupling_row_scale: np.ndarray  # (4,): see feedback_linearization.nominal_row_scale


class AutopilotMemory(NamedTuple):
    """State the autopilot carries between ticks."""

    filter_state: np.ndarray  # (2, 3): command filter of φ and θ, (y, ẏ, ÿ)
    position_integral: np.ndarray  # (2,): ∫ horizontal position error [m·s] (PID only)
    last_setpoint: np.ndarray  # (SETPOINT_SIZE,): last valid setpoint
    started: np.ndarray  # (1,): 0 until the first tick initialised the filter
    counters: np.ndarray  # int64 (5,): see COUNT_*


class AutopilotWorkspace(NamedTuple):
    """Scratch arrays of a tick."""

    linearization: LinearizationWorkspace
    desired: np.ndarray  # (4, 4): y_d and three derivatives, columns φ, θ, ψ, Z
    outputs: np.ndarray  # (4, 4): y, ẏ, ÿ, b
    feedforward: np.ndarray  # (2, 4)
    filtered: np.ndarray  # (4,)
    trig: np.ndarray  # (2, 4): sin α, cos α
    rotor_accel: np.ndarray  # (4,)


def new_memory(initial_setpoint: np.ndarray) -> AutopilotMemory:
    """Fresh memory holding ``initial_setpoint`` (flat, finite) as the last valid setpoint."""
    setpoint = np.array(initial_setpoint, dtype=np.float64).reshape(SETPOINT_SIZE)
    if not np.all(np.isfinite(setpoint)):
        raise ValueError(f"initial setpoint must be finite, got {setpoint.tolist()}")
    return AutopilotMemory(np.zeros((2, 3)), np.zeros(2), setpoint, np.zeros(1), np.zeros(5, dtype=np.int64))


def new_workspace() -> AutopilotWorkspace:
    """Fresh scratch space for :func:`autopilot_step`."""
    return AutopilotWorkspace(new_linearization_workspace(), np.zeros((4, 4)), np.zeros((4, 4)), np.zeros((2, 4)),
                              np.zeros(4), np.zeros((2, 4)), np.zeros(4))


@njit(cache=True, error_model="numpy", inline="always")
def horizontal_acceleration(gains: ControlGains, memory: AutopilotMemory, state: np.ndarray, setpoint: np.ndarray,
                            step_s: float) -> tuple[float, float]:
    """Desired world horizontal acceleration [m/s²]: setpoint feed-forward + PD (PID) on the position error, limited
    in norm to ``max_horizontal_accel_m_s2`` (the integral is frozen while limited)."""
    ex = setpoint[0] - state[0]
    ey = setpoint[1] - state[1]
    evx = setpoint[3] - state[3]
    evy = setpoint[4] - state[4]
    k = gains.position
    if gains.position_integral:
        ax = setpoint[6] + k[0] * memory.position_integral[0] + k[1] * ex + k[2] * evx
        ay = setpoint[7] + k[0] * memory.position_integral[1] + k[1] * ey + k[2] * evy
    else:
        ax = setpoint[6] + k[0] * ex + k[1] * evx
        ay = setpoint[7] + k[0] * ey + k[1] * evy
    norm = math.sqrt(ax * ax + ay * ay)
    limit = gains.max_horizontal_accel_m_s2
    if norm > limit:
        ax *= limit / norm
        ay *= limit / norm
    elif gains.position_integral:
        memory.position_integral[0] += ex * step_s
        memory.position_integral[1] += ey * step_s
    return ax, ay


@njit(cache=True, error_model="numpy")
def autopilot_step(
    config: AutopilotConfig,
    memory: AutopilotMemory,
    work: AutopilotWorkspace,
    state: np.ndarray,
    setpoint: np.ndarray,
    time_s: float,
    tilt: np.ndarray,
    tilt_rate: np.ndarray,
    out: np.ndarray,
) -> None:
    """One tick of the autopilot: writes U, desired attitude, det and flags into ``out`` (AUTOPILOT_OUTPUT_SIZE,).

    ``state``: flat physics state (true state, seed frames); ``setpoint``: flat setpoint; ``time_s``: the gait clock
    [s]; ``tilt``, ``tilt_rate``: α(t) [rad], α̇(t) [rad/s].
    """
    sp = memory.last_setpoint
    counters = memory.counters
    valid = True
    for i in range(SETPOINT_SIZE):
        if not math.isfinite(setpoint[i]):
            valid = False
    if valid:
        for i in range(SETPOINT_SIZE):
            sp[i] = setpoint[i]
    else:
        counters[COUNT_REFUSED_SETPOINT] += 1
    gains = config.gains
    g = config.params.gravity_m_s2

    ax, ay = horizontal_acceleration(gains, memory, state, sp, config.step_s)
    yaw = math.atan2(state[9], state[6])
    roll_cmd, pitch_cmd = conventional_attitude(ax, ay, yaw, g)
    roll_filter = memory.filter_state[0]
    pitch_filter = memory.filter_state[1]
    if memory.started[0] == 0.0:
        roll_filter[0] = roll_cmd
        pitch_filter[0] = pitch_cmd
        memory.started[0] = 1.0

    desired = work.desired
    filtered = work.filtered
    filt = config.command_filter
    filter_derivatives(filt, roll_filter, roll_cmd, filtered)
    for order in range(4):
        desired[order, 0] = filtered[order]
    filter_derivatives(filt, pitch_filter, pitch_cmd, filtered)
    for order in range(4):
        desired[order, 1] = filtered[order]
    if config.decoupler == MODIFIED:
        feedforward = work.feedforward
        feedforward_at(config.feedforward, time_s, feedforward)
        for order in range(4):
            desired[order, 0] += feedforward[0, order]
            desired[order, 1] += feedforward[1, order]
    limit = gains.max_tilt_rad
    for axis in range(2):
        if abs(desired[0, axis]) > limit:
            desired[0, axis] = limit if desired[0, axis] > 0.0 else -limit
            for order in range(1, 4):
                desired[order, axis] = 0.0
            counters[COUNT_TILT_LIMITED] += 1
    desired[0, 2] = sp[9]
    desired[1, 2] = sp[10]
    desired[2, 2] = 0.0
    desired[3, 2] = 0.0
    desired[0, 3] = sp[2]
    desired[1, 3] = sp[5]
    desired[2, 3] = sp[8]
    desired[3, 3] = 0.0

    sin_tilt = work.trig[0]
    cos_tilt = work.trig[1]
    for i in range(4):
        sin_tilt[i] = math.sin(tilt[i])
        cos_tilt[i] = math.cos(tilt[i])
    rotor_accel = work.rotor_accel
    flags, det = linearizing_control(config.law, state, sin_tilt, cos_tilt, tilt_rate, desired, gains,
                                     config.params, config.decoupling_row_scale, work.linearization, work.outputs,
                                     rotor_accel)
    if flags & GUARD_DAMPED:
        counters[COUNT_SINGULAR] += 1
    if flags & GUARD_CLIPPED:
        counters[COUNT_CLIPPED] += 1
    if flags & GUARD_NON_FINITE:
        counters[COUNT_NON_FINITE] += 1

    filter_advance(filt, roll_filter, roll_cmd)
    filter_advance(filt, pitch_filter, pitch_cmd)

    for i in range(4):
        out[i] = rotor_accel[i]
    out[4] = desired[0, 0]
    out[5] = desired[0, 1]
    out[6] = desired[0, 2]
    out[7] = det
    out[8] = flags


def autopilot_config(gait: Gait, law: str = "exact", decoupler: str = "modified",
                     params: VehicleParameters = SEED, spec: ControlSpec = SEED_CONTROL,
                     step_s: float = 1e-3) -> AutopilotConfig:
    """Build the fixed part of the autopilot: gains from ``spec`` (python-control), the command filter at ``step_s``,
    and the modified decoupler's feed-forward table for ``gait``. Unknown law or decoupler names raise ``ValueError``."""
    if law not in LAWS:
        raise ValueError(f"unknown control law {law!r}; known: {', '.join(LAWS)}")
    if decoupler not in DECOUPLERS:
        raise ValueError(f"unknown decoupler {decoupler!r}; known: {', '.join(DECOUPLERS)}")
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise ValueError(f"step_s must be finite and > 0, got {step_s!r}")
    params.validate()
    gains = design_gains(spec)
    return AutopilotConfig(
        LAWS[law],
        DECOUPLERS[decoupler],
        gains,
        command_filter(gains.command_filter_bandwidth_rad_s, step_s),
        decoupler_feedforward(gait, params, gains.command_filter_bandwidth_rad_s),
        params,
        float(step_s),
        nominal_row_scale(LAWS[law], params),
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

    ``update`` takes the true flat state and a flat setpoint (seed frames) and returns U. Counters of guard events
    and refused setpoints are properties.
    """

    def __init__(self, gait: Gait, law: str = "exact", decoupler: str = "modified", params: VehicleParameters = SEED,
                 spec: ControlSpec = SEED_CONTROL, step_s: float = 1e-3,
                 initial_setpoint: np.ndarray | None = None) -> None:
        self.gait = gait
        self.config = autopilot_config(gait, law, decoupler, params, spec, step_s)
        self._gait_table: GaitTable = gait.table()
        self.memory = new_memory(np.zeros(SETPOINT_SIZE) if initial_setpoint is None else initial_setpoint)
        self._work = new_workspace()
        self._tilt = np.zeros((3, 4))
        self._out = np.zeros(AUTOPILOT_OUTPUT_SIZE)

    def update(self, state: np.ndarray, setpoint: np.ndarray, time_s: float) -> AutopilotOutput:
        """One tick at gait time ``time_s`` [s]; a non-finite setpoint is refused and the last valid one used."""
        gait_tilt(self._gait_table, float(time_s), self._tilt[0], self._tilt[1], self._tilt[2])
        autopilot_step(self.config, self.memory, self._work, np.ascontiguousarray(state, dtype=np.float64),
                       np.ascontiguousarray(setpoint, dtype=np.float64), float(time_s), self._tilt[0], self._tilt[1],
                       self._out)
        return AutopilotOutput(self._out[OUT_ROTOR_ACCEL].copy(), self._out[OUT_DESIRED_RPY].copy(),
                               float(self._out[OUT_DET]), int(self._out[OUT_FLAGS]))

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
