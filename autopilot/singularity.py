"""When the decoupling matrix is singular: seed eqs. (11), (15), (18) corrected (docs/model.md §5), and gait analysis.

    det A = ∏ 2|ϖᵢ| · det W · det M,   det W = 1/cos θ,   det M = (2 K_f³ K_m L² / (m Ixx Iyy Izz)) · P
    P(α, φ, θ) = sin θ · A(α) + cos θ · (sin φ · B(α) + cos φ · C(α))

ψ does not appear and the inertia only scales. For fixed α the singular attitudes are the curve P = 0 in the (φ, θ)
plane; when A(α) ≠ 0 it is the graph θ*(φ) = atan(−(sin φ B + cos φ C) / A), one θ in (−90°, 90°) for every φ (hence
Proposition 1 is overstated); when A(α) = 0 it is the vertical line φ* = atan(−C / B).

Angles in the analysis results are in degrees (φ, θ) as in the seed's Figs. 9–11.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from autopilot.airframe import ROTOR_SPIN_SIGN, trim_series
from autopilot.gaits import Gait
from autopilot.vehicle_parameters import SEED, VehicleParameters

#: A(α) with |A| below this is treated as zero (vertical singular line).
_VERTICAL_EPS = 1e-12


@dataclass(frozen=True)
class DetCoefficients:
    """A(α), B(α), C(α) of P, arrays of the shape of α without its last axis."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray


def det_coefficients(alpha_rad: np.ndarray, params: VehicleParameters = SEED) -> DetCoefficients:
    """A, B, C of docs/model.md §5 for tilt angles α [rad] (last axis of length 4), κ = K_m/(L K_f), q = (1 −
    κ²)/(2κ)."""
    alpha = np.asarray(alpha_rad, dtype=np.float64)
    if alpha.shape[-1] != 4:
        raise ValueError(f"alpha must have 4 entries in its last axis, got shape {alpha.shape}")
    kappa = params.drag_coefficient_nm_s2 / (params.arm_length_m * params.thrust_coefficient_n_s2)
    q = (1.0 - kappa**2) / (2.0 * kappa)
    s1, s2, s3, s4 = np.moveaxis(np.sin(alpha), -1, 0)
    c1, c2, c3, c4 = np.moveaxis(np.cos(alpha), -1, 0)
    c = (
        4.0 * c1 * c2 * c3 * c4
        + (1.0 / kappa - 2.0 * kappa) * (c1 * c2 * c3 * s4 - c1 * c2 * s3 * c4 + c1 * s2 * c3 * c4 - s1 * c2 * c3 * c4)
        + (1.0 - kappa**2) * (c1 * c2 * s3 * s4 + c1 * s2 * s3 * c4 + s1 * c2 * c3 * s4 + s1 * s2 * c3 * c4)
        - 2.0 * (c1 * s2 * c3 * s4 + s1 * c2 * s3 * c4)
        + kappa * (-c1 * s2 * s3 * s4 + s1 * c2 * s3 * s4 - s1 * s2 * c3 * s4 + s1 * s2 * s3 * c4)
    )
    a = (
        c1 * c2 * c3 * s4
        - c1 * s2 * c3 * c4
        + s1 * s2 * s3 * c4
        - s1 * c2 * s3 * s4
        + q * (-c1 * c2 * s3 * s4 + c1 * s2 * s3 * c4 - s1 * c2 * c3 * s4 + s1 * s2 * c3 * c4)
    )
    b = (
        c1 * c2 * s3 * c4
        - s1 * c2 * c3 * c4
        + s1 * s2 * c3 * s4
        - c1 * s2 * s3 * s4
        + q * (c1 * c2 * s3 * s4 + c1 * s2 * s3 * c4 - s1 * c2 * c3 * s4 - s1 * s2 * c3 * c4)
    )
    return DetCoefficients(a, b, c)


def det_polynomial(
    alpha_rad: np.ndarray,
    roll_rad: np.ndarray | float,
    pitch_rad: np.ndarray | float,
    params: VehicleParameters = SEED,
) -> np.ndarray:
    """P(α, φ, θ), broadcast over α (last axis 4) and the attitude arrays [rad]; α = 0 gives 4 cos φ cos θ."""
    coeff = det_coefficients(alpha_rad, params)
    roll = np.asarray(roll_rad, dtype=np.float64)
    pitch = np.asarray(pitch_rad, dtype=np.float64)
    return np.sin(pitch) * coeff.a + np.cos(pitch) * (np.sin(roll) * coeff.b + np.cos(roll) * coeff.c)


def det_scale(params: VehicleParameters = SEED) -> float:
    """2 K_f³ K_m L² / (m Ixx Iyy Izz): det M = det_scale · P."""
    p = params
    return (
        2.0
        * p.thrust_coefficient_n_s2**3
        * p.drag_coefficient_nm_s2
        * p.arm_length_m**2
        / (p.mass_kg * p.inertia_xx_kg_m2 * p.inertia_yy_kg_m2 * p.inertia_zz_kg_m2)
    )


