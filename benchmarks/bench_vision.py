"""Tracking and closed-loop latency on 1280 x 1024 frames.

1. ``--frames`` frames of a moving, turning robot from the synthetic camera (noise and lens
   distortion on), tracked in tracking mode (a region around the last pose) and, the same frames,
   with a full-frame search each time: p50 and p99 per frame. The same run measures a baseline,
   one Gaussian blur and threshold of the whole frame (the least any tracker does per frame).
2. ``--episodes`` closed-loop episodes of the greedy controller on the simulated rig whose pose
   source is the synthetic camera plus the tracker: the time from a frame's exposure to the fire
   command for the leg chosen on it (tracking, observation, decision), p50 and p99.

Goals: tracking mode <= 10 ms p99, frame-to-command <= 20 ms p99 (the camera delivers a frame
every 40 ms). Final JSON line
``{"track_ms": {"p50": .., "p99": ..}, "full_search_ms": {...}, "frame_to_command_ms": {...}}``.
"""

from __future__ import annotations

import argparse
import json
import time

import cv2
import numpy as np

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()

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
    print(json.dumps({"track_ms": track, "full_search_ms": full, "frame_to_command_ms": command}))


if __name__ == "__main__":
    main()
