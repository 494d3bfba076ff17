"""The world in the compiled loop: wind (mean, Dryden turbulence, 1 − cos gusts) and failure events, tick by tick.

:class:`World` is the front door: built from a :class:`~sitl.world.profile.WorldProfile` and the step, it gives the
physics options and the autopilot's (mismatched) parameters, and owns the compiled :class:`WorldConfig`, the
:class:`WorldMemory` a flight carries, and the seeded noise that drives the turbulence. :func:`world_tick` runs once
per tick inside the loop and writes the step's environment (the ENV_* layout of :mod:`sitl.physics`).
Frames: seed world (X north, Y west, Z up; NED = (X, −Y, −Z)).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from autopilot.decoupler import ServoModel
from autopilot.frames import vector_ned_to_seed
from autopilot.kernel import inner_stage
from autopilot.vehicle_parameters import VehicleParameters
from sitl.physics import (
    ENV_EFFICIENCY,
    ENV_PAYLOAD_KG,
    ENV_SERVO_STUCK,
    ENV_STUCK_ANGLE,
    ENV_WIND,
    ENVIRONMENT,
    STATE_TILT,
    PhysicsOptions,
    ideal_environment,
)
from sitl.world.dryden import discrete_filters, low_altitude_scales
from sitl.world.profile import IDEAL, Wind, WorldProfile

# Failure kinds in the compiled event table (columns: time [s], kind, rotor index 0–3, value).
FAILURE_EFFICIENCY, FAILURE_SERVO_STUCK, FAILURE_PAYLOAD = 0, 1, 2
_FAILURE_IDS = {"rotor_efficiency": FAILURE_EFFICIENCY, "servo_stuck": FAILURE_SERVO_STUCK, "payload": FAILURE_PAYLOAD}


class WorldConfig(NamedTuple):
    """The fixed part of the world for compiled code: mean wind (3,) [m/s]; turbulence filters (Φ (3, 2, 2),
    G (3, 2, 2), c (3, 2)) and the axes u, v, w as the columns of ``turbulence_axes`` (3, 3); gusts (n, 5): start
    [s], duration [s], peak velocity (3,) [m/s]; failure events (n, 4): time [s], kind, rotor index, value."""

    mean_wind_m_s: np.ndarray
    turbulent: bool
    transition: np.ndarray
    noise_gain: np.ndarray
    output: np.ndarray
    turbulence_axes: np.ndarray
    gusts: np.ndarray
    failures: np.ndarray


class WorldMemory(NamedTuple):
    """What the world carries through a flight: the turbulence filter states (3, 2), the index of the next failure
    event (1,), and the environment of the current step (ENV_SIZE,)."""

    turbulence: np.ndarray
    next_failure: np.ndarray
    environment: np.ndarray


def air_velocity_seed(speed_m_s: float, direction_deg: float, vertical_m_s: float) -> np.ndarray:
    """World velocity of the air (seed frame) for a wind of ``speed_m_s`` blowing *from* ``direction_deg`` (NED,
    clockwise from north) and rising at ``vertical_m_s``."""
    d = math.radians(direction_deg)
    return vector_ned_to_seed(np.array([-speed_m_s * math.cos(d), -speed_m_s * math.sin(d), -vertical_m_s]))


def world_config(wind: Wind, failures_table: np.ndarray, step_s: float) -> WorldConfig:
    """Compile ``wind`` for a loop stepped at ``step_s`` [s]."""
    mean = air_velocity_seed(wind.speed_m_s, wind.direction_deg, wind.vertical_m_s)
    sigma_w = wind.turbulence_sigma_w_m_s()
    transition, noise_gain, output = np.zeros((3, 2, 2)), np.zeros((3, 2, 2)), np.zeros((3, 2))
    if sigma_w > 0.0:
        scales = low_altitude_scales(wind.height_m, sigma_w)
        transition, noise_gain, output = discrete_filters(scales, wind.convection_speed_m_s(), step_s)
    along = air_velocity_seed(1.0, wind.direction_deg, 0.0)  # u: where the mean wind goes (north wind: south)
    axes = np.column_stack([along, np.cross([0.0, 0.0, 1.0], along), [0.0, 0.0, 1.0]])
    gusts = np.array(
        [
            [g.start_s, g.duration_s, *air_velocity_seed(g.speed_m_s, g.direction_deg, g.vertical_m_s)]
            for g in wind.gusts
        ]
    ).reshape(-1, 5)
    return WorldConfig(
        mean_wind_m_s=mean,
        turbulent=sigma_w > 0.0,
        transition=transition,
        noise_gain=noise_gain,
        output=output,
        turbulence_axes=axes,
        gusts=gusts,
        failures=failures_table,
    )


def failure_table(profile: WorldProfile) -> np.ndarray:
    """The profile's failure events as the compiled table (n, 4), in time order."""
    rows = []
    for event in profile.failures:
        kind = _FAILURE_IDS[event.kind]
        value = {
            FAILURE_EFFICIENCY: event.factor,
            FAILURE_SERVO_STUCK: event.angle_rad,
            FAILURE_PAYLOAD: event.mass_kg,
        }[kind]
        rows.append([event.time_s, kind, max(event.rotor - 1, 0), value])
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


