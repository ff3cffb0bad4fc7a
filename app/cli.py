"""The ``lcn`` command.

Bad arguments exit with code 2 and a message naming the argument (argparse's convention, and the
same for a :class:`~lcn_core.errors.ConfigError` raised by the library).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from lcn_core.errors import ConfigError


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from app.config import Settings
    from app.main import create_app

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port)) if v is not None}
    settings = Settings(**overrides)
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    where = settings.data_dir.resolve()
    print(f"lcn-lab dashboard on http://{settings.host}:{settings.port}  (data in {where})")
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info")
    return 0


def _sim(args: argparse.Namespace) -> int:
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lcn", description="lcn-lab: light-driven soft micro-robot control."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    serve = sub.add_parser("serve", help="start the dashboard (FastAPI) on the embedded defaults")
    serve.add_argument("--host", help="interface to listen on (default LCN_HOST or 127.0.0.1)")
    serve.add_argument("--port", type=int, help="TCP port (default LCN_PORT or 8000)")
    serve.set_defaults(run=_serve)

    sim = sub.add_parser("sim", help="run simulated episodes with random actions and print their outcomes")
    sim.add_argument("--stage", type=int, default=1, choices=(1, 2, 3, 4), help="randomness stage (1-4)")
    sim.add_argument("--episodes", type=int, default=1000, help="episodes to run (>= 1)")
    sim.add_argument(
        "--max-steps", type=int, default=20, help="step limit per episode (>= 1; thesis: 20, eval 50)"
    )
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--reward", default="thesis-code", choices=("thesis-code", "thesis-text"))
    sim.add_argument("--forward-noise", default="after", choices=("after", "before"))
    sim.add_argument(
        "--target", type=float, nargs=2, metavar=("X", "Y"), help="fixed target (inside the circle)"
    )
    sim.add_argument("--render", metavar="PNG", help="draw the first episode's trajectory to this PNG file")
    sim.set_defaults(run=_sim)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except ConfigError as error:
        parser.exit(2, f"lcn {args.command}: error: {error}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
