"""A mission's keep-out zones: circles and polygons, and whether points lie in one (or near
it, by a clearance), docs/missions.md."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CircleZone:
    x: float
    y: float
    radius: float

    def describe(self) -> str:
        return f"the circle at ({self.x:g}, {self.y:g}) of radius {self.radius:g}"


@dataclass(frozen=True)
class PolygonZone:
    points: tuple[tuple[float, float], ...]

    def describe(self) -> str:
        return f"the polygon of {len(self.points)} points from ({self.points[0][0]:g}, {self.points[0][1]:g})"


Zone = CircleZone | PolygonZone


def inside_zone(
    zone: Zone, x: np.ndarray | float, y: np.ndarray | float, clearance: float = 0.0
) -> np.ndarray:
    """Whether each point lies inside ``zone`` or within ``clearance`` of it."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if isinstance(zone, CircleZone):
        return np.hypot(x - zone.x, y - zone.y) < zone.radius + clearance
    points = np.asarray(zone.points, np.float64)
    inside = np.zeros(np.broadcast(x, y).shape, bool)
    near = np.zeros_like(inside)
    with np.errstate(divide="ignore", invalid="ignore"):
        for (x1, y1), (x2, y2) in zip(points, np.roll(points, -1, axis=0), strict=True):
            crosses = (y1 > y) != (y2 > y)
            inside ^= crosses & (x < x1 + (y - y1) * (x2 - x1) / (y2 - y1))  # even-odd rule
            if clearance > 0:
                dx, dy = x2 - x1, y2 - y1
                t = np.clip(((x - x1) * dx + (y - y1) * dy) / max(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
                near |= np.hypot(x - (x1 + t * dx), y - (y1 + t * dy)) < clearance
    return inside | near
