"""Where things are: the robot's pose as the camera or the vision link reports it (workspace mm),
and the map between workspace mm and the simulator's units.

Low in the tree on purpose: the rig, the vision tracker and the closed loop all import it, and it
imports none of them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

GRID_PITCH_MM = 9.3053  # the calibration dot grid's spacing (docs/thesis.md, "The rig": camera)


@dataclass(frozen=True)
class RobotPose:
    """The robot as seen from above, in workspace mm (the thesis's vision link sends this)."""

    left: tuple[float, float]
    middle: tuple[float, float]
    right: tuple[float, float]
    angle_deg: float
    target: tuple[float, float] | None
    timestamp: float
    score: float = 1.0

    def leg(self, k: int) -> tuple[float, float]:
        return (self.left, self.middle, self.right)[k - 1]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class WorkspaceTransform:
    """Workspace mm (the rig, the camera) <-> simulator units: ``unit = (mm - origin_mm) /
    mm_per_unit``, same axes. The rig owns one (``Rig.workspace``); everything else asks it."""

    origin_mm: tuple[float, float] = (20.0, 10.0)
    mm_per_unit: float = 0.1

    def to_sim(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        return (x_mm - self.origin_mm[0]) / self.mm_per_unit, (y_mm - self.origin_mm[1]) / self.mm_per_unit

    def to_mm(self, x: float, y: float) -> tuple[float, float]:
        return self.origin_mm[0] + x * self.mm_per_unit, self.origin_mm[1] + y * self.mm_per_unit
