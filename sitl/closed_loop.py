"""In-process closed loop: the autopilot and the model at 1 kHz, fed by a reference through the setpoint type.

Each tick: reference → setpoint (flat :mod:`autopilot.setpoint` layout, the same the MAVLink layer decodes into);
gait → α(t), α̇(t); :func:`autopilot.controller.autopilot_step` → U; one ode3 step of the physics with α at the stage
times. The whole loop is compiled; :func:`fly` is its front door and returns a :class:`Flight` with a
:class:`FlightLog` of arrays.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from autopilot.controller import (
    COUNT_CLIPPED,
    COUNT_NON_FINITE,
    COUNT_REFUSED_SETPOINT,
    COUNT_SINGULAR,
    COUNT_TILT_LIMITED,
    ControlChoice,
)
from autopilot.estimator import (
    E_NAVIGATION_SIZE,
    ERROR,
    EstimatorConfig,
    new_estimator,
)
from autopilot.frames import rotation_from_vector
from autopilot.gains import SEED_CONTROL, ControlSpec
from autopilot.gaits import Gait
from autopilot.metrics import TrackingMetrics, tracking_metrics
from autopilot.references import Reference
from autopilot.vehicle_parameters import SEED, VehicleParameters
from sitl.flight_assembly import flight_setup, matched_estimator
from sitl.flight_results import Flight, named_flight_log, one_sample_rows
from sitl.integrators import METHODS
from sitl.loop_kernels import FLY, closed_loop_kernel
from sitl.loop_types import LoopNoise, NavSource, new_loop_log, new_loop_memory
from sitl.physics import (
    FREE_FLIGHT,
    TILT,
    PhysicsOptions,
)
from sitl.plant import VehicleState, validate_state
from sitl.sensors import (
    SENSOR_NOISE_SIZE,
    SensorConfig,
    new_sensor_memory,
    sensor_config,
)
from sitl.world import IDEAL, World, WorldProfile

STARTS = ("seed", "ground")
#: With ``start="ground"`` the vehicle rests on the ground plane Z = 0 and the reference is raised by this much [m].
GROUND_START_ALTITUDE_M = 1.0


@dataclass(frozen=True)
class FlightConfig:
    """Every choice of an in-process flight, typed (the vehicle's parameters carry the same choices: docs/sitl.md).

    ``choice``: controller, law, decoupler and feed-forward (:class:`autopilot.controller.ControlChoice`); ``world``:
    what surrounds the vehicle (servos, motors, air, wind, the autopilot's model errors, failures; docs/world.md);
    ``nav``: ``truth`` (the seed's reproduction) or ``ekf`` (the autopilot flies on :mod:`autopilot.estimator` fed
    by :mod:`sitl.sensors` with models ``sensors`` (default: the world's ``[sensors]``) and the filter ``estimator``
    (default: matched to them); ``sensor_seed`` seeds their noise, the turn-on biases and the filter's initial error,
    drawn from its initial covariance); ``method``: the integrator (:data:`sitl.integrators.METHODS`) at ``step_s``
    [s]; ``duration_s`` [s]; ``start``: ``"seed"`` (the seed's airborne start at the origin, free flight) or
    ``"ground"`` (at rest on the ground plane Z = 0, rotors at 300 rad/s, the reference raised by
    ``GROUND_START_ALTITUDE_M``); ``params``: the plant's parameters; ``spec``: the control specification, with
    disturbance rejection (:func:`autopilot.gains.control_spec`); ``log_rate_hz``: the log's rate [Hz];
    ``gyroscopic``: the plant's ω × I_B ω term (the seed's plant has none)."""

    choice: ControlChoice = field(default_factory=ControlChoice)
    world: WorldProfile = IDEAL
    nav: NavSource = NavSource.TRUTH
    method: str = "ode3"
    step_s: float = 1e-3
    duration_s: float = 120.0
    start: str = "seed"
    params: VehicleParameters = SEED
    spec: ControlSpec = SEED_CONTROL
    log_rate_hz: float = 100.0
    gyroscopic: bool = True
    sensors: SensorConfig | None = None
    estimator: EstimatorConfig | None = None
    sensor_seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "nav", NavSource.parse(self.nav))
        _check_flight_arguments(self.start, self.duration_s, self.log_rate_hz, self.method)
        if not (math.isfinite(self.step_s) and self.step_s > 0.0):
            raise ValueError(f"step_s must be finite and > 0, got {self.step_s!r}")


def fly(gait: Gait, reference: str = "hover", config: FlightConfig | None = None) -> Flight:
    """Fly ``gait`` along ``reference`` (hover, rectilinear, circle) in process, as ``config`` says (default: the
    seed's flight: the exact law, the modified decoupler, the ideal world, on truth, 120 s)."""
    c = config or FlightConfig()
    step_s, duration_s, log_rate_hz, params, world = c.step_s, c.duration_s, c.log_rate_hz, c.params, c.world
    source = c.nav
    ready = World(world, step_s)
    initial, options, origin = _start(c.start, c.gyroscopic, ready)
    validate_state(initial, params)
    ref = Reference.named(reference, origin)
    method_id = METHODS[c.method]
    sensors = c.sensors or sensor_config(step_s, world.sensors, params.rotor_speed_max_rad_s)
    estimator = c.estimator or matched_estimator(sensors, params.gravity_m_s2)
    setup = flight_setup(
        gait,
        c.choice,
        ready,
        params,
        c.spec,
        step_s=step_s,
        method=method_id,
        options=options,
        nav=source,
        sensors=sensors,
        estimator=estimator,
    )
    rng = np.random.default_rng(c.sensor_seed)
    sensor_memory = new_sensor_memory(
        rng, velocity_m_s=initial.velocity_m_s, gps_error_sigma_m=sensors.gps_markov_sigma_m
    )
    # The filter starts off by a draw of its own covariance.
    error = rng.normal(0.0, estimator.initial_sigma[:E_NAVIGATION_SIZE])
    filter_memory = new_estimator(
        estimator,
        initial.position_m + error[ERROR.position.slice],
        initial.velocity_m_s + error[ERROR.velocity.slice],
        initial.rotation @ rotation_from_vector(error[ERROR.attitude.slice]),
    )
    memory = new_loop_memory(ref.sample(0.0), ready, sensor_memory, filter_memory, setup.autopilot)
    n_steps = int(round(duration_s / step_s))
    log_every = max(1, int(round(1.0 / (log_rate_hz * step_s))))
    log = new_loop_log((n_steps + log_every - 1) // log_every, n_steps, log_every)
    state = initial.to_array()
    state[TILT] = gait.sample(0.0).tilt_rad  # the servos start where the gait does
    noise = LoopNoise(
        ready.noise(n_steps),
        rng.standard_normal((n_steps, SENSOR_NOISE_SIZE))
        if source is NavSource.EKF
        else np.zeros((0, SENSOR_NOISE_SIZE)),
    )
    run = closed_loop_kernel(setup)
    run(setup, memory, log, state, ref, 0.0, 0, noise, FLY)  # compile or load outside the timed run
    wall = time.perf_counter()
    ticks, _, saturated = run(setup, memory, log, state, ref, 0.0, n_steps, noise, FLY)
    wall = time.perf_counter() - wall
    rows = (ticks + log_every - 1) // log_every if ticks < n_steps else log.state.shape[0]
    error_time = np.arange(ticks) * step_s
    counters = memory.autopilot.counters
    return Flight(
        log=named_flight_log(log, rows, step_s, params),
        metrics=tracking_metrics(error_time, log.error_norm[:ticks], ticks * step_s)
        if ticks
        else TrackingMetrics(math.nan, math.nan, 0, 0),
        singular_events=int(counters[COUNT_SINGULAR]),
        clipped_events=int(counters[COUNT_CLIPPED]),
        non_finite_events=int(counters[COUNT_NON_FINITE]),
        refused_setpoints=int(counters[COUNT_REFUSED_SETPOINT]),
        tilt_limited_events=int(counters[COUNT_TILT_LIMITED]),
        rotor_saturated_steps=saturated,
        ticks=ticks,
        final=VehicleState.from_array(state),
        final_tilt_rad=state[TILT].copy(),
        steps_per_s=ticks / wall if wall > 0 else math.inf,
        error_time_s=error_time,
        error_norm_m=log.error_norm[:ticks],
        covariance=log.covariance[:rows],
        nis=log.nis[:rows],
        estimator_state=memory.estimator.x.copy(),
        estimator_rejected=memory.estimator.rejected.copy(),
        sensor_bias=memory.sensors.bias.copy(),
        output_integral=memory.autopilot.output_integral.copy(),
        gps_innovation=one_sample_rows(log.gps_innovation[:rows], log.gps_samples[:rows]),
        sensor_gps_error_m=memory.sensors.gps_markov.copy(),
        sensor_baro_drift_m=float(memory.sensors.baro_drift[0]),
    )


def _check_flight_arguments(start: str, duration_s: float, log_rate_hz: float, method: str) -> None:
    if start not in STARTS:
        raise ValueError(f"unknown start {start!r}; known: {', '.join(STARTS)}")
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s must be finite and > 0, got {duration_s!r}")
    if not (math.isfinite(log_rate_hz) and log_rate_hz > 0.0):
        raise ValueError(f"log_rate_hz must be finite and > 0, got {log_rate_hz!r}")
    if method not in METHODS:
        raise ValueError(f"unknown integrator {method!r}; known: {', '.join(METHODS)}")


def _start(start: str, gyroscopic: bool, world: World) -> tuple[VehicleState, PhysicsOptions, np.ndarray]:
    """Initial state, physics options and reference origin [m] of a start (see :func:`fly`)."""
    if start == "seed":
        return (
            VehicleState.seed_airborne(),
            world.physics_options(gyroscopic, FREE_FLIGHT.ground_height_m),
            np.zeros(3),
        )
    return (VehicleState.level(), world.physics_options(gyroscopic, 0.0), np.array([0.0, 0.0, GROUND_START_ALTITUDE_M]))
