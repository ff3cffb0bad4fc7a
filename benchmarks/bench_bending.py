"""The bending-strip tool against ground truth, and how fast it measures.

1. Angle error per frame on synthetic strips swept 0 -> 330 -> 0 degrees (past 180), clean and
   with pixel noise, measured from a real MJPG video file (what a camera recording goes through).
2. The thesis's described strip (section 5.1: on at 1.5 s, 137 deg/s to 242 degrees, off at
   5.0 s, 8 deg/s back): the rates the analysis recovers, as ratios to the described ones, and the
   fitted model's RMS error as a fraction of the total bend.
3. The model fit on synthetic strips made by the model itself (contact with the substrate, 1.5
   degree frame noise, a 34 s relaxation tail), ``--seeds`` each: the share of 95 % intervals that
   hold the true value (goal about 95 %), how often a straight part's time constant is rightly
   reported not determined, the worst RMS error as a share of the bend's range (goal < 3 %), and
   the time one fit (with its profile intervals) takes.
4. Measuring speed in frames per second, against decoding the same video alone (the baseline:
   the ratio is what finding the strip and its tip adds).
5. With ``--fig PATH``: a recorded curve saved as a MATLAB figure (the thesis author's own is
   ``angle_mearurment_tool/2.fig`` in github.com/amankhan47/Aman_SPM_TUNI; it is not copied
   here, the repository carries no licence): fitted with one relaxation time, with two, and as
   the fit chooses (the snap onto the substrate too), the RMS error over the whole curve and by
   phase, against the frames' scatter at rest and a spline's floor in the relaxation.

Final JSON line with the figures.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.smoke import parse_args
from lcn_core.vision.bending import AngleSeries, analyse, measure_angles, read_frames
from lcn_core.vision.strip_model import fit_model
from lcn_core.vision.synthetic_strips import (
    LIGHT,
    StripGeometry,
    render_strip,
    strip_curve,
    synthetic_strips,
    thesis_curve,
    true_values,
    write_video,
)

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
    fit = fit_model(t, series.angle_deg, figures.light_on_s, 5.0, contact=True)  # the text's light-off
    return {
        "lit_rate_deg_s": round(figures.lit_rate_deg_s, 2),
        "lit_rate_ratio_to_137": round(figures.lit_rate_deg_s / 137.0, 4),
        "relax_rate_deg_s": round(figures.relax_rate_deg_s, 3),
        "relax_rate_ratio_to_8": round(figures.relax_rate_deg_s / 8.0, 4),
        "total_bend_deg": round(figures.total_bend_deg, 2),
        "fit_rms_deg": round(fit.rms_deg, 2),
        "fit_rms_fraction_of_bend": round(fit.rms_deg / figures.total_bend_deg, 4),
    }


def figure_line(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The first plotted line's x and y in a MATLAB ``.fig`` (a MAT-file of handle graphics)."""
    from scipy import io

    figure = io.loadmat(path, squeeze_me=True, struct_as_record=False)["hgS_070000"]
    for axes in np.atleast_1d(figure.children):
        for child in np.atleast_1d(getattr(axes, "children", [])):
            if getattr(child, "type", "") in ("graph2d.lineseries", "line"):
                return np.asarray(child.properties.XData, float), np.asarray(child.properties.YData, float)
    raise SystemExit(f"{path}: no plotted line in this figure")


def recorded_curve(path: Path) -> dict:
    """The recorded curve fitted both ways; RMS by phase (before the light, lit and held at the
    substrate, relaxing after it leaves the substrate)."""
    t, angle = figure_line(path)
    figures = analyse(AngleSeries(t, angle, np.ones(len(t), bool)))
    out: dict = {"frames": len(t), "light_on_s": figures.light_on_s, "plateau_end_s": figures.light_off_s}
    variants = (
        ("one relaxation time, no snap", 1, False),
        ("two relaxation times, no snap", 2, False),
        ("chosen by the curve", None, None),
    )
    for label, scales, snap in variants:
        started = time.perf_counter()
        fit = fit_model(
            t,
            angle,
            figures.light_on_s,
            contact=True,
            plateau_end_s=figures.light_off_s,
            time_scales=scales,
            snap=snap,
        )
        seconds = time.perf_counter() - started
        residual = fit.model.angle(t, fit.schedule) - angle
        phases = {
            "before the light": t < figures.light_on_s,
            "lit and held": (t >= figures.light_on_s) & (t < figures.light_off_s),
            "relaxing": t >= figures.light_off_s,
        }
        out[label] = {
            "snap": fit.snap["taken"],
            "snap_evidence": fit.snap["evidence"],
            "time_scales": fit.relaxation["time_scales"],
            "evidence": fit.relaxation["evidence"],
            "rms_deg": round(fit.rms_deg, 2),
            "rms_over_frame_noise": round(fit.rms_deg / fit.noise_deg, 1),
            "rms_by_phase_deg": {
                k: round(float(np.sqrt(np.mean(residual[m] ** 2))), 2) for k, m in phases.items()
            },
            "parameters": {k: p.value for k, p in fit.parameters.items()},
            "warnings": fit.warnings,
            "fit_s": round(seconds, 2),
        }
        r = out[label]
        print(
            f"recorded curve, {label}: {r['time_scales']} time scale(s), RMS {r['rms_deg']} deg "
            f"({r['rms_over_frame_noise']}x the frames' scatter {fit.noise_deg:.2f}); by phase "
            + ", ".join(f"{k} {v}" for k, v in r["rms_by_phase_deg"].items())
            + f"; evidence for a second time {r['evidence']}, for the snap {r['snap_evidence']} "
            f"(threshold {fit.relaxation['threshold']})"
        )
    out["smooth reference"] = smooth_reference(t, angle, figures.light_off_s)
    return out


