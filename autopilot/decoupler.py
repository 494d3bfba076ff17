"""Attitude–position decouplers: desired horizontal acceleration → desired roll and pitch (seed eqs. 12–14).

    conventional:  φ_d = (Ẍ_d sψ − Ÿ_d cψ)/g,            θ_d = (Ẍ_d cψ + Ÿ_d sψ)/g
    modified:      φ_d = conventional + F_Y/(m g),         θ_d = conventional − F_X/(m g)

with (F_X, F_Y) the lateral body force of the eq.-(14) trim at the current tilt α(t) (docs/model.md §6). Frames: seed
world
(Z up) for the acceleration, ψ the yaw; F_X, F_Y in the body frame.

The jerk-level attitude law needs φ_d, θ_d and their first three derivatives. They come from two parts:

- the **feedback part** (from the position loop) goes through a causal third-order filter ω³/(s + ω)³
  (:class:`CommandFilter`), whose states are the filtered value and its derivatives;
- the **feed-forward part** F_Y/(m g), −F_X/(m g) of the modified decoupler depends only on the prescribed gait, so it
  is known in advance. ``preview`` (our default): it is tabulated over one gait period and smoothed with the same
  magnitude response but zero phase (no lag), and its derivatives are the exact derivatives of the smoothed periodic
  table (spectral, FFT). α(t) is only C¹, so the raw feed-forward has jumps in its second derivative; the smoothing is
  what makes a third derivative exist. ``causal``: the raw value at the current time is added to the conventional
  command before the causal filter, so it lags like the feedback part and uses no future value of the gait.
  ``servo``: as ``preview``, but tabulated from the tilt the servos will reach rather than the gait's command: the
  gait passed through the autopilot's model of its servos (:class:`ServoModel`: first-order lag, rate limit, travel;
  :func:`servo_response`, the periodic steady state). With an ideal servo it is ``preview`` bit for bit. Knowing the
  servos' nominal lag is our design choice (a flight controller's actuator configuration), not the seed's.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np
import scipy.linalg

from autopilot.airframe import ROTOR_SPIN_SIGN, lateral_force_series, trim_series
from autopilot.gaits import Gait
from autopilot.kernel import inner_stage, stage
from autopilot.vehicle_parameters import VehicleParameters


class Decoupler(IntEnum):
    """The attitude–position decoupler: the conventional one or the seed's modified one (docs/model.md §4)."""

    CONVENTIONAL = 0
    MODIFIED = 1


CONVENTIONAL, MODIFIED = Decoupler.CONVENTIONAL, Decoupler.MODIFIED
DECOUPLERS: dict[str, Decoupler] = {decoupler.name.lower(): decoupler for decoupler in Decoupler}


# How the modified decoupler's gait feed-forward reaches the attitude law (a design choice of ours, not the seed's):
class Feedforward(IntEnum):
    """How the modified decoupler's gait feed-forward is tabulated and applied."""

    PREVIEW = 0  # zero-phase smoothed table with exact derivatives: uses the prescribed gait's future
    CAUSAL = 1  # the raw feed-forward at the current time through the same causal filter as the feedback command
    SERVO = 2  # PREVIEW of the tilt the servo model reaches (the gait filtered by the servos' lag, rate limit, travel)


PREVIEW, CAUSAL, SERVO = Feedforward.PREVIEW, Feedforward.CAUSAL, Feedforward.SERVO
FEEDFORWARDS: dict[str, Feedforward] = {mode.name.lower(): mode for mode in Feedforward}
#: Sub-steps of the servo model per τ/SERVO_STEPS_PER_TAU at least, and its periodic convergence.
SERVO_STEPS_PER_TAU = 20
SERVO_PERIODS_MAX = 500
SERVO_CONVERGED_RAD = 1e-13


class ServoModel(NamedTuple):
    """The tilt servos as the autopilot models them: first-order lag τ [s] (0: the tilt is the command), rate limit
    [rad/s], travel [rad] (docs/model.md §11's servo, with the world's nominal values)."""

    time_constant_s: float = 0.0
    rate_limit_rad_s: float = math.inf
    min_rad: float = -math.inf
    max_rad: float = math.inf


