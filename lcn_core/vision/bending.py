"""The bending-strip tool (thesis Appendix B, section 5.1): the angle of an LCN strip fixed at its
base, frame by frame, the figures of its actuation and relaxation, and a photothermal model of it.

Angles are directed, counter-clockwise as seen in the image, from the fixed axis to the
base-to-tip axis, in 0-360 degrees and then unwrapped across frames (a bend past 180 degrees stays
continuous). ``axis_deg`` gives the fixed axis the same way (0 = image right, 90 = image up, the
thesis's vertical axis). A frame where no strip touches the base is marked not found and gets no
angle: it is never guessed.

The photothermal model and its fit are :mod:`lcn_core.vision.strip_model`'s.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from lcn_core.errors import ConfigError

if TYPE_CHECKING:  # the fit needs SciPy (a second to import); reading frames and CSVs does not
    from lcn_core.vision.strip_model import ModelFit

MIN_STRIP_PIXELS = 60
NEAR_BASE_PX = 12  # the strip must touch a disc of this radius around the base point
TIP_BAND_PX = 4.0  # pixels this close to the farthest one make the tip


IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"}


def read_frames(source: str | Path) -> tuple[Iterator[np.ndarray], float | None]:
    """The frames of a video file or of a folder of images (in name order), and the video's
    frame rate (None for images: give ``fps``)."""
    source = Path(source)
    if source.is_dir():
        files = sorted(p for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise ConfigError("video", f"{source} holds no images ({', '.join(sorted(IMAGE_SUFFIXES))})")
        return (cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) for p in files), None
    if not source.is_file():
        raise ConfigError("video", f"no file or folder {source}")
    capture = cv2.VideoCapture(str(source))
    ok, first = capture.read() if capture.isOpened() else (False, None)
    if not ok:
        capture.release()
        raise ConfigError("video", f"OpenCV cannot read {source} as a video")
    fps = capture.get(cv2.CAP_PROP_FPS) or None

    def frames() -> Iterator[np.ndarray]:
        frame = first
        try:
            while frame is not None:
                yield cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY) if frame.ndim == 3 else frame
                ok, frame = capture.read()
                frame = frame if ok else None
        finally:
            capture.release()

    return frames(), fps


# -- measuring --------------------------------------------------------------------------------
@dataclass
class AngleSeries:
    time_s: np.ndarray
    angle_deg: np.ndarray  # unwrapped; NaN where not found
    found: np.ndarray

    def write_csv(self, path: str | Path) -> Path:
        path = Path(path)
        with path.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["frame", "time_s", "angle_deg", "found"])
            for i, (t, a, f) in enumerate(zip(self.time_s, self.angle_deg, self.found, strict=True)):
                writer.writerow([i, f"{t:.4f}", "" if not f else f"{a:.3f}", int(bool(f))])
        return path

    @classmethod
    def read_csv(cls, path: str | Path) -> AngleSeries:
        """Streamed row by row into typed arrays (memory ~17 bytes a row, not a dict a row); a
        malformed row is a ConfigError naming its line."""
        from array import array

        times, angles, found = array("d"), array("d"), array("b")
        reader = None
        try:
            with Path(path).open(newline="") as handle:
                reader = csv.DictReader(handle)
                for row in reader:
                    seen = row.get("found", "1") not in ("0", "", "false") and row["angle_deg"] != ""
                    times.append(float(row["time_s"]))
                    angles.append(float(row["angle_deg"]) if seen else math.nan)
                    found.append(seen)
        except (OSError, KeyError, ValueError, TypeError, csv.Error) as error:
            line = reader.line_num if reader is not None else 0
            raise ConfigError(
                "csv", f"{path}: line {line}: needs columns time_s, angle_deg (and found): {error}"
            ) from None
        return cls(np.array(times, dtype=float), np.array(angles, dtype=float), np.array(found, dtype=bool))


def strip_angle(frame: np.ndarray, base: tuple[float, float], axis_deg: float) -> float | None:
    """The base-to-tip angle in one grey frame (0-360), or None when no strip touches the base
    or the strip runs out of the picture (its tip is not seen)."""
    height, width = frame.shape[:2]
    if not (0 <= base[0] < width and 0 <= base[1] < height):
        raise ConfigError("base", f"must lie inside the {width} x {height} frame; got {base}")
    blurred = cv2.GaussianBlur(frame, (5, 5), 0)
    _, mask = cv2.threshold(blurred, 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    _, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    near = np.zeros_like(mask)
    cv2.circle(near, (round(base[0]), round(base[1])), NEAR_BASE_PX, 255, -1)
    touching = np.unique(labels[(near > 0) & (labels > 0)])
    touching = [k for k in touching if stats[k, cv2.CC_STAT_AREA] >= MIN_STRIP_PIXELS]
    if not touching or stats[0, cv2.CC_STAT_AREA] < 0.2 * mask.size:  # no strip, or no background
        return None
    strip = max(touching, key=lambda k: stats[k, cv2.CC_STAT_AREA])
    x0, y0 = stats[strip, cv2.CC_STAT_LEFT], stats[strip, cv2.CC_STAT_TOP]
    x1, y1 = x0 + stats[strip, cv2.CC_STAT_WIDTH], y0 + stats[strip, cv2.CC_STAT_HEIGHT]
    if x0 == 0 or y0 == 0 or x1 == width or y1 == height:
        return None  # the strip runs out of the picture: its tip is not seen
    ys, xs = np.nonzero(labels == strip)
    distance = np.hypot(xs - base[0], ys - base[1])
    if distance.max() < 3 * NEAR_BASE_PX:
        return None  # only a blob at the base: no strip to measure
    tip = distance >= distance.max() - TIP_BAND_PX
    dx, dy = xs[tip].mean() - base[0], ys[tip].mean() - base[1]
    return (math.degrees(math.atan2(-dy, dx)) - axis_deg) % 360.0


def measure_angles(
    frames: Iterable[np.ndarray], base: tuple[float, float], axis_deg: float, fps: float
) -> AngleSeries:
    if not (fps > 0 and math.isfinite(fps)):
        raise ConfigError("fps", f"must be > 0; got {fps}")
    raw = [strip_angle(f, base, axis_deg) for f in frames]
    if not raw:
        raise ConfigError("video", "it has no frames")
    found = np.array([a is not None for a in raw])
    angles = np.full(len(raw), np.nan)
    if found.any():
        unwrapped = np.degrees(np.unwrap(np.radians([a for a in raw if a is not None])))
        if unwrapped[0] >= 180.0:  # a strip that starts near its axis reads about 0, not 360
            unwrapped -= 360.0
        angles[found] = unwrapped
    return AngleSeries(np.arange(len(raw)) / fps, angles, found)


# -- analysis ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class BendFigures:
    light_on_s: float
    light_off_s: float
    start_deg: float
    total_bend_deg: float
    lit_rate_deg_s: float  # average angular velocity while lit, until saturated
    relax_rate_deg_s: float  # average while relaxing, until back within 5 degrees
    time_to_saturate_s: float  # light on -> within 5 % of the full bend
    time_to_relax_s: float | None  # light off -> within 5 degrees of the start (None: never)

    def to_dict(self) -> dict:
        return asdict(self)


def _valid(series: AngleSeries, minimum: int = 10) -> tuple[np.ndarray, np.ndarray]:
    t, a = series.time_s[series.found], series.angle_deg[series.found]
    if len(t) < minimum:
        raise ConfigError("series", f"needs at least {minimum} frames with the strip found; has {len(t)}")
    return t, a


def analyse(
    series: AngleSeries, light_on_s: float | None = None, light_off_s: float | None = None
) -> BendFigures:
    """The figures of one actuation: light on and off are given, or found from the curve (the
    bend starting, and the bend leaving its peak)."""
    t, a = _valid(series)
    start = float(np.median(a[: max(3, min(10, len(a) // 20))]))
    # frame-to-frame jitter, robust to the bend itself (which moves only a few frames' worth)
    noise = max(1.0, 3.0 * 1.4826 * float(np.median(np.abs(np.diff(a)))) / math.sqrt(2.0))
    bend = a - start
    peak_index = int(np.argmax(np.abs(bend)))
    sign = 1.0 if bend[peak_index] >= 0 else -1.0
    bend, total = bend * sign, abs(float(bend[peak_index]))
    if total < 5.0:
        raise ConfigError("series", f"the strip bends only {total:.1f} degrees: nothing to analyse")
    if light_on_s is None:
        moved = np.nonzero(bend > noise)[0]
        first = int(moved[0])
        # back to where the departure began: the last frame before it still within the noise
        light_on_s = float(t[max(0, first - 1)])
    if light_off_s is None:
        high = np.nonzero(bend >= total - noise)[0]
        light_off_s = float(t[int(high[-1])])
    if not light_on_s < light_off_s:
        raise ConfigError(
            "light_off_s", f"must come after light on ({light_on_s:g} s); got {light_off_s:g} s"
        )
    lit = (t >= light_on_s) & (t <= light_off_s)
    saturated = np.nonzero(lit & (bend >= 0.95 * total))[0]
    t_sat = float(t[saturated[0]]) if len(saturated) else light_off_s
    lit_rate = float(np.interp(t_sat, t, bend)) / max(t_sat - light_on_s, 1e-9)
    off_bend = float(np.interp(light_off_s, t, bend))
    back = np.nonzero((t > light_off_s) & (bend <= 5.0))[0]
    t_back = float(t[back[0]]) if len(back) else None
    relax_end = t_back if t_back is not None else float(t[-1])
    relax_rate = (off_bend - float(np.interp(relax_end, t, bend))) / max(relax_end - light_off_s, 1e-9)
    return BendFigures(
        light_on_s=light_on_s,
        light_off_s=light_off_s,
        start_deg=start,
        total_bend_deg=total,
        lit_rate_deg_s=lit_rate,
        relax_rate_deg_s=relax_rate,
        time_to_saturate_s=t_sat - light_on_s,
        time_to_relax_s=None if t_back is None else t_back - light_off_s,
    )


# -- the plot ---------------------------------------------------------------------------------
def plot_png(
    series: AngleSeries,
    path: str | Path,
    figures: BendFigures | None = None,
    fit: ModelFit | None = None,
    size: tuple[int, int] = (900, 500),
) -> Path:
    """Angle against time (dots where found, gaps where not), the light period shaded, and the
    model's curve when fitted: a PNG drawn with OpenCV (no plotting library needed)."""
    width, height = size
    left, right, top, bottom = 70, 20, 20, 50
    image = np.full((height, width, 3), 255, np.uint8)
    t = series.time_s
    shown = series.angle_deg[series.found]
    low, high = (float(np.min(shown)), float(np.max(shown))) if len(shown) else (0.0, 1.0)
    low, high = low - 0.05 * (high - low + 1), high + 0.05 * (high - low + 1)
    t_max = float(t[-1]) if len(t) and t[-1] > 0 else 1.0

    def px(time_s: float, angle: float) -> tuple[int, int]:
        x = left + (width - left - right) * time_s / t_max
        y = top + (height - top - bottom) * (high - angle) / (high - low)
        return round(x), round(y)

    if figures is not None:
        cv2.rectangle(image, px(figures.light_on_s, high), px(figures.light_off_s, low), (210, 235, 255), -1)
    cv2.rectangle(image, (left, top), (width - right, height - bottom), (90, 90, 90), 1)
    for k in range(6):
        angle = low + (high - low) * k / 5
        cv2.putText(
            image, f"{angle:.0f}", (8, px(0, angle)[1] + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (60, 60, 60), 1
        )
        time_s = t_max * k / 5
        cv2.putText(
            image,
            f"{time_s:.1f}",
            (px(time_s, low)[0] - 12, height - bottom + 18),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (60, 60, 60),
            1,
        )
    cv2.putText(
        image, "time (s)", (width // 2 - 30, height - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1
    )
    cv2.putText(image, "angle (deg)", (left + 6, top + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    if fit is not None:
        curve = fit.model.angle(t, fit.schedule)
        points = np.array([px(a, b) for a, b in zip(t, curve, strict=True)], np.int32)
        cv2.polylines(image, [points], False, (40, 40, 220), 2, cv2.LINE_AA)
    for time_s, angle, ok in zip(t, series.angle_deg, series.found, strict=True):
        if ok:
            cv2.circle(image, px(time_s, angle), 2, (200, 90, 20), -1, cv2.LINE_AA)
        else:
            cv2.drawMarker(image, px(time_s, low), (0, 0, 200), cv2.MARKER_TILTED_CROSS, 6, 1)
    path = Path(path)
    if not cv2.imwrite(str(path), image):
        raise ConfigError("plot", f"cannot write {path}")
    return path
