"""Camera calibration from the dot grid: lens distortion, then pixels <-> workspace mm.

The grid (9.3053 mm pitch) is found with OpenCV's circle-grid detector, tuned for large dots and
tried both dark-on-bright and bright-on-dark. Each view's plane-to-image homography and one
radial distortion about the image centre are then fitted jointly to the dot centres
(docs/vision.md, "Calibration"). A camera that is not exactly overhead is a homography like any
other, so a tilt is never mistaken for lens distortion, and no focal length is guessed (holding
it at a guess was what made a small tilt look like distortion before). The map from undistorted
pixels to mm is the first view's homography, inverted. The reprojection error (px), the worst
dot's pixel-to-mm error and, where the views cannot separate distortion from perspective, a
warning are reported; calibrations save and load as JSON.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import cv2
import numpy as np
from scipy import optimize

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
    worst_grid_error_mm: float | None = None  # the worst dot's px -> mm error on the first view
    warnings: tuple[str, ...] = ()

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
        return json.dumps({"format": "lcn-calibration", "version": 1, **asdict(self)}, indent=2)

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
            worst_grid_error_mm=data.get("worst_grid_error_mm"),  # absent in older files
            warnings=tuple(data.get("warnings", ())),
        )


def _distort(ideal: np.ndarray, centre: np.ndarray, scale: float, k1: float, k2: float) -> np.ndarray:
    """OpenCV's radial model about the image centre, radii in units of ``scale`` px."""
    offset = (ideal - centre) / scale
    r2 = (offset**2).sum(axis=1, keepdims=True)
    return centre + offset * (1.0 + k1 * r2 + k2 * r2 * r2) * scale


def _project(h: np.ndarray, mm: np.ndarray) -> np.ndarray:
    """A plane-to-image homography (its 8 free entries, h33 = 1) applied to points in mm."""
    m = np.append(h, 1.0).reshape(3, 3)
    p = np.column_stack([mm, np.ones(len(mm))]) @ m.T
    return p[:, :2] / p[:, 2:3]


def calibrate(
    images: list[np.ndarray],
    pattern: tuple[int, int] = (6, 5),
    pitch_mm: float = GRID_PITCH_MM,
    origin_mm: tuple[float, float] = (0.0, 0.0),
    first_dot_mm: tuple[float, float] | None = None,
    y_up: bool = True,
    radial_terms: int = 1,
) -> Calibration:
    """Calibrate from one or more views of the grid.

    Each view's plane-to-image homography (any tilt of the camera: 8 parameters) is fitted jointly
    with one radial distortion shared by the views (``radial_terms``: k1, or k1 and k2), about
    the image centre, by least squares on the dot centres; no focal length is assumed. The first
    view's plane is the workspace. Workspace axes: x along the grid's rows (left to right in the
    image), y up the image when ``y_up``; the top-left dot sits at ``first_dot_mm`` (default:
    ``origin_mm`` plus the grid's own extent, so that ``origin_mm`` is the bottom-left dot).
    """
    if not images:
        raise CalibrationError("images", "give at least one image of the dot grid")
    if radial_terms not in (1, 2):
        raise CalibrationError("radial_terms", f"must be 1 (k1) or 2 (k1, k2); got {radial_terms!r}")
    columns, rows = pattern
    height, width = images[0].shape[:2]
    grid_xy = np.array([(i * pitch_mm, j * pitch_mm) for j in range(rows) for i in range(columns)])
    if first_dot_mm is None:
        first_dot_mm = (origin_mm[0], origin_mm[1] + (rows - 1) * pitch_mm if y_up else origin_mm[1])
    sign = -1.0 if y_up else 1.0
    grid_mm = np.column_stack([first_dot_mm[0] + grid_xy[:, 0], first_dot_mm[1] + sign * grid_xy[:, 1]])
    detections = [detect_grid(image, pattern).astype(np.float64) for image in images]
    centre, scale = np.array([width / 2.0, height / 2.0]), float(max(width, height))

    starts = []
    for found in detections:
        h, _ = cv2.findHomography(grid_mm, found, 0)
        starts.append((h / h[2, 2]).ravel()[:8])
    x0 = np.concatenate([np.zeros(radial_terms), *starts])

    def residuals(x: np.ndarray) -> np.ndarray:
        k1, k2 = x[0], (x[1] if radial_terms == 2 else 0.0)
        out = []
        for view, found in enumerate(detections):
            h = x[radial_terms + 8 * view : radial_terms + 8 * (view + 1)]
            out.append((_distort(_project(h, grid_mm), centre, scale, k1, k2) - found).ravel())
        return np.concatenate(out)

    fit = optimize.least_squares(residuals, x0, x_scale="jac", method="lm")
    k1, k2 = float(fit.x[0]), float(fit.x[1]) if radial_terms == 2 else 0.0
    points = sum(len(d) for d in detections)
    rms = float(np.sqrt(np.sum(fit.fun**2) / points))
    warnings = _separation_warnings(fit, points, radial_terms, centre, scale, (width, height))
    to_image = np.append(fit.x[radial_terms : radial_terms + 8], 1.0).reshape(3, 3)
    homography = np.linalg.inv(to_image)
    calibration = Calibration(
        (width, height),
        ((scale, 0.0, centre[0]), (0.0, scale, centre[1]), (0.0, 0.0, 1.0)),
        (k1, k2, 0.0, 0.0, 0.0),
        tuple(map(tuple, homography / homography[2, 2])),
        rms,
    )
    worst = float(np.linalg.norm(calibration.px_to_mm(detections[0]) - grid_mm, axis=1).max())
    return replace(calibration, worst_grid_error_mm=worst, warnings=tuple(warnings))


DISTORTION_UNCERTAIN_PX = 0.5  # the distortion's 1-sd effect at the frame's corner that calls for more views


def _separation_warnings(fit, points: int, radial_terms: int, centre, scale, size) -> list[str]:
    """Whether the views separate distortion from perspective: the distortion's standard error
    (the residuals' variance times (J^T J)^-1) as pixels at the frame's corner."""
    dof = max(1, 2 * points - len(fit.x))
    variance = float(np.sum(fit.fun**2)) / dof
    try:
        covariance = np.linalg.inv(fit.jac.T @ fit.jac) * variance
    except np.linalg.LinAlgError:
        return ["the views cannot separate lens distortion from perspective (a singular fit): add views"]
    corner = float(np.hypot(*size) / 2.0) / scale  # the corner's radius in the distortion's units
    effect = scale * corner * np.sqrt(max(covariance[0, 0], 0.0)) * corner**2
    if radial_terms == 2:
        effect = max(effect, scale * corner * np.sqrt(max(covariance[1, 1], 0.0)) * corner**4)
    if effect > DISTORTION_UNCERTAIN_PX:
        return [
            f"the views cannot separate lens distortion from perspective: the distortion is uncertain by "
            f"{effect:.1f} px at the frame's corners; add views with the grid nearer the corners"
        ]
    return []
