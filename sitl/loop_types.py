"""The closed loop's types: what is fixed for a flight (:class:`LoopSetup`), the navigation source, what the loop
carries between ticks (:class:`LoopMemory`, :class:`LoopScratch`), its noise and its log (:class:`LoopLog`), each
built by one function. The compiled loop is :mod:`sitl.loop_kernels`; its front door :func:`sitl.closed_loop.fly`.
"""

from __future__ import annotations

from enum import IntEnum
from typing import NamedTuple

import numpy as np

from autopilot.controller import (
    AUTOPILOT_OUTPUT_SIZE,
    AutopilotConfig,
    AutopilotMemory,
    AutopilotWorkspace,
    new_memory,
    new_workspace,
)
from autopilot.envelope import SHAPED_SIZE
from autopilot.estimator import (
    E_NAVIGATION_SIZE,
    FUSE_KINDS,
    MEAS_SIZE,
    EstimatorConfig,
    EstimatorMemory,
    estimator_config,
    new_estimator,
)
from autopilot.gaits import GaitTable
from autopilot.navigation import NAV_SIZE
from autopilot.setpoint import SETPOINT_SIZE
from autopilot.vehicle_parameters import VehicleParameters
from sitl.integrators import Workspace
from sitl.integrators import new_workspace as new_integrator_workspace
from sitl.physics import (
    STATE_SIZE,
    PhysicsOptions,
)
from sitl.sensors import (
    IMU_BIAS_SIZE,
    SensorConfig,
    SensorMemory,
    new_sensor_memory,
    sensor_config,
)
from sitl.world import World
from sitl.world.runtime import WorldConfig, WorldMemory

#: The filter configuration carried by flights on truth (never run; keeps the loop's argument types fixed).
PLACEHOLDER_ESTIMATOR = estimator_config()
PLACEHOLDER_SENSORS = sensor_config()


class LoopSetup(NamedTuple):
    """What is fixed for a closed-loop flight: integrator id (:data:`sitl.integrators.METHODS`) and step [s], the
    stage fractions of that integrator, the gait table, the autopilot's configuration, the physics options, the
    plant's parameters (the autopilot's may differ: model mismatch) and the world (wind, failures)."""

    method: int
    step_s: float
    stage_fractions: np.ndarray
    gait: GaitTable
    autopilot: AutopilotConfig
    options: PhysicsOptions
    plant: VehicleParameters
    world: WorldConfig
    nav_mode: int  # a NavSource
    sensors: SensorConfig
    estimator: EstimatorConfig


class NavSource(IntEnum):
    """What the autopilot flies on: the simulator's truth (the seed's reproduction) or its own EKF."""

    TRUTH = 0
    EKF = 1

    @classmethod
    def parse(cls, nav: str | NavSource) -> NavSource:
        """``"truth"`` or ``"ekf"`` (or a NavSource); ValueError naming the known ones."""
        if isinstance(nav, NavSource):
            return nav
        try:
            return cls[str(nav).upper()]
        except KeyError:
            raise ValueError(f"unknown navigation {nav!r}; known: {', '.join(NAV_SOURCES)}") from None


NAV_SOURCES = tuple(source.name.lower() for source in NavSource)  # the names on command lines and in specs


class LoopNoise(NamedTuple):
    """Unit normals for a run of ticks, one row per tick: the turbulence's (n, 3, 2) and the sensors' (n,
    SENSOR_NOISE_SIZE); empty blocks when the world has no turbulence or the autopilot flies on truth."""

    turbulence: np.ndarray
    sensors: np.ndarray


class LoopScratch(NamedTuple):
    """The loop's own per-tick arrays (allocated once: the compiled loop allocates nothing)."""

    setpoint: np.ndarray  # (SETPOINT_SIZE,)
    tilt: np.ndarray  # (3, 4): commanded α at the integrator's stage times
    tilt_rate: np.ndarray  # (4,): commanded α̇ now
    scratch: np.ndarray  # (2, 4): α̇ and α̈ of the stage samples, unused
    measured: np.ndarray  # (2, 4): the servos' α and α̇
    output: np.ndarray  # (AUTOPILOT_OUTPUT_SIZE,)
    meas: np.ndarray  # (MEAS_SIZE,): this tick's sensor readings
    esc_rate: np.ndarray  # (4,): the rate of the ESC's speed command sent this tick [rad/s²] (autopilot.motor_lag)


