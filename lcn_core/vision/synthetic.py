"""A synthetic overhead camera: 1280 x 1024 monochrome frames with ground truth.

It renders the three-legged swimmer at a known pose (a dark body with three darker leg pads at
its left, middle and right legs, on a bright water background with an illumination gradient and
noise), an optional target marker (a bright square), and the calibration dot grid (9.3053 mm
pitch, dark on bright or bright on dark). Lens distortion is the radial model OpenCV calibrates
(``k1`` about the image centre, focal length ``focal_px``), applied to the whole rendered frame.

Geometry: the undistorted pixel of a workspace point (x, y) mm is
``u = (x - x0) * px_per_mm``, ``v = height - (y - y0) * px_per_mm`` (image rows grow downwards,
workspace y grows upwards).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from lcn_core.workspace import GRID_PITCH_MM

SPOT_RADIUS_MM = 0.25  # the laser spot as the camera sees it


@dataclass(frozen=True)
class RobotShape:
    """The swimmer's outline and leg pads in mm (the simulator's body scaled by 0.1 mm per unit)."""

    half_width: float = 1.25
    half_height: float = 0.8333
    nose: float = 2.5
    pad_radius: float = 0.3
    body_level: int = 70
    pad_level: int = 25

    def outline(self, x: float, y: float, a_deg: float) -> np.ndarray:
        w, h = self.half_width, self.half_height
        local = [(-w, -h), (w, -h), (w, h), (0.0, self.nose * h), (-w, h)]
        return _place(local, x, y, a_deg)

    def legs(self, x: float, y: float, a_deg: float) -> np.ndarray:
        """Left, middle, right leg positions (mm): the body's lateral axis through its centre."""
        w = self.half_width - self.pad_radius * 1.2
        return _place([(-w, 0.0), (0.0, 0.0), (w, 0.0)], x, y, a_deg)


def _place(local: list[tuple[float, float]], x: float, y: float, a_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(a_deg)), math.sin(math.radians(a_deg))
    return np.array([(x + c * px - s * py, y + s * px + c * py) for px, py in local])


