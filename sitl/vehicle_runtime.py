"""The vehicle the SITL process flies: model + autopilot advanced in compiled batches between I/O polls.

:class:`SimulatedVehicle` owns the true state, the autopilot's configuration and memory, and the gait clock. The
process calls :meth:`SimulatedVehicle.advance` with the mode logic's :class:`autopilot.modes.Command` for a batch of
ticks; the batch runs the same compiled closed loop as the in-process flights (:func:`sitl.closed_loop.run_closed_loop`)
with the target propagated at every tick, or spools the rotors when not flying.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.controller import AUTOPILOT_OUTPUT_SIZE, autopilot_config, new_memory, new_workspace
from autopilot.gaits import GaitTable, gait_tilt
from autopilot.modes import Command, Motors
from autopilot.parameter_table import Configuration
from autopilot.setpoint import SETPOINT_SIZE
from sitl.closed_loop import run_closed_loop
from sitl.integrators import ODE3, STAGE_FRACTIONS, Workspace, integrate_step
from sitl.integrators import new_workspace as new_integrator_workspace
from sitl.physics import FLAG_ON_GROUND, FLAG_REJECTED, FLAG_ROTOR_SATURATED, STATE_SIZE, PhysicsOptions
from sitl.vehicle import VehicleState

SPOOL_RATE_PER_S = 8.0  # rotor speed error decays at this rate when spooling [1/s]


@njit(cache=True, error_model="numpy")
def run_spool(state: np.ndarray, start_time_s: float, n_steps: int, step_s: float, speed_rad_s: float,
              max_accel_rad_s2: float, gait: GaitTable, stage_fractions: np.ndarray, params, options,
              integrator: Workspace) -> int:
    """Drive every rotor toward ``speed_rad_s`` (with its sign) for ``n_steps`` ticks, no control; OR of the flags."""
    tilt = np.empty((3, 4))
    rate = np.empty(4)
    accel = np.empty(4)
    rotor_accel = np.empty(4)
    flags = 0
    for k in range(n_steps):
        t = start_time_s + k * step_s
        for s in range(3):
            gait_tilt(gait, t + stage_fractions[s] * step_s, tilt[s], rate, accel)
        for i in range(4):
            sign = -1.0 if i % 2 == 0 else 1.0
            u = SPOOL_RATE_PER_S * (sign * speed_rad_s - state[18 + i])
            rotor_accel[i] = min(max_accel_rad_s2, max(-max_accel_rad_s2, u))
        step_flags = integrate_step(ODE3, state, step_s, rotor_accel, tilt, params, options, integrator)
        flags |= step_flags
        if step_flags & FLAG_REJECTED:
            return flags
    return flags


@dataclass(frozen=True)
class BatchReport:
    """What a batch did: physics flags (OR), whether the vehicle ends on the ground, ticks with a rotor at a limit."""

    flags: int
    on_ground: bool
    rotor_saturated_ticks: int


class SimulatedVehicle:
    """Model + autopilot on the seed frame with a ground plane at Z = 0 (home), stepped at ``step_s``."""

    def __init__(self, configuration: Configuration, idle_speed_rad_s: float, step_s: float = 1e-3) -> None:
        self.step_s = step_s
        self.ticks = 0
        self.time_s = 0.0  # ticks · step_s (a count, so that the clock does not drift by rounding)
        self.options = PhysicsOptions(gyroscopic=True, ground_height_m=0.0)
        self.idle_speed_rad_s = idle_speed_rad_s
        self._fractions = np.array(STAGE_FRACTIONS[ODE3])
        self._integrator = new_integrator_workspace()
        self._state = VehicleState.level(
            rotor_speed_rad_s=configuration.params.rotor_speed_min_rad_s * ROTOR_SPIN_SIGN).to_array()
        self.output = np.zeros(AUTOPILOT_OUTPUT_SIZE)
        self.setpoint = np.zeros(SETPOINT_SIZE)
        self.tilt_rad = np.zeros(4)
        self.configure(configuration)
        self._was_flying = False
        # Scratch logs of run_closed_loop (one row per batch is enough: the process reads the state directly).
        self._log_state = np.zeros((1, STATE_SIZE))
        self._log_setpoint = np.zeros((1, SETPOINT_SIZE))
        self._log_tilt = np.zeros((1, 4))
        self._log_output = np.zeros((1, AUTOPILOT_OUTPUT_SIZE))
        self._errors = np.zeros(1)

    def configure(self, configuration: Configuration) -> None:
        """Rebuild the autopilot for a new configuration (only between flights)."""
        self.configuration = configuration
        self.params = configuration.params
        self.gait = configuration.gait
        self._gait_table = configuration.gait.table()
        self.autopilot = autopilot_config(configuration.gait, configuration.law, configuration.decoupler,
                                          configuration.params, configuration.spec, self.step_s)
        self._memory = new_memory(np.zeros(SETPOINT_SIZE))
        self._work = new_workspace()

    @property
    def state(self) -> np.ndarray:
        """The true flat state (a view: read only)."""
        return self._state

    @property
    def counters(self) -> np.ndarray:
        """The autopilot's guard counters (see ``autopilot.controller.COUNT_*``)."""
        return self._memory.counters

    def advance(self, n_ticks: int, command: Command) -> BatchReport:
        """Run ``n_ticks`` ticks under ``command``."""
        if n_ticks <= 0:
            return BatchReport(0, bool(self._state[2] <= 0.0), 0)
        saturated = 0
        if command.motors == Motors.FLYING:
            reference = command.target.reference()
            if not self._was_flying:
                self._memory = new_memory(reference.sample(self.time_s))
            if len(self._errors) < n_ticks:
                self._errors = np.zeros(n_ticks)
            _, flags, saturated = run_closed_loop(
                ODE3, self._state, self.time_s, n_ticks, self.step_s, reference, self._gait_table, self._fractions,
                self.autopilot, self._memory, self._work, self.options, self._integrator, n_ticks + 1,
                self._log_state, self._log_setpoint, self._log_tilt, self._log_output, self._errors)
            self.output[:] = self._log_output[0]
            self.setpoint[:] = reference.sample(self.time_s + n_ticks * self.step_s)
        else:
            speed = self.idle_speed_rad_s if command.motors == Motors.IDLE else self.params.rotor_speed_min_rad_s
            flags = run_spool(self._state, self.time_s, n_ticks, self.step_s, speed,
                              self.configuration.spec.max_rotor_accel_rad_s2, self._gait_table, self._fractions,
                              self.params, self.options, self._integrator)
            self.output[:] = 0.0
            self.setpoint[:] = 0.0
            self.setpoint[0:3] = self._state[0:3]
        self._was_flying = command.motors == Motors.FLYING
        self.ticks += n_ticks
        self.time_s = self.ticks * self.step_s
        tilt, rate, accel = np.empty(4), np.empty(4), np.empty(4)
        gait_tilt(self._gait_table, self.time_s, tilt, rate, accel)
        self.tilt_rad = tilt
        return BatchReport(flags, bool(flags & FLAG_ON_GROUND) or self._state[2] <= 1e-9, saturated)
