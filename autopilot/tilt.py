"""Tilt-angle schedules α(t): the interface every gait implements, and two elementary schedules.

A schedule gives the four tilt angles αᵢ [rad] (rotation of rotor i about its arm, positive as in the seed's Fig. 1)
and their rates α̇ᵢ [rad/s] at a time t [s]. The physics needs α at the integrator's stage times; the control law
also uses α̇. Gaits (``autopilot.gaits``) implement the same :class:`TiltSchedule` protocol.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numba import njit


@dataclass(frozen=True)
class TiltSample:
    """Tilt angles α [rad] and rates α̇ [rad/s] of rotors 1..4 at one instant."""

    tilt_rad: np.ndarray
    tilt_rate_rad_s: np.ndarray


@runtime_checkable
class TiltSchedule(Protocol):
    """Anything that gives α(t) and α̇(t)."""

    def sample(self, time_s: float) -> TiltSample:
        """α and α̇ of rotors 1..4 at ``time_s`` [s]."""
        ...


def _four_finite(values: np.ndarray | list[float], name: str) -> np.ndarray:
    array = np.asarray(values, dtype=np.float64).reshape(-1)
    if array.shape != (4,):
        raise ValueError(f"{name} must have 4 entries (rotors 1..4), got shape {np.shape(values)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    return array


class FixedTilt:
    """Constant tilt α [rad], α̇ = 0 (the fixed-tilt case; all zeros is an ordinary quadrotor)."""

    def __init__(self, tilt_rad: np.ndarray | list[float]) -> None:
        self._sample = TiltSample(_four_finite(tilt_rad, "tilt_rad"), np.zeros(4))

    def sample(self, time_s: float) -> TiltSample:
        """The constant tilt, whatever ``time_s``."""
        return self._sample


class HarmonicTilt(NamedTuple):
    """αᵢ(t) = meanᵢ + amplitudeᵢ · sin(2π t / period + phaseᵢ) [rad]; compiled code takes it as an argument."""

    mean_rad: np.ndarray
    amplitude_rad: np.ndarray
    phase_rad: np.ndarray
    period_s: float

    @classmethod
    def create(
        cls,
        mean_rad: np.ndarray | list[float],
        amplitude_rad: np.ndarray | list[float],
        phase_rad: np.ndarray | list[float],
        period_s: float,
    ) -> HarmonicTilt:
        """Validated constructor: four finite entries per array, period finite and > 0."""
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s must be finite and > 0, got {period_s!r}")
        return cls(
            _four_finite(mean_rad, "mean_rad"),
            _four_finite(amplitude_rad, "amplitude_rad"),
            _four_finite(phase_rad, "phase_rad"),
            float(period_s),
        )

    def sample(self, time_s: float) -> TiltSample:
        """α and α̇ at ``time_s`` [s]."""
        tilt = np.empty(4)
        rate = np.empty(4)
        harmonic_tilt(self, time_s, tilt)
        harmonic_tilt_rate(self, time_s, rate)
        return TiltSample(tilt, rate)


@njit(cache=True, error_model="numpy")
def harmonic_tilt(schedule: HarmonicTilt, time_s: float, out: np.ndarray) -> None:
    """α(t) of a :class:`HarmonicTilt`, written into ``out`` (4,) [rad]."""
    omega = 2.0 * math.pi / schedule.period_s
    for i in range(4):
        out[i] = schedule.mean_rad[i] + schedule.amplitude_rad[i] * math.sin(omega * time_s + schedule.phase_rad[i])


@njit(cache=True, error_model="numpy")
def harmonic_tilt_rate(schedule: HarmonicTilt, time_s: float, out: np.ndarray) -> None:
    """α̇(t) of a :class:`HarmonicTilt`, written into ``out`` (4,) [rad/s]."""
    omega = 2.0 * math.pi / schedule.period_s
    for i in range(4):
        out[i] = schedule.amplitude_rad[i] * omega * math.cos(omega * time_s + schedule.phase_rad[i])
