"""Top-down view of the workspace, as in the thesis's Figure 25.

Boundary circle (red), target (red dot with its 30-unit arrival zone), the trajectory so far
(grey) and the body polygon (light blue, the listing's [0.3010 0.7450 0.9330]). The workspace
y axis points up, so rows are flipped.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from lcn_core.sim.params import SwimmerParams

BODY_RGB = (77, 190, 238)
RED = (220, 30, 30)
GREY = (140, 140, 140)


def render_frame(
    params: SwimmerParams,
    trajectory: Sequence[tuple[float, float, float]],
    target: tuple[float, float],
    size: int = 500,
) -> np.ndarray:
    """An RGB ``(size, size, 3)`` uint8 image of the poses ``(x, y, a)`` and the target."""
    scale = size / params.workspace
    frame = np.full((size, size, 3), 255, np.uint8)

    def px(x: float, y: float) -> tuple[int, int]:
        return round(x * scale), round((params.workspace - y) * scale)

    c = params.circle
    cv2.circle(frame, px(c.cx, c.cy), round(c.radius * scale), RED, 2, cv2.LINE_AA)
    tx, ty = px(*target)
    cv2.circle(frame, (tx, ty), max(1, round(params.proximity * scale)), (250, 190, 190), 1, cv2.LINE_AA)
    cv2.circle(frame, (tx, ty), max(2, round(4 * scale)), RED, -1, cv2.LINE_AA)
    if len(trajectory) > 1:
        points = np.array([px(x, y) for x, y, _ in trajectory], np.int32)
        cv2.polylines(frame, [points], False, GREY, 1, cv2.LINE_AA)
    x, y, a = trajectory[-1]
    body = np.array([px(vx, vy) for vx, vy in params.body.polygon(x, y, a)], np.int32)
    cv2.fillPoly(frame, [body], BODY_RGB, cv2.LINE_AA)
    cv2.polylines(frame, [body], True, (30, 80, 120), 1, cv2.LINE_AA)
    return frame
