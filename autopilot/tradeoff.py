"""The seed's open trade-off (Section 7): scaling a gait enlarges the accepted attitude zone but shrinks the lateral
force the tilts produce. Both sides along a continuous scale s ∈ (0, 1], α_s(t) = s · α(t) (the seed's 1/n is
s = 1/n), computed from the closed forms (docs/gaits.md "Lateral force and the trade-off").

Lateral-force capacity at scale s: hold the vehicle level at the hover trim of eq. (14) (zero torque, vertical force
= weight) through the cycle; the tilts then push sideways with F_lat(t) = rows X, Y of F(α_s(t)) w(t) [N, body frame].
``lateral_capacity_n`` is the cycle mean of |F_lat|, ``lateral_worst_n`` its minimum, ``lateral_peak_n`` its
maximum, and ``lateral_net_n`` = |cycle mean of F_lat| the steady push (what a constant tilt bias adds, and what the
position loop must lean against; zero for a gait whose push averages out). They exist only where the trim does and
keeps the rotors' signs (``hover_feasible``); elsewhere they are NaN.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autopilot.airframe import lateral_force_series
from autopilot.gaits import Gait
from autopilot.singularity import analyze_tilt, hover_trim_rows, usable_trim
from autopilot.vehicle_parameters import SEED, VehicleParameters

#: The scales ``tiltrotor-gaits tradeoff`` evaluates by default: 0.05, 0.10, …, 1.
DEFAULT_SCALES = tuple(round(0.05 * k, 2) for k in range(1, 21))


@dataclass(frozen=True)
class LateralCapacity:
    """|F_lat| over the cycle at the hover trim [N]: mean, minimum, maximum, and the steady push |mean F_lat| (NaN
    where the trim is infeasible)."""

    mean_n: float
    worst_n: float
    peak_n: float
    net_n: float


@dataclass(frozen=True)
class TradeoffPoint:
    """One gait at one continuous scale s: the singularity side (margin [deg], accepted area [deg²], regular at
    level, hover trim feasible) and the lateral-force side (:class:`LateralCapacity`)."""

    gait: str
    scale: float
    singular_at_level: bool
    margin_deg: float
    accepted_area_deg2: float
    hover_feasible: bool
    lateral_capacity_n: float
    lateral_worst_n: float
    lateral_peak_n: float
    lateral_net_n: float


def lateral_capacity(
    tilt_rad: np.ndarray, params: VehicleParameters = SEED, hover_trim: np.ndarray | None = None
) -> LateralCapacity:
    """The lateral force at the hover trim over the tilt rows ``tilt_rad`` (K, 4) [rad] of one cycle;
    ``hover_trim`` as in :func:`~autopilot.singularity.analyze_tilt`."""
    tilt = np.ascontiguousarray(tilt_rad, dtype=np.float64)
    w = hover_trim_rows(tilt, params) if hover_trim is None else usable_trim(hover_trim)
    if w is None:
        return LateralCapacity(math.nan, math.nan, math.nan, math.nan)
    force = np.empty((tilt.shape[0], 2))
    lateral_force_series(tilt, w, params, force)
    magnitude = np.hypot(force[:, 0], force[:, 1])
    net = force.mean(axis=0)
    return LateralCapacity(
        float(magnitude.mean()), float(magnitude.min()), float(magnitude.max()), float(math.hypot(net[0], net[1]))
    )


def tradeoff(
    gait: Gait,
    scales: Sequence[float] = DEFAULT_SCALES,
    samples: int = 500,
    resolution_deg: float = 0.25,
    params: VehicleParameters = SEED,
) -> list[TradeoffPoint]:
    """Both sides of the trade-off for ``gait`` (its unscaled shape) at each scale s ∈ (0, 1]."""
    base = gait.with_scale(1).cycle(samples).tilt_rad
    points = []
    for s in scales:
        if not (math.isfinite(s) and 0.0 < s <= 1.0):
            raise ValueError(f"scale must be in (0, 1], got {s!r}")
        tilt = s * base
        analysis = analyze_tilt(tilt, resolution_deg, params)
        capacity = lateral_capacity(tilt, params)
        points.append(
            TradeoffPoint(
                gait=gait.name,
                scale=float(s),
                singular_at_level=analysis.singular_at_level,
                margin_deg=analysis.margin_deg,
                accepted_area_deg2=analysis.accepted_area_deg2,
                hover_feasible=analysis.hover_feasible,
                lateral_capacity_n=capacity.mean_n,
                lateral_worst_n=capacity.worst_n,
                lateral_peak_n=capacity.peak_n,
                lateral_net_n=capacity.net_n,
            )
        )
    return points


def pareto_front(points: Sequence[TradeoffPoint]) -> list[TradeoffPoint]:
    """The points no other point beats in both margin and lateral capacity (among those regular at level with a
    hover trim), by increasing capacity."""
    usable = [p for p in points if p.hover_feasible and not p.singular_at_level and math.isfinite(p.lateral_capacity_n)]
    front = [
        p
        for p in usable
        if not any(
            q.margin_deg >= p.margin_deg
            and q.lateral_capacity_n >= p.lateral_capacity_n
            and (q.margin_deg > p.margin_deg or q.lateral_capacity_n > p.lateral_capacity_n)
            for q in usable
        )
    ]
    return sorted(front, key=lambda p: p.lateral_capacity_n)
