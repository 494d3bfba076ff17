"""Dryden turbulence of MIL-HDBK-1797 (low-altitude form) as shaping filters with an exact discretisation.

Continuous spectra (frequency ω [rad/s], airspeed V [m/s], scale lengths L [m], intensities σ [m/s]):

    Φ_u(ω) = σ_u² (2 L_u / (π V)) / (1 + (L_u ω / V)²)
    Φ_v(ω) = σ_v² (L_v / (π V)) (1 + 3 (L_v ω / V)²) / (1 + (L_v ω / V)²)²     (and Φ_w with L_w, σ_w)

one-sided (∫₀^∞ Φ dω = σ²). Low altitude (h < 1000 ft, h in feet): L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
σ_w = 0.1 W₂₀, σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4, W₂₀ the wind at 20 ft (6 m): 15, 30, 45 kt for light,
moderate and severe turbulence. Heights below 10 ft are taken as 10 ft (as MATLAB's Dryden block does).

Each axis is a filter driven by unit-intensity white noise, H_u = σ_u √(2 L_u/V) / (1 + (L_u/V) s) and
H_v = σ_v √(L_v/V) (1 + √3 (L_v/V) s) / (1 + (L_v/V) s)², in a two-state form x⁺ = Φ x + G n, y = c·x with n ~ N(0, I₂)
per tick: Φ = e^{A h}, G Gᵀ = ∫₀ʰ e^{A s} B Bᵀ e^{Aᵀ s} ds (Van Loan), so the sampled process has exactly the
continuous process's statistics at the sample times (docs/model.md §11).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.linalg

FEET = 0.3048  # m
KNOT = 0.514444  # m/s
#: W₂₀ [m/s] of MIL-HDBK-1797's named levels.
TURBULENCE_LEVELS_W20_M_S: dict[str, float] = {"light": 15 * KNOT, "moderate": 30 * KNOT, "severe": 45 * KNOT}
MIN_HEIGHT_M = 10 * FEET
MAX_HEIGHT_M = 1000 * FEET
#: A profile's turbulence tied to its mean wind (the low-altitude rule from the wind at 20 ft, :func:`wind_at_20_ft`).
TURBULENCE_FROM_WIND = "from_wind"
#: Frozen turbulence not tied to the mean wind is carried past a hovering vehicle at no less than this [m/s].
MIN_CONVECTION_SPEED_M_S = 1.0
TWENTY_FEET_M = 20 * FEET


def wind_at_20_ft(speed_m_s: float, height_m: float, roughness_m: float) -> float:
    """W₂₀ [m/s]: the mean wind ``speed_m_s`` at ``height_m`` carried to 20 ft (6.1 m) by the neutral log profile
    U(z) ∝ ln(z/z₀) over terrain of roughness z₀ = ``roughness_m`` (both heights above z₀)."""
    return speed_m_s * math.log(TWENTY_FEET_M / roughness_m) / math.log(height_m / roughness_m)


def sigma_w_over_sigma_u(height_m: float) -> float:
    """σ_w/σ_u of the low-altitude model at ``height_m``: (0.177 + 0.000823 h)^0.4, h in feet (10–1000 ft)."""
    h_ft = min(max(height_m, MIN_HEIGHT_M), MAX_HEIGHT_M) / FEET
    return (0.177 + 0.000823 * h_ft) ** 0.4


class DrydenScales(NamedTuple):
    """Scale lengths [m] and intensities [m/s] of the three axes (u along the mean wind, v across, w vertical)."""

    length_m: tuple[float, float, float]
    sigma_m_s: tuple[float, float, float]


def low_altitude_scales(height_m: float, sigma_w_m_s: float) -> DrydenScales:
    """MIL-HDBK-1797 low-altitude scale lengths and intensities at ``height_m`` for vertical intensity σ_w [m/s]."""
    h_ft = min(max(height_m, MIN_HEIGHT_M), MAX_HEIGHT_M) / FEET
    ratio = 0.177 + 0.000823 * h_ft
    length_uv = h_ft / ratio**1.2 * FEET
    sigma_uv = sigma_w_m_s / ratio**0.4
    return DrydenScales((length_uv, length_uv, h_ft * FEET), (sigma_uv, sigma_uv, sigma_w_m_s))


def sigma_w_of_level(level: str) -> float:
    """σ_w [m/s] of a named level: 0.1 W₂₀."""
    return 0.1 * TURBULENCE_LEVELS_W20_M_S[level]


def one_sided_psd(axis: int, omega_rad_s: np.ndarray, scales: DrydenScales, airspeed_m_s: float) -> np.ndarray:
    """Φ(ω) [(m/s)²/(rad/s)] of axis 0 (u), 1 (v) or 2 (w), one-sided: ∫₀^∞ Φ dω = σ²."""
    length, sigma = scales.length_m[axis], scales.sigma_m_s[axis]
    x = (length * np.asarray(omega_rad_s) / airspeed_m_s) ** 2
    if axis == 0:
        return sigma**2 * 2.0 * length / (math.pi * airspeed_m_s) / (1.0 + x)
    return sigma**2 * length / (math.pi * airspeed_m_s) * (1.0 + 3.0 * x) / (1.0 + x) ** 2


def _continuous(axis: int, scales: DrydenScales, airspeed_m_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, c) of the axis's shaping filter in a two-state form (the u axis's second state is unused)."""
    length, sigma = scales.length_m[axis], scales.sigma_m_s[axis]
    a = length / airspeed_m_s  # time constant [s]
    if axis == 0:
        return (
            np.array([[-1.0 / a, 0.0], [0.0, -1.0 / a]]),
            np.array([1.0, 0.0]),
            np.array([sigma * math.sqrt(2.0 * a) / a, 0.0]),
        )
    # (1 + √3 a s)/(1 + a s)²: controllable canonical form of (√3/a s + 1/a²)/(s² + 2 s/a + 1/a²)
    gain = sigma * math.sqrt(a)
    return (
        np.array([[0.0, 1.0], [-1.0 / a**2, -2.0 / a]]),
        np.array([0.0, 1.0]),
        gain * np.array([1.0 / a**2, math.sqrt(3.0) / a]),
    )


def discrete_filters(
    scales: DrydenScales, airspeed_m_s: float, step_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Φ (3, 2, 2), G (3, 2, 2), c (3, 2)) of the three axes at ``step_s`` [s] (see the module docstring)."""
    transition = np.zeros((3, 2, 2))
    noise_gain = np.zeros((3, 2, 2))
    output = np.zeros((3, 2))
    for axis in range(3):
        a, b, c = _continuous(axis, scales, airspeed_m_s)
        # Van Loan: exp([[−A, B Bᵀ], [0, Aᵀ]] h) = [[·, Φ⁻¹ Q], [0, Φᵀ]]
        block = np.zeros((4, 4))
        block[:2, :2] = -a
        block[:2, 2:] = np.outer(b, b)
        block[2:, 2:] = a.T
        e = scipy.linalg.expm(block * step_s)
        phi = e[2:, 2:].T
        q = phi @ e[:2, 2:]
        q = 0.5 * (q + q.T)
        if axis == 0:
            noise_gain[axis, 0, 0] = math.sqrt(max(q[0, 0], 0.0))
        else:
            noise_gain[axis] = np.linalg.cholesky(q + 1e-300 * np.eye(2))
        transition[axis] = phi
        output[axis] = c
    return transition, noise_gain, output
