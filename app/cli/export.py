"""``lcn export RUN --tensorboard DIR``: a recorded training run's curves as TensorBoard event
files, for runs trained before they were written live (lcn_core/rl/tensorboard.py)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lcn_core.errors import ConfigError


def add(commands: argparse._SubParsersAction) -> None:
    export = commands.add_parser(
        "export", help="a training run's curves as TensorBoard event files (--tensorboard DIR)"
    )
    export.add_argument("run_id", type=int, metavar="RUN")
    export.add_argument(
        "--tensorboard", required=True, metavar="DIR", help="the folder to write (TensorBoard's --logdir)"
    )
    export.set_defaults(run=run_export)


def run_export(args: argparse.Namespace) -> int:
    from app.cli.registry import visible_run
    from app.config import Settings
    from app.db import repository
    from app.db.session import open_existing_registry
    from lcn_core.rl.tensorboard import EPISODES_PER_POINT, ScalarWriter

    settings = Settings()
    _, factory = open_existing_registry(settings)
    with factory.begin() as session:
        run = visible_run(session, args.run_id)
        if run.kind != "train":
            raise ConfigError("run", f"run {args.run_id} is a {run.kind} run: only training runs have curves")
        total = repository.episode_count(session, run.id)
        points = repository.episode_buckets(session, run.id, 0, total, EPISODES_PER_POINT)
    summary = settings.run_dir(args.run_id) / "summary.json"
    evaluations = json.loads(summary.read_text()).get("evaluations", []) if summary.is_file() else []
    out = Path(args.tensorboard)
    writer = ScalarWriter(out)
    try:
        for point in points:
            writer.add_point(point)
        for row in evaluations:
            writer.add_evaluation(row["env_steps"], row["success_rate"], row["mean_return"])
    finally:
        writer.close()
    print(
        f"run {args.run_id}: {total:,} episodes as {len(points):,} points, {len(evaluations)} evaluations "
        f"-> {out} (tensorboard --logdir {out})"
    )
    return 0