def decoupling_determinant(
    alpha_rad: np.ndarray,
    roll_rad: float,
    pitch_rad: float,
    rotor_speed_rad_s: np.ndarray,
    params: VehicleParameters = SEED,
) -> float:
    """det A in closed form: ∏ 2|ϖᵢ| · (1/cos θ) · det_scale · P."""
    return float(
        np.prod(2.0 * np.abs(rotor_speed_rad_s))
        / math.cos(pitch_rad)
        * det_scale(params)
        * det_polynomial(alpha_rad, roll_rad, pitch_rad, params)
    )


# --- singular curves of a gait ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SingularCurves:
    """The singular attitudes of a gait over one cycle.

    ``roll_deg`` (m,): the φ grid; ``pitch_deg`` (K, m): θ*(φ) of each of the K tilt samples (NaN where that sample's
    curve is a vertical line); ``vertical_roll_deg`` (K,): φ* of a vertical line, NaN otherwise;
    ``level_value`` (K,): P at φ = θ = 0, i.e. C(α(t)).
    """

    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    vertical_roll_deg: np.ndarray
    level_value: np.ndarray


def singular_curves(
    alpha_rad: np.ndarray, resolution_deg: float = 0.25, params: VehicleParameters = SEED
) -> SingularCurves:
    """θ*(φ) on the φ grid [−90°, 90°] (step ``resolution_deg``) for each tilt row of ``alpha_rad`` (K, 4)."""
    coeff = det_coefficients(np.atleast_2d(alpha_rad), params)
    roll_deg = np.linspace(-90.0, 90.0, int(round(180.0 / resolution_deg)) + 1)
    roll = np.radians(roll_deg)
    vertical = np.abs(coeff.a) < _VERTICAL_EPS
    safe_a = np.where(vertical, 1.0, coeff.a)
    numerator = -(np.sin(roll)[None, :] * coeff.b[:, None] + np.cos(roll)[None, :] * coeff.c[:, None])
    pitch_deg = np.degrees(np.arctan(numerator / safe_a[:, None]))
    pitch_deg[vertical, :] = np.nan
    vertical_roll = np.where(vertical, np.degrees(np.arctan2(-coeff.c, np.where(vertical, coeff.b, 1.0))), np.nan)
    # atan2 gives φ* in (−180, 180]; the line sin φ B + cos φ C = 0 also passes through φ* ± 180°: fold into ±90°.
    vertical_roll = np.where(vertical_roll > 90.0, vertical_roll - 180.0, vertical_roll)
    vertical_roll = np.where(vertical_roll < -90.0, vertical_roll + 180.0, vertical_roll)
    return SingularCurves(roll_deg, pitch_deg, vertical_roll, coeff.c)


@dataclass(frozen=True)
class GaitSingularity:
    """The singularity analysis of one gait at one scale (angles in degrees).

    ``singular_at_level``: P changes sign or vanishes at φ = θ = 0 during the cycle;
    ``margin_deg``: distance from (0, 0) to the nearest attitude singular at some time of the cycle (0 if level is);
    ``accepted_area_deg2``: area of the connected region around (0, 0) that no curve of the cycle enters;
    ``hover_feasible``: the eq.-(14) hover rotor speeds exist and keep their signs through the whole cycle;
    ``level_det_min``, ``level_det_max``: range of P(α(t), 0, 0) over the cycle (α = 0 gives 4).
    """

    gait: str
    period_s: float
    scale: int
    singular_at_level: bool
    margin_deg: float
    accepted_area_deg2: float
    hover_feasible: bool
    level_det_min: float
    level_det_max: float


@dataclass(frozen=True)
class CurveEnvelope:
    """The part of a cycle's singular curves that bounds the region around (0, 0), on the φ grid (m,) [deg].

    ``upper_deg``/``lower_deg``: lowest curve above and highest curve below (0, 0) at each φ, clipped to ±90°;
    ``nearest_deg``: min over the cycle of |θ*(φ)|; ``left_deg``/``right_deg``: the nearest vertical lines
    (φ* < 0 and φ* > 0), ∓inf when there are none.
    """

    roll_deg: np.ndarray
    upper_deg: np.ndarray
    lower_deg: np.ndarray
    nearest_deg: np.ndarray
    left_deg: float
    right_deg: float


