"""Mirror steering: a laser-spot position in the workspace (mm) <-> the two actuator positions (mm).

:class:`LinearSteering` is the thesis's calibration (docs/thesis.md, *The mirror's calibration*), the
default. :class:`FittedSteering` is fitted from calibration pairs (motor positions and the spot
positions the camera saw): affine (6 parameters) or a homography (8), with its residuals. Both
refuse a target outside the allowed workspace area, naming the reachable range.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from lcn_core.errors import ConfigError

THESIS_X = {"origin": 7.40389, "far": 5.34398, "span_mm": 10 * 9.305264, "offset": 0.0534 + 0.0029}
THESIS_Y = {"origin": 9.42645, "far": 6.99811, "span_mm": 8 * 9.305264, "offset": -0.0670}


class Steering(Protocol):
    """Where the mirror's two actuators (mm) put the spot in the workspace (mm), both ways, and
    the area (mm) the laser may be aimed at."""

    area: Area

    def to_motor(self, x_mm: float, y_mm: float) -> tuple[float, float]: ...

    def to_workspace(self, motor_x: float, motor_y: float) -> tuple[float, float]: ...


@dataclass(frozen=True)
class Area:
    """The rectangle of the workspace (mm) the laser may be aimed at."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def edge_from(self, point: tuple[float, float], direction: tuple[float, float]) -> tuple[float, float]:
        """Where the ray from ``point`` (inside) along ``direction`` leaves this rectangle."""
        x, y = point
        dx, dy = direction
        steps = [
            (bound - start) / step
            for start, step, low, high in ((x, dx, self.x_min, self.x_max), (y, dy, self.y_min, self.y_max))
            if step
            for bound in ((high,) if step > 0 else (low,))
        ]
        t = max(0.0, min(steps))
        return (min(max(x + t * dx, self.x_min), self.x_max), min(max(y + t * dy, self.y_min), self.y_max))

    def check(self, x_mm: float, y_mm: float) -> None:
        if not (math.isfinite(x_mm) and math.isfinite(y_mm)):
            raise ConfigError("target", f"must be finite; got ({x_mm}, {y_mm})")
        if not self.x_min <= x_mm <= self.x_max:
            raise ConfigError(
                "x_mm",
                f"must be in [{self.x_min:g}, {self.x_max:g}] mm (the reachable workspace); got {x_mm:.3f}",
            )
        if not self.y_min <= y_mm <= self.y_max:
            raise ConfigError(
                "y_mm",
                f"must be in [{self.y_min:g}, {self.y_max:g}] mm (the reachable workspace); got {y_mm:.3f}",
            )


THESIS_AREA = Area(0.0, THESIS_X["span_mm"], 0.0, THESIS_Y["span_mm"])