@inner_stage
def world_tick(
    config: WorldConfig, memory: WorldMemory, noise: np.ndarray, k: int, time_s: float, state: np.ndarray
) -> None:
    """Advance the world to tick ``k`` at ``time_s`` [s]: apply the failure events that are due, step the
    turbulence filters with ``noise[k]`` (3, 2), and write the wind (mean + turbulence + gusts) into the
    environment."""
    env = memory.environment
    events = config.failures
    i = memory.next_failure[0]
    while i < events.shape[0] and time_s >= events[i, 0]:
        kind = int(events[i, 1])
        rotor = int(events[i, 2])
        if kind == FAILURE_EFFICIENCY:
            env[ENV_EFFICIENCY + rotor] = events[i, 3]
        elif kind == FAILURE_SERVO_STUCK:
            env[ENV_SERVO_STUCK + rotor] = 1.0
            env[ENV_STUCK_ANGLE + rotor] = events[i, 3]
            state[STATE_TILT + rotor] = events[i, 3]
        else:
            env[ENV_PAYLOAD_KG] += events[i, 3]
        i += 1
    memory.next_failure[0] = i
    for axis in range(3):
        env[ENV_WIND + axis] = config.mean_wind_m_s[axis]
    if config.turbulent:
        x = memory.turbulence
        for axis in range(3):
            x0, x1 = x[axis, 0], x[axis, 1]
            phi = config.transition[axis]
            gain = config.noise_gain[axis]
            n0, n1 = noise[k, axis, 0], noise[k, axis, 1]
            x[axis, 0] = phi[0, 0] * x0 + phi[0, 1] * x1 + gain[0, 0] * n0 + gain[0, 1] * n1
            x[axis, 1] = phi[1, 0] * x0 + phi[1, 1] * x1 + gain[1, 0] * n0 + gain[1, 1] * n1
            value = config.output[axis, 0] * x[axis, 0] + config.output[axis, 1] * x[axis, 1]
            for j in range(3):
                env[ENV_WIND + j] += config.turbulence_axes[j, axis] * value
    gusts = config.gusts
    for g in range(gusts.shape[0]):
        elapsed = time_s - gusts[g, 0]
        if 0.0 <= elapsed <= gusts[g, 1]:
            shape = 0.5 * (1.0 - math.cos(2.0 * math.pi * elapsed / gusts[g, 1]))
            for j in range(3):
                env[ENV_WIND + j] += shape * gusts[g, 2 + j]


