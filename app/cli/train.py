"""``lcn train``: a training job (app/jobs/specs/train.py) run here, in the foreground, and
recorded in the registry like a dashboard's run."""

from __future__ import annotations

import argparse
from pathlib import Path

from app.cli.options import add_spec_options, spec_from_args
from app.jobs.specs import TrainSettings, TrainSpec


def add(commands: argparse._SubParsersAction) -> None:
    train = commands.add_parser(
        "train", help="train a deep-Q controller (a preset, a curriculum or one stage)"
    )
    add_spec_options(train, TrainSettings)
    train.add_argument("--out", help="output folder (default: the registry run's folder)")
    train.add_argument(
        "--resume", metavar="CHECKPOINT", help="continue from a checkpoint.pt (same preset and stages)"
    )
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.add_argument("--no-registry", action="store_true", help="do not record the run in the registry")
    train.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from datetime import datetime

    from app.config import Settings
    from app.jobs.specs import registry_config

    spec = spec_from_args(TrainSpec, args)
    plan = spec.plan()  # a bad combination exits 2 here, before anything is written or torch imported
    from app.jobs.train import train
    from app.recorded_training import RecordedTraining

    settings = Settings()
    recorded = None
    if not args.no_registry:
        recorded = RecordedTraining.start(settings, plan.curriculum.name, registry_config(spec))
    if args.out:
        out = Path(args.out)
    elif recorded:
        out = settings.run_dir(recorded.run_id)
    else:
        out = settings.data_dir / "runs" / datetime.now().strftime("train-%Y%m%d-%H%M%S")
    where = f" (registry run {recorded.run_id})" if recorded else ""
    what = f"preset {spec.preset!r}, curriculum {plan.curriculum.name!r}, seed {spec.seed}"
    print(f"training {what} -> {out}{where}")
    try:
        summary = train(
            spec,
            out,
            resume=Path(args.resume) if args.resume else None,
            progress=not args.quiet,
            callbacks=[recorded.recorder] if recorded else None,
        )
    except BaseException as error:
        if recorded:
            recorded.fail(error)
        raise
    if recorded:
        recorded.finish(summary, settings.data_dir)
    print(summary.table())
    if summary.interrupted:
        print(f"interrupted: resume with --resume {out / 'checkpoint.pt'}")
        return 130
    return 0
