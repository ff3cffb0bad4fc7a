"""Synthetic bending strips with a known angle: frames, videos and the thesis's own curve, the
ground truth the bending tool (:mod:`lcn_core.vision.bending`) is tested and benchmarked on, and
the screenshots' demo data. The analysis itself never uses them."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from lcn_core.errors import ConfigError

STRIP_LEVEL, BACKGROUND_LEVEL = 40, 215


@dataclass(frozen=True)
class StripGeometry:
    base: tuple[float, float] = (240.0, 240.0)
    axis_deg: float = 90.0
    length_px: float = 200.0
    width_px: float = 12.0
    sag: float = 0.15  # the arc's sagitta over its chord: a gently curved strip


def direction(angle_deg: float) -> np.ndarray:
    """A unit vector in image pixels (y down) for a counter-clockwise-on-screen angle."""
    r = math.radians(angle_deg)
    return np.array([math.cos(r), -math.sin(r)])


def strip_points(angle_deg: float, geometry: StripGeometry, count: int = 48) -> np.ndarray:
    """The strip's centre line, an arc whose chord leaves the base at ``angle_deg`` from the axis."""
    chord = direction(geometry.axis_deg + angle_deg)
    normal = np.array([-chord[1], chord[0]])
    s = np.linspace(0.0, 1.0, count)
    bulge = 4.0 * geometry.sag * s * (1.0 - s)  # a parabola through base and tip
    chord_length = geometry.length_px / (1.0 + 8.0 / 3.0 * geometry.sag**2)  # keep the arc length
    local = np.outer(s, chord) + np.outer(bulge, normal)
    return np.asarray(geometry.base) + chord_length * local


def render_strip(
    angle_deg: float,
    geometry: StripGeometry = StripGeometry(),
    size: tuple[int, int] = (480, 480),
    noise_sigma: float = 0.0,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """A grey frame (``size`` = width, height) of a dark strip on a light background."""
    frame = np.full((size[1], size[0]), BACKGROUND_LEVEL, np.float32)
    points = np.round(strip_points(angle_deg, geometry) * 16).astype(np.int32)
    cv2.polylines(frame, [points], False, STRIP_LEVEL, int(geometry.width_px), cv2.LINE_AA, shift=4)
    if noise_sigma > 0:
        frame += (rng or np.random.default_rng(0)).normal(0.0, noise_sigma, frame.shape)
    return np.clip(frame, 0, 255).astype(np.uint8)


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float) -> Path:
    """Frames to a lossless-enough MJPG ``.avi`` (what OpenCV writes everywhere)."""
    path, writer = Path(path), None
    for frame in frames:
        if writer is None:
            height, width = frame.shape[:2]
            writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (width, height))
        writer.write(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR) if frame.ndim == 2 else frame)
    if writer is None:
        raise ConfigError("frames", "no frames to write")
    writer.release()
    return path


# -- reading frames ---------------------------------------------------------------------------


def thesis_curve(time_s: np.ndarray) -> np.ndarray:
    """The strip of the thesis's section 5.1 as described: light on at 1.5 s, bending at 137
    deg/s to 242 degrees (touching the substrate stops it there), light off at 5.0 s (heating
    saturated), relaxing at 8 deg/s, straight again about 30 s later."""
    time_s = np.asarray(time_s, float)
    rise = np.clip(137.0 * (time_s - 1.5), 0.0, 242.0)
    fall = np.clip(242.0 - 8.0 * (time_s - 5.0), 0.0, 242.0)
    return np.where(time_s < 5.0, rise, np.minimum(rise, fall))


LIGHT = (2.0, 6.0)  # the synthetic strips' light period, s


def strip_curve(truth, seed: int, noise_deg: float = 1.5, fps: float = 25.0, duration_s: float = 40.0):
    """Times and angles of a :class:`~lcn_core.vision.strip_model.StripModel` curve of the kind
    the thesis shows: 2 s of flat baseline, the light on at 2 s and off at 6 s, a long
    relaxation tail, Gaussian frame noise."""
    t = np.arange(0.0, duration_s, 1.0 / fps)
    return t, truth.angle(t, [LIGHT]) + np.random.default_rng(seed).normal(0.0, noise_deg, len(t))


def synthetic_strips() -> dict:
    """Hidden strips for the fit to recover (a None: a straight part, whose time constant the curve
    cannot give)."""
    from lcn_core.vision.strip_model import StripModel

    return {
        # a rise of about 240 degrees in 1.7 s held at the substrate, relaxing by cooling
        "contact, cooling": StripModel(51.0, 200.0, 400.0, 0.0, 7.5, contact_deg=240.0),
        # as the thesis's strip: a steady relaxation once the substrate lets go
        "contact, steady relaxation": StripModel(51.0, 141.0, 300.0, 8.0, None, contact_deg=240.0),
        # both parts of the relaxation, a slower saturation
        "contact, both": StripModel(51.0, 180.0, 500.0, 4.0, 20.0, contact_deg=240.0),
        # a straight rise: where it would saturate is not in the curve
        "contact, straight rise": StripModel(51.0, 141.0, None, 30.0, None, contact_deg=240.0),
        "free strip": StripModel(10.0, 150.0, 260.0, 0.0, 6.0),
        # a fast fall and a slow tail, as the thesis author's recorded strip relaxes
        "contact, two relaxation times": StripModel(
            51.0, 180.0, 400.0, 0.0, 4.0, contact_deg=240.0, slow_share=0.4, tau_slow_s=15.0
        ),
        # a straight rise that the substrate pulls in over its last 70 degrees, as the author's strip
        "contact, snap": StripModel(
            51.0, 120.0, None, 20.0, None, contact_deg=240.0, snap_gap_deg=70.0, snap_rate_deg_s=180.0
        ),
    }


def true_values(truth) -> dict:
    """What the fit reports, as the hidden strip has it."""
    return {
        "baseline_deg": truth.baseline_deg,
        "rise_rate_deg_s": truth.rise_rate_deg_s,
        "saturation_deg": truth.saturation_deg,
        "tau_heat_s": truth.tau_heat_s,
        "relax_rate_deg_s": truth.relax_rate_deg_s,
        "tau_cool_s": truth.tau_cool_s,
        "contact_deg": truth.contact_deg,
        "light_off_s": LIGHT[1],
        "slow_share": truth.slow_share,
        "tau_slow_s": truth.tau_slow_s,
        "snap_gap_deg": truth.snap_gap_deg,
        "snap_rate_deg_s": truth.snap_rate_deg_s,
    }