class World:
    """A world profile made ready for a loop stepped at ``step_s`` [s] (the front door of :mod:`sitl.world`)."""

    def __init__(self, profile: WorldProfile = IDEAL, step_s: float = 1e-3) -> None:
        self.profile = profile
        self.step_s = step_s
        self.config = world_config(profile.wind, failure_table(profile), step_s)
        self._rng = np.random.default_rng(profile.wind.seed)

    def physics_options(self, gyroscopic: bool = True, ground_height_m: float = 0.0) -> PhysicsOptions:
        """The plant's options in this world."""
        p = self.profile
        cog = p.mismatch.cog_offset_m
        return PhysicsOptions(
            gyroscopic=gyroscopic,
            ground_height_m=ground_height_m,
            servo_time_constant_s=p.servo.time_constant_s,
            servo_rate_limit_rad_s=p.servo.rate_limit_rad_s,
            servo_min_rad=p.servo.min_rad,
            servo_max_rad=p.servo.max_rad,
            motor_time_constant_s=p.motor.time_constant_s,
            motor_max_accel_rad_s2=p.motor.max_accel_rad_s2,
            rotor_inertia_kg_m2=p.motor.rotor_inertia_kg_m2,
            rotor_drag_coefficient=p.aero.rotor_drag_coefficient,
            body_drag_area_m2=p.aero.body_drag_area_m2,
            air_density_kg_m3=p.aero.air_density_kg_m3,
            cog_offset_x_m=float(cog[0]),
            cog_offset_y_m=float(cog[1]),
            cog_offset_z_m=float(cog[2]),
        )

    def servo_model(self) -> ServoModel:
        """The servos as the autopilot models them (the ``servo`` feed-forward): the profile's, as they are (no model
        error is drawn for them)."""
        s = self.profile.servo
        return ServoModel(s.time_constant_s, s.rate_limit_rad_s, s.min_rad, s.max_rad)

    def motor_time_constant_s(self) -> float:
        """τ̂ [s] the autopilot shapes its rotor commands for (:mod:`autopilot.motor_lag`): the profile's motor lag
        times (1 + ``[mismatch] motor_time_constant``); −1 there leaves the commands unshaped."""
        return float(self.profile.motor.time_constant_s) * (1.0 + self.profile.mismatch.motor_time_constant)

    def autopilot_parameters(self, plant: VehicleParameters) -> VehicleParameters:
        """What the autopilot believes: the plant's parameters with the profile's relative errors."""
        m = self.profile.mismatch
        if (m.mass, m.inertia, m.thrust_coefficient, m.drag_torque_coefficient, m.arm_length) == (0.0,) * 5:
            return plant
        return plant._replace(
            mass_kg=plant.mass_kg * (1.0 + m.mass),
            inertia_xx_kg_m2=plant.inertia_xx_kg_m2 * (1.0 + m.inertia),
            inertia_yy_kg_m2=plant.inertia_yy_kg_m2 * (1.0 + m.inertia),
            inertia_zz_kg_m2=plant.inertia_zz_kg_m2 * (1.0 + m.inertia),
            thrust_coefficient_n_s2=plant.thrust_coefficient_n_s2 * (1.0 + m.thrust_coefficient),
            drag_coefficient_nm_s2=plant.drag_coefficient_nm_s2 * (1.0 + m.drag_torque_coefficient),
            arm_length_m=plant.arm_length_m * (1.0 + m.arm_length),
        )

    def new_memory(self) -> WorldMemory:
        """Fresh world memory: filters at rest, no event applied, the ideal environment plus the mean wind."""
        environment = ideal_environment()
        environment[ENVIRONMENT.wind.slice] = self.config.mean_wind_m_s
        return WorldMemory(np.zeros((3, 2)), np.zeros(1, dtype=np.int64), environment)

    def noise(self, n_ticks: int) -> np.ndarray:
        """The next ``n_ticks`` ticks of unit normal noise (n, 3, 2) for the turbulence (seeded by the profile;
        consecutive calls continue one stream); an empty block when there is no turbulence."""
        if not self.config.turbulent:
            return np.zeros((0, 3, 2))
        return self._rng.standard_normal((n_ticks, 3, 2))
