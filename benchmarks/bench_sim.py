"""Simulator throughput: one env through ``gymnasium.make`` and the native batch env.

Prints a table, then one JSON line with ``single_steps_per_s`` and ``batch_steps_per_s`` (the
stage-4 figures: the full-noise case, the slowest). Every figure is the best of ``--repeats``
timed runs, since these machines are shared; the ratio lines compare against a plain-Python
loop measured in the same run, so a loaded machine shows up in both.

Goals on the 2-core machine: single >= 100,000 steps/s, batch >= 10,000,000 env-steps/s.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import gymnasium as gym
import numpy as np

import lcn_core  # noqa: F401  (registers LCNSwimmer-v0)
from benchmarks.smoke import parse_args


def best_rate(run, repeats: int) -> float:
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        steps = run()
        rates.append(steps / (time.perf_counter() - t0))
    return max(rates)


def single_rate(stage: int, steps: int, repeats: int, sample_actions: bool) -> float:
    env = gym.make("LCNSwimmer-v0", stage=stage)
    env.reset(seed=0)
    env.action_space.seed(0)
    actions = np.random.default_rng(0).integers(0, 3, steps).tolist()

    def run() -> int:
        step, reset, sample = env.step, env.reset, env.action_space.sample
        for i in range(steps):
            _, _, terminated, truncated, _ = step(sample() if sample_actions else actions[i])
            if terminated or truncated:
                reset()
        return steps

    return best_rate(run, repeats)


def batch_rate(stage: int, num_envs: int, steps: int, repeats: int, parallel: bool = True) -> float:
    env = gym.make_vec(
        "LCNSwimmer-v0",
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        stage=stage,
        parallel=parallel,
    )
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [rng.integers(0, 3, num_envs) for _ in range(steps)]
    for a in actions[:3]:
        env.step(a)

    def run() -> int:
        for a in actions:
            env.step(a)
        return steps * num_envs

    rate = best_rate(run, repeats)
    env.close()
    return rate


def python_baseline(steps: int, repeats: int) -> float:
    """Steps/s of the same arithmetic as a bare Python loop (no gymnasium, no checks)."""

    def run() -> int:
        x, y, a = 150.0, 200.0, -45.0
        for i in range(steps):
            a += 25.0 if i % 3 == 0 else -25.0
            r = math.radians(a)
            x += 20 * -math.sin(r) * 0.01
            y += 20 * math.cos(r) * 0.01
            math.acos(max(-1.0, min(1.0, (x - y) / 1000.0)))
        return steps

    return best_rate(run, repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--single-steps", type=int, default=200_000)
    parser.add_argument("--num-envs", type=int, default=65_536)
    parser.add_argument("--batch-steps", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=3)
    args = parse_args(parser, single_steps=2_000, num_envs=1_024, batch_steps=5, repeats=1)

    baseline = python_baseline(args.single_steps, args.repeats)
    rows = []
    for stage in (1, 4):
        single = single_rate(stage, args.single_steps, args.repeats, sample_actions=False)
        sampled = single_rate(stage, args.single_steps // 4, args.repeats, sample_actions=True)
        vector = batch_rate(stage, args.num_envs, args.batch_steps, args.repeats)
        one_thread = batch_rate(stage, args.num_envs, args.batch_steps, args.repeats, parallel=False)
        rows.append((stage, single, sampled, vector, one_thread))
    print(f"plain-Python loop of the same arithmetic (baseline): {baseline:,.0f} steps/s")
    print(
        f"{'stage':>5} {'single, pre-drawn actions':>26} {'single, action_space.sample':>28} "
        f"{'batch N=' + format(args.num_envs, ','):>18} {'batch, 1 thread':>16} "
        f"{'single/baseline':>16} {'batch/single':>13} {'2 threads/1':>12}"
    )
    for stage, single, sampled, vector, one_thread in rows:
        print(
            f"{stage:>5} {single:>23,.0f}/s {sampled:>25,.0f}/s {vector:>16,.0f}/s {one_thread:>14,.0f}/s "
            f"{single / baseline:>16.2f} {vector / single:>13.1f} {vector / one_thread:>12.2f}"
        )
    stage4 = rows[-1]
    print(
        json.dumps(
            {
                "single_steps_per_s": round(stage4[1]),
                "batch_steps_per_s": round(stage4[3]),
                "stage": 4,
                "num_envs": args.num_envs,
                "single_stage1_steps_per_s": round(rows[0][1]),
                "batch_stage1_steps_per_s": round(rows[0][3]),
                "batch_one_thread_steps_per_s": round(stage4[4]),
            }
        )
    )


if __name__ == "__main__":
    main()
