"""The simulated vehicle: a named state, initial conditions, and a step that refuses bad input.

:class:`Plant` wraps the compiled physics (:mod:`sitl.physics`) and integrator (:mod:`sitl.integrators`) for code that
steps one tick at a time (tests, benchmarks, notebooks). Batch loops (the in-process flights, the vehicle process)
call :func:`sitl.integrators.integrate_step` directly on the flat state array.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from autopilot.airframe import ROTOR_SPIN_SIGN
from autopilot.frames import euler_from_rotation
from autopilot.tilt import TiltSchedule
from autopilot.vehicle_parameters import SEED, VehicleParameters
from sitl.integrators import METHODS, STAGE_FRACTIONS, integrate_step, new_workspace
from sitl.physics import (
    BODY_RATE,
    FLAG_ON_GROUND,
    FLAG_REJECTED,
    POSITION,
    ROTATION,
    ROTOR_COMMAND,
    ROTOR_SPEED,
    STATE_SIZE,
    TILT,
    VELOCITY,
    PhysicsOptions,
    ideal_environment,
)

#: The seed's initial rotor speeds (Section 5): |ϖᵢ| = 300 rad/s, ϖ₁,₃ < 0, ϖ₂,₄ > 0.
SEED_INITIAL_ROTOR_SPEED_RAD_S = 300.0 * ROTOR_SPIN_SIGN


@dataclass(frozen=True)
class VehicleState:
    """The true state of the vehicle (seed frames: world Z up, body FLU).

    ``position_m``, ``velocity_m_s``: world frame; ``rotation``: 3×3 body → world (ᵂR of eq. 2), orthonormal;
    ``body_rate_rad_s``: ω in the body frame; ``rotor_speed_rad_s``: signed ϖᵢ (ϖ₁,₃ < 0, ϖ₂,₄ > 0).
    """

    position_m: np.ndarray
    velocity_m_s: np.ndarray
    rotation: np.ndarray
    body_rate_rad_s: np.ndarray
    rotor_speed_rad_s: np.ndarray

    def to_array(self, tilt_rad: np.ndarray | None = None) -> np.ndarray:
        """The flat layout of :mod:`sitl.physics` (STATE_SIZE,): the servos at ``tilt_rad`` [rad] (default 0) and
        the ESC commands at the rotor speeds."""
        state = np.empty(STATE_SIZE)
        state[POSITION] = self.position_m
        state[VELOCITY] = self.velocity_m_s
        state[ROTATION] = np.asarray(self.rotation, dtype=np.float64).reshape(9)
        state[BODY_RATE] = self.body_rate_rad_s
        state[ROTOR_SPEED] = self.rotor_speed_rad_s
        state[TILT] = 0.0 if tilt_rad is None else tilt_rad
        state[ROTOR_COMMAND] = self.rotor_speed_rad_s
        return state

    @classmethod
    def from_array(cls, state: np.ndarray) -> VehicleState:
        """Named copy of the rigid body in a flat state array (STATE_SIZE,)."""
        s = np.array(state, dtype=np.float64)
        return cls(s[POSITION], s[VELOCITY], s[ROTATION].reshape(3, 3), s[BODY_RATE], s[ROTOR_SPEED])

    def euler_rad(self) -> np.ndarray:
        """(φ, θ, ψ) [rad] of the attitude, seed convention Rz(ψ)·Ry(θ)·Rx(φ)."""
        return euler_from_rotation(np.ascontiguousarray(self.rotation))

    @classmethod
    def level(
        cls,
        position_m: np.ndarray | Sequence[float] = (0.0, 0.0, 0.0),
        rotor_speed_rad_s: np.ndarray | list[float] = SEED_INITIAL_ROTOR_SPEED_RAD_S,
    ) -> VehicleState:
        """At rest and level at ``position_m`` with the given signed rotor speeds."""
        return cls(
            np.array(position_m, dtype=np.float64),
            np.zeros(3),
            np.eye(3),
            np.zeros(3),
            np.array(rotor_speed_rad_s, dtype=np.float64),
        )

    @classmethod
    def seed_airborne(cls) -> VehicleState:
        """The seed's initial condition: at the origin, level, at rest, ϖ = (−300, 300, −300, 300) rad/s.

        At 300 rad/s the rotors lift 69 % of the weight, so the vehicle first drops. Fly it with
        :data:`sitl.physics.FREE_FLIGHT` (no ground), as the seed's Simulink model does.
        """
        return cls.level()

    @classmethod
    def hover(
        cls, params: VehicleParameters = SEED, position_m: np.ndarray | Sequence[float] = (0.0, 0.0, 0.0)
    ) -> VehicleState:
        """Level, at rest, rotors at the analytic hover speed sqrt(m g / 4 K_f) with α = 0 (361.4 rad/s for the
        seed)."""
        return cls.level(position_m, params.hover_rotor_speed_rad_s() * ROTOR_SPIN_SIGN)


def validate_state(state: VehicleState, params: VehicleParameters) -> None:
    """Raise ``ValueError`` naming the first inadmissible part of ``state`` (non-finite, wrong rotor sign or range,
    non-orthonormal attitude)."""
    for name in ("position_m", "velocity_m_s", "rotation", "body_rate_rad_s", "rotor_speed_rad_s"):
        value = np.asarray(getattr(state, name), dtype=np.float64)
        expected = (3, 3) if name == "rotation" else ((4,) if name == "rotor_speed_rad_s" else (3,))
        if value.shape != expected:
            raise ValueError(f"state.{name} must have shape {expected}, got {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"state.{name} must be finite, got {value.tolist()}")
    rotation = np.asarray(state.rotation, dtype=np.float64)
    if np.max(np.abs(rotation.T @ rotation - np.eye(3))) > 1e-9 or np.linalg.det(rotation) < 0.0:
        raise ValueError("state.rotation must be a proper orthonormal matrix")
    speed = np.asarray(state.rotor_speed_rad_s, dtype=np.float64)
    magnitude = speed * ROTOR_SPIN_SIGN
    for i in range(4):
        if not params.rotor_speed_min_rad_s <= magnitude[i] <= params.rotor_speed_max_rad_s:
            raise ValueError(
                f"state.rotor_speed_rad_s[{i}] = {speed[i]!r}: rotor {i + 1} must spin "
                f"{'negative' if ROTOR_SPIN_SIGN[i] < 0 else 'positive'} with magnitude in "
                f"[{params.rotor_speed_min_rad_s}, {params.rotor_speed_max_rad_s}] rad/s"
            )


@dataclass(frozen=True)
class StepReport:
    """What happened during one step: which rotors were held at a speed limit, and ground contact after it."""

    time_s: float
    rotor_saturated: tuple[bool, bool, bool, bool]
    on_ground: bool


@dataclass
class Plant:
    """A tilt-rotor integrated with a fixed step.

    ``method``: ``"ode3"`` (Bogacki–Shampine, the seed's solver) or ``"rk4"``; ``step_s``: the fixed step [s].
    ``saturation_count`` counts, per rotor, the steps during which that rotor was held at a speed limit.
    """

    params: VehicleParameters = SEED
    options: PhysicsOptions = PhysicsOptions()  # noqa: RUF009 (a NamedTuple: one shared default is safe)
    initial_state: VehicleState = field(default_factory=VehicleState.seed_airborne)
    method: str = "ode3"
    step_s: float = 1e-3
    time_s: float = 0.0

    def __post_init__(self) -> None:
        self.params.validate()
        if self.method not in METHODS:
            raise ValueError(f"unknown integrator {self.method!r}; known: {', '.join(METHODS)}")
        if not (math.isfinite(self.step_s) and self.step_s > 0.0):
            raise ValueError(f"step_s must be finite and > 0, got {self.step_s!r}")
        validate_state(self.initial_state, self.params)
        self._method_id = METHODS[self.method]
        self._fractions = np.array(STAGE_FRACTIONS[self._method_id])
        self._state = self.initial_state.to_array()
        self._environment = ideal_environment()
        self._work = new_workspace()
        self._tilt_stages = np.zeros((3, 4))
        self.saturation_count = np.zeros(4, dtype=np.int64)

    @property
    def state(self) -> VehicleState:
        """A copy of the current state."""
        return VehicleState.from_array(self._state)

    @property
    def state_array(self) -> np.ndarray:
        """A copy of the current flat state (STATE_SIZE,)."""
        return self._state.copy()

    @property
    def environment(self) -> np.ndarray:
        """The environment held over each step (ENV_* layout of :mod:`sitl.physics`; writable: set the wind here)."""
        return self._environment

    def step(self, rotor_accel_rad_s2: np.ndarray | list[float], tilt: TiltSchedule) -> StepReport:
        """Advance one step with rotor accelerations U [rad/s²] held and the tilt schedule evaluated at stage times.

        A non-finite U or tilt raises ``ValueError`` and leaves the state and time unchanged.
        """
        rotor_accel = np.asarray(rotor_accel_rad_s2, dtype=np.float64).reshape(-1)
        if rotor_accel.shape != (4,):
            raise ValueError(f"rotor_accel_rad_s2 must have 4 entries, got shape {np.shape(rotor_accel_rad_s2)}")
        if not np.all(np.isfinite(rotor_accel)):
            raise ValueError(f"rotor_accel_rad_s2 must be finite, got {rotor_accel.tolist()}; state unchanged")
        for row, fraction in enumerate(self._fractions):
            tilt_rad = np.asarray(tilt.sample(self.time_s + fraction * self.step_s).tilt_rad, dtype=np.float64)
            if tilt_rad.shape != (4,) or not np.all(np.isfinite(tilt_rad)):
                raise ValueError(f"tilt schedule gave an invalid tilt {tilt_rad.tolist()}; state unchanged")
            self._tilt_stages[row] = tilt_rad
        flags = integrate_step(
            self._method_id,
            self._state,
            self.step_s,
            rotor_accel,
            self._tilt_stages,
            self.params,
            self.options,
            self._environment,
            self._work,
        )
        if flags & FLAG_REJECTED:
            raise ValueError("the step produced a non-finite state; state unchanged")
        self.time_s += self.step_s
        saturated = tuple(bool(flags & (1 << i)) for i in range(4))
        self.saturation_count += np.array(saturated, dtype=np.int64)
        return StepReport(self.time_s, saturated, bool(flags & FLAG_ON_GROUND))  # type: ignore[arg-type]
