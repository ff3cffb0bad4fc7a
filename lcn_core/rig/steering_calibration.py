"""Calibrating the mirror from the camera: where each pair of motor positions really puts the
spot (docs/safety.md, "Calibrating the mirror"). The rig moves over a grid of aims, flashes the
laser briefly at each (at low power, or with the camera's laser filter out), finds the spot as
what a frame with the beam on shows and one without it does not, and fits a
:class:`~lcn_core.rig.steering.FittedSteering` to the pairs, with its residuals.

Everything here is free of I/O; :meth:`lcn_core.rig.rig.Rig.calibrate_steering` drives it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from lcn_core.errors import ConfigError
from lcn_core.rig.steering import Area, FittedSteering

MIN_CONTRAST = 40  # grey levels the spot must add to the frame without it
STEERING_MODELS = ("affine", "homography")


def aim_grid(area: Area, columns: int, rows: int, margin: float = 0.1) -> list[tuple[float, float]]:
    """``columns`` x ``rows`` aims (workspace mm) over ``area``, ``margin`` of it in from the edges."""
    if not (2 <= columns <= 20 and 2 <= rows <= 20):
        raise ConfigError("grid", f"columns and rows must be in [2, 20]; got {columns} x {rows}")
    dx, dy = (area.x_max - area.x_min) * margin, (area.y_max - area.y_min) * margin
    xs = np.linspace(area.x_min + dx, area.x_max - dx, columns)
    ys = np.linspace(area.y_min + dy, area.y_max - dy, rows)
    return [(float(x), float(y)) for y in ys for x in xs]


def seen_area(area: Area, frame: np.ndarray, calibration) -> Area:
    """The part of ``area`` the camera sees (the frame's corners through its calibration)."""
    height, width = frame.shape[:2]
    corners = calibration.px_to_mm(np.array([[0.0, 0.0], [width, 0.0], [width, height], [0.0, height]]))
    xs, ys = np.sort(corners[:, 0]), np.sort(corners[:, 1])
    seen = Area(
        max(area.x_min, xs[1]), min(area.x_max, xs[2]), max(area.y_min, ys[1]), min(area.y_max, ys[2])
    )
    if seen.x_min >= seen.x_max or seen.y_min >= seen.y_max:
        raise ConfigError("camera", "the camera does not see the mirror's allowed area: no aims to calibrate")
    return seen


def find_spot(dark: np.ndarray, lit: np.ndarray, calibration) -> tuple[float, float] | None:
    """The spot in workspace mm: the centroid of the largest region the beam brightened by at
    least :data:`MIN_CONTRAST`, through the camera's calibration; None where none shows."""
    difference = cv2.subtract(np.asarray(lit, np.uint8), np.asarray(dark, np.uint8))
    if difference.ndim == 3:
        difference = cv2.cvtColor(difference, cv2.COLOR_BGR2GRAY)
    difference = cv2.GaussianBlur(difference, (5, 5), 0)
    count, labels, stats, _ = cv2.connectedComponentsWithStats((difference >= MIN_CONTRAST).astype(np.uint8))
    if count < 2:
        return None
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    weights = np.where(labels == largest, difference.astype(np.float64), 0.0)
    total = weights.sum()
    v, u = np.indices(weights.shape)
    centre = np.array([[(weights * u).sum() / total, (weights * v).sum() / total]])
    x, y = calibration.px_to_mm(centre)[0]
    return float(x), float(y)


@dataclass(frozen=True)
class SteeringCalibration:
    steering: FittedSteering
    motor_mm: tuple[tuple[float, float], ...]
    spot_mm: tuple[tuple[float, float] | None, ...]  # None: the spot was not seen there

    def to_dict(self) -> dict:
        points = []
        for motor, spot in zip(self.motor_mm, self.spot_mm, strict=True):
            residual = None
            if spot is not None:
                back = self.steering.to_workspace(*motor)
                residual = float(np.hypot(back[0] - spot[0], back[1] - spot[1]))
            points.append(
                {
                    "motor_mm": list(motor),
                    "spot_mm": None if spot is None else list(spot),
                    "residual_mm": residual,
                }
            )
        return {
            "model": self.steering.model,
            "rms_residual_mm": self.steering.rms_residual_mm,
            "max_residual_mm": self.steering.max_residual_mm,
            "seen": sum(spot is not None for spot in self.spot_mm),
            "points": points,
            "steering": self.steering.to_dict(),
        }


def fit_pairs(
    motor_mm: Sequence[tuple[float, float]],
    spot_mm: Sequence[tuple[float, float] | None],
    model: str,
    area: Area,
) -> SteeringCalibration:
    """The steering fitted to the aims where the spot was seen (the others are reported, not used)."""
    if model not in STEERING_MODELS:
        raise ConfigError("model", f"must be 'affine' or 'homography'; got {model!r}")
    seen = [(m, s) for m, s in zip(motor_mm, spot_mm, strict=True) if s is not None]
    need = 3 if model == "affine" else 4
    if len(seen) < need + 2:
        raise ConfigError(
            "spots",
            f"the camera saw the spot at {len(seen)} of {len(motor_mm)} aims; a {model} fit needs at least "
            f"{need + 2} (is the laser's filter out, the power enough, the spot in the camera's view?)",
        )
    steering = FittedSteering.fit([m for m, _ in seen], [s for _, s in seen], model=model, area=area)
    return SteeringCalibration(steering, tuple(map(tuple, motor_mm)), tuple(spot_mm))
