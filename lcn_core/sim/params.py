"""Frozen physical parameters of the thesis simulator (Appendix C, Program 2).

Every number the dynamics use lives here once; the scalar and the batch implementations read
the same objects, so they cannot drift apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum


class Action(IntEnum):
    """The three actions, 0-based as in gymnasium.

    ======  ===========  ==========================  ===========================
    action  thesis ``k``  laser target (leg)          effect on the swimmer
    ======  ===========  ==========================  ===========================
    0       1            left leg                    clockwise rotation (a -= ...)
    1       2            middle leg (body)           forward move along heading
    2       3            right leg                   anticlockwise rotation (a += ...)
    ======  ===========  ==========================  ===========================

    This table is the only place the mapping is defined; use :func:`thesis_k` and
    :func:`from_thesis_k` to convert.
    """

    CLOCKWISE = 0
    FORWARD = 1
    ANTICLOCKWISE = 2


LEG_NAMES: dict[Action, str] = {
    Action.CLOCKWISE: "left",
    Action.FORWARD: "middle",
    Action.ANTICLOCKWISE: "right",
}


LEGS_BY_K: dict[int, str] = {int(action) + 1: name for action, name in LEG_NAMES.items()}  # k -> leg


def thesis_k(action: int) -> int:
    """The thesis's control string k (1, 2, 3) for a 0-based action."""
    return int(Action(action)) + 1


def from_thesis_k(k: int) -> Action:
    """The 0-based action for the thesis's control string k (1, 2, 3)."""
    if k not in (1, 2, 3):
        raise ValueError(f"k must be 1 (left leg), 2 (middle leg) or 3 (right leg); got {k!r}")
    return Action(k - 1)


@dataclass(frozen=True)
class Circle:
    """The boundary circle of the workspace; leaving it ends the episode."""

    cx: float = 250.0
    cy: float = 250.0
    radius: float = 250.0


@dataclass(frozen=True)
class Body:
    """The robot polygon in its body frame: (-w,-h), (w,-h), (w,h), (0, nose*h), (-w,h)."""

    half_width: float = 500.0 / 40.0
    half_height: float = 500.0 / 60.0
    nose: float = 2.5

    def polygon(self, x: float, y: float, a_deg: float) -> list[tuple[float, float]]:
        """The five vertices in workspace coordinates for pose (x, y, a)."""
        w, h = self.half_width, self.half_height
        c, s = math.cos(math.radians(a_deg)), math.sin(math.radians(a_deg))
        local = [(-w, -h), (w, -h), (w, h), (0.0, self.nose * h), (-w, h)]
        return [(x + c * px - s * py, y + s * px + c * py) for px, py in local]


@dataclass(frozen=True)
class Pose:
    """Position in workspace units and body angle in degrees (0 = nose towards +y)."""

    x: float
    y: float
    a: float


@dataclass(frozen=True)
class SwimmerParams:
    """Geometry and kinematics of the simulated swimmer (thesis 6.1, Table 10)."""

    workspace: float = 500.0
    circle: Circle = field(default_factory=Circle)
    step_length: float = 20.0
    rotation_deg: float = 25.0
    proximity: float = 30.0
    body: Body = field(default_factory=Body)
    start: Pose = field(default_factory=lambda: Pose(150.0, 200.0, -45.0))
    default_target: tuple[float, float] = (150.0, 400.0)

    def observation_bounds(self) -> tuple[list[float], list[float]]:
        """Low and high bounds of ``[d, angle, x, y, a, xt, yt]``.

        A robot is inside the circle before every step and moves at most one step, so it is
        never farther than ``radius + step_length`` from the centre; one unit of slack covers
        float32 rounding.
        """
        c, reach = self.circle, self.circle.radius + self.step_length + 1.0
        d_max = c.radius + reach
        low = [0.0, -180.0, c.cx - reach, c.cy - reach, -180.0, 0.0, 0.0]
        high = [d_max, 180.0, c.cx + reach, c.cy + reach, 180.0, self.workspace, self.workspace]
        return low, high


DEFAULT_PARAMS = SwimmerParams()
