"""The lab's hidden true mirror: where the two actuators really put the spot.

By default it is the thesis's constants (docs/thesis.md, "The mirror's calibration") with a small
error, as a real mirror is never exactly its nominal map: so the mirror's calibration on the lab
has something to find, and a controller that skips it misses by about the hit radius.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from lcn_core.rig.steering import FittedSteering, LinearSteering, Steering

# the default error: the spot lands 1.2 % farther in x, 0.8 % shorter in y, turned by 0.4 degrees
# and shifted (0.25, -0.2) mm about the workspace centre, against what the thesis's map predicts
ERROR_SCALE = (1.012, 0.992)
ERROR_TURN_DEG = 0.4
ERROR_SHIFT_MM = (0.25, -0.2)
ERROR_CENTRE_MM = (45.0, 35.0)


def thesis_with_error(
    scale: tuple[float, float] = ERROR_SCALE,
    turn_deg: float = ERROR_TURN_DEG,
    shift_mm: tuple[float, float] = ERROR_SHIFT_MM,
) -> FittedSteering:
    """The thesis's map, off by an affine error (exactly affine: the fit's residual is rounding)."""
    nominal = LinearSteering()
    area = nominal.area
    c, s = math.cos(math.radians(turn_deg)), math.sin(math.radians(turn_deg))
    cx, cy = ERROR_CENTRE_MM
    aims, spots = [], []
    for x in np.linspace(area.x_min, area.x_max, 5):
        for y in np.linspace(area.y_min, area.y_max, 5):
            dx, dy = (x - cx) * scale[0], (y - cy) * scale[1]
            spots.append((cx + c * dx - s * dy + shift_mm[0], cy + s * dx + c * dy + shift_mm[1]))
            aims.append(nominal.to_motor(x, y))
    return FittedSteering.fit(aims, spots, model="affine", area=area)


def load_mirror(spec: str | None) -> Steering:
    """``None``: the thesis's map with the default error; ``"thesis"``: exactly the thesis's map;
    else a steering file (``lcn rig calibrate-steering`` writes them)."""
    if spec is None:
        return thesis_with_error()
    if spec == "thesis":
        return LinearSteering()
    return FittedSteering.load(Path(spec))
