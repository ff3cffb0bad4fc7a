"""The tracking pipeline: frame -> robot pose in mm, with scores and a PASS/FAIL verdict.

Steps, as in the thesis's vision state machine (acquire, Vision Assistant, detect in ROI1, ROI2
around the body, match the legs, overlay), done rotation-aware:

1. **preprocess** (configurable): lookup table (gamma), smoothing, threshold for the dark robot,
   dilation;
2. **detect** the robot in the search region: the connected component whose area is nearest the
   expected body area. In tracking mode the region is a box around the last pose; if the robot is
   not there the whole frame is searched;
3. **legs** in a second region around the body: the three darkest pads, found by a second
   threshold, ordered along the body's lateral axis (left, middle, right). This is rotation
   invariant, where plain template matching loses its score past about 15 degrees;
4. **angle** from the left-to-right pad line, its 180-degree ambiguity settled by the body's
   elongation towards the nose (third moment along the body axis);
5. **score**: the overlap (IoU) of the body outline drawn at the found pose with the detected
   blob, and the pad count; PASS needs both. A FAIL carries no pose.

Everything is measured in pixels and mapped to mm through the :class:`Calibration`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from lcn_core.errors import CameraFault
from lcn_core.vision.calibration import Calibration
from lcn_core.vision.synthetic import RobotShape
from lcn_core.workspace import RobotPose


@dataclass(frozen=True)
class TrackerConfig:
    gamma: float = 1.0  # lookup table: out = 255 * (in/255) ** gamma
    blur: int = 3  # Gaussian smoothing kernel (odd; 0 or 1: none)
    body_threshold: int = 120  # darker than this is robot
    pad_threshold: int = 48  # darker than this is a leg pad
    dilate: int = 0  # dilation iterations of the robot mask
    track_margin_mm: float = 6.0  # half-size of the tracking-mode search box
    min_score: float = 0.6
    target_threshold: int = 235  # brighter than this is the target marker


@dataclass(frozen=True)
class TrackResult:
    verdict: str  # "PASS" or "FAIL"
    pose: RobotPose | None  # None unless PASS
    reason: str
    score: float
    mode: str  # "track" or "full"
    search_px: tuple[int, int, int, int]  # x, y, w, h of the region searched
    body_px: tuple[int, int, int, int] | None
    legs_px: list[tuple[float, float]] = field(default_factory=list)
    elapsed_ms: float = 0.0


class Tracker:
    """Holds the calibration, the robot's shape and the last pose (for tracking mode)."""

    def __init__(
        self, calibration: Calibration, shape: RobotShape | None = None, config: TrackerConfig | None = None
    ):
        self.calibration = calibration
        self.shape = shape or RobotShape()
        self.config = config or TrackerConfig()
        self.px_per_mm = calibration.px_per_mm()
        self.last: RobotPose | None = None
        outline = self.shape.outline(0, 0, 0)
        self.body_area_px = cv2.contourArea(outline.astype(np.float32)) * self.px_per_mm**2
        gamma = self.config.gamma
        self._lut = np.clip(255 * (np.arange(256) / 255.0) ** gamma, 0, 255).astype(np.uint8)

    # -- steps ----------------------------------------------------------------------------------
    def preprocess(self, image: np.ndarray) -> np.ndarray:
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if self.config.gamma != 1.0:
            gray = cv2.LUT(gray, self._lut)
        if self.config.blur > 1:
            gray = cv2.GaussianBlur(gray, (self.config.blur, self.config.blur), 0)
        return gray

    def _search_region(self, shape: tuple[int, int]) -> tuple[int, int, int, int] | None:
        if self.last is None:
            return None
        u, v = self.calibration.mm_to_px(np.array([self.last.middle]))[0]
        half = self.config.track_margin_mm * self.px_per_mm
        x0, y0 = max(0, int(u - half)), max(0, int(v - half))
        x1, y1 = min(shape[1], int(u + half)), min(shape[0], int(v + half))
        if x1 - x0 < 8 or y1 - y0 < 8:
            return None
        return x0, y0, x1 - x0, y1 - y0

    def track(self, image: np.ndarray, timestamp: float | None = None) -> TrackResult:
        """One frame. Tracking mode around the last pose, the whole frame when that fails."""
        started = time.perf_counter()
        timestamp = time.time() if timestamp is None else timestamp
        region = self._search_region(image.shape[:2])
        result = None
        if region is not None:
            result = self._find(image, region, "track", timestamp)
        if result is None or result.verdict != "PASS":
            full = (0, 0, image.shape[1], image.shape[0])
            result = self._find(image, full, "full", timestamp)
        self.last = result.pose if result.verdict == "PASS" else None
        elapsed = (time.perf_counter() - started) * 1000
        return TrackResult(**{**result.__dict__, "elapsed_ms": elapsed})

    def _fail(self, reason: str, mode: str, region, score: float = 0.0, body=None) -> TrackResult:
        return TrackResult("FAIL", None, reason, score, mode, region, body)

    def _find(
        self, gray: np.ndarray, region: tuple[int, int, int, int], mode: str, timestamp: float
    ) -> TrackResult:
        x0, y0, w, h = region
        roi = self.preprocess(gray[y0 : y0 + h, x0 : x0 + w])  # only the region: tracking mode stays cheap
        mask = (roi < self.config.body_threshold).astype(np.uint8)
        if self.config.dilate:
            mask = cv2.dilate(mask, np.ones((3, 3), np.uint8), iterations=self.config.dilate)
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if count <= 1:
            return self._fail("no robot in the search region", mode, region)
        areas = stats[1:, cv2.CC_STAT_AREA].astype(float)
        plausible = np.flatnonzero((areas > 0.4 * self.body_area_px) & (areas < 2.5 * self.body_area_px))
        if plausible.size == 0:
            return self._fail("no blob of the robot's size", mode, region)
        best = plausible[np.argmin(np.abs(np.log(areas[plausible] / self.body_area_px)))] + 1
        bx, by, bw, bh = (int(v) for v in stats[best, :4])
        if mode == "track" and (bx == 0 or by == 0 or bx + bw >= w or by + bh >= h):
            # cut by the search region's edge (the robot jumped: it was placed by hand, or
            # frames were missed): a part of the body reads as a wrong pose; look at the whole frame
            return self._fail("the robot crosses the search region's edge", mode, region)
        pad = max(2, int(0.3 * self.px_per_mm))
        ax0, ay0 = max(0, bx - pad), max(0, by - pad)
        ax1, ay1 = min(w, bx + bw + pad), min(h, by + bh + pad)
        body_mask = (labels[ay0:ay1, ax0:ax1] == best).astype(np.uint8)
        body_box = (x0 + ax0, y0 + ay0, ax1 - ax0, ay1 - ay0)

        # legs: the darkest pads inside the body's box
        patch = roi[ay0:ay1, ax0:ax1]
        pads_mask = ((patch < self.config.pad_threshold) & (body_mask > 0)).astype(np.uint8)
        n, _, pad_stats, pad_centres = cv2.connectedComponentsWithStats(pads_mask, connectivity=8)
        pad_area = math.pi * (self.shape.pad_radius * self.px_per_mm) ** 2
        centres = [
            pad_centres[i]
            for i in range(1, n)
            if 0.25 * pad_area < pad_stats[i, cv2.CC_STAT_AREA] < 3 * pad_area
        ]
        if len(centres) != 3:
            return self._fail(f"found {len(centres)} leg pads, not 3", mode, region, 0.0, body_box)
        offset = np.array([x0 + ax0, y0 + ay0], float)
        legs_px = np.array(centres, float) + offset
        legs_mm = self.calibration.px_to_mm(legs_px)

        # order along the lateral axis: the two farthest apart are the outer legs
        pairs = [(0, 1), (0, 2), (1, 2)]
        i, j = max(pairs, key=lambda p: np.linalg.norm(legs_mm[p[0]] - legs_mm[p[1]]))
        middle = 3 - i - j
        lateral = legs_mm[j] - legs_mm[i]
        angle = math.degrees(math.atan2(lateral[1], lateral[0]))  # i -> j taken as left -> right
        heading = np.array([-math.sin(math.radians(angle)), math.cos(math.radians(angle))])
        if self._nose_skew(body_mask, offset, heading) < 0:  # the pad line was read backwards
            i, j, angle = j, i, angle + 180.0
        angle = (angle + 180.0) % 360.0 - 180.0
        centre = legs_mm[middle]
        score = self._overlap(body_mask, offset, centre, angle)
        if score < self.config.min_score:
            return self._fail(
                f"shape score {score:.2f} below {self.config.min_score}", mode, region, score, body_box
            )
        pose = RobotPose(
            left=tuple(map(float, legs_mm[i])),
            middle=tuple(map(float, centre)),
            right=tuple(map(float, legs_mm[j])),
            angle_deg=float(angle),
            target=self._target(gray, mode),
            timestamp=timestamp,
            score=float(score),
        )
        legs_order = [tuple(map(float, legs_px[k])) for k in (i, middle, j)]
        return TrackResult("PASS", pose, "ok", float(score), mode, region, body_box, legs_order)

    def _nose_skew(self, body_mask: np.ndarray, offset: np.ndarray, heading: np.ndarray) -> float:
        """The body's third moment along ``heading`` (the pad line's normal, mm frame): positive
        when the heavier-tailed end, the nose's triangle, lies ahead. Measured along the pad
        line's normal, not the blob's principal axis: the body is nearly as wide as it is long,
        so its principal axis is often the lateral one, along which the skew is noise (a heading
        read 180 degrees off in 2 % of frames, and a fire on the opposite leg)."""
        ys, xs = np.nonzero(body_mask)
        if xs.size < 10:
            return 0.0
        points = self.calibration.px_to_mm(np.column_stack([xs, ys]) + offset)
        along = (points - points.mean(axis=0)) @ heading
        return float(np.mean(along**3))

    def _overlap(self, body_mask: np.ndarray, offset: np.ndarray, centre: np.ndarray, angle: float) -> float:
        outline_px = self.calibration.mm_to_px(self.shape.outline(centre[0], centre[1], angle)) - offset
        drawn = np.zeros_like(body_mask)
        cv2.fillPoly(drawn, [np.round(outline_px * 16).astype(np.int32)], 1, shift=4)
        union = np.count_nonzero(drawn | body_mask)
        return np.count_nonzero(drawn & body_mask) / union if union else 0.0

    def _target(self, gray: np.ndarray, mode: str) -> tuple[float, float] | None:
        """The target marker: the brightest blob above ``target_threshold`` (None when absent).
        In tracking mode it is looked for around where it was last seen first."""
        if mode == "track" and self.last is not None and self.last.target is not None:
            u, v = (int(c) for c in self.calibration.mm_to_px(np.array([self.last.target]))[0])
            found = self._target_near(gray, u, v)
            if found is not None:
                return found
        small = gray[::4, ::4]
        _, peak, _, where = cv2.minMaxLoc(small)
        if peak < self.config.target_threshold:
            return None
        return self._target_near(gray, where[0] * 4, where[1] * 4)

    def _target_near(self, gray: np.ndarray, u: int, v: int) -> tuple[float, float] | None:
        half = int(self.px_per_mm * 1.5)
        patch = gray[max(0, v - half) : v + half, max(0, u - half) : u + half]
        moments = cv2.moments((patch >= self.config.target_threshold).astype(np.uint8), binaryImage=True)
        if moments["m00"] == 0:
            return None
        centre = np.array(
            [
                [
                    max(0, u - half) + moments["m10"] / moments["m00"],
                    max(0, v - half) + moments["m01"] / moments["m00"],
                ]
            ]
        )
        return tuple(map(float, self.calibration.px_to_mm(centre)[0]))


