"""Where a mission's robot may be: inside the dish less the wall's margin, outside every
keep-out zone; and whether the zones leave a way between consecutive waypoints for the robot's
body (docs/missions.md). On a raster of the dish; the planner reads the same test."""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING

import numpy as np

from lcn_core.errors import ConfigError

if TYPE_CHECKING:
    from lcn_core.missions.mission import Mission, Zone

REACH_CELL = 2.5  # units a cell of the raster that checks a way exists


def inside_zone(
    zone: Zone, x: np.ndarray | float, y: np.ndarray | float, clearance: float = 0.0
) -> np.ndarray:
    """Whether each point lies inside ``zone`` or within ``clearance`` of it."""
    from lcn_core.missions.mission import CircleZone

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


def free(
    mission: Mission, x: np.ndarray | float, y: np.ndarray | float, clearance: float = 0.0
) -> np.ndarray:
    """Whether each point is free: ``clearance`` inside the wall less its margin, and outside
    every zone by ``clearance``."""
    c = mission.params.circle
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    ok = np.hypot(x - c.cx, y - c.cy) < c.radius - mission.wall_margin - clearance
    for zone in mission.zones:
        ok &= ~inside_zone(zone, x, y, clearance)
    return ok


def body_clearance(mission: Mission) -> float:
    """How far the robot's middle must keep from a zone or the wall to pass at all: half its
    narrowest width (a way narrower than that is closed for certain)."""
    return mission.params.body.half_height


def check_reachable(mission: Mission) -> None:
    """Refuse zones that close every way from the start (when given) to the first waypoint, or
    between two consecutive waypoints, naming the two."""
    from scipy import ndimage

    c = mission.params.circle
    axis = np.arange(c.cx - c.radius, c.cx + c.radius + REACH_CELL, REACH_CELL)
    gx, gy = np.meshgrid(axis, axis, indexing="ij")
    clearance = body_clearance(mission)
    labels, _ = ndimage.label(free(mission, gx, gy, clearance))  # 4-connected: no squeezing past a corner

    def reachable_from(x: float, y: float, radius: float) -> set[int]:
        near = (np.hypot(gx - x, gy - y) <= radius) & (labels > 0)
        return set(np.unique(labels[near]).tolist())

    stops = [(w.x, w.y, w.tolerance, f"waypoint {i}") for i, w in enumerate(mission.waypoints)]
    if mission.start is not None:
        stops.insert(0, (*mission.start, clearance + REACH_CELL, "the start"))
    current = reachable_from(*stops[0][:3])
    for (_, _, _, before), (x, y, radius, after) in itertools.pairwise(stops):
        current &= reachable_from(x, y, radius)
        if not current:
            raise ConfigError(
                "zones",
                f"leave no way from {before} to {after} for the robot's body (its middle "
                f"{clearance:.1f} units from every zone and from the wall less its margin)",
            )
