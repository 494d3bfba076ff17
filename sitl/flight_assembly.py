"""The one assembly of a flight's fixed part (:func:`flight_setup`), for the in-process flight
(:func:`sitl.closed_loop.fly`) and the vehicle (:class:`sitl.simulated_vehicle.SimulatedVehicle`) alike, and the
navigation filter matched to the sensors (:func:`matched_estimator`).
"""

from __future__ import annotations

import math

import numpy as np

from autopilot.controller import (
    ControlChoice,
    autopilot_config,
)
from autopilot.estimator import (
    EstimatorConfig,
    estimator_config,
)
from autopilot.gains import ControlSpec
from autopilot.gaits import Gait
from autopilot.vehicle_parameters import VehicleParameters
from sitl.integrators import STAGE_FRACTIONS
from sitl.loop_types import LoopSetup, NavSource
from sitl.physics import (
    PhysicsOptions,
)
from sitl.sensors import (
    TURN_ON_BIAS_SIGMA,
    UNIFORM_TO_SIGMA,
    SensorConfig,
)
from sitl.world import World


def flight_setup(
    gait: Gait,
    choice: ControlChoice,
    world: World,
    params: VehicleParameters,
    spec: ControlSpec,
    *,
    step_s: float,
    method: int,
    options: PhysicsOptions,
    nav: NavSource,
    sensors: SensorConfig,
    estimator: EstimatorConfig,
) -> LoopSetup:
    """The one assembly of a flight's fixed part, for the in-process flight (:func:`fly`) and the vehicle
    (:class:`sitl.simulated_vehicle.SimulatedVehicle`) alike: the autopilot flies ``choice`` with the gains of ``spec``
    on what ``world`` makes it believe (the plant's ``params`` with the profile's model errors, the profile's servo
    model for the ``servo`` feed-forward, its motor lag τ̂), at ``step_s`` [s] with integrator ``method``
    (:data:`sitl.integrators.METHODS`), on ``nav``."""
    autopilot = autopilot_config(
        gait,
        choice.law,
        choice.decoupler,
        world.autopilot_parameters(params),
        spec,
        step_s,
        feedforward=choice.feedforward,
        controller=choice.controller,
        servo=world.servo_model(),
        motor_time_constant_s=world.motor_time_constant_s(),
    )
    return LoopSetup(
        method=method,
        step_s=step_s,
        stage_fractions=np.array(STAGE_FRACTIONS[method]),
        gait=gait.table(),
        autopilot=autopilot,
        options=options,
        plant=params,
        world=world.config,
        nav_mode=int(nav),
        sensors=sensors,
        estimator=estimator,
    )


def matched_estimator(sensors: SensorConfig, gravity_m_s2: float = 9.8, max_lag_s: float = 0.0) -> EstimatorConfig:
    """The filter configured from the sensors' own noise figures (its assumptions match the models: the GPS's white
    and Gauss–Markov errors, the barometer's drift; the vibration taken as at full throttle: docs/estimation.md); its
    buffer holds GPS samples as late as the sensors' lag or ``max_lag_s`` [s], whichever is longer."""
    field = sensors.earth_field_gauss
    horizontal = math.hypot(field[0], field[1])
    root_h = math.sqrt(sensors.step_s)  # a per-sample σ as a density: σ·√h
    gyro = math.hypot(sensors.gyro_noise, sensors.vibration_gyro_rad_s * UNIFORM_TO_SIGMA * root_h)
    accel = math.hypot(sensors.accel_noise, sensors.vibration_accel_m_s2 * UNIFORM_TO_SIGMA * root_h)
    return estimator_config(
        sensors.step_s,
        gravity_m_s2,
        gyro,
        accel,
        sensors.gyro_bias_walk,
        sensors.accel_bias_walk,
        sensors.gps_position_noise_m,
        sensors.gps_velocity_noise_m_s,
        sensors.baro_noise_m,
        sensors.mag_noise_gauss / horizontal,
        max_gps_lag_ticks=max(sensors.gps_lag_ticks + 20, int(round(max_lag_s / sensors.step_s)) + 20, 40),
        earth_field=tuple(field),
        gps_bias_sigma_m=sensors.gps_markov_sigma_m,
        gps_bias_time_s=sensors.gps_markov_time_s,
        baro_bias_walk=sensors.baro_drift_m_sqrt_s,
        imu_bias_initial_sigma=TURN_ON_BIAS_SIGMA,
    )
