"""Is the navigation filter honest about itself? NEES against the truth, and the whiteness of its GPS innovations.

A consistent filter's navigation error e = (δp, δv, δθ) (9 dof) has NEES ε = eᵀ P⁻¹ e distributed as χ²(9) at each
instant; averaged over N independent runs at one instant, N ε̄ is χ²(9 N) (Bar-Shalom, Li & Kirubarajan, *Estimation
with Applications to Tracking and Navigation*, 2001, §5.4). Its innovations over their σ are white: their normalised
autocorrelation at lag l ≥ 1 is inside ±1.96/√n at 95 % (docs/estimation.md, "Consistency").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.stats import chi2

NAVIGATION_DOF = 9  # δp, δv, δθ


def _rotation_vectors(relative: np.ndarray) -> np.ndarray:
    """Log(R) of rotation matrices (n, 3, 3) as rotation vectors (n, 3) [rad]."""
    trace = np.einsum("nii->n", relative)
    angle = np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0))
    vee = np.stack(
        [
            relative[:, 2, 1] - relative[:, 1, 2],
            relative[:, 0, 2] - relative[:, 2, 0],
            relative[:, 1, 0] - relative[:, 0, 1],
        ],
        axis=1,
    )
    small = angle < 1e-9
    scale = np.where(small, 0.5, angle / (2.0 * np.sin(np.where(small, 1.0, angle))))
    return vee * scale[:, None]


def navigation_nees(
    position_m: np.ndarray,
    velocity_m_s: np.ndarray,
    rotation: np.ndarray,
    nav_position_m: np.ndarray,
    nav_velocity_m_s: np.ndarray,
    nav_rotation: np.ndarray,
    covariance: np.ndarray,
) -> np.ndarray:
    """NEES per row (rows,) of the truth (world position [m], velocity [m/s], R body → world) against the estimate,
    with the filter's (δp, δv, δθ) covariance (rows, 9, 9); δθ is the body-frame error, R_true = R̂ Exp(δθ)."""
    theta = _rotation_vectors(np.einsum("nji,njk->nik", nav_rotation, rotation))  # R̂ᵀ R
    error = np.concatenate([position_m - nav_position_m, velocity_m_s - nav_velocity_m_s, theta], axis=1)
    if error.shape[0] == 0:
        return np.zeros(0)
    return np.einsum("ni,ni->n", error, np.linalg.solve(covariance, error[:, :, None])[:, :, 0])


def per_sample_bounds(dof: int = NAVIGATION_DOF, confidence: float = 0.95) -> tuple[float, float]:
    """The two-sided ``confidence`` interval of one NEES sample, χ²(dof)."""
    tail = (1.0 - confidence) / 2.0
    return float(chi2.ppf(tail, dof)), float(chi2.ppf(1.0 - tail, dof))


def run_averaged_bounds(runs: int, dof: int = NAVIGATION_DOF, confidence: float = 0.95) -> tuple[float, float]:
    """The two-sided ``confidence`` interval of the NEES averaged over ``runs`` independent runs: χ²(dof·runs)/runs."""
    tail = (1.0 - confidence) / 2.0
    return float(chi2.ppf(tail, dof * runs) / runs), float(chi2.ppf(1.0 - tail, dof * runs) / runs)


def inside_fraction(nees: np.ndarray, dof: int = NAVIGATION_DOF, confidence: float = 0.95) -> float:
    """The fraction of NEES samples inside their per-sample two-sided bounds (``confidence`` of them if consistent)."""
    low, high = per_sample_bounds(dof, confidence)
    values = np.asarray(nees, dtype=np.float64)
    return float(np.mean((values > low) & (values < high))) if values.size else math.nan


def whiteness_band(samples: int, confidence: float = 0.95) -> float:
    """The half-width of the ``confidence`` band of a white sequence's normalised autocorrelation at one lag, z/√n."""
    from scipy.stats import norm

    return float(norm.ppf(0.5 + confidence / 2.0) / math.sqrt(samples))


@dataclass(frozen=True)
class Whiteness:
    """Normalised autocorrelation at lags 1 … L (averaged over sequences of equal weight), the 95 % band for the
    pooled sample count, and the lags outside it."""

    autocorrelation: np.ndarray
    band: float
    samples: int

    @property
    def lags_outside(self) -> tuple[int, ...]:
        return tuple(int(lag) for lag in np.flatnonzero(np.abs(self.autocorrelation) > self.band) + 1)

    @property
    def ljung_box_p(self) -> float:
        """The portmanteau test over all the lags at once: Q = n (n + 2) Σ ρ²(l)/(n − l) against χ²(L) (Ljung & Box
        1978); small p: not white. One test for the L lags, where L tests at 95 % leave one lag in 20 outside by
        chance."""
        n, lags = self.samples, np.arange(1, self.autocorrelation.size + 1)
        q = n * (n + 2) * float(np.sum(self.autocorrelation**2 / (n - lags)))
        return float(chi2.sf(q, self.autocorrelation.size))


def pooled_whiteness(sequences: list[np.ndarray], max_lag: int = 20, confidence: float = 0.95) -> Whiteness:
    """The normalised autocorrelation of independent sequences pooled (sums of lagged products over sums of squares):
    the estimate a single sequence of their total length would give, with its band z/√n_total."""
    lagged = np.zeros(max_lag)
    energy, samples = 0.0, 0
    for sequence in sequences:
        x = np.asarray(sequence, dtype=np.float64)
        if x.size <= max_lag:
            continue
        energy += float(x @ x)
        samples += x.size
        for lag in range(1, max_lag + 1):
            lagged[lag - 1] += float(x[:-lag] @ x[lag:])
    if samples == 0 or energy == 0.0:
        raise ValueError(f"no sequence longer than {max_lag} samples")
    return Whiteness(lagged / energy, whiteness_band(samples, confidence), samples)
