"""The hardware path against the lab in a box, beside the simulator on the same truth: closed-loop
success paired on the same episodes, frame-to-command latency at the camera's 25 fps, and the
frames the camera's stream dropped while the loop ran (docs/lab.md, "The figures").

1. ``lcn lab`` in its own process, with its default hidden mirror (the thesis's map off by 1.2 %,
   -0.8 %, 0.4 degrees and (0.25, -0.2) mm). The hardware rig (``open_rig`` on
   ``LCN_RIG=hardware``: the KDC101 driver on both cubes, the SC10 driver, the camera tracker
   over HTTP) is calibrated as a lab would: the camera from the lab's grid plate, then the mirror
   from the camera (``Rig.calibrate_steering``, a 5 x 5 grid of flashes: ``--grid``). The aim's error over
   the dish is printed before and after, measured against the lab's true mirror.
2. ``--episodes`` episodes of one controller (the greedy turn rule, stage 4): episode ``i`` on
   the lab starts as the simulator's ``reset(seed=i)`` does (``POST /episode``: the start pose
   and the draws) towards target ``i`` (seeded, uniform over the stage-4 disc), and the rig's
   ``ClosedLoop`` drives it through the devices; the same controller drives ``SwimmerEnv``
   (stage 4) from ``reset(seed=i)`` to the same target: the baseline, in the same run. Printed:
   each side's success rate with its Wilson interval, the pairs (both, lab only, simulator only,
   neither) and the difference in percentage points (goal: within 3 pp).
3. Frame to command: the closed loop's own figure per fire (from the frame reaching this process
   to the fire handed to the rig's command thread: tracking, observation, decision) and, from the
   lab's side, from the frame reaching us to the first move command the lab's cube logged for
   that fire (both on the system's monotonic clock); p50 / p99 (goal: p99 <= 20 ms).
4. Frames: the lab's count for the rig's stream while the loop ran: sent, sent more than a
   frame period after their exposure (the camera's buffer, lcn_core/lab/view.py, lets a stream
   that was held up catch up), and skipped because the stream fell more than that buffer behind
   the sensor's clock (goal: 0), each skip put down to what held it (writing to the viewer,
   rendering, a late wake); the frames the reader received; and the loop's shutter openings
   that hit no leg (the lab's log).

    python -m benchmarks.bench_lab                 # 200 paired episodes
    python -m benchmarks.bench_lab --smoke         # 2, on a 3 x 3 calibration, for the test suite
"""

import argparse
import json
import math
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

from benchmarks.smoke import parse_args
from tests.serving import hardware_settings, lcn_lab
from tests.waiting import HANG_S

FRAME_PERIOD_S = 0.04  # the lab camera's 25 fps
STAGE = 4


