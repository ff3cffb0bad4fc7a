"""``lcn sweep``: a sweep spec (app/jobs/specs/sweep.py) from a JSON or TOML file, queued and run
here (or only queued, for a running dashboard), then its ranked children."""

from __future__ import annotations

import argparse
import sys

from lcn_core.errors import require_int


def add(commands: argparse._SubParsersAction) -> None:
    sweep = commands.add_parser(
        "sweep", help="run a sweep (a JSON or TOML spec: base, grid, points) and print its ranked children"
    )
    sweep.add_argument("spec", help="the sweep spec file (.json or .toml)")
    sweep.add_argument("--executor", choices=("local", "ray"), help="where the children run (LCN_EXECUTOR)")
    sweep.add_argument("--ray-address", help="the Ray cluster (LCN_RAY_ADDRESS; default a private one)")
    sweep.add_argument("--parallel", type=int, help="children at once (LCN_MAX_PARALLEL_JOBS)")
    sweep.add_argument("--tag", action="append", help="a tag on the sweep and its children (repeatable)")
    sweep.add_argument(
        "--queue", action="store_true", help="only queue the children, for a running dashboard to start"
    )
    sweep.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.db import repository
    from app.db.session import open_registry
    from app.jobs.local_sweep import run_sweep_here
    from app.jobs.specs import SweepSpec, parse
    from app.jobs.sweep import load_spec, plan_sweep, queue_sweep, summarise, table

    spec = parse(SweepSpec, load_spec(args.spec))
    plan_sweep(spec)  # every child checked before anything connects or queues
    overrides = {"executor": args.executor, "ray_address": args.ray_address}
    if args.parallel is not None:
        overrides["max_parallel_jobs"] = require_int("--parallel", args.parallel, low=1, high=4096)
    settings = Settings(**{k: v for k, v in overrides.items() if v is not None})
    settings.make_data_dir()
    _, factory = open_registry(settings)
    sweep_id = queue_sweep(factory, spec, tags=args.tag or ())
    with factory.begin() as session:
        count = len(repository.children_of(session, sweep_id))
    print(f"sweep {sweep_id}: {count} children queued (registry {settings.resolved_database_url()})")
    if args.queue:
        print("a running dashboard starts them; follow with: lcn runs show", sweep_id)
        return 0
    try:
        run_sweep_here(settings, factory, sweep_id, lambda line: print(line, flush=True))
    except KeyboardInterrupt:
        print("stopped: the sweep and its running children were cancelled", file=sys.stderr)
        return 130
    with factory.begin() as session:
        sweep = repository.get_run(session, sweep_id)
        print(table(summarise(session, sweep)))
        print(f"sweep {sweep_id} {sweep.status}{': ' + sweep.error if sweep.error else ''}")
        return 0 if sweep.status == "succeeded" else 1