@njit(cache=True, error_model="numpy")
def _envelope_ratios(
    a: np.ndarray,
    b: np.ndarray,
    c: np.ndarray,
    roll_rad: np.ndarray,
    upper: np.ndarray,
    lower: np.ndarray,
    nearest: np.ndarray,
) -> None:
    """Per φ: the extreme values of g_k(φ) = −(sin φ B_k + cos φ C_k)/A_k over the graph curves k (|A_k| ≥ eps).

    tan θ* = g and atan is monotone, so one atan per φ (in the caller) replaces one per curve and φ. A curve is above
    (0, 0) when g_k(0) = −C_k/A_k > 0. Curve by curve, so that the loop over φ has no branch and vectorises (the
    extremes do not depend on the order the curves come in).
    """
    n = roll_rad.shape[0]
    sphi = np.empty(n)
    cphi = np.empty(n)
    for j in range(n):
        sphi[j] = math.sin(roll_rad[j])
        cphi[j] = math.cos(roll_rad[j])
        upper[j] = math.inf
        lower[j] = -math.inf
        nearest[j] = math.inf
    for k in range(a.shape[0]):
        ak, bk, ck = a[k], b[k], c[k]
        if abs(ak) < _VERTICAL_EPS:
            continue
        if -ck / ak > 0.0:
            for j in range(n):
                g = -(sphi[j] * bk + cphi[j] * ck) / ak
                upper[j] = min(upper[j], g)
                nearest[j] = min(nearest[j], abs(g))
        else:
            for j in range(n):
                g = -(sphi[j] * bk + cphi[j] * ck) / ak
                lower[j] = max(lower[j], g)
                nearest[j] = min(nearest[j], abs(g))


def curve_envelope(
    alpha_rad: np.ndarray, resolution_deg: float = 0.25, params: VehicleParameters = SEED
) -> CurveEnvelope:
    """The envelope of the singular curves of the tilt rows ``alpha_rad`` (K, 4) on the φ grid [−90°, 90°]."""
    return _envelope_of(det_coefficients(np.atleast_2d(alpha_rad), params), resolution_deg)


def _envelope_of(coeff: DetCoefficients, resolution_deg: float) -> CurveEnvelope:
    roll_deg = np.linspace(-90.0, 90.0, int(round(180.0 / resolution_deg)) + 1)
    upper, lower, nearest = (np.empty(roll_deg.size) for _ in range(3))
    _envelope_ratios(coeff.a, coeff.b, coeff.c, np.radians(roll_deg), upper, lower, nearest)
    vertical = np.abs(coeff.a) < _VERTICAL_EPS
    lines = np.degrees(np.arctan(-coeff.c[vertical] / np.where(coeff.b[vertical] == 0.0, 1e-300, coeff.b[vertical])))
    lines = lines[np.abs(lines) < 90.0 - 1e-9]  # a line at φ = ±90° is the edge of the square itself
    return CurveEnvelope(
        roll_deg,
        np.minimum(np.degrees(np.arctan(upper)), 90.0),
        np.maximum(np.degrees(np.arctan(lower)), -90.0),
        np.degrees(np.arctan(nearest)),
        float(lines[lines < 0.0].max(initial=-math.inf)),
        float(lines[lines > 0.0].min(initial=math.inf)),
    )


def _accepted_area_deg2(envelope: CurveEnvelope) -> float:
    """Area [deg²] of the component of (0, 0) in the square |φ|, |θ| ≤ 90° cut by every curve."""
    roll = envelope.roll_deg
    inside = (envelope.upper_deg > envelope.lower_deg) & (roll > envelope.left_deg) & (roll < envelope.right_deg)
    centre = int(np.argmin(np.abs(roll)))
    if not inside[centre]:
        return 0.0
    # The φ-interval around 0 where the column is open (a graph curve above (0, 0) bounds it from above everywhere).
    closed = np.flatnonzero(~inside)
    lo = closed[closed < centre].max(initial=-1) + 1
    hi = closed[closed > centre].min(initial=roll.size) - 1
    height = (envelope.upper_deg - envelope.lower_deg)[lo : hi + 1]
    return float(np.trapezoid(height, roll[lo : hi + 1])) if hi > lo else 0.0


def _margin_deg(envelope: CurveEnvelope) -> float:
    nearest = float(np.min(np.hypot(envelope.roll_deg, envelope.nearest_deg)))
    return min(nearest, -envelope.left_deg, envelope.right_deg)


@dataclass(frozen=True)
class TiltAnalysis:
    """The singularity analysis of a cycle of tilt rows (fields as in :class:`GaitSingularity`)."""

    singular_at_level: bool
    margin_deg: float
    accepted_area_deg2: float
    hover_feasible: bool
    level_det_min: float
    level_det_max: float