def servo_response(tilt_rad: np.ndarray, period_s: float, servo: ServoModel) -> np.ndarray:
    """The tilt (N, 4) [rad] the servos reach in periodic steady state when commanded the periodic ``tilt_rad``
    (N, 4), sampled evenly over ``period_s``: α̇ = clamp((clamp(α_cmd, travel) − α)/τ, ±rate), the command linear
    between samples, each sub-step exact for the lag under that ramp and then rate-limited. With τ = 0, the command
    within the travel (the command itself, bit for bit, with an unbounded travel)."""
    commanded = np.clip(np.asarray(tilt_rad, dtype=np.float64), servo.min_rad, servo.max_rad)
    if servo.time_constant_s <= 0.0:
        return commanded
    samples = commanded.shape[0]
    dt = period_s / samples
    tau = servo.time_constant_s
    substeps = max(1, math.ceil(dt * SERVO_STEPS_PER_TAU / tau))
    h = dt / substeps
    keep = math.exp(-h / tau)
    limit = servo.rate_limit_rad_s * h
    alpha = commanded[0].copy()
    out = np.empty_like(commanded)
    for _ in range(SERVO_PERIODS_MAX):
        start = alpha.copy()
        for i in range(samples):
            out[i] = alpha
            slope = (commanded[(i + 1) % samples] - commanded[i]) / dt  # the command's ramp [rad/s]
            for k in range(substeps):
                begin = commanded[i] + slope * (k * h)
                # exact for a ramp: α(h) = c(h) − r τ + (α₀ − c₀ + r τ) e^(−h/τ), then the rate limit
                exact = begin + slope * h - slope * tau + (alpha - begin + slope * tau) * keep
                alpha = alpha + np.clip(exact - alpha, -limit, limit)
        if np.max(np.abs(alpha - start)) < SERVO_CONVERGED_RAD:
            break
    return out


FEEDFORWARD_SAMPLES = 1024


class CommandFilter(NamedTuple):
    """Exact discretisation x⁺ = Φ x + Γ u of ω³/(s + ω)³, state x = (y, ẏ, ÿ); ``bandwidth_rad_s`` = ω."""

    transition: np.ndarray  # Φ (3, 3)
    input_gain: np.ndarray  # Γ (3,)
    bandwidth_rad_s: float


def command_filter(bandwidth_rad_s: float, step_s: float) -> CommandFilter:
    """The filter of bandwidth ω [rad/s] discretised (zero-order hold) at ``step_s`` [s]."""
    w = bandwidth_rad_s
    continuous = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-(w**3), -3.0 * w**2, -3.0 * w]])
    augmented = np.zeros((4, 4))
    augmented[:3, :3] = continuous
    augmented[2, 3] = w**3
    discrete = scipy.linalg.expm(augmented * step_s)
    return CommandFilter(discrete[:3, :3].copy(), discrete[:3, 3].copy(), float(w))


@stage
def filter_derivatives(filt: CommandFilter, state: np.ndarray, command: float, out: np.ndarray) -> None:
    """(y, ẏ, ÿ, y⃛) of the filter now, for the current input ``command``; ``out`` (4,)."""
    w = filt.bandwidth_rad_s
    out[0] = state[0]
    out[1] = state[1]
    out[2] = state[2]
    out[3] = w * w * w * (command - state[0]) - 3.0 * w * w * state[1] - 3.0 * w * state[2]


@stage
def filter_advance(filt: CommandFilter, state: np.ndarray, command: float) -> None:
    """One step of the filter with the input held, in place."""
    y0, y1, y2 = state[0], state[1], state[2]
    for i in range(3):
        state[i] = (
            filt.transition[i, 0] * y0
            + filt.transition[i, 1] * y1
            + filt.transition[i, 2] * y2
            + filt.input_gain[i] * command
        )


class DecouplerFeedforward(NamedTuple):
    """The modified decoupler's feed-forward over one gait period: ``table`` (2, 4, N) holds, for φ (row 0,
    F_Y/(m g)) and θ (row 1, −F_X/(m g)), the value [rad] and its first three time derivatives at N evenly spaced
    times of the period; ``raw`` (2, N) the unsmoothed values (what the causal mode filters). ``reverses_rotor`` is
    True if the trim needed a rotor to reverse somewhere in the cycle; ``singular`` if it did not exist (its
    feed-forward is then 0 there)."""

    period_s: float
    table: np.ndarray
    raw: np.ndarray
    reverses_rotor: bool
    singular: bool