def overlay(image: np.ndarray, result: TrackResult) -> np.ndarray:
    """The operator's view: search region, body box, legs (L, M, R) and the verdict with its score."""
    view = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image.copy()
    x, y, w, h = result.search_px
    cv2.rectangle(view, (x, y), (x + w - 1, y + h - 1), (255, 160, 0), 2)
    if result.body_px is not None:
        bx, by, bw, bh = result.body_px
        cv2.rectangle(view, (bx, by), (bx + bw, by + bh), (0, 200, 255), 1)
    for label, (u, v) in zip("LMR", result.legs_px, strict=False):
        cv2.circle(view, (round(u), round(v)), 6, (0, 255, 0), 1)
        cv2.putText(view, label, (round(u) + 6, round(v) - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 255, 0), 1)
    colour = (0, 200, 0) if result.verdict == "PASS" else (0, 0, 255)
    text = (
        f"{result.verdict} {result.mode} score {result.score:.2f} {result.elapsed_ms:.1f} ms  {result.reason}"
    )
    cv2.putText(view, text, (10, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.8, colour, 2)
    return view


def tracked_pose_source(source: object, tracker: Tracker, timeout_s: float = 1.0):
    """A rig's pose source from a frame source and the tracker: the newest frame's pose, or
    None on a FAIL. The pose is stamped with its frame's exposure time (wall clock), so the closed
    loop can refuse a stale one."""

    def pose() -> RobotPose | None:
        try:
            frame = source.latest(timeout_s)
        except TimeoutError:
            raise CameraFault(f"the camera gave no frame within {timeout_s:g} s") from None
        except EOFError:
            raise CameraFault("the camera's stream ended") from None
        exposed = time.time() - (time.monotonic() - frame.timestamp)
        return tracker.track(frame.image, timestamp=exposed).pose

    return pose


def synthetic_tracker(camera) -> Tracker:
    """A tracker for a :class:`~lcn_core.vision.synthetic.SyntheticCamera`, calibrated on the
    camera's own dot grid (the twin's camera and ``lcn vision link --synthetic``)."""
    from lcn_core.vision.calibration import calibrate

    grid, dots = camera.render_grid()
    return Tracker(calibrate([grid], origin_mm=tuple(dots[-6])), shape=camera.shape)
