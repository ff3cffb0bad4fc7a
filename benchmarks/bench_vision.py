"""Tracking and closed-loop latency on 1280 x 1024 frames.

1. ``--frames`` frames of a moving, turning robot from the synthetic camera (noise and lens
   distortion on), tracked in tracking mode (a region around the last pose) and, the same frames,
   with a full-frame search each time: p50 and p99 per frame. The same run measures a baseline,
   one Gaussian blur and threshold of the whole frame (the least any tracker does per frame).
2. ``--episodes`` closed-loop episodes of the greedy controller on the simulated rig whose pose
   source is the synthetic camera plus the tracker: the time from a frame's exposure to the fire
   command for the leg chosen on it (tracking, observation, decision), p50 and p99.

3. Camera calibration on sharp synthetic dot grids (sub-pixel dots, 1 px blur, noise) from a
   camera 100 mm above the plate leaning by 0, 0.7, 1.5 and 3 degrees, with and without lens
   distortion: the reprojection error, the distortion found against the true one, and the worst
   pixel-to-mm error over the whole frame, for the calibration (homography and distortion fitted
   jointly) and, as the baseline in the same run, the one it replaced (``cv2.calibrateCamera``
   with the focal length held at a guess, the frame's width).
4. The mirror's calibration on the twin whose mirror is not the thesis's: the residuals, and how
   far the spot lands from its aim over the camera's view, before and after.

Goals: tracking mode <= 10 ms p99, frame-to-command <= 20 ms p99 (the camera delivers a frame
every 40 ms). Final JSON line
``{"track_ms": {"p50": .., "p99": ..}, "full_search_ms": {...}, "frame_to_command_ms": {...},
"calibration": {...}, "steering": {...}}``.
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np

from benchmarks.smoke import parse_args
from lcn_core.rig.closed_loop import ClosedLoop
from lcn_core.rig.twin import SimulatedRig
from lcn_core.rl.policies import resolve_policy
from lcn_core.sim.config import make_config
from lcn_core.vision.calibration import calibrate
from lcn_core.vision.synthetic import SyntheticCamera
from lcn_core.vision.tracking import Tracker


def percentiles(values: list[float]) -> dict[str, float]:
    return {
        "p50": round(float(np.percentile(values, 50)), 2),
        "p99": round(float(np.percentile(values, 99)), 2),
    }


def tracking(frames: int) -> tuple[dict, dict, dict]:
    camera = SyntheticCamera(noise_sigma=6.0, k1=-0.05, seed=5)
    grid, dots = camera.render_grid()
    tracker = Tracker(calibrate([grid], origin_mm=tuple(dots[-6])), shape=camera.shape)
    images = [
        camera.render((30.0 + 0.1 * i, 25.0 + 0.05 * i, 4.0 * i), target_mm=(55.0, 45.0))
        for i in range(frames)
    ]
    track, full, baseline = [], [], []
    for image in images:
        result = tracker.track(image)
        assert result.verdict == "PASS", result.reason
        track.append(result.elapsed_ms)
    for image in images:
        tracker.last = None
        result = tracker.track(image)
        assert result.verdict == "PASS" and result.mode == "full"
        full.append(result.elapsed_ms)
    for image in images:
        started = time.perf_counter()
        cv2.threshold(cv2.GaussianBlur(image, (3, 3), 0), 120, 255, cv2.THRESH_BINARY_INV)
        baseline.append((time.perf_counter() - started) * 1000)
    return percentiles(track[1:]), percentiles(full), percentiles(baseline)


def closed_loop(episodes: int) -> dict[str, float]:
    rig = SimulatedRig(
        stage=4, target="random", camera=SyntheticCamera(noise_sigma=4.0, k1=-0.05), time_scale=50.0
    )
    try:
        rig.arm().wait()
        loop = ClosedLoop(rig, resolve_policy("greedy"), config=make_config(stage=4), fire_duration_s=0.001)
        latencies = []
        for episode in range(episodes):
            rig.reset_robot(seed=episode)
            loop.frame_period_s = 1.0  # the twin films on demand; staleness is not what is measured
            outcome = loop.run_episode(rig.true_pose().target, max_steps=20)
            latencies += [r.frame_to_command_ms for r in outcome.records if r.frame_to_command_ms is not None]
        return percentiles(latencies)
    finally:
        rig.close()


FRAME = np.column_stack([g.ravel() for g in np.meshgrid(np.linspace(16, 74, 12), np.linspace(12, 57, 10))])


def fixed_focal_calibration(image: np.ndarray, dots: np.ndarray):
    """The calibration this project used before (the baseline): ``cv2.calibrateCamera`` with the
    focal length held at the frame's width, k1 and the plate's pose fitted; px -> mm by a
    homography on the undistorted dots. Returns (reprojection px, k1, px -> mm function)."""
    from lcn_core.vision.calibration import detect_grid

    height, width = image.shape[:2]
    found = detect_grid(image, (6, 5)).astype(np.float32)
    grid = np.array([(i * 9.305264, j * 9.305264, 0.0) for j in range(5) for i in range(6)], np.float32)
    k = np.array([[width, 0, width / 2], [0, width, height / 2], [0, 0, 1]], np.float64)
    flags = (
        cv2.CALIB_USE_INTRINSIC_GUESS
        | cv2.CALIB_FIX_FOCAL_LENGTH
        | cv2.CALIB_FIX_PRINCIPAL_POINT
        | cv2.CALIB_FIX_ASPECT_RATIO
        | cv2.CALIB_ZERO_TANGENT_DIST
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
    )
    rms, k, dist, _, _ = cv2.calibrateCamera([grid], [found], (width, height), k, np.zeros(5), flags=flags)
    undistort = lambda px: cv2.undistortPoints(np.asarray(px, np.float64).reshape(-1, 1, 2), k, dist, P=k)  # noqa: E731
    homography, _ = cv2.findHomography(undistort(found).reshape(-1, 2), dots, 0)
    return (
        float(rms),
        float(dist.ravel()[0]),
        lambda px: cv2.perspectiveTransform(undistort(px), homography).reshape(-1, 2),
    )


def calibration_on_tilted_grids() -> dict:
    out = {}
    for k1 in (0.0, -0.08):
        for tilt in (0.0, 0.7, 1.5, 3.0):
            camera = SyntheticCamera(k1=k1, focal_px=2000.0, tilt_deg=tilt, tilt_axis_deg=30.0, blur_px=1.0)
            image, dots = camera.render_grid()
            truth_k1 = k1 * (max(camera.width, camera.height) / camera.focal_px) ** 2
            seen = camera.mm_to_px(FRAME)
            new = calibrate([image], origin_mm=tuple(dots[-6]))
            old_rms, old_k1, old_map = fixed_focal_calibration(image, dots)
            old_truth_k1 = k1 * (camera.width / camera.focal_px) ** 2
            row = {
                "reprojection_px": round(new.reprojection_error_px, 4),
                "k1_error": round(new.distortion[0] - truth_k1, 5),
                "worst_frame_mm": round(float(np.linalg.norm(new.px_to_mm(seen) - FRAME, axis=1).max()), 4),
                "warnings": len(new.warnings),
                "fixed_focal_reprojection_px": round(old_rms, 4),
                "fixed_focal_k1_error": round(old_k1 - old_truth_k1, 5),
                "fixed_focal_worst_frame_mm": round(
                    float(np.linalg.norm(old_map(seen) - FRAME, axis=1).max()), 4
                ),
            }
            out[f"k1 {k1:+.2f}, tilt {tilt:g} deg"] = row
            r = row
            print(
                f"calibration, k1 {k1:+.2f}, tilt {tilt:>3g} deg: reprojection {r['reprojection_px']:.3f} px "
                f"(fixed focal {r['fixed_focal_reprojection_px']:.3f}), k1 off by {r['k1_error']:+.4f} "
                f"({r['fixed_focal_k1_error']:+.4f}), worst px->mm over the frame {r['worst_frame_mm']:.4f} "
                f"mm ({r['fixed_focal_worst_frame_mm']:.4f})",
                flush=True,
            )
    return out


def steering_on_the_twin() -> dict:
    from tests.test_steering_calibration import INSIDE, another_mirror, worst_aim_error_mm

    truth = another_mirror()
    rig = SimulatedRig(stage=1, camera=SyntheticCamera(noise_sigma=4.0), true_steering=truth, time_scale=20.0)
    try:
        rig.arm().wait()
        before = worst_aim_error_mm(rig.steering, truth)
        started = time.perf_counter()
        result = rig.calibrate_steering(columns=5, rows=4, flash_s=0.05).wait(300)
        took = time.perf_counter() - started
    finally:
        rig.close()
    out = {
        "aims": len(result.spot_mm),
        "seen": sum(s is not None for s in result.spot_mm),
        "rms_residual_mm": round(result.steering.rms_residual_mm, 4),
        "max_residual_mm": round(result.steering.max_residual_mm, 4),
        "worst_aim_error_before_mm": round(before, 3),
        "worst_aim_error_after_mm": round(worst_aim_error_mm(result.steering, truth), 4),
        "probe_aims": len(INSIDE),
        "wall_s_at_time_scale_20": round(took, 1),
    }
    print(
        f"mirror calibration on the twin: spot seen at {out['seen']} of {out['aims']} aims, residual RMS "
        f"{out['rms_residual_mm']} mm (worst {out['max_residual_mm']}); the spot lands up to "
        f"{out['worst_aim_error_before_mm']} mm from its aim with the thesis's constants, "
        f"{out['worst_aim_error_after_mm']} mm after"
    )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--episodes", type=int, default=20)
    args = parse_args(parser, frames=20, episodes=2)

    track, full, baseline = tracking(args.frames)
    print(f"tracking mode:      p50 {track['p50']:6.2f} ms  p99 {track['p99']:6.2f} ms")
    print(f"full-frame search:  p50 {full['p50']:6.2f} ms  p99 {full['p99']:6.2f} ms")
    print(
        f"baseline (blur + threshold of one frame): p50 {baseline['p50']:.2f} ms; "
        f"tracking mode p50 = {track['p50'] / baseline['p50']:.1f} x baseline, "
        f"p99 = {track['p99'] / 40:.2f} of the 40 ms frame period"
    )
    command = closed_loop(args.episodes)
    print(
        f"frame -> fire command in the closed loop: p50 {command['p50']:.2f} ms  p99 {command['p99']:.2f} ms"
    )
    calibration = calibration_on_tilted_grids()
    steering = steering_on_the_twin()
    report = {"track_ms": track, "full_search_ms": full, "frame_to_command_ms": command}
    print(json.dumps({**report, "calibration": calibration, "steering": steering}))


if __name__ == "__main__":
    main()
