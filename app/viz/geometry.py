"""Where things go in the viser scene: workspace millimetres to scene units, and the shapes drawn.

The scene is the workspace seen from above, in centimetres around the workspace circle's centre
(the robot is 2.5 mm wide, the circle 50 mm across: millimetres would make the camera's near
plane and line widths awkward). Simulator units (recorded trajectories) go through the rig's
:class:`~lcn_core.rig.closed_loop.WorkspaceTransform`, the same mapping the closed loop uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lcn_core.rig.steering import THESIS_AREA, Area
from lcn_core.sim.params import Circle
from lcn_core.vision.synthetic import RobotShape
from lcn_core.workspace import WorkspaceTransform

SCENE_PER_MM = 0.1
DEFAULT_SHAPE = RobotShape()


@dataclass(frozen=True)
class SceneFrame:
    """Workspace mm <-> scene units, for one rig's transform and circle."""

    transform: WorkspaceTransform = field(default_factory=WorkspaceTransform)
    circle: Circle = field(default_factory=Circle)

    @property
    def centre_mm(self) -> tuple[float, float]:
        return self.transform.to_mm(self.circle.cx, self.circle.cy)

    @property
    def radius_mm(self) -> float:
        return self.circle.radius * self.transform.mm_per_unit

    def to_scene(self, x_mm: float, y_mm: float) -> tuple[float, float, float]:
        cx, cy = self.centre_mm
        return ((x_mm - cx) * SCENE_PER_MM, (y_mm - cy) * SCENE_PER_MM, 0.0)

    def to_mm(self, x: float, y: float) -> tuple[float, float]:
        cx, cy = self.centre_mm
        return (cx + x / SCENE_PER_MM, cy + y / SCENE_PER_MM)

    def sim_to_scene(self, x: float, y: float) -> tuple[float, float, float]:
        return self.to_scene(*self.transform.to_mm(x, y))

    def workspace_segments(self, count: int = 128) -> np.ndarray:
        """The boundary circle as (count, 2, 3) line segments."""
        radius = self.radius_mm * SCENE_PER_MM
        return closed_polyline(
            [(radius * math.cos(t), radius * math.sin(t)) for t in np.linspace(0, 2 * math.pi, count, False)]
        )

    def area_segments(self, area: Area = THESIS_AREA) -> np.ndarray:
        """The rectangle the mirror can reach."""
        corners = [(area.x_min, area.y_min), (area.x_max, area.y_min), (area.x_max, area.y_max)]
        corners.append((area.x_min, area.y_max))
        return closed_polyline([self.to_scene(x, y)[:2] for x, y in corners])


def closed_polyline(points: list[tuple[float, float]]) -> np.ndarray:
    xy = np.asarray(points, dtype=np.float32)
    starts = np.column_stack([xy, np.zeros(len(xy), np.float32)])
    return np.stack([starts, np.roll(starts, -1, axis=0)], axis=1)


def path_segments(points: np.ndarray) -> np.ndarray:
    """(N, 3) points -> (N-1, 2, 3) segments; one degenerate segment for fewer than two points."""
    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if len(points) < 2:
        point = points[:1] if len(points) else np.zeros((1, 3), np.float32)
        return np.stack([point, point], axis=1)
    return np.stack([points[:-1], points[1:]], axis=1)


def body_mesh(shape: RobotShape = DEFAULT_SHAPE) -> tuple[np.ndarray, np.ndarray]:
    """The swimmer's outline (legs across x, nose towards +y) as a triangle fan, in scene units
    around the middle leg; the robot's frame then only needs a position and a yaw."""
    outline = shape.outline(0.0, 0.0, 0.0) * SCENE_PER_MM
    centre = outline.mean(axis=0)
    vertices = np.vstack([centre, outline])
    vertices = np.column_stack([vertices, np.full(len(vertices), 0.002)]).astype(np.float32)
    count = len(outline)
    faces = np.array([(0, 1 + i, 1 + (i + 1) % count) for i in range(count)], dtype=np.uint32)
    return vertices, faces


def leg_offsets(shape: RobotShape = DEFAULT_SHAPE) -> list[tuple[float, float, float]]:
    """Left, middle, right leg pads relative to the middle leg, in scene units."""
    return [(float(x) * SCENE_PER_MM, float(y) * SCENE_PER_MM, 0.004) for x, y in shape.legs(0.0, 0.0, 0.0)]


def yaw(angle_deg: float) -> tuple[float, float, float, float]:
    half = math.radians(angle_deg) / 2
    return (math.cos(half), 0.0, 0.0, math.sin(half))


def ray_hits_floor(origin: tuple[float, ...], direction: tuple[float, ...]) -> tuple[float, float] | None:
    """Where a click's ray meets the z = 0 plane (None: it points away from it)."""
    if abs(direction[2]) < 1e-9:
        return None
    t = -origin[2] / direction[2]
    if t <= 0:
        return None
    return (origin[0] + t * direction[0], origin[1] + t * direction[1])
