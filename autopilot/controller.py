"""The autopilot's tick over whichever controller flies (:mod:`autopilot.controllers`): the setpoint guard, sin α and
cos α, then the controller's own step, which writes U, the desired attitude, det, the guard flags and the
integrators into the shared output (:mod:`autopilot.control_outputs`).

:class:`ControlChoice` names what a flight flies (controller, law, decoupler, feed-forward), checked once;
:func:`autopilot_config` builds the fixed part from it: the shared gains, parameters and step, and the controller's
own configuration (its record: the compiled loop is specialised on its type, so a flight compiles only the controller
it flies). :class:`Autopilot` is the object front door for code that ticks one step at a time (tests, notebooks);
the compiled loops (the in-process flights and the vehicle process) call :func:`autopilot_step`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from autopilot.airframe import tilt_trig
from autopilot.control_outputs import (
    AUTOPILOT_OUTPUT_SIZE,
    COUNT_CLIPPED,
    COUNT_NON_FINITE,
    COUNT_REFUSED_SETPOINT,
    COUNT_SINGULAR,
    COUNT_TILT_LIMITED,
    COUNTERS,
    OUT_DESIRED_PITCH,
    OUT_DESIRED_ROLL,
    OUT_DESIRED_RPY,
    OUT_DESIRED_YAW,
    OUT_DET,
    OUT_FLAGS,
    OUT_INTEGRAL,
    OUT_INTEGRAL_START,
    OUT_ROTOR_ACCEL,
    OUT_U1,
    OUTPUT,
)
from autopilot.controllers import CONTROLLERS, REGISTRY, Controller, control_step, controller_of
from autopilot.decoupler import DECOUPLERS, FEEDFORWARDS, ServoModel
from autopilot.feedback_linearization import (
    CHANNEL_COUNT,
    LAWS,
    LinearizationWorkspace,
    new_linearization_workspace,
)
from autopilot.gains import SEED_CONTROL, ControlGains, ControlSpec, design_gains
from autopilot.gaits import Gait, GaitTable, gait_tilt
from autopilot.kernel import stage
from autopilot.navigation import NAV_SIZE, NavigationState
from autopilot.setpoint import SETPOINT_SIZE
from autopilot.vehicle_parameters import SEED, VehicleParameters

__all__ = [  # the output layout and counters, read through this module by the loop and the tools
    "AUTOPILOT_OUTPUT_SIZE",
    "CONTROLLERS",
    "COUNTERS",
    "COUNT_CLIPPED",
    "COUNT_NON_FINITE",
    "COUNT_REFUSED_SETPOINT",
    "COUNT_SINGULAR",
    "COUNT_TILT_LIMITED",
    "OUTPUT",
    "OUT_DESIRED_PITCH",
    "OUT_DESIRED_ROLL",
    "OUT_DESIRED_RPY",
    "OUT_DESIRED_YAW",
    "OUT_DET",
    "OUT_FLAGS",
    "OUT_INTEGRAL",
    "OUT_INTEGRAL_START",
    "OUT_ROTOR_ACCEL",
    "OUT_U1",
    "Autopilot",
    "AutopilotConfig",
    "AutopilotMemory",
    "AutopilotOutput",
    "AutopilotWorkspace",
    "ControlChoice",
    "accept_setpoint",
    "autopilot_config",
    "autopilot_step",
    "new_memory",
    "new_workspace",
]


@dataclass(frozen=True)
class ControlChoice:
    """Which control law a flight flies, by name: the controller (:data:`CONTROLLERS`, the registry of
    :mod:`autopilot.controllers`), the feedback-linearization law (``exact``, ``paper``), the decoupler
    (``modified``, ``conventional``) and the modified decoupler's feed-forward (``preview``, ``causal``, ``servo``;
    :mod:`autopilot.decoupler`). The same record for the in-process flight and the vehicle (whose FF_TYPE, FL_LAW,
    DECOUPLER and CTRL_TYPE build it). Unknown names raise ``ValueError`` naming the known ones."""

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
    """Everything fixed for a flight: the controller's number (CTRL_TYPE) and its own configuration (its module's
    record), the shared limits and gains, the parameters (the autopilot's model of the vehicle), the step [s] and
    τ̂ [s] of the ESC and motor the commands are shaped for (autopilot.motor_lag; 0: none)."""

    controller: int
    control: Any
    gains: ControlGains
    params: VehicleParameters
    step_s: float
    motor_time_constant_s: float


class AutopilotMemory(NamedTuple):
    """State the autopilot carries between ticks: the controller's own, and what every controller shares."""

    control: Any
    output_integral: np.ndarray  # (CHANNEL_COUNT,): ∫ (y_d − y) of φ, θ, ψ [rad·s] and Z [m·s] (fl's rejection)
    last_setpoint: np.ndarray  # (SETPOINT_SIZE,): last valid setpoint
    counters: np.ndarray  # int64 (COUNTERS.size,): see COUNT_*


class AutopilotWorkspace(NamedTuple):
    """Scratch arrays of a tick: the controller's own, and what every controller shares."""

    control: Any
    linearization: LinearizationWorkspace
    trig: np.ndarray  # (2, 4): sin α, cos α
    rotor_accel: np.ndarray  # (4,)


def _controller(config: AutopilotConfig | None) -> Controller:
    return REGISTRY["fl"] if config is None else controller_of(config)


def new_memory(initial_setpoint: np.ndarray, config: AutopilotConfig | None = None) -> AutopilotMemory:
    """Fresh memory holding ``initial_setpoint`` (flat, finite) as the last valid setpoint, for the controller of
    ``config`` (default ``fl``)."""
    setpoint = np.array(initial_setpoint, dtype=np.float64).reshape(SETPOINT_SIZE)
    if not np.all(np.isfinite(setpoint)):
        raise ValueError(f"initial setpoint must be finite, got {setpoint.tolist()}")
    return AutopilotMemory(
        control=_controller(config).new_memory(),
        output_integral=np.zeros(CHANNEL_COUNT),
        last_setpoint=setpoint,
        counters=np.zeros(COUNTERS.size, dtype=np.int64),
    )


def new_workspace(config: AutopilotConfig | None = None) -> AutopilotWorkspace:
    """Fresh scratch space for :func:`autopilot_step`, for the controller of ``config`` (default ``fl``)."""
    return AutopilotWorkspace(
        control=_controller(config).new_workspace(),
        linearization=new_linearization_workspace(),
        trig=np.zeros((2, 4)),
        rotor_accel=np.zeros(4),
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
    accept_setpoint(memory, setpoint)
    tilt_trig(tilt, work.trig[0], work.trig[1])
    control_step(config, memory, work, nav, memory.last_setpoint, time_s, tilt_rate, out)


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
    """Build the fixed part of the autopilot: the shared gains from ``spec`` (python-control) and the controller's own
    configuration (``controller``: a name of :data:`CONTROLLERS`; ``fl`` builds the command filter at ``step_s`` and
    the modified decoupler's feed-forward table for ``gait``: ``feedforward`` ``preview``, ``causal`` or ``servo``, see
    :mod:`autopilot.decoupler`, ``servo`` tabulating it through the servo model ``servo``, default ideal; the cascade
    ignores law, decoupler and feed-forward); ``motor_time_constant_s``: the lag τ̂ [s] of the ESCs and motors the
    rotor commands are shaped for (:mod:`autopilot.motor_lag`; 0: none, the seed's). Unknown names raise
    ``ValueError``."""
    choice = ControlChoice(controller, law, decoupler, feedforward)  # names checked once, there
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise ValueError(f"step_s must be finite and > 0, got {step_s!r}")
    if not (math.isfinite(motor_time_constant_s) and motor_time_constant_s >= 0.0):
        raise ValueError(f"motor_time_constant_s must be finite and >= 0, got {motor_time_constant_s!r}")
    params.validate()
    gains = design_gains(spec)
    control = REGISTRY[controller].build(
        gait=gait, choice=choice, params=params, spec=spec, gains=gains, step_s=float(step_s), servo=servo
    )
    return AutopilotConfig(
        controller=CONTROLLERS[controller],
        control=control,
        gains=gains,
        params=params,
        step_s=float(step_s),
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
        self.memory = new_memory(np.zeros(SETPOINT_SIZE) if initial_setpoint is None else initial_setpoint, self.config)
        self._work = new_workspace(self.config)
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
