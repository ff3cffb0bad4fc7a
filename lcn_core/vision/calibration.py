"""Camera calibration from the dot grid: lens distortion, then pixels <-> workspace mm.

The grid (9.3053 mm pitch) is found with OpenCV's circle-grid detector, tuned for large dots and
tried both dark-on-bright and bright-on-dark. ``cv2.calibrateCamera`` then estimates the radial
distortion and the plate's pose with the focal length held at a guess: for one fronto-parallel
camera above a plane only the product of the two is observable, so fixing one loses nothing.
The map from undistorted pixels to mm is a homography fitted to the grid, placed at the chosen
origin and axes. The reprojection error (px) is reported; calibrations save and load as JSON.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from lcn_core.errors import ConfigError
from lcn_core.workspace import GRID_PITCH_MM


class CalibrationError(ConfigError):
    pass


def blob_detector(
    min_area: float = 30, max_area: float = 200_000, dark: bool = True
) -> cv2.SimpleBlobDetector:
    params = cv2.SimpleBlobDetector_Params()
    params.filterByArea, params.minArea, params.maxArea = True, min_area, max_area
    params.filterByColor, params.blobColor = True, 0 if dark else 255
    params.filterByCircularity, params.minCircularity = True, 0.6
    params.filterByConvexity, params.filterByInertia = False, False
    params.minThreshold, params.maxThreshold, params.thresholdStep = 20, 235, 10
    return cv2.SimpleBlobDetector_create(params)


def detect_grid(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray:
    """Dot centres (N x 2 px), row by row from the top-left, or a CalibrationError."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    for dark in (True, False):
        found, centres = cv2.findCirclesGrid(
            gray, pattern, flags=cv2.CALIB_CB_SYMMETRIC_GRID, blobDetector=blob_detector(dark=dark)
        )
        if found:
            return centres.reshape(-1, 2)
    raise CalibrationError("image", f"no {pattern[0]} x {pattern[1]} dot grid found (dark or bright dots)")


@dataclass(frozen=True)
class Calibration:
    image_size: tuple[int, int]
    camera_matrix: tuple[tuple[float, ...], ...]
    distortion: tuple[float, ...]
    homography: tuple[tuple[float, ...], ...]  # undistorted px -> mm
    reprojection_error_px: float

    # -- mapping ------------------------------------------------------------------------------
    def undistort_points(self, pixels: np.ndarray) -> np.ndarray:
        points = np.asarray(pixels, np.float64).reshape(-1, 1, 2)
        k = np.asarray(self.camera_matrix)
        return cv2.undistortPoints(points, k, np.asarray(self.distortion), P=k).reshape(-1, 2)

    def px_to_mm(self, pixels: np.ndarray) -> np.ndarray:
        ideal = self.undistort_points(pixels).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(ideal, np.asarray(self.homography)).reshape(-1, 2)

    def mm_to_px(self, points_mm: np.ndarray) -> np.ndarray:
        mm = np.asarray(points_mm, np.float64).reshape(-1, 1, 2)
        ideal = cv2.perspectiveTransform(mm, np.linalg.inv(np.asarray(self.homography))).reshape(-1, 2)
        k = np.asarray(self.camera_matrix)
        normalized = (ideal - k[:2, 2]) / np.array([k[0, 0], k[1, 1]])
        k1, k2 = self.distortion[0], self.distortion[1]
        r2 = (normalized**2).sum(axis=1, keepdims=True)
        return k[:2, 2] + normalized * (1 + k1 * r2 + k2 * r2 * r2) * np.array([k[0, 0], k[1, 1]])

    def px_per_mm(self) -> float:
        centre = np.array([[self.image_size[0] / 2, self.image_size[1] / 2]])
        a, b = self.px_to_mm(np.vstack([centre, centre + np.array([10.0, 0.0])]))
        return 10.0 / float(np.linalg.norm(b - a))

    # -- files --------------------------------------------------------------------------------
    def to_json(self) -> str:
        return json.dumps({"format": "lcn-calibration", "version": 1, **self.__dict__}, indent=2)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(self.to_json())
        return path

    @classmethod
    def load(cls, path: str | Path) -> Calibration:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError) as error:
            raise CalibrationError("calibration", f"cannot read {path}: {error}") from None
        if data.pop("format", None) != "lcn-calibration" or data.pop("version", None) != 1:
            raise CalibrationError("calibration", f"{path} is not an lcn-lab calibration file")
        return cls(
            image_size=tuple(data["image_size"]),
            camera_matrix=tuple(map(tuple, data["camera_matrix"])),
            distortion=tuple(data["distortion"]),
            homography=tuple(map(tuple, data["homography"])),
            reprojection_error_px=data["reprojection_error_px"],
        )


def calibrate(
    images: list[np.ndarray],
    pattern: tuple[int, int] = (6, 5),
    pitch_mm: float = GRID_PITCH_MM,
    origin_mm: tuple[float, float] = (0.0, 0.0),
    first_dot_mm: tuple[float, float] | None = None,
    y_up: bool = True,
    focal_guess_px: float | None = None,
) -> Calibration:
    """Calibrate from one or more views of the grid.

    Workspace axes: x along the grid's rows (left to right in the image), y up the image when
    ``y_up``; the top-left dot sits at ``first_dot_mm`` (default: ``origin_mm`` plus the grid's
    own extent, so that ``origin_mm`` is the bottom-left dot).
    """
    if not images:
        raise CalibrationError("images", "give at least one image of the dot grid")
    columns, rows = pattern
    height, width = images[0].shape[:2]
    grid_xy = np.array(
        [(i * pitch_mm, j * pitch_mm) for j in range(rows) for i in range(columns)], np.float32
    )
    object_points = np.column_stack([grid_xy, np.zeros(len(grid_xy), np.float32)])
    detections = [detect_grid(image, pattern).astype(np.float32) for image in images]
    focal = focal_guess_px or float(width)
    k_guess = np.array([[focal, 0, width / 2], [0, focal, height / 2], [0, 0, 1]], np.float64)
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS
        | cv2.CALIB_FIX_FOCAL_LENGTH
        | cv2.CALIB_FIX_PRINCIPAL_POINT
        | cv2.CALIB_FIX_ASPECT_RATIO
        | cv2.CALIB_ZERO_TANGENT_DIST
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
    )
    rms, k, dist, _, _ = cv2.calibrateCamera(
        [object_points] * len(images), detections, (width, height), k_guess, np.zeros(5), flags=flags
    )
    if first_dot_mm is None:
        first_dot_mm = (origin_mm[0], origin_mm[1] + (rows - 1) * pitch_mm if y_up else origin_mm[1])
    sign = -1.0 if y_up else 1.0
    grid_mm = np.column_stack([first_dot_mm[0] + grid_xy[:, 0], first_dot_mm[1] + sign * grid_xy[:, 1]])
    calibration = Calibration(
        (width, height),
        tuple(map(tuple, k)),
        tuple(dist.ravel()),
        ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
        float(rms),
    )
    ideal = calibration.undistort_points(detections[0])
    homography, _ = cv2.findHomography(ideal, grid_mm, 0)
    return Calibration(
        calibration.image_size,
        calibration.camera_matrix,
        calibration.distortion,
        tuple(map(tuple, homography)),
        float(rms),
    )
