"""Training benchmark on stage 4 with random targets: ``"fast"`` vs Stable-Baselines3's DQN.

In one process: trains the ``"fast"`` preset through its curriculum (the product's path,
periodic evaluations and best-policy keeping included in its wall time), trains SB3's DQN with
its default settings on scaled observations for 100,000 steps, then evaluates both, the greedy
turning rule and the dynamic-programming oracle on the same 100,000 episodes (same seed, so
the same targets and noise) at 20 and 50 steps. ``"fast"``'s row is its best policy (what
``lcn train`` hands over as ``policy_best.pt``, re-measured here on episodes it was not chosen
on); its final policy is printed too. The oracle's ceiling is the DP's upper bound at 20 steps.

Needs the benchmark extra: ``pip install -e ".[bench]"`` (stable-baselines3).
Goals: fast success@20 within 0.5 points of the ceiling, in at most half SB3's wall time, and at
least SB3's success.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import gymnasium as gym
import numpy as np
import torch

import lcn_core  # noqa: F401  (registers LCNSwimmer-v0)
from benchmarks.smoke import parse_args, shrunk
from lcn_core.rl import CURRICULA, PRESETS, GreedyTurnPolicy, Oracle, OracleSpec, evaluate, load_policy
from lcn_core.rl.evaluation import format_results
from lcn_core.rl.training_run import run_training
from lcn_core.sim import SwimmerVectorEnv

SB3_SCALE = np.array([500, 180, 500, 500, 180, 500, 500], np.float32)


class SB3Policy:
    """SB3's Q-network behind our policy interface (with its observation scaling)."""

    def __init__(self, model) -> None:
        self.model = model

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        scaled = torch.as_tensor(np.ascontiguousarray(obs) / SB3_SCALE, dtype=torch.float32)
        return self.model.q_net(scaled).argmax(dim=1).numpy()


def train_sb3(steps: int, seed: int) -> tuple[SB3Policy, float]:
    from stable_baselines3 import DQN

    env = gym.make("LCNSwimmer-v0", stage=4, max_episode_steps=20)
    env = gym.wrappers.TransformObservation(
        env, lambda o: o / SB3_SCALE, gym.spaces.Box(-2.0, 2.0, (7,), np.float32)
    )
    started = time.perf_counter()
    model = DQN("MlpPolicy", env, seed=seed, device="cpu")
    model.learn(steps)
    return SB3Policy(model), time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100_000)
    parser.add_argument("--sb3-steps", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--fast-steps", type=int, default=None, help="the fast curriculum's budget (default its own)"
    )
    args = parse_args(parser, episodes=200, sb3_steps=200, fast_steps=500)
    eval_seed = 7
    curriculum = (
        CURRICULA["fast"] if args.fast_steps is None else shrunk(CURRICULA["fast"], env_steps=args.fast_steps)
    )

    with tempfile.TemporaryDirectory() as out:
        summary = run_training(PRESETS["fast"], curriculum, out, seed=args.seed, progress=False)
        fast_best = load_policy(f"{out}/policy_best.pt")
        fast_final = load_policy(f"{out}/policy_final.pt")
    fast_steps = sum(s["env_steps"] for s in summary.stages)
    sb3_policy, sb3_wall = train_sb3(args.sb3_steps, args.seed)

    oracles = {k: Oracle(OracleSpec(stage=4, horizon=k)) for k in (20, 50)}
    starts, _ = SwimmerVectorEnv(num_envs=args.episodes, stage=4).reset(seed=eval_seed)
    ceiling = oracles[20].ceiling(starts)

    def ev(policy, limit):
        return evaluate(policy, stage=4, episodes=args.episodes, max_steps=limit, seed=eval_seed)[limit]

    rows = {
        "fast (best)": {k: ev(fast_best, k) for k in (20, 50)},
        "fast (final)": {k: ev(fast_final, k) for k in (20, 50)},
        "sb3": {k: ev(sb3_policy, k) for k in (20, 50)},
        "greedy:45": {k: ev(GreedyTurnPolicy(45), k) for k in (20, 50)},
        "oracle": {k: ev(oracles[k].policy(), k) for k in (20, 50)},
    }
    print(format_results(rows))
    print(f"oracle ceiling @20 (upper bound, boundary ignored): {ceiling:.2%}")
    print(
        f"fast: {fast_steps:,} env steps in {summary.wall_time:.1f} s; "
        f"sb3: {args.sb3_steps:,} steps in {sb3_wall:.1f} s"
    )

    fast20, sb320 = rows["fast (best)"][20].success_rate, rows["sb3"][20].success_rate
    goals = {
        "fast within 0.5 pp of the ceiling": ceiling - fast20 <= 0.005,
        "fast wall <= half of sb3": summary.wall_time <= sb3_wall / 2,
        "fast success >= sb3": fast20 >= sb320,
    }
    for goal, met in goals.items():
        print(f"goal {'met    ' if met else 'NOT MET'}: {goal}")
    print(
        f"ratios: fast/sb3 wall {summary.wall_time / sb3_wall:.2f}; "
        f"fast-ceiling {100 * (fast20 - ceiling):+.2f} pp; "
        f"fast-sb3 {100 * (fast20 - sb320):+.2f} pp"
    )

    def entry(name, wall, steps):
        return {
            "train_wall_s": round(wall, 2),
            "env_steps": steps,
            "success@20": round(rows[name][20].success_rate, 5),
            "success@50": round(rows[name][50].success_rate, 5),
        }

    report = {
        "fast": {
            **entry("fast (best)", summary.wall_time, fast_steps),
            "final_success@20": round(rows["fast (final)"][20].success_rate, 5),
        },
        "sb3": entry("sb3", sb3_wall, args.sb3_steps),
        "greedy": entry("greedy:45", 0, 0),
        "oracle": {**entry("oracle", 0, 0), "ceiling@20": round(ceiling, 5)},
    }
    print(json.dumps(report))


if __name__ == "__main__":
    main()
