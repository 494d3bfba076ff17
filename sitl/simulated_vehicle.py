"""The vehicle the SITL process flies: model + autopilot advanced in compiled batches between I/O polls.

:class:`SimulatedVehicle` owns the true state, the autopilot's configuration and memory, and the gait clock. The
process calls :meth:`SimulatedVehicle.advance` with the mode logic's :class:`autopilot.modes.Command` for a batch of
ticks; the batch runs the same compiled closed loop as the in-process flights
(:func:`sitl.closed_loop.closed_loop_kernel`)
with the target propagated at every tick, or spools the rotors (no control) when not flying.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.controller import (
    AUTOPILOT_OUTPUT_SIZE,
    OUT_DESIRED_RPY,
    OUT_DET,
)
from autopilot.envelope import LIMIT_MODE, SHAPE_OFF, SHAPED_ACCELERATION, SHAPED_POSITION, SHAPED_VELOCITY
from autopilot.estimator import (
    FUSE_GPS_POSITION,
    MEAS_MAG_VALID,
    MEAS_SIZE,
    MEASUREMENT,
    level_attitude,
    new_estimator,
)
from autopilot.gaits import gait_tilt
from autopilot.modes import Command, Motors
from autopilot.navigation import NAV_POSITION, NAV_SIZE, NAV_VELOCITY
from autopilot.navigation_health import GATES, TRUTH, HealthGates, NavigationHealth, navigation_health
from autopilot.parameter_table import Configuration
from autopilot.references import reference_setpoint
from autopilot.setpoint import SETPOINT_ACCELERATION, SETPOINT_POSITION, SETPOINT_SIZE, SETPOINT_VELOCITY
from autopilot.targets import hold
from sitl.flight_assembly import flight_setup, matched_estimator
from sitl.integrators import METHODS, ODE3, STAGE_FRACTIONS
from sitl.loop_kernels import FLY, DirectCall, closed_loop_kernel, navigation_from_truth
from sitl.loop_types import LoopLog, LoopMemory, LoopNoise, NavSource, new_loop_log, new_loop_memory
from sitl.physics import (
    ENVIRONMENT,
    FLAG_ON_GROUND,
    POSITION,
    STATE_Z,
    TILT,
    servo_feedback,
)
from sitl.plant import VehicleState
from sitl.sensors import SENSOR_NOISE_SIZE, new_sensor_memory, sample_sensors, sensor_config
from sitl.world import IDEAL, World, WorldProfile

NO_SENSOR_NOISE = np.zeros((0, SENSOR_NOISE_SIZE))
MAX_GPS_LAG_S = 0.5  # the longest SIM_GPS1_LAG_MS the filter's buffer is sized for
#: At rest on the ground, an estimate faster than this [m/s] or deeper than this under the ground [m] is wrong.
REST_SPEED_M_S = 0.5
REST_DEPTH_M = 1.0


@dataclass(frozen=True)
class BatchReport:
    """What a batch did: physics flags (OR), whether the vehicle ends on the ground, ticks with a rotor at a limit."""

    flags: int
    on_ground: bool
    rotor_saturated_ticks: int


class SimulatedVehicle:
    """Model + autopilot on the seed frame with a ground plane at Z = 0 (home), stepped at ``step_s`` [s].

    After each :meth:`advance`, ``state``, ``setpoint`` and ``tilt_rad`` are at ``time_s`` (the end of the batch) and
    ``desired_rpy_rad``, ``decoupling_det`` are the autopilot's output on the batch's last tick, one step before (they
    were the first tick's, up to a batch stale)."""

    def __init__(
        self,
        configuration: Configuration,
        idle_speed_rad_s: float,
        step_s: float = 1e-3,
        world: WorldProfile = IDEAL,
        nav: str | NavSource = "truth",
    ) -> None:
        self.nav_source = NavSource.parse(nav)
        self.method = ODE3  # the plant's integrator (set_integrator)
        self.step_s = step_s
        self.ticks = 0
        self.time_s = 0.0  # ticks · step_s (a count, so that the clock does not drift by rounding)
        self.world = World(world, step_s)
        self.options = self.world.physics_options(gyroscopic=True, ground_height_m=0.0)
        self._world_memory = self.world.new_memory()
        self.sensors = sensor_config(step_s, world.sensors, configuration.params.rotor_speed_max_rad_s)
        self.estimator = matched_estimator(self.sensors, configuration.params.gravity_m_s2, max_lag_s=MAX_GPS_LAG_S)
        self._sensor_rng = np.random.default_rng(world.wind.seed + 1)
        self._sensor_memory = new_sensor_memory(self._sensor_rng, gps_error_sigma_m=self.sensors.gps_markov_sigma_m)
        self._estimator_memory = new_estimator(self.estimator, np.zeros(3), np.zeros(3), np.eye(3))
        self._nav_state = np.zeros(NAV_SIZE)
        self.health_gates = replace(GATES, innovation_gate_sigma=tuple(self.estimator.gate_sigma))
        self.idle_speed_rad_s = idle_speed_rad_s
        self._state = VehicleState.level(
            rotor_speed_rad_s=configuration.params.rotor_speed_min_rad_s * ROTOR_SPIN_SIGN
        ).to_array()
        self.setpoint = np.zeros(SETPOINT_SIZE)  # the target's (raw) setpoint at time_s
        self.flown_setpoint = np.zeros(SETPOINT_SIZE)  # what the autopilot flew: the envelope's when it shapes
        self.tilt_rad = np.zeros(4)
        self._output = np.zeros(AUTOPILOT_OUTPUT_SIZE)
        self.configure(configuration)
        self._state[TILT] = configuration.gait.sample(0.0).tilt_rad  # the servos start where the gait does
        self._was_flying = False
        self._logs: dict[int, LoopLog] = {}  # by batch length: one row, the batch's last tick

    def warm_up(self) -> None:
        """Compile (or load from the cache) every batch kind this vehicle flies, on a throwaway copy of it. The loop
        is compiled per controller (:mod:`autopilot.controllers`): another controller's is loaded when CTRL_TYPE
        selects it (:mod:`sitl.mavlink.parameter_effects`)."""
        scratch = SimulatedVehicle(self.configuration, self.idle_speed_rad_s, nav=self.nav_source)
        for motors in (Motors.DISARMED, Motors.IDLE, Motors.FLYING):
            scratch.advance(2, Command(motors, hold(np.zeros(3), 0.0, 0.0)))

    def configure(self, configuration: Configuration) -> None:
        """Rebuild the autopilot for a new configuration (only between flights)."""
        self.configuration = configuration
        self.params = configuration.params
        self.gait = configuration.gait
        self._setup = flight_setup(
            configuration.gait,
            configuration.choice,
            self.world,
            configuration.params,
            configuration.spec,
            step_s=self.step_s,
            method=self.method,
            options=self.options,
            nav=self.nav_source,
            sensors=self.sensors,
            estimator=self.estimator,
        )
        self.autopilot_config = self._setup.autopilot
        self._memory = self._new_loop_memory(np.zeros(SETPOINT_SIZE))
        # The loop is compiled per controller (its configuration's type): a new one has its own entry point.
        self._run_closed_loop = DirectCall(closed_loop_kernel(self._setup))

    def set_horizontal_accel_limit(self, limit_m_s2: float) -> None:
        """The position loop's horizontal acceleration bound [m/s²] (ANGLE_MAX), in flight: a value, not a type, of
        the compiled loop's configuration, so the loop and its memory carry on."""
        gains = self._setup.autopilot.gains._replace(max_horizontal_accel_m_s2=float(limit_m_s2))
        self._setup = self._setup._replace(autopilot=self._setup.autopilot._replace(gains=gains))
        self.autopilot_config = self._setup.autopilot

    def _new_loop_memory(self, setpoint: np.ndarray) -> LoopMemory:
        """Fresh autopilot memory; the world (its filters, applied failures, environment), the sensors and the
        navigation filter carry on."""
        memory = new_loop_memory(setpoint, autopilot=self._setup.autopilot)
        shaped = memory.shaped  # shaping starts from the setpoint flown (autopilot.envelope)
        shaped[SHAPED_POSITION] = setpoint[SETPOINT_POSITION]
        shaped[SHAPED_VELOCITY] = setpoint[SETPOINT_VELOCITY]
        shaped[SHAPED_ACCELERATION] = setpoint[SETPOINT_ACCELERATION]
        return memory._replace(
            world=self._world_memory, sensors=self._sensor_memory, estimator=self._estimator_memory, nav=self._nav_state
        )

    def align(self, samples: int = 500) -> None:
        """Ground alignment of the navigation filter (on the EKF): average ``samples`` readings of the accelerometer
        and magnetometer at rest, level from the first and head from the second; position at home, within the
        filter's initial covariance. Restarts the filter (and the sensors' clock)."""
        if self.nav_source is not NavSource.EKF:
            return
        sensor_memory = new_sensor_memory(self._sensor_rng, gps_error_sigma_m=self.sensors.gps_markov_sigma_m)
        meas = np.zeros(MEAS_SIZE)
        accel, field = np.zeros(3), np.zeros(3)
        noise = self._sensor_rng.standard_normal((samples, SENSOR_NOISE_SIZE))
        mag_samples = 0
        for k in range(samples):
            sample_sensors(self.sensors, sensor_memory, self._state, self.params.gravity_m_s2, 0.0, noise[k], meas)
            accel += meas[MEASUREMENT.accel.slice]
            if meas[MEAS_MAG_VALID]:
                field += meas[MEASUREMENT.mag.slice]
                mag_samples += 1
        rotation = level_attitude(
            accel / samples,
            field / max(mag_samples, 1),
            math.atan2(-self.sensors.earth_field_gauss[1], self.sensors.earth_field_gauss[0]),
        )
        self._sensor_memory = new_sensor_memory(self._sensor_rng, gps_error_sigma_m=self.sensors.gps_markov_sigma_m)
        self._estimator_memory = new_estimator(self.estimator, self._state[POSITION], np.zeros(3), rotation)
        self._memory = self._new_loop_memory(self._memory.autopilot.last_setpoint)

    @property
    def navigation(self) -> np.ndarray:
        """What the autopilot knows of itself (NAV_* layout of :mod:`autopilot.navigation`): the filter's estimate
        on the EKF, the truth otherwise (a copy)."""
        if self.nav_source is NavSource.EKF:
            return self._nav_state.copy()
        nav = np.zeros(NAV_SIZE)
        navigation_from_truth(self._state, nav)
        return nav

    @property
    def measurement(self) -> np.ndarray | None:
        """The last sensor readings (MEAS_* layout of :mod:`autopilot.estimator`, a copy) on the EKF; None on
        truth."""
        return self._memory.scratch.meas.copy() if self.nav_source is NavSource.EKF else None

    @property
    def gps_fix_age_s(self) -> float:
        """Time since the simulated receiver's last fix [s] (inf before the first; 0 on truth)."""
        if self.nav_source is not NavSource.EKF:
            return 0.0
        last = int(self._sensor_memory.last_fix_tick[0])
        return math.inf if last < 0 else (int(self._sensor_memory.tick[0]) - last) * self.step_s

    def navigation_health(self) -> NavigationHealth:
        """The filter's health record (:mod:`autopilot.navigation_health`: sigmas against their gates, alignment, the
        GPS fix, the last innovation test ratios); on truth, :data:`~autopilot.navigation_health.TRUTH`."""
        if self.nav_source is not NavSource.EKF:
            return TRUTH
        memory = self._estimator_memory
        return navigation_health(
            memory.cov,
            memory.nis,
            int(memory.fused[FUSE_GPS_POSITION]),
            self.gps_fix_age_s,
            bool(np.all(np.isfinite(self._nav_state))),
            self.health_gates,
            self.sensors.gps_period_ticks * self.step_s,
        )

    def realign_if_contradicted(self) -> bool:
        """On the EKF, resting on the ground disarmed (the caller's to know): align again, as at start-up, when the
        estimate says the vehicle moves (over ``REST_SPEED_M_S``) or is under the ground (below ``-REST_DEPTH_M``),
        what a crash's tumble does to the filter; whether it did."""
        nav = self._nav_state
        speed = math.sqrt(sum(nav[NAV_VELOCITY + i] ** 2 for i in range(3)))
        moving = speed > REST_SPEED_M_S or nav[NAV_POSITION + 2] < -REST_DEPTH_M or not np.all(np.isfinite(nav))
        if self.nav_source is NavSource.EKF and moving:
            self.align()
            return True
        return False

    def navigation_aligned(self) -> bool:
        """On the EKF: GPS positions have been fused and the filter's sigmas are inside their gates (the "EKF not
        aligned" pre-arm check); always on truth."""
        return self.navigation_health().aligned

    def set_world(self, world: WorldProfile) -> None:
        """Change the world while flying (SIM_* parameters): wind, the plant's options and the sensors' models take
        effect on the next batch; the turbulence filters, the sensors' biases, the GPS samples in flight and the
        failures already applied carry on, and the navigation filter keeps its tuning (firmware does not know)."""
        self.world = World(world, self.step_s)
        self.options = self.world.physics_options(gyroscopic=True, ground_height_m=0.0)
        outage = (self.sensors.gps_outage_start_s, self.sensors.gps_outage_end_s)
        self.sensors = sensor_config(self.step_s, world.sensors, self.params.rotor_speed_max_rad_s)._replace(
            gps_outage_start_s=outage[0], gps_outage_end_s=outage[1]
        )
        self._setup = self._setup._replace(
            options=self.options,
            sensors=self.sensors,
            world=self.world.config._replace(failures=self._setup.world.failures),
        )

    def set_integrator(self, method: int) -> None:
        """The plant's integrator from the next batch on (:data:`sitl.integrators.METHODS`, SIM_INTEGRATOR)."""
        if method not in METHODS.values():
            raise ValueError(f"unknown integrator {method!r}; known: {METHODS}")
        self.method = method
        self._setup = self._setup._replace(method=method, stage_fractions=np.array(STAGE_FRACTIONS[method]))

    def set_navigation_gates(self, gates: HealthGates) -> None:
        """The health record's thresholds and the filter's innovation gates (``gates.innovation_gate_sigma``) from
        now on (NAV_GATE_*, EK3_*_I_GATE)."""
        self.health_gates = gates
        self.estimator = self.estimator._replace(gate_sigma=np.array(gates.innovation_gate_sigma, dtype=np.float64))
        self._setup = self._setup._replace(estimator=self.estimator)

    def set_gps_disabled(self, disabled: bool) -> None:
        """No GPS samples from now on (SIM_GPS1_ENABLE = 0), or again (1); samples already in flight arrive."""
        start = self.time_s if disabled else math.inf
        self.sensors = self.sensors._replace(gps_outage_start_s=start, gps_outage_end_s=math.inf)
        self._setup = self._setup._replace(sensors=self.sensors)

    def _sensor_noise(self, n_ticks: int) -> np.ndarray:
        if self.nav_source is not NavSource.EKF:
            return NO_SENSOR_NOISE
        return self._sensor_rng.standard_normal((n_ticks, SENSOR_NOISE_SIZE))

    def set_engine_efficiency(self, efficiency: np.ndarray) -> None:
        """Thrust factor of each rotor (4,) from now on (SIM_ENGINE_MUL / SIM_ENGINE_FAIL)."""
        self._world_memory.environment[ENVIRONMENT.efficiency.slice] = efficiency

    @property
    def environment(self) -> np.ndarray:
        """The environment of the last step (ENV_* layout of :mod:`sitl.physics`: wind, rotor efficiency, ...)."""
        return self._world_memory.environment

    @property
    def state(self) -> np.ndarray:
        """The true flat state (layout of :mod:`sitl.physics`; a view: read only)."""
        return self._state

    @property
    def counters(self) -> np.ndarray:
        """The autopilot's guard counters (see ``autopilot.controller.COUNT_*``)."""
        return self._memory.autopilot.counters

    @property
    def desired_rpy_rad(self) -> np.ndarray:
        """The decoupler's desired (φ_d, θ_d) and ψ_d [rad] of the last tick (seed convention); zeros when not
        flying."""
        return self._output[OUT_DESIRED_RPY].copy()

    @property
    def decoupling_det(self) -> float:
        """Scaled det of the decoupling matrix on the last tick (1 at the nominal hover); 0 when not flying."""
        return float(self._output[OUT_DET])

    def _log_for(self, n_ticks: int) -> LoopLog:
        log = self._logs.get(n_ticks)
        if log is None:
            log = self._logs[n_ticks] = new_loop_log(1, n_ticks, n_ticks, n_ticks - 1)
        return log

    def advance(self, n_ticks: int, command: Command) -> BatchReport:
        """Run ``n_ticks`` ticks under ``command``."""
        if n_ticks <= 0:
            return BatchReport(0, bool(self._state[STATE_Z] <= 0.0), 0)
        reference = command.target.reference()
        if command.motors == Motors.FLYING:
            if not self._was_flying:
                self._memory = self._new_loop_memory(reference.sample(self.time_s))
            spool_speed = FLY
        else:  # the rotors spool to idle (armed) or to their minimum (disarmed), no control
            spool_speed = self.idle_speed_rad_s if command.motors == Motors.IDLE else self.params.rotor_speed_min_rad_s
        log = self._log_for(n_ticks)
        _, flags, saturated = self._run_closed_loop(
            self._setup,
            self._memory,
            log,
            self._state,
            reference,
            self.time_s,
            n_ticks,
            LoopNoise(self.world.noise(n_ticks), self._sensor_noise(n_ticks)),
            spool_speed,
        )
        self._output[:] = log.output[0] if command.motors == Motors.FLYING else 0.0
        self._was_flying = command.motors == Motors.FLYING
        self.ticks += n_ticks
        self.time_s = self.ticks * self.step_s
        if command.motors == Motors.FLYING:
            reference_setpoint(reference, self.time_s, self.setpoint)
        else:
            self.setpoint[:] = 0.0
            self.setpoint[SETPOINT_POSITION] = self._state[POSITION]
        self.flown_setpoint[:] = self.setpoint
        if command.motors == Motors.FLYING and reference.envelope[LIMIT_MODE] != SHAPE_OFF:
            shaped = self._memory.shaped  # what the autopilot flew on the last tick: the shaped setpoint
            self.flown_setpoint[SETPOINT_POSITION] = shaped[SHAPED_POSITION]
            self.flown_setpoint[SETPOINT_VELOCITY] = shaped[SHAPED_VELOCITY]
            self.flown_setpoint[SETPOINT_ACCELERATION] = shaped[SHAPED_ACCELERATION]
        tilt_command, rate, accel = np.empty(4), np.empty(4), np.empty(4)
        gait_tilt(self._setup.gait, self.time_s, tilt_command, rate, accel)
        servo_feedback(
            self._state, tilt_command, rate, self.options, self._world_memory.environment, self.tilt_rad, accel
        )
        return BatchReport(flags, bool(flags & FLAG_ON_GROUND) or self._state[STATE_Z] <= 1e-9, saturated)
