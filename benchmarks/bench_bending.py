"""The bending-strip tool against ground truth, and how fast it measures.

1. Angle error per frame on synthetic strips swept 0 -> 330 -> 0 degrees (past 180), clean and
   with pixel noise, measured from a real MJPG video file (what a camera recording goes through).
2. The thesis's described strip (section 5.1: on at 1.5 s, 137 deg/s to 242 degrees, off at
   5.0 s, 8 deg/s back): the rates the analysis recovers, as ratios to the described ones, and the
   fitted model's RMS error as a fraction of the total bend.
3. Measuring speed in frames per second, against decoding the same video alone (the baseline:
   the ratio is what finding the strip and its tip adds).

Final JSON line with the figures.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from lcn_core.vision.bending import AngleSeries, analyse, fit_model, measure_angles, read_frames
from lcn_core.vision.synthetic_strips import StripGeometry, render_strip, thesis_curve, write_video

GEOMETRY = StripGeometry(base=(240.0, 240.0), axis_deg=90.0)


def sweep_errors(frames: int, noise_sigma: float, folder: Path) -> tuple[dict[str, float], float, float]:
    truth = np.concatenate(
        [np.linspace(0.0, 330.0, frames // 2), np.linspace(330.0, 0.0, frames - frames // 2)]
    )
    rng = np.random.default_rng(3)
    video = write_video(
        (render_strip(a, GEOMETRY, noise_sigma=noise_sigma, rng=rng) for a in truth),
        folder / f"sweep-{noise_sigma:g}.avi",
        fps=25.0,
    )
    started = time.perf_counter()
    decoded = sum(1 for _ in read_frames(video)[0])
    decode_s = time.perf_counter() - started
    started = time.perf_counter()
    series = measure_angles(read_frames(video)[0], GEOMETRY.base, GEOMETRY.axis_deg, fps=25.0)
    measure_s = time.perf_counter() - started
    errors = np.abs(series.angle_deg - truth)
    figures = {
        "frames": decoded,
        "found": int(series.found.sum()),
        "max_error_deg": round(float(np.nanmax(errors)), 3),
        "mean_error_deg": round(float(np.nanmean(errors)), 3),
    }
    return figures, decoded / decode_s, decoded / measure_s


def thesis_figures() -> dict[str, float]:
    t = np.arange(0.0, 40.0, 1 / 25)
    series = AngleSeries(
        t, thesis_curve(t) + np.random.default_rng(0).normal(0.0, 0.5, len(t)), np.ones(len(t), bool)
    )
    figures = analyse(series)
    fit = fit_model(series, [(figures.light_on_s, figures.light_off_s)])
    return {
        "lit_rate_deg_s": round(figures.lit_rate_deg_s, 2),
        "lit_rate_ratio_to_137": round(figures.lit_rate_deg_s / 137.0, 4),
        "relax_rate_deg_s": round(figures.relax_rate_deg_s, 3),
        "relax_rate_ratio_to_8": round(figures.relax_rate_deg_s / 8.0, 4),
        "total_bend_deg": round(figures.total_bend_deg, 2),
        "fit_rms_deg": round(fit.rms_deg, 2),
        "fit_rms_fraction_of_bend": round(fit.rms_deg / figures.total_bend_deg, 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    args = parser.parse_args()
    report: dict = {"sweeps": {}}
    with tempfile.TemporaryDirectory() as folder:
        for sigma in (0.0, 6.0, 18.0):
            figures, decode_fps, measure_fps = sweep_errors(args.frames, sigma, Path(folder))
            report["sweeps"][f"noise_{sigma:g}"] = figures
            print(
                f"sweep 0-330-0 deg, noise sigma {sigma:>4g}: {figures['found']}/{figures['frames']} found, "
                f"max error {figures['max_error_deg']:.3f} deg, mean {figures['mean_error_deg']:.3f} deg"
            )
        report["speed"] = {
            "decode_fps": round(decode_fps, 1),
            "measure_fps": round(measure_fps, 1),
            "measure_over_decode_time": round(decode_fps / measure_fps, 2),
        }
        print(
            f"speed: decode alone {decode_fps:.0f} frames/s (baseline), decode + measure "
            f"{measure_fps:.0f} frames/s ({decode_fps / measure_fps:.2f}x the baseline's time)"
        )
    report["thesis"] = thesis_figures()
    thesis = report["thesis"]
    print(
        f"thesis strip: lit {thesis['lit_rate_deg_s']} deg/s ({thesis['lit_rate_ratio_to_137']} of 137), "
        f"relaxing {thesis['relax_rate_deg_s']} deg/s ({thesis['relax_rate_ratio_to_8']} of 8), "
        f"fit RMS {thesis['fit_rms_deg']} deg ({100 * thesis['fit_rms_fraction_of_bend']:.2f} % of the bend)"
    )
    print(json.dumps(report))


if __name__ == "__main__":
    main()
