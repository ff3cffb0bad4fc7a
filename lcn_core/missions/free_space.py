"""Where a mission's robot may be: inside the dish less the wall's margin, outside every
keep-out zone; and whether the zones leave a way between consecutive stops for the robot's body
(docs/missions.md). On a raster of the dish; the planner reads the same test."""

from __future__ import annotations

import itertools

import numpy as np

from lcn_core.errors import ConfigError
from lcn_core.missions.shapes import Zone, inside_zone
from lcn_core.sim.params import Circle

REACH_CELL = 2.5  # units a cell of the raster that checks a way exists


def free(
    circle: Circle,
    wall_margin: float,
    zones: tuple[Zone, ...],
    x: np.ndarray | float,
    y: np.ndarray | float,
    clearance: float = 0.0,
) -> np.ndarray:
    """Whether each point is free: ``clearance`` inside the wall less its margin, and outside
    every zone by ``clearance``."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    ok = np.hypot(x - circle.cx, y - circle.cy) < circle.radius - wall_margin - clearance
    for zone in zones:
        ok &= ~inside_zone(zone, x, y, clearance)
    return ok


def check_reachable(
    stops: list[tuple[float, float, float, str]],
    circle: Circle,
    wall_margin: float,
    zones: tuple[Zone, ...],
    clearance: float,
) -> None:
    """Refuse zones that close every way between two consecutive ``stops`` ((x, y, within,
    name): the start, when given, and the waypoints in order) for a robot whose middle keeps
    ``clearance`` from every zone and the wall (half the body's narrowest width: a way narrower
    than that is closed for certain), naming the two."""
    from scipy import ndimage

    axis = np.arange(circle.cx - circle.radius, circle.cx + circle.radius + REACH_CELL, REACH_CELL)
    gx, gy = np.meshgrid(axis, axis, indexing="ij")
    labels, _ = ndimage.label(free(circle, wall_margin, zones, gx, gy, clearance))  # 4-connected

    def regions_near(x: float, y: float, within: float) -> set[int]:
        near = (np.hypot(gx - x, gy - y) <= max(within, clearance + REACH_CELL)) & (labels > 0)
        return set(np.unique(labels[near]).tolist())

    current = regions_near(*stops[0][:3])
    for (_, _, _, before), (x, y, within, after) in itertools.pairwise(stops):
        current &= regions_near(x, y, within)
        if not current:
            raise ConfigError(
                "zones",
                f"leave no way from {before} to {after} for the robot's body (its middle "
                f"{clearance:.1f} units from every zone and from the wall less its margin)",
            )