def decoupler_feedforward(
    gait: Gait,
    params: VehicleParameters,
    bandwidth_rad_s: float,
    samples: int = FEEDFORWARD_SAMPLES,
    servo: ServoModel | None = None,
) -> DecouplerFeedforward:
    """Tabulate F_Y/(m g) and −F_X/(m g) of the eq.-(14) trim along the gait, zero-phase smoothed, with derivatives;
    with ``servo``, along the tilt that servo model reaches (:func:`servo_response`) instead of the gait's command."""
    times = np.arange(samples) * (gait.period_s / samples)
    tilt = gait.series(times).tilt_rad
    if servo is not None:
        tilt = servo_response(tilt, gait.period_s, servo)
    w = np.empty_like(tilt)
    trim_series(tilt, params, w)
    singular = bool(np.any(~np.isfinite(w)))
    w = np.where(np.isfinite(w), w, 0.0)
    lateral = np.empty((samples, 2))
    lateral_force_series(np.ascontiguousarray(tilt), w, params, lateral)
    weight = params.mass_kg * params.gravity_m_s2
    raw = np.stack([lateral[:, 1] / weight, -lateral[:, 0] / weight])  # (φ_ff, θ_ff)
    spectrum = np.fft.rfft(raw, axis=1)
    omega = 2.0 * math.pi * np.fft.rfftfreq(samples, d=gait.period_s / samples)
    smoothing = (1.0 + (omega / bandwidth_rad_s) ** 2) ** -1.5  # |ω³/(s+ω)³|, zero phase
    table = np.empty((2, 4, samples))
    for order in range(4):
        table[:, order, :] = np.fft.irfft(spectrum * smoothing * (1j * omega) ** order, n=samples, axis=1)
    reverses = bool(np.any(np.sign(w) != ROTOR_SPIN_SIGN))
    return DecouplerFeedforward(float(gait.period_s), table, np.ascontiguousarray(raw), reverses, singular)


@inner_stage
def _table_position(period_s: float, n: int, time_s: float) -> tuple[int, int, float]:
    """Where ``time_s`` falls in a periodic table of ``n`` samples over ``period_s``: (i0, i1, fraction)."""
    position = time_s / period_s
    position = (position - math.floor(position)) * n
    i0 = int(position)
    if i0 >= n:
        i0 = n - 1
    return i0, i0 + 1 if i0 + 1 < n else 0, position - i0


@inner_stage
def feedforward_at(feedforward: DecouplerFeedforward, time_s: float, out: np.ndarray) -> None:
    """The feed-forward (2, 4) at ``time_s``: rows φ, θ; columns value and three derivatives (linear interpolation)."""
    i0, i1, frac = _table_position(feedforward.period_s, feedforward.table.shape[2], time_s)
    for axis in range(2):
        for order in range(4):
            out[axis, order] = (1.0 - frac) * feedforward.table[axis, order, i0] + frac * feedforward.table[
                axis, order, i1
            ]


@inner_stage
def raw_feedforward_at(feedforward: DecouplerFeedforward, time_s: float) -> tuple[float, float]:
    """The unsmoothed feed-forward (φ, θ) [rad] at ``time_s`` (linear interpolation of the raw table)."""
    i0, i1, frac = _table_position(feedforward.period_s, feedforward.raw.shape[1], time_s)
    raw = feedforward.raw
    return ((1.0 - frac) * raw[0, i0] + frac * raw[0, i1], (1.0 - frac) * raw[1, i0] + frac * raw[1, i1])


@inner_stage
def conventional_attitude(accel_x: float, accel_y: float, yaw_rad: float, gravity: float) -> tuple[float, float]:
    """Seed eqs. (12)–(13) without the tilt-rotor terms: (φ_d, θ_d) [rad] for a world acceleration [m/s²]."""
    s = math.sin(yaw_rad)
    c = math.cos(yaw_rad)
    return (accel_x * s - accel_y * c) / gravity, (accel_x * c + accel_y * s) / gravity