@dataclass
class SyntheticCamera:
    width: int = 1280
    height: int = 1024
    px_per_mm: float = 20.0
    origin_mm: tuple[float, float] = (13.0, 9.4)  # the workspace point at the bottom-left pixel
    k1: float = 0.0  # radial distortion (OpenCV's model), 0: an ideal lens
    focal_px: float = 1000.0  # the lens; the camera sits focal_px / px_per_mm mm above the plane
    tilt_deg: float = 0.0  # how far the camera leans from looking straight down
    tilt_axis_deg: float = 0.0  # the in-plane axis it leans about (0: the image's x axis)
    blur_px: float = 0.0  # the optics' blur (Gaussian sigma, px); 0: none
    noise_sigma: float = 2.0
    gradient: float = 30.0  # grey levels of illumination fall-off across the frame
    water_level: int = 175
    shape: RobotShape = field(default_factory=RobotShape)
    seed: int = 0
    frame_period_s: float = 0.04
    _maps: tuple[np.ndarray, np.ndarray] | None = None

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    # -- geometry ------------------------------------------------------------------------------
    def mm_to_ideal_px(self, points_mm: np.ndarray) -> np.ndarray:
        """Where a workspace point appears through an ideal lens: a pinhole camera looking at the
        view's centre, leaning by ``tilt_deg`` (straight down: exactly ``px_per_mm`` everywhere)."""
        points = np.atleast_2d(np.asarray(points_mm, float))
        if self.tilt_deg == 0.0:
            u = (points[:, 0] - self.origin_mm[0]) * self.px_per_mm
            v = self.height - (points[:, 1] - self.origin_mm[1]) * self.px_per_mm
            return np.column_stack([u, v])
        centre_mm = (
            self.origin_mm[0] + self.width / (2 * self.px_per_mm),
            self.origin_mm[1] + self.height / (2 * self.px_per_mm),
        )
        # the camera leans about the view's centre: its optical axis still meets the plane there
        offsets = np.column_stack(
            [points[:, 0] - centre_mm[0], -(points[:, 1] - centre_mm[1]), np.zeros(len(points))]
        )
        seen = offsets @ self._tilt().T + np.array([0.0, 0.0, self.focal_px / self.px_per_mm])
        return np.column_stack(
            [
                self.focal_px * seen[:, 0] / seen[:, 2] + self.width / 2,
                self.focal_px * seen[:, 1] / seen[:, 2] + self.height / 2,
            ]
        )

    def _tilt(self) -> np.ndarray:
        """The rotation by ``tilt_deg`` about the in-plane axis at ``tilt_axis_deg`` (Rodrigues)."""
        axis = np.array(
            [math.cos(math.radians(self.tilt_axis_deg)), math.sin(math.radians(self.tilt_axis_deg)), 0.0]
        )
        vector = axis * math.radians(self.tilt_deg)
        rotation, _ = cv2.Rodrigues(vector)
        return rotation

    def camera_matrix(self) -> np.ndarray:
        return np.array(
            [[self.focal_px, 0, self.width / 2], [0, self.focal_px, self.height / 2], [0, 0, 1.0]]
        )

    def mm_to_px(self, points_mm: np.ndarray) -> np.ndarray:
        """Where a workspace point appears in the (distorted) frame."""
        ideal = self.mm_to_ideal_px(points_mm)
        if self.k1 == 0:
            return ideal
        centre = np.array([self.width / 2, self.height / 2])
        normalized = (ideal - centre) / self.focal_px
        r2 = (normalized**2).sum(axis=1, keepdims=True)
        return centre + normalized * (1 + self.k1 * r2) * self.focal_px

    def _distortion_maps(self) -> tuple[np.ndarray, np.ndarray]:
        """For every distorted pixel, the ideal pixel it shows (undistortPoints of the pixel grid)."""
        if self._maps is None:
            v, u = np.mgrid[0 : self.height, 0 : self.width].astype(np.float32)
            points = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
            dist = np.array([self.k1, 0, 0, 0, 0], float)
            ideal = cv2.undistortPoints(points, self.camera_matrix(), dist, P=self.camera_matrix()).reshape(
                -1, 2
            )
            self._maps = (
                ideal[:, 0].reshape(self.height, self.width).astype(np.float32),
                ideal[:, 1].reshape(self.height, self.width).astype(np.float32),
            )
        return self._maps

    # -- rendering -------------------------------------------------------------------------------
    def _background(self) -> np.ndarray:
        if getattr(self, "_background_cache", None) is None:
            self._background_cache = self._draw_background()
        return self._background_cache.copy()

    def _draw_background(self) -> np.ndarray:
        ramp = np.linspace(-self.gradient / 2, self.gradient / 2, self.width, dtype=np.float32)
        vertical = np.linspace(-self.gradient / 4, self.gradient / 4, self.height, dtype=np.float32)[:, None]
        return self.water_level + ramp[None, :] + vertical

    def _polygon(self, image: np.ndarray, points_mm: np.ndarray, level: int) -> None:
        px = np.round(self.mm_to_ideal_px(points_mm) * 16).astype(np.int32)
        cv2.fillPoly(image, [px], level, lineType=cv2.LINE_AA, shift=4)

    def _disc(self, image: np.ndarray, centre_mm: np.ndarray, radius_mm: float, level: int) -> None:
        if self.tilt_deg != 0.0:  # a disc seen at an angle: the projected outline (an ellipse)
            angles = np.linspace(0.0, 2.0 * math.pi, 96, endpoint=False)
            rim = centre_mm[0] + radius_mm * np.column_stack([np.cos(angles), np.sin(angles)])
            self._polygon(image, rim, level)
            return
        centre = np.round(self.mm_to_ideal_px(centre_mm)[0] * 16).astype(int)
        cv2.circle(
            image,
            tuple(int(c) for c in centre),
            round(radius_mm * self.px_per_mm * 16),
            level,
            -1,
            lineType=cv2.LINE_AA,
            shift=4,
        )

    def _finish(self, scene: np.ndarray) -> np.ndarray:
        if self.blur_px > 0:
            scene = cv2.GaussianBlur(scene, (0, 0), self.blur_px)
        if self.k1 != 0:
            map_u, map_v = self._distortion_maps()
            scene = cv2.remap(scene, map_u, map_v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if self.noise_sigma > 0:
            self._add_noise(scene)
        np.clip(scene, 0, 255, out=scene)
        return scene.astype(np.uint8)

    def _add_noise(self, scene: np.ndarray) -> None:
        """Sensor noise, added in place: one of eight pre-drawn Gaussian fields, rolled by a
        random shift (drawing 1.3 million normals per frame would cost more than tracking it).
        The roll is four slice additions: the frame's values are ``np.roll``'s, without the
        two whole-frame copies (a third of the render, which the closed-loop tests pay twice a
        fire)."""
        shape = scene.shape
        if getattr(self, "_noise_bank", None) is None or self._noise_bank[0].shape != shape:
            self._noise_bank = [
                self.rng.normal(0, self.noise_sigma, shape).astype(np.float32) for _ in range(8)
            ]
        field = self._noise_bank[int(self.rng.integers(8))]
        down, right = int(self.rng.integers(shape[0])), int(self.rng.integers(shape[1]))
        height, width = shape
        # rolled[i, j] = field[(i - down) % height, (j - right) % width]
        for rows, source_rows in (
            (slice(down, None), slice(0, height - down)),
            (slice(0, down), slice(height - down, None)),
        ):
            for cols, source_cols in (
                (slice(right, None), slice(0, width - right)),
                (slice(0, right), slice(width - right, None)),
            ):
                scene[rows, cols] += field[source_rows, source_cols]

    def render(
        self,
        pose: tuple[float, float, float] | None,
        target_mm: tuple[float, float] | None = None,
        spot_mm: tuple[float, float] | None = None,
    ) -> np.ndarray:
        """A frame with the robot at ``pose`` = (x mm, y mm, angle deg), or none for ``None``;
        ``spot_mm``: the laser's spot, where the beam is on (what the camera sees of it with the
        laser filter out)."""
        scene = self._background()
        if target_mm is not None:
            half = 0.5
            tx, ty = target_mm
            square = np.array(
                [
                    (tx - half, ty - half),
                    (tx + half, ty - half),
                    (tx + half, ty + half),
                    (tx - half, ty + half),
                ]
            )
            self._polygon(scene, square, 250)
        if pose is not None:
            x, y, a = pose
            self._polygon(scene, self.shape.outline(x, y, a), self.shape.body_level)
            for leg in self.shape.legs(x, y, a):
                self._disc(scene, leg[None, :], self.shape.pad_radius, self.shape.pad_level)
        if spot_mm is not None:
            self._disc(scene, np.array([spot_mm]), SPOT_RADIUS_MM, 255)
        return self._finish(scene)

    def render_grid(
        self, columns: int = 6, rows: int = 5, dot_diameter_mm: float = 3.0, bright_on_dark: bool = False
    ) -> tuple[np.ndarray, np.ndarray]:
        """The dot grid (centred in the view) and the true workspace positions of its dots."""
        width_mm, height_mm = self.width / self.px_per_mm, self.height / self.px_per_mm
        x_start = self.origin_mm[0] + (width_mm - (columns - 1) * GRID_PITCH_MM) / 2
        y_start = self.origin_mm[1] + (height_mm - (rows - 1) * GRID_PITCH_MM) / 2
        dots = np.array(
            [
                (x_start + i * GRID_PITCH_MM, y_start + (rows - 1 - j) * GRID_PITCH_MM)
                for j in range(rows)
                for i in range(columns)
            ]
        )
        scene = np.full((self.height, self.width), 40.0 if bright_on_dark else 200.0, np.float32)
        for dot in dots:
            self._disc(scene, dot[None, :], dot_diameter_mm / 2, 230 if bright_on_dark else 30)
        return self._finish(scene), dots


@dataclass(frozen=True)
class Frame:
    image: np.ndarray
    timestamp: float  # time.monotonic() when the frame was exposed
    index: int


class SyntheticSource:
    """Frames of a scene whose robot pose comes from ``pose_of()`` (e.g. the simulated rig)."""

    def __init__(self, camera: SyntheticCamera, pose_of, target_of=None) -> None:
        self.camera, self.pose_of, self.target_of = camera, pose_of, target_of or (lambda: None)
        self.index = 0

    def latest(self, timeout: float = 0.0) -> Frame:
        """A frame of the scene as it is now (rendered on demand: never stale)."""
        pose = self.pose_of()
        image = self.camera.render(pose, self.target_of())
        self.index += 1
        return Frame(image, time.monotonic(), self.index)

    def close(self) -> None:
        """Nothing to release (every source has a close: the rig closes whichever it has)."""


@dataclass(frozen=True)
class WanderingRobot:
    """A robot that swims slowly round a circle in the camera's view: something for a dry run
    of the vision program to track (``lcn vision link --synthetic``)."""

    centre_mm: tuple[float, float] = (45.0, 35.0)
    radius_mm: float = 5.0
    period_s: float = 60.0

    def pose(self, t: float) -> tuple[float, float, float]:
        """(x mm, y mm, heading deg) at ``t`` seconds: heading along the circle."""
        phase = 2.0 * math.pi * t / self.period_s
        x = self.centre_mm[0] + self.radius_mm * math.cos(phase)
        y = self.centre_mm[1] + self.radius_mm * math.sin(phase)
        return x, y, math.degrees(phase)
