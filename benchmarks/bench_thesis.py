"""The faithful reproduction: the ``"thesis"`` preset through the ``"thesis"`` curriculum.

For each seed (default 0, 1, 2) it trains stages 1 to 4 with the thesis's 500, 1,200, 2,000 and
4,500 episodes, and after every stage reports

- the success rate over that stage's training episodes and a greedy evaluation on the stage's
  own environment (10,000 episodes, 20 steps);
- the thesis's own evaluation cases: the stage-1 target (150, 400) at 20 steps (the thesis:
  reached in 8 steps, return 130) and the evaluation target (250, 450) at 50 steps (the thesis:
  the stage-1 policy left the circle after 25 steps; later policies reached other targets);
- whether the Q-function collapsed: the greedy action is the same for every observation
  (the scalar-action critic can collapse to "always rotate anticlockwise": Q linear in the action).

The last line is one JSON object with all figures.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from benchmarks.smoke import parse_args, shrunk
from lcn_core.rl import CURRICULA, PRESETS, CurriculumSpec, evaluate, record_trajectory
from lcn_core.rl.curriculum import make_trainer, run_curriculum
from lcn_core.sim import SwimmerVectorEnv

ACTION_NAMES = ("clockwise", "forward", "anticlockwise")


def probe_collapse(policy, seed: int = 0) -> dict:
    """Greedy actions over 10,000 stage-4 first observations: one action everywhere = collapse."""
    obs, _ = SwimmerVectorEnv(num_envs=10_000, stage=4).reset(seed=seed)
    counts = np.bincount(policy.act(obs), minlength=3)
    return {
        "collapsed": bool((counts > 0).sum() == 1),
        "action_share": {
            name: round(float(c) / counts.sum(), 4) for name, c in zip(ACTION_NAMES, counts, strict=True)
        },
    }


def case(policy, target, max_steps, stage) -> dict:
    path = record_trajectory(policy, target, stage=stage, max_steps=max_steps)
    last = path[-1]
    return {
        "target": list(target),
        "max_steps": max_steps,
        "outcome": last.get("termination") or "step limit",
        "steps": last["step"],
        "return": round(sum(row["reward"] for row in path), 2),
    }


def run_seed(seed: int, spec: CurriculumSpec, eval_episodes: int) -> dict:
    trainer = make_trainer(PRESETS["thesis"], spec, seed=seed)
    rows = []
    started = time.perf_counter()

    def stage_done(index, stage, outcome):
        policy = trainer.policy()
        history = outcome.result.history
        evaluation = evaluate(
            policy, config=trainer.env_config, episodes=eval_episodes, max_steps=20, seed=99
        )[20]
        row = {
            "stage": stage.stage,
            "episodes": outcome.result.episodes,
            "env_steps": outcome.result.env_steps,
            "train_success": round(sum(r.success for r in history) / max(len(history), 1), 4),
            "eval_success@20": round(evaluation.success_rate, 4),
            "case_150_400@20": case(policy, (150.0, 400.0), 20, stage.stage),
            "case_250_450@50": case(policy, (250.0, 450.0), 50, stage.stage),
            **probe_collapse(policy),
        }
        rows.append(row)
        c1, c2 = row["case_150_400@20"], row["case_250_450@50"]
        print(
            f"seed {seed} stage {stage.stage}: {row['episodes']:>5} episodes {row['env_steps']:>7,} steps | "
            f"train success {row['train_success']:6.1%} | eval@20 {row['eval_success@20']:6.1%} | "
            f"(150,400): {c1['outcome']} in {c1['steps']} steps, return {c1['return']:g} | "
            f"(250,450)@50: {c2['outcome']} in {c2['steps']} steps, return {c2['return']:g}"
            + (
                " | COLLAPSED: always " + max(row["action_share"], key=row["action_share"].get)
                if row["collapsed"]
                else ""
            ),
            flush=True,
        )

    run_curriculum(trainer, spec, on_stage_end=stage_done)
    return {"seed": seed, "wall_s": round(time.perf_counter() - started, 1), "stages": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument(
        "--stage-episodes", type=int, default=None, help="every stage's budget (default the thesis's)"
    )
    parser.add_argument("--eval-episodes", type=int, default=10_000)
    args = parse_args(parser, seeds=[0], stage_episodes=3, eval_episodes=100)
    spec = CURRICULA["thesis"]
    if args.stage_episodes is not None:
        spec = shrunk(spec, episodes=args.stage_episodes)
    print(
        "thesis (6.3-6.4): stage 1 reached (150, 400) in 8 steps with return 130; "
        "all stages reached their targets"
    )
    results = [run_seed(seed, spec, args.eval_episodes) for seed in args.seeds]
    print(f"\nsummary: eval success@20 on each stage's own environment ({args.eval_episodes:,} episodes)")
    print("seed " + " ".join(f"{'stage ' + str(s):>9}" for s in (1, 2, 3, 4)) + "   collapsed")
    for r in results:
        cells = " ".join(f"{row['eval_success@20']:>9.1%}" for row in r["stages"])
        collapsed = [row["stage"] for row in r["stages"] if row["collapsed"]]
        print(f"{r['seed']:>4} {cells}   {collapsed or 'no'}")
    print(json.dumps({"thesis_curriculum": results}))


if __name__ == "__main__":
    main()