def smooth_reference(t: np.ndarray, angle: np.ndarray, plateau_end_s: float) -> dict:
    """What no smooth curve gets below: a cubic spline through the relaxation with a knot at
    every third frame (far more freedom than any model of it) still misses the recording's held
    values (the same angle for several frames while the strip moves), so its RMS there is the
    recording's own floor, not the frames' 0.12 degree scatter at rest."""
    from scipy.interpolate import LSQUnivariateSpline

    relaxing = t >= plateau_end_s
    times, angles = t[relaxing], angle[relaxing]
    knots = times[3:-3:3]  # every interval between knots holds frames: the fit is well posed
    spline = LSQUnivariateSpline(times, angles, knots, k=3)
    rms = float(np.sqrt(np.mean((spline(times) - angles) ** 2)))
    held = int(np.sum(np.diff(angles) == 0.0))
    coefficients = len(knots) + 4
    print(
        f"recorded curve, a cubic spline with a knot at every third frame through the relaxation "
        f"({coefficients} coefficients for {len(times)} frames, {held} of them holding the last "
        f"frame's value): RMS {rms:.2f} deg"
    )
    return {"coefficients": coefficients, "frames": len(times), "held_frames": held, "rms_deg": round(rms, 2)}


def fit_recovery(seeds: int, strips: list[str] | None = None) -> dict[str, dict]:
    out = {}
    for name, truth in synthetic_strips().items():
        if strips is not None and name not in strips:
            continue
        held = total = straight_named = straight = two_scales = snaps = 0
        worst_rms, seconds = 0.0, []
        truths = true_values(truth)
        for seed in range(seeds):
            t, angles = strip_curve(truth, seed)
            started = time.perf_counter()
            fit = fit_model(
                t, angles, LIGHT[0], contact=truth.contact_deg is not None, plateau_end_s=LIGHT[1] + 2
            )
            seconds.append(time.perf_counter() - started)
            two_scales += fit.relaxation["time_scales"] == 2
            snaps += fit.snap.get("taken", False)
            worst_rms = max(worst_rms, fit.rms_deg / float(np.ptp(truth.angle(t, [LIGHT]))))
            for key, p in fit.parameters.items():
                if truths[key] is None:
                    straight += 1
                    straight_named += not p.determined
                elif p.determined:
                    low, high = p.ci95
                    held += low <= truths[key] <= high
                    total += 1
        out[name] = {
            "intervals": total,
            "coverage": round(held / max(total, 1), 4),
            "straight_parts_not_determined": f"{straight_named}/{straight}",
            "worst_rms_fraction_of_range": round(worst_rms, 4),
            "fit_s_median": round(float(np.median(seconds)), 2),
            "two_relaxation_times": f"{two_scales}/{seeds}",
            "snap": f"{snaps}/{seeds}",
        }
        r = out[name]
        print(
            f"fit on {name:<27} {seeds} seeds: {r['coverage']:6.1%} of {total} intervals hold the truth, "
            f"straight parts not determined {r['straight_parts_not_determined']}, worst RMS "
            f"{100 * worst_rms:.2f} % of the range, two relaxation times chosen "
            f"{r['two_relaxation_times']}, the snap {r['snap']}, {r['fit_s_median']} s a fit",
            flush=True,
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--seeds", type=int, default=20, help="synthetic curves per hidden strip")
    parser.add_argument("--fig", type=Path, help="a recorded curve as a MATLAB .fig, fitted too")
    parser.add_argument("--strips", nargs="+", choices=list(synthetic_strips()), help="default: every one")
    # the smoke fits one strip of each relaxation: every branch of the fit, in seconds
    args = parse_args(parser, frames=20, seeds=1, strips=["free strip", "contact, two relaxation times"])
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
    report["fit_recovery"] = fit_recovery(args.seeds, args.strips)
    if args.fig:
        report["recorded"] = recorded_curve(args.fig)
    print(json.dumps(report))


if __name__ == "__main__":
    main()
