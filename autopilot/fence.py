"""The geofence: which fences the vehicle is outside of, as a pure function of its position (ArduPilot's AC_Fence).

Fences (FENCE_TYPE bits): maximum altitude above home (FENCE_ALT_MAX), a circle about home (FENCE_RADIUS), and the
zones uploaded with the mission protocol's FENCE type: inclusion polygons and circles (the vehicle must stay inside
every one), exclusion polygons and circles (it must stay out of each), all under the POLYGON bit as in ArduPilot. A
breach clears only once the vehicle is back inside by FENCE_MARGIN (hysteresis; ArduPilot uses the margin for its
avoidance, which we do not fly). Positions in the seed frame (X north, Y west, Z up, metres from the local origin);
the autopilot checks its own estimate, as firmware does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntFlag

import numpy as np

from autopilot.events import Event, EventKind


class FenceType(IntFlag):
    """FENCE_TYPE bits."""

    NONE = 0
    ALT_MAX = 1
    CIRCLE = 2
    POLYGON = 4


class FenceAction:
    """FENCE_ACTION values (ArduPilot Copter's): what a breach does."""

    REPORT_ONLY = 0
    RTL_OR_LAND = 1
    LAND = 2
    SMART_RTL_OR_RTL = 3  # flown as RTL (no SmartRTL here)
    BRAKE_OR_LAND = 4
    SMART_RTL_OR_LAND = 5  # flown as RTL


@dataclass(frozen=True)
class FenceSettings:
    """FENCE_ENABLE, FENCE_TYPE, FENCE_ACTION, FENCE_ALT_MAX [m], FENCE_RADIUS [m], FENCE_MARGIN [m]."""

    enabled: bool = False
    types: FenceType = FenceType.ALT_MAX | FenceType.CIRCLE | FenceType.POLYGON
    action: int = FenceAction.RTL_OR_LAND
    alt_max_m: float = 100.0
    radius_m: float = 300.0
    margin_m: float = 2.0


@dataclass(frozen=True)
class FenceZones:
    """The uploaded zones (seed frame, horizontal): polygons as (n, 2) vertex arrays, circles as (x, y, radius)."""

    inclusion_polygons: tuple[np.ndarray, ...] = ()
    exclusion_polygons: tuple[np.ndarray, ...] = ()
    inclusion_circles: tuple[tuple[float, float, float], ...] = ()
    exclusion_circles: tuple[tuple[float, float, float], ...] = ()

    @property
    def empty(self) -> bool:
        return not (
            self.inclusion_polygons or self.exclusion_polygons or self.inclusion_circles or self.exclusion_circles
        )


def inside_polygon(point_xy: np.ndarray, vertices: np.ndarray) -> bool:
    """Whether ``point_xy`` is inside the polygon ``vertices`` (n, 2) (even-odd rule, by ray casting)."""
    x, y = float(point_xy[0]), float(point_xy[1])
    inside = False
    n = len(vertices)
    for i in range(n):
        (x1, y1), (x2, y2) = vertices[i], vertices[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _distance_to_polygon_edge(point_xy: np.ndarray, vertices: np.ndarray) -> float:
    """The distance [m] from ``point_xy`` to the nearest edge of the polygon."""
    best = math.inf
    p = np.asarray(point_xy, dtype=np.float64)
    n = len(vertices)
    for i in range(n):
        a, b = np.asarray(vertices[i], dtype=np.float64), np.asarray(vertices[(i + 1) % n], dtype=np.float64)
        ab = b - a
        t = 0.0 if not ab.any() else min(1.0, max(0.0, float(np.dot(p - a, ab) / np.dot(ab, ab))))
        best = min(best, float(np.linalg.norm(p - (a + t * ab))))
    return best


def breaches(
    settings: FenceSettings, zones: FenceZones, position_m: np.ndarray, home_m: np.ndarray, margin_m: float = 0.0
) -> FenceType:
    """The enabled fences ``position_m`` is outside of (FENCE_ENABLE aside: the caller decides when fences act).
    ``margin_m`` > 0 asks whether it is outside of or within that distance of each (the clearing test)."""
    found = FenceType.NONE
    position = np.asarray(position_m, dtype=np.float64)
    xy = position[0:2]
    if settings.types & FenceType.ALT_MAX and position[2] - home_m[2] > settings.alt_max_m - margin_m:
        found |= FenceType.ALT_MAX
    if settings.types & FenceType.CIRCLE and math.dist(xy, home_m[0:2]) > settings.radius_m - margin_m:
        found |= FenceType.CIRCLE
    if settings.types & FenceType.POLYGON and _outside_zones(zones, xy, margin_m):
        found |= FenceType.POLYGON
    return found


def _outside_zones(zones: FenceZones, xy: np.ndarray, margin_m: float) -> bool:
    for vertices in zones.inclusion_polygons:
        if not inside_polygon(xy, vertices) or _distance_to_polygon_edge(xy, vertices) < margin_m:
            return True
    for vertices in zones.exclusion_polygons:
        if inside_polygon(xy, vertices) or _distance_to_polygon_edge(xy, vertices) < margin_m:
            return True
    for x, y, radius in zones.inclusion_circles:
        if math.dist(xy, (x, y)) > radius - margin_m:
            return True
    return any(math.dist(xy, (x, y)) < radius + margin_m for x, y, radius in zones.exclusion_circles)


@dataclass
class FenceMonitor:
    """Breach state across updates: the latched breach, its count and time, and the messages to send."""

    breached: FenceType = FenceType.NONE
    count: int = 0
    last_breach_s: float = 0.0
    events: list[Event] = field(default_factory=list)

    def update(
        self, settings: FenceSettings, zones: FenceZones, position_m: np.ndarray, home_m: np.ndarray, time_s: float
    ) -> FenceType:
        """The fences newly breached at ``time_s`` (none when disabled); clears those the vehicle is back inside by
        FENCE_MARGIN."""
        if not settings.enabled:
            self.breached = FenceType.NONE
            return FenceType.NONE
        now = breaches(settings, zones, position_m, home_m)
        new = now & ~self.breached
        if new:
            self.breached |= new
            self.count += 1
            self.last_breach_s = time_s
            self.events.append(Event(f"Fence breached: {_names(new)}", kind=EventKind.FENCE_BREACHED))
        if self.breached:
            still = breaches(settings, zones, position_m, home_m, settings.margin_m)
            cleared = self.breached & ~still
            if cleared:
                self.breached &= ~cleared
                if not self.breached:
                    self.events.append(Event("Fence breach cleared", kind=EventKind.FENCE_CLEARED))
        return new


def _names(types: FenceType) -> str:
    return ", ".join(
        name
        for flag, name in (
            (FenceType.ALT_MAX, "max altitude"),
            (FenceType.CIRCLE, "circle"),
            (FenceType.POLYGON, "polygon"),
        )
        if types & flag
    )
