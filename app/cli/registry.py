"""``lcn db`` (the registry's schema), ``lcn runs`` (list the runs, show one) and ``lcn report``
(a run as one HTML page for the lab notebook)."""

from __future__ import annotations

import argparse
from typing import Any

from app.db.statuses import RUN_STATUSES
from lcn_core.errors import ConfigError


def add(commands: argparse._SubParsersAction) -> None:
    db = commands.add_parser(
        "db", help="the registry database: upgrade (apply migrations), current, downgrade"
    )
    db.add_argument("action", choices=("upgrade", "current", "downgrade"))
    db.set_defaults(run=run_db)

    runs = commands.add_parser("runs", help="the run registry: list, show ID")
    actions = runs.add_subparsers(dest="action", required=True, metavar="ACTION")
    listing = actions.add_parser("list", help="the latest runs")
    listing.add_argument("--limit", type=int, default=50)
    listing.add_argument("--status", choices=RUN_STATUSES)
    show = actions.add_parser("show", help="one run in full")
    show.add_argument("run_id", type=int)
    runs.set_defaults(run=run_runs)

    report = commands.add_parser(
        "report", help="a run as one self-contained HTML page (settings, curves, evaluations, episodes)"
    )
    report.add_argument("run_id", type=int, metavar="RUN")
    report.add_argument("--out", help="where to write it (default run-RUN-report.html)")
    report.set_defaults(run=run_report)


def visible_run(session: Any, run_id: int, field: str = "run") -> Any:
    """The run a command names, or a ConfigError (exit 2) when this registry has none by that id."""
    from app.db import repository

    run = repository.get_run(session, run_id)
    if run is None or run.deleted_at is not None:
        raise ConfigError(field, f"no run {run_id} in this registry (lcn runs list)")
    return run


def run_db(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.db import migrate
    from app.db.engine import check_connection, make_engine

    engine = make_engine(Settings().resolved_database_url())
    check_connection(engine)
    if args.action == "upgrade":
        migrate.upgrade(engine)
    elif args.action == "downgrade":
        migrate.downgrade(engine, "base")
    where = engine.url.render_as_string(hide_password=True)
    current, head = migrate.current_revision(engine), migrate.head_revision(engine)
    print(f"registry {where} at revision {current} (head {head})")
    return 0


def run_runs(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.db import repository
    from app.db.session import open_existing_registry

    _, factory = open_existing_registry(Settings())
    with factory.begin() as session:
        if args.action == "list":
            runs = repository.list_runs(session, limit=args.limit, status=args.status)
            print(f"{'id':>5} {'kind':<8} {'status':<12} {'created (UTC)':<20} {'episodes':>8}  name")
            for run in runs:
                count = repository.episode_count(session, run.id)
                print(
                    f"{run.id:>5} {run.kind:<8} {run.status:<12} {run.created_at:%Y-%m-%d %H:%M:%S} "
                    f"{count:>8}  {run.name}"
                )
            return 0
        run = repository.get_run(session, args.run_id)
        if run is None:
            raise ConfigError("run_id", f"no run {args.run_id} in the registry")
        print(f"run {run.id}: {run.kind} {run.name!r}, {run.status}")
        print(f"  created {run.created_at}, started {run.started_at}, finished {run.finished_at}")
        print(f"  version {run.package_version}, commit {run.git_commit or 'unknown'}")
        if run.error:
            print(f"  error: {run.error}")
        print(f"  config: {run.config}")
        print(f"  episodes recorded: {repository.episode_count(session, run.id)}")
        for stage in run.stages:
            print(f"  stage {stage.index}: {stage.name}, {stage.episodes} episodes, {stage.env_steps} steps")
        for artifact in run.artifacts:
            print(f"  {artifact.kind} {artifact.role}: {artifact.path} (sha256 {artifact.sha256[:12]}...)")
        for evaluation in repository.evaluations_of(session, run.id):
            print(
                f"  evaluation {evaluation.policy_ref}: "
                f"success@{evaluation.max_steps} {evaluation.success_rate:.2%} "
                f"[{evaluation.ci_low:.2%}, {evaluation.ci_high:.2%}] over {evaluation.episodes:,} episodes"
            )
    return 0


def run_report(args: argparse.Namespace) -> int:
    from pathlib import Path

    from app.config import Settings
    from app.db.session import open_existing_registry
    from app.reports.run_report import run_report as report

    settings = Settings()
    _, factory = open_existing_registry(settings)
    with factory.begin() as session:
        page = report(session, settings, visible_run(session, args.run_id))
    out = Path(args.out or f"run-{args.run_id}-report.html")
    out.write_text(page)
    print(f"run {args.run_id}'s report is in {out} ({len(page) / 1024:.0f} KiB, self-contained)")
    return 0
