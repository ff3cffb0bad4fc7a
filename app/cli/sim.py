"""``lcn sim``: simulated episodes with random actions, and their outcomes."""

from __future__ import annotations

import argparse

from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES
from lcn_core.sim.rewards import REWARD_PRESETS


def add(commands: argparse._SubParsersAction) -> None:
    sim = commands.add_parser(
        "sim", help="run simulated episodes with random actions and print their outcomes"
    )
    sim.add_argument("--stage", type=int, default=1, choices=STAGES, help="randomness stage (1-4)")
    sim.add_argument("--episodes", type=int, default=1000, help="episodes to run (>= 1)")
    sim.add_argument(
        "--max-steps", type=int, default=20, help="step limit per episode (>= 1; thesis: 20, eval 50)"
    )
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--reward", default="thesis-code", choices=tuple(REWARD_PRESETS))
    sim.add_argument("--forward-noise", default="after", choices=FORWARD_NOISE_ORDERS)
    sim.add_argument(
        "--target", type=float, nargs=2, metavar=("X", "Y"), help="fixed target (inside the circle)"
    )
    sim.add_argument("--render", metavar="PNG", help="draw the first episode's trajectory to this PNG file")
    sim.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from lcn_core.sim.rollout import run_random_episodes

    summary = run_random_episodes(
        stage=args.stage,
        episodes=args.episodes,
        max_steps=args.max_steps,
        seed=args.seed,
        reward=args.reward,
        forward_noise=args.forward_noise,
        target=tuple(args.target) if args.target else None,
        render_path=args.render,
    )
    print(summary.table())
    if args.render:
        print(f"trajectory of the first episode drawn to {args.render}")
    return 0