@dataclass(frozen=True)
class LinearSteering:
    """The thesis's per-axis linear map (x motor depends on x only, y on y only)."""

    area: Area = THESIS_AREA
    x: dict = field(default_factory=lambda: dict(THESIS_X))
    y: dict = field(default_factory=lambda: dict(THESIS_Y))

    def to_motor(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        self.area.check(x_mm, y_mm)
        return self._axis(self.x, x_mm), self._axis(self.y, y_mm)

    def to_workspace(self, motor_x: float, motor_y: float) -> tuple[float, float]:
        return self._inverse(self.x, motor_x), self._inverse(self.y, motor_y)

    @staticmethod
    def _axis(p: dict, move_mm: float) -> float:
        return p["origin"] - (p["origin"] - p["far"]) * move_mm / p["span_mm"] + p["offset"]

    @staticmethod
    def _inverse(p: dict, motor: float) -> float:
        return (p["origin"] + p["offset"] - motor) * p["span_mm"] / (p["origin"] - p["far"])


@dataclass(frozen=True)
class FittedSteering:
    """Workspace -> motor as an affine map or a homography, least-squares fitted."""

    matrix: tuple[tuple[float, ...], ...]  # 3x3, workspace (x, y, 1) -> motor (homogeneous)
    area: Area
    model: str
    rms_residual_mm: float
    max_residual_mm: float

    @classmethod
    def fit(
        cls,
        motor_mm: list[tuple[float, float]],
        spot_mm: list[tuple[float, float]],
        model: str = "affine",
        area: Area | None = None,
    ) -> FittedSteering:
        """Fit from pairs (the motors at ``motor_mm[i]`` put the spot at ``spot_mm[i]``)."""
        motors, spots = np.asarray(motor_mm, float), np.asarray(spot_mm, float)
        need = {"affine": 3, "homography": 4}
        if model not in need:
            raise ConfigError("model", f"must be 'affine' or 'homography'; got {model!r}")
        if motors.shape != spots.shape or motors.ndim != 2 or motors.shape[1] != 2:
            raise ConfigError("pairs", "motor and spot positions must be equally many (x, y) pairs")
        if len(motors) < need[model]:
            raise ConfigError("pairs", f"a {model} fit needs at least {need[model]} pairs; got {len(motors)}")
        if model == "affine":
            design = np.column_stack([spots, np.ones(len(spots))])
            solution, *_ = np.linalg.lstsq(design, motors, rcond=None)
            matrix = np.vstack([solution.T, [0.0, 0.0, 1.0]])
        else:
            import cv2

            matrix, _ = cv2.findHomography(spots, motors, 0)
            if matrix is None:
                raise ConfigError(
                    "pairs", "the spot positions are degenerate (collinear?); no homography fits"
                )
        if area is None:
            pad = 0.0
            area = Area(
                spots[:, 0].min() - pad,
                spots[:, 0].max() + pad,
                spots[:, 1].min() - pad,
                spots[:, 1].max() + pad,
            )
        fitted = cls(tuple(map(tuple, matrix)), area, model, 0.0, 0.0)
        back = np.array([fitted.to_workspace(*m) for m in motors])
        errors = np.linalg.norm(back - spots, axis=1)
        return cls(fitted.matrix, area, model, float(np.sqrt(np.mean(errors**2))), float(errors.max()))

    def to_dict(self) -> dict:
        return {
            "format": "lcn-steering",
            "version": 1,
            "model": self.model,
            "matrix": [list(row) for row in self.matrix],
            "area": [self.area.x_min, self.area.x_max, self.area.y_min, self.area.y_max],
            "rms_residual_mm": self.rms_residual_mm,
            "max_residual_mm": self.max_residual_mm,
        }

    def save(self, path: str | Path) -> Path:
        out = Path(path)
        out.write_text(json.dumps(self.to_dict(), indent=2))
        return out

    @classmethod
    def load(cls, path: str | Path) -> FittedSteering:
        """A saved calibration (``lcn rig calibrate-steering``), or a ConfigError naming ``steering_file``."""
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError) as error:
            raise ConfigError("steering_file", f"cannot read {path}: {error}") from None
        if not isinstance(data, dict) or data.get("format") != "lcn-steering":
            raise ConfigError("steering_file", f"{path} is not an lcn-lab steering calibration")
        matrix = np.asarray(data["matrix"], float)
        if matrix.shape != (3, 3) or not np.isfinite(matrix).all() or abs(np.linalg.det(matrix)) < 1e-12:
            raise ConfigError("steering_file", f"{path}: the matrix must be an invertible 3 x 3")
        return cls(
            tuple(map(tuple, matrix)),
            Area(*map(float, data["area"])),
            str(data["model"]),
            float(data["rms_residual_mm"]),
            float(data["max_residual_mm"]),
        )

    def to_motor(self, x_mm: float, y_mm: float) -> tuple[float, float]:
        self.area.check(x_mm, y_mm)
        mx, my, w = np.asarray(self.matrix) @ np.array([x_mm, y_mm, 1.0])
        return float(mx / w), float(my / w)

    def to_workspace(self, motor_x: float, motor_y: float) -> tuple[float, float]:
        x, y, w = np.linalg.inv(np.asarray(self.matrix)) @ np.array([motor_x, motor_y, 1.0])
        return float(x / w), float(y / w)