def analyze_tilt(
    tilt_rad: np.ndarray,
    resolution_deg: float = 0.25,
    params: VehicleParameters = SEED,
    hover_trim: np.ndarray | None = None,
) -> TiltAnalysis:
    """Singularity analysis of the tilt rows ``tilt_rad`` (K, 4) [rad] sampled over one cycle (any scale, integer or
    not: the rows are what is analysed). ``hover_trim``: the rows' eq.-(14) trim w [rad²/s²] from
    :func:`trim_rows`, when the caller has it (not computed again)."""
    coeff = det_coefficients(np.atleast_2d(tilt_rad), params)
    level = coeff.c
    singular_at_level = bool(level.min() <= 0.0 <= level.max())
    if singular_at_level:
        margin, area = 0.0, 0.0
    else:
        envelope = _envelope_of(coeff, resolution_deg)
        margin, area = _margin_deg(envelope), _accepted_area_deg2(envelope)
    trim = hover_trim if hover_trim is not None else trim_rows(tilt_rad, params)
    return TiltAnalysis(
        singular_at_level, margin, area, usable_trim(trim) is not None, float(level.min()), float(level.max())
    )


def analyze_gait(
    gait: Gait, samples: int = 1000, resolution_deg: float = 0.25, params: VehicleParameters = SEED
) -> GaitSingularity:
    """Singularity analysis of ``gait`` (at its own scale) over one cycle of ``samples`` tilt samples."""
    result = analyze_tilt(gait.cycle(samples).tilt_rad, resolution_deg, params)
    return GaitSingularity(
        gait=gait.name,
        period_s=gait.period_s,
        scale=gait.scale,
        singular_at_level=result.singular_at_level,
        margin_deg=result.margin_deg,
        accepted_area_deg2=result.accepted_area_deg2,
        hover_feasible=result.hover_feasible,
        level_det_min=result.level_det_min,
        level_det_max=result.level_det_max,
    )


def level_singular(gait: Gait, samples: int = 1000, params: VehicleParameters = SEED) -> bool:
    """Whether P(α(t), 0, 0) changes sign or vanishes during the cycle (cheap: no curves)."""
    level = det_coefficients(gait.cycle(samples).tilt_rad, params).c
    return bool(level.min() <= 0.0 <= level.max())


def hover_trim_feasible(gait: Gait, samples: int = 1000, params: VehicleParameters = SEED) -> bool:
    """Whether the eq.-(14) hover rotor speeds exist and keep the rotors' signs at every sample of the cycle."""
    return hover_trim_rows(gait.cycle(samples).tilt_rad, params) is not None


def hover_trim_rows(tilt_rad: np.ndarray, params: VehicleParameters = SEED) -> np.ndarray | None:
    """The eq.-(14) hover trim w [rad²/s²] (K, 4) at each tilt row, or None where it fails somewhere in the cycle
    (singular, or a rotor would have to reverse)."""
    return usable_trim(trim_rows(tilt_rad, params))


def trim_rows(tilt_rad: np.ndarray, params: VehicleParameters = SEED) -> np.ndarray:
    """The eq.-(14) hover trim w [rad²/s²] (K, 4) at each tilt row, as it comes (NaN where singular)."""
    tilt = np.ascontiguousarray(tilt_rad, dtype=np.float64)
    w = np.empty_like(tilt)
    trim_series(tilt, params, w)
    return w


def usable_trim(w: np.ndarray) -> np.ndarray | None:
    """``w`` (trim rows [rad²/s²]), or None where it fails somewhere (not finite, or a rotor would reverse)."""
    return w if bool(np.all(np.isfinite(w)) and np.all(np.sign(w) == ROTOR_SPIN_SIGN)) else None


def min_scale(
    gait: Gait,
    margin_deg: float | None = None,
    samples: int = 1000,
    resolution_deg: float = 0.25,
    params: VehicleParameters = SEED,
    max_scale: int = 100,
    hover_trim: bool = False,
) -> int | None:
    """Smallest integer n ≥ 1 whose gait α/n is non-singular at level; given ``margin_deg``, whose margin is also at
    least that large; with ``hover_trim``, whose hover trim is also feasible. None if no n ≤ ``max_scale`` does."""
    for n in range(1, max_scale + 1):
        scaled = gait.with_scale(n)
        if level_singular(scaled, samples, params):
            continue
        if hover_trim and not hover_trim_feasible(scaled, samples, params):
            continue
        if margin_deg is None:
            return n
        if _margin_deg(curve_envelope(scaled.cycle(samples).tilt_rad, resolution_deg, params)) >= margin_deg:
            return n
    return None


def flying_scale(gait: Gait, params: VehicleParameters = SEED) -> int:
    """The scale n a gait is flown at when none is given (GAIT_SCALE 0, ``--scale auto``, the paper grid): the smallest
    that is regular at level **and** keeps the eq.-(14) hover trim with the rotors' signs through the cycle
    (docs/control.md, "Which scale a gait flies at"). ``ValueError`` when no n ≤ 100 does."""
    n = min_scale(gait, hover_trim=True, params=params)
    if n is None:
        raise ValueError(f"gait {gait.name!r} has no scale ≤ 100 that is regular at level with a hover trim")
    return n