class LoopMemory(NamedTuple):
    """What a closed loop carries and scribbles on: the autopilot's memory and workspace, the integrator's
    workspace, the navigation state handed to the autopilot, the world's memory and the loop's scratch."""

    autopilot: AutopilotMemory
    work: AutopilotWorkspace
    integrator: Workspace
    nav: np.ndarray  # (NAV_SIZE,)
    world: WorldMemory
    scratch: LoopScratch
    sensors: SensorMemory
    estimator: EstimatorMemory
    shaped: np.ndarray  # (SHAPED_SIZE,): the envelope's shaped setpoint state (autopilot.envelope)


class LoopLog(NamedTuple):
    """Where a closed loop logs: one row every ``every`` ticks, at the ticks k ≡ ``phase`` (mod ``every``): the
    state before the tick, its setpoint, tilt and autopilot output; ``error_norm`` (n_steps,) gets ‖P − P_ref‖ at every
    tick."""

    every: int
    phase: int
    state: np.ndarray  # (rows, STATE_SIZE)
    setpoint: np.ndarray  # (rows, SETPOINT_SIZE)
    tilt: np.ndarray  # (rows, 4)
    output: np.ndarray  # (rows, AUTOPILOT_OUTPUT_SIZE)
    error_norm: np.ndarray  # (n_steps,)
    nav: np.ndarray  # (rows, NAV_SIZE): what the autopilot flew on
    covariance: np.ndarray  # (rows, E_NAVIGATION_SIZE²): δp, δv, δθ covariance (zeros on truth)
    nis: np.ndarray  # (rows, FUSE_KINDS): the filter's last NIS of each kind of correction
    bias: np.ndarray  # (rows, 2, IMU_BIAS): the filter's, then the sensors' true ones
    gps_innovation: np.ndarray  # (rows, 3): the last GPS position innovations over their σ, per axis
    gps_samples: np.ndarray  # (rows,): GPS position samples the filter has tested so far (fused or refused)


def new_loop_memory(
    initial_setpoint: np.ndarray,
    world: World | None = None,
    sensors: SensorMemory | None = None,
    estimator: EstimatorMemory | None = None,
    autopilot: AutopilotConfig | None = None,
) -> LoopMemory:
    """Fresh memory for a flight that starts on ``initial_setpoint`` (flat, finite) in ``world`` (default ideal);
    ``sensors`` and ``estimator`` for a flight on the EKF (placeholders otherwise); the autopilot's for the controller
    of ``autopilot`` (default ``fl``)."""
    scratch = LoopScratch(
        setpoint=np.zeros(SETPOINT_SIZE),
        tilt=np.zeros((3, 4)),
        tilt_rate=np.zeros(4),
        scratch=np.zeros((2, 4)),
        measured=np.zeros((2, 4)),
        output=np.zeros(AUTOPILOT_OUTPUT_SIZE),
        meas=np.zeros(MEAS_SIZE),
        esc_rate=np.zeros(4),
    )
    if sensors is None:
        sensors = new_sensor_memory(np.random.default_rng(0))
    if estimator is None:
        estimator = new_estimator(PLACEHOLDER_ESTIMATOR, np.zeros(3), np.zeros(3), np.eye(3))
    return LoopMemory(
        autopilot=new_memory(initial_setpoint, autopilot),
        work=new_workspace(autopilot),
        integrator=new_integrator_workspace(),
        nav=np.zeros(NAV_SIZE),
        world=(world or World()).new_memory(),
        scratch=scratch,
        sensors=sensors,
        estimator=estimator,
        shaped=np.zeros(SHAPED_SIZE),
    )


def new_loop_log(n_rows: int, n_steps: int, every: int, phase: int = 0) -> LoopLog:
    """Log buffers for ``n_rows`` rows and ``n_steps`` error samples."""
    return LoopLog(
        every=every,
        phase=phase,
        state=np.zeros((n_rows, STATE_SIZE)),
        setpoint=np.zeros((n_rows, SETPOINT_SIZE)),
        tilt=np.zeros((n_rows, 4)),
        output=np.zeros((n_rows, AUTOPILOT_OUTPUT_SIZE)),
        error_norm=np.zeros(max(1, n_steps)),
        nav=np.zeros((n_rows, NAV_SIZE)),
        covariance=np.zeros((n_rows, E_NAVIGATION_SIZE, E_NAVIGATION_SIZE)),
        nis=np.zeros((n_rows, FUSE_KINDS)),
        bias=np.zeros((n_rows, 2, IMU_BIAS_SIZE)),
        gps_innovation=np.zeros((n_rows, 3)),
        gps_samples=np.zeros(n_rows),
    )