def lab_call(base: str, path: str, body: dict | None = None) -> dict:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(f"{base}{path}", data, {"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=HANG_S) as reply:
        return json.load(reply)


def percentiles(values: list[float]) -> dict[str, float]:
    if not values:
        return {"p50": float("nan"), "p99": float("nan"), "n": 0}
    return {
        "p50": round(float(np.percentile(values, 50)), 2),
        "p99": round(float(np.percentile(values, 99)), 2),
        "n": len(values),
    }


def open_calibrated_rig(lab: dict[str, str], base: str, folder: Path, grid: int):
    """The hardware rig on the lab, its camera calibrated from the plate (``lcn vision calibrate``
    --camera, as a lab does) and its mirror from the camera; the rig and the mirror's figures."""
    from app.cli import main
    from app.config import Settings
    from app.rig_factory import open_rig

    origin = lab_call(base, "/grid", {"in": True})["grid"]["origin_mm"]
    time.sleep(0.2)  # frames of the plate, not of the dish
    calibration_file = folder / "calibration.json"
    command = ["vision", "calibrate", "--camera", lab["LCN_CAMERA"], "--frames", "2"]
    if main([*command, "--out", str(calibration_file), "--origin", *map(str, origin)]) != 0:
        raise SystemExit("the camera's calibration from the lab's plate failed")
    lab_call(base, "/grid", {"in": False})
    settings = Settings(data_dir=folder, calibration_file=calibration_file, **hardware_settings(lab))
    rig = open_rig(settings)
    rig.arm().wait(HANG_S)
    before = aim_error(rig.steering)
    fitted = rig.calibrate_steering(columns=grid, rows=grid, flash_s=0.2, model="homography").wait(120)
    rig.steering = fitted.steering
    mirror = {
        "spots_seen": sum(spot is not None for spot in fitted.spot_mm),
        "aims": len(fitted.spot_mm),
        "aim_error_mm_before": before,
        "aim_error_mm_after": aim_error(rig.steering),
    }
    return rig, mirror


def aim_error(steering) -> dict[str, float]:
    """Where an aim by ``steering`` lands through the lab's true mirror, over the dish: mean and
    worst distance from the aim, mm."""
    from lcn_core.lab.mirror import thesis_with_error

    truth = thesis_with_error()
    errors = []
    for x in np.linspace(25.0, 65.0, 9):
        for y in np.linspace(15.0, 55.0, 9):
            if math.dist((x, y), (45.0, 35.0)) <= 22.0:
                errors.append(math.dist(truth.to_workspace(*steering.to_motor(x, y)), (x, y)))
    return {"mean": round(float(np.mean(errors)), 3), "max": round(float(np.max(errors)), 3)}


def simulate(policy, seed: int, target: tuple[float, float], max_steps: int) -> bool:
    """The same controller on the simulator: episode ``seed`` towards ``target``; reached?"""
    from lcn_core.sim.env import SwimmerEnv

    env = SwimmerEnv(stage=STAGE)
    obs, _ = env.reset(seed=seed, options={"target": target})
    for _ in range(max_steps):
        obs, _, terminated, _, info = env.step(int(policy.act(obs[None, :])[0]))
        if terminated:
            return info["termination"] == "target"
    return False


def wait_for_start(rig, base: str) -> None:
    """Until the camera shows the robot where the lab put it (not a frame from before)."""
    truth = lab_call(base, "/state")["robot"]["middle_mm"]
    deadline = time.monotonic() + HANG_S
    while time.monotonic() < deadline:
        pose = rig.observe()
        if pose is not None and math.dist(pose.middle, truth) < 0.3:
            return
    raise SystemExit(f"the camera never showed the robot at {truth} mm")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--max-steps", type=int, default=20)
    parser.add_argument("--fire-s", type=float, default=0.2, help="each fire's on-time")
    parser.add_argument("--grid", type=int, default=5, help="the mirror's calibration: N x N flashes")
    # the smoke: the fewest flashes a homography is fitted from with points to spare, two episodes
    args = parse_args(parser, episodes=2, grid=3)

    from lcn_core.rig.closed_loop import ClosedLoop
    from lcn_core.rl.evaluation import wilson_interval
    from lcn_core.rl.policies import resolve_policy
    from lcn_core.sim.config import make_config
    from lcn_core.sim.env import SwimmerEnv
    from lcn_core.sim.targets import RandomTargets

    policy = resolve_policy("greedy")
    params = SwimmerEnv(stage=STAGE).config.params
    targets = RandomTargets().sample(np.random.default_rng(2026), args.episodes, params)

    with tempfile.TemporaryDirectory() as folder, lcn_lab("--seed", "0") as lab:
        base = lab["LCN_CAMERA"].rsplit("/", 1)[0]
        rig, mirror = open_calibrated_rig(lab, base, Path(folder), args.grid)
        try:
            print(f"mirror: {json.dumps(mirror)}", flush=True)
            frames_seen: list[float] = []  # each observed frame's arrival, monotonic

            def observe():
                pose = rig.observe()
                if pose is not None:  # the tracker stamps wall time; the lab's logs are monotonic
                    frames_seen.append(pose.timestamp - (time.time() - time.monotonic()))
                return pose

            loop = ClosedLoop(
                rig,
                policy,
                observe=observe,
                transform=rig.workspace,
                config=make_config(stage=STAGE),
                fire_duration_s=args.fire_s,
                frame_period_s=FRAME_PERIOD_S,
            )
            stream = len(lab_call(base, "/state")["streams"]) - 1  # the rig's camera stream
            first_frame = rig.camera[0].received
            before_loop = lab_call(base, "/state")
            lab_start = before_loop["streams"][stream]
            openings_before = len(before_loop["fires"])  # the mirror's flashes
            pairs = {"both": 0, "lab only": 0, "simulator only": 0, "neither": 0}
            outcomes: dict[str, int] = {}
            software_ms: list[float] = []
            decided: list[float] = []  # the frame (monotonic) each fire was chosen on
            started = time.monotonic()
            for episode in range(args.episodes):
                target_sim = tuple(float(v) for v in targets[episode])
                target_mm = rig.workspace.to_mm(*target_sim)
                lab_call(base, "/episode", {"seed": episode, "x_mm": target_mm[0], "y_mm": target_mm[1]})
                wait_for_start(rig, base)
                frames_seen.clear()
                outcome = loop.run_episode(target_mm, args.max_steps)
                on_lab = outcome.success
                on_sim = simulate(policy, episode, target_sim, args.max_steps)
                key = {(True, True): "both", (True, False): "lab only", (False, True): "simulator only"}
                pairs[key.get((on_lab, on_sim), "neither")] += 1
                outcomes[outcome.outcome] = outcomes.get(outcome.outcome, 0) + 1
                for record, frame_at in zip(outcome.records, frames_seen, strict=False):
                    if record.frame_to_command_ms is not None:
                        software_ms.append(record.frame_to_command_ms)
                        decided.append(frame_at)
                if (episode + 1) % 10 == 0 or episode + 1 == args.episodes:
                    print(f"episode {episode + 1}/{args.episodes}: pairs {pairs}", flush=True)
            elapsed = time.monotonic() - started
            state = lab_call(base, "/state")
            received = rig.camera[0].received - first_frame
        finally:
            rig.close()

    lab_stream = state["streams"][stream]
    moves = sorted(at for at, _, _ in state["moves"])
    device_ms = []
    for frame_at in decided:  # the first move the cubes logged after the frame each fire was chosen on
        later = np.searchsorted(moves, frame_at)
        if later < len(moves):
            device_ms.append((moves[later] - frame_at) * 1000)
    n = args.episodes
    lab_successes = pairs["both"] + pairs["lab only"]
    sim_successes = pairs["both"] + pairs["simulator only"]
    lab_rate, sim_rate = lab_successes / n, sim_successes / n
    result = {
        "episodes": n,
        "max_steps": args.max_steps,
        "fire_s": args.fire_s,
        "seconds": round(elapsed, 1),
        "mirror": mirror,
        "lab_success": {
            "rate": lab_rate,
            "interval": [round(v, 3) for v in wilson_interval(lab_successes, n)],
        },
        "simulator_success": {
            "rate": sim_rate,
            "interval": [round(v, 3) for v in wilson_interval(sim_successes, n)],
        },
        "difference_pp": round(100 * (lab_rate - sim_rate), 2),
        "pairs": pairs,
        "lab_outcomes": outcomes,
        "frame_to_command_ms": percentiles(software_ms),
        "frame_to_cube_move_ms": percentiles(device_ms),
        "frame_to_command_p99_over_frame_period": round(
            percentiles(software_ms)["p99"] / (FRAME_PERIOD_S * 1000), 3
        ),
        "openings": len(state["fires"]) - openings_before,
        "missed": sum(fire["leg"] is None for fire in state["fires"][openings_before:]),
        "frames": {
            "sent": lab_stream["sent"] - lab_start["sent"],
            "skipped": lab_stream["skipped"] - lab_start["skipped"],
            "late": lab_stream["late"] - lab_start["late"],
            "latest_ms": round(1000 * lab_stream["latest_s"], 1),
            "skipped_by": {  # what held the stream back (lcn_core/lab/http.py, StreamCount)
                cause: lab_stream[f"skipped_{cause}"] - lab_start[f"skipped_{cause}"]
                for cause in ("writing", "rendering", "waking")
            },
            "received": received,
        },
    }
    print(
        f"success: lab {100 * lab_rate:.1f} %, simulator {100 * sim_rate:.1f} % "
        f"(difference {result['difference_pp']:+.1f} pp; goal within 3 pp) over {n} paired episodes"
    )
    print(
        f"frame to command p50 {result['frame_to_command_ms']['p50']} ms, "
        f"p99 {result['frame_to_command_ms']['p99']} ms (goal <= 20); to the cube's move p99 "
        f"{result['frame_to_cube_move_ms']['p99']} ms; frames sent {result['frames']['sent']}, "
        f"skipped {result['frames']['skipped']} (goal 0; by {result['frames']['skipped_by']}), "
        f"sent over a frame period late {result['frames']['late']} "
        f"(the latest in the stream's life {result['frames']['latest_ms']} ms), "
        f"received {result['frames']['received']}; "
        f"{result['missed']} of the loop's {result['openings']} openings hit no leg"
    )
    print(json.dumps(result))


if __name__ == "__main__":
    main()
