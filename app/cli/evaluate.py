"""``lcn eval`` (an evaluation job's settings, app/jobs/specs/evaluate.py, run here) and
``lcn oracle`` (the dynamic-programming oracle: the success ceiling and its policy)."""

from __future__ import annotations

import argparse

from app.cli.options import add_spec_options, spec_from_args
from app.jobs.specs import EvaluateSettings
from lcn_core.budgets import EVAL_EPISODES
from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES


def add(commands: argparse._SubParsersAction) -> None:
    ev = commands.add_parser(
        "eval", help="evaluate a policy file or a baseline (greedy, greedy:DEG, random, oracle)"
    )
    ev.add_argument("policy", help="policy file (.pt) or baseline name")
    add_spec_options(ev, EvaluateSettings, skip=("trajectories",))  # replays are the registry's
    ev.set_defaults(run=run_eval)

    oracle = commands.add_parser(
        "oracle", help="solve the dynamic-programming oracle: success ceiling and its policy"
    )
    oracle.add_argument("--stage", type=int, default=4, choices=STAGES)
    oracle.add_argument("--max-steps", type=int, default=20, help="horizon K (default 20)")
    oracle.add_argument(
        "--episodes", type=int, default=EVAL_EPISODES, help="episodes for the ceiling and the check"
    )
    oracle.add_argument("--seed", type=int, default=7)
    oracle.add_argument("--forward-noise", default="after", choices=FORWARD_NOISE_ORDERS)
    oracle.add_argument("--model", help="plan for this motion model (a JSON file, e.g. lcn identify's)")
    oracle.add_argument("--out", help="write the oracle policy to this file")
    oracle.set_defaults(run=run_oracle)


def run_eval(args: argparse.Namespace) -> int:
    from app.jobs.evaluate import ceiling, results
    from lcn_core.rl.evaluation import format_results

    spec = spec_from_args(EvaluateSettings, args)
    measured = dict(zip(spec.max_steps, results(spec, args.policy), strict=True))
    print(format_results({args.policy: measured}))
    for limit in spec.max_steps if spec.model is not None else ():
        print(f"oracle ceiling on this model within {limit} steps: {ceiling(spec, limit):.2%}")
    return 0


def run_oracle(args: argparse.Namespace) -> int:
    from lcn_core.rl.evaluation import evaluate, format_results
    from lcn_core.rl.oracle import Oracle, OracleSpec
    from lcn_core.rl.policies import GreedyTurnPolicy, save_policy
    from lcn_core.sim.motion import MotionModel
    from lcn_core.sim.vector_env import SwimmerVectorEnv

    model = MotionModel.load(args.model) if args.model else None
    spec = OracleSpec(stage=args.stage, horizon=args.max_steps, forward_noise=args.forward_noise)
    oracle = Oracle(spec, model=model)
    starts, _ = SwimmerVectorEnv(
        num_envs=args.episodes, stage=args.stage, forward_noise=args.forward_noise, model=model
    ).reset(seed=args.seed)
    ceiling = oracle.ceiling(starts)
    policy = oracle.policy(ceiling)
    moving = f"model {model.name!r}" if model else f"forward noise {args.forward_noise!r}"
    print(f"stage {args.stage}, {args.max_steps} steps, {moving}")
    print(f"success ceiling (boundary ignored, so an upper bound): {ceiling:.2%}")
    episodes = {
        "stage": args.stage,
        "episodes": args.episodes,
        "max_steps": args.max_steps,
        "seed": args.seed,
        "forward_noise": args.forward_noise,
        "model": model,
    }
    rows = {"oracle": evaluate(policy, **episodes), "greedy:45": evaluate(GreedyTurnPolicy(45), **episodes)}
    print(format_results(rows))
    if args.out:
        print(f"oracle policy written to {save_policy(policy, args.out)}")
    return 0
