"""Registry reads and writes. Route handlers, the CLI and workers call these, never raw SQL."""

from __future__ import annotations

import functools
import hashlib
import subprocess
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from sqlalchemy import Integer, String, cast, func, insert, select, update
from sqlalchemy.orm import Session

import lcn_core
from app.db.models import (
    Artifact,
    AuditEntry,
    EpisodeMetric,
    Evaluation,
    Run,
    RunStage,
    Trajectory,
    TrajectoryStep,
    utcnow,
)
from app.db.statuses import ACTIVE_STATUSES, FINISHED_STATUSES, RUN_KINDS, RUN_STATUSES
from lcn_core.errors import require_choice

REPO = Path(__file__).resolve().parents[2]


@functools.cache
def git_commit() -> str | None:
    """The checkout's commit, or None outside a git checkout (asked once per process)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=5
        )
    except (OSError, subprocess.TimeoutExpired):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


def create_run(
    session: Session,
    kind: str,
    name: str,
    config: dict[str, Any],
    tags: Sequence[str] = (),
    status: str = "queued",
    parent_id: int | None = None,
    resumed_from_id: int | None = None,
) -> Run:
    require_choice("kind", kind, RUN_KINDS)
    require_choice("status", status, RUN_STATUSES)
    run = Run(
        kind=kind,
        name=name,
        tags=list(tags),
        status=status,
        config=config,
        package_version=lcn_core.__version__,
        git_commit=git_commit(),
        parent_id=parent_id,
        resumed_from_id=resumed_from_id,
    )
    session.add(run)
    session.flush()
    return run


def mark_running(session: Session, run_id: int, executor_handle: str | None = None) -> None:
    """A queued (or already running) run is running from now; a run that has ended stays ended.

    The runner and its worker both call this, in either order (a warm Ray worker can start
    before the runner's transaction commits), so the handle is only written when given and the
    status never goes back from an end state.
    """
    now = utcnow()
    session.execute(
        update(Run)
        .where(Run.id == run_id, Run.status.in_(ACTIVE_STATUSES))
        .values(status="running", started_at=now, heartbeat_at=now)
    )
    if executor_handle is not None:
        session.execute(update(Run).where(Run.id == run_id).values(executor_handle=executor_handle))


def heartbeat(session: Session, run_id: int) -> None:
    session.execute(update(Run).where(Run.id == run_id).values(heartbeat_at=utcnow()))


def finish_run(
    session: Session, run_id: int, status: str, error: str | None = None, exit_code: int | None = None
) -> bool:
    """End a run that has not ended yet; True when this call ended it. A terminal status is
    final: a late worker cannot turn "interrupted" or "failed" into "succeeded"."""
    require_choice("status", status, FINISHED_STATUSES)
    result = session.execute(
        update(Run)
        .where(Run.id == run_id, Run.status.not_in(FINISHED_STATUSES))
        .values(status=status, finished_at=utcnow(), error=error, exit_code=exit_code)
    )
    return result.rowcount == 1


def mark_interrupted(session: Session) -> list[int]:
    """Runs left ``running`` by a server that died: now ``interrupted``; returns their ids. A
    sweep stays running: its queued children start again and it ends with the last of them."""
    ids = list(session.scalars(select(Run.id).where(Run.status == "running", Run.kind != "sweep")))
    if ids:
        session.execute(
            update(Run)
            .where(Run.id.in_(ids))
            .values(
                status="interrupted",
                finished_at=utcnow(),
                error="the server stopped while this run was running",
            )
        )
    return ids


def add_stage(
    session: Session,
    run_id: int,
    index: int,
    name: str,
    stage: int,
    episodes: int,
    env_steps: int,
    reason: str,
) -> RunStage:
    row = RunStage(
        run_id=run_id,
        index=index,
        name=name,
        stage=stage,
        episodes=episodes,
        env_steps=env_steps,
        reason=reason,
        finished_at=utcnow(),
    )
    session.add(row)
    return row


def add_episodes(session: Session, run_id: int, records: Iterable[Any]) -> int:
    """Bulk-insert :class:`~lcn_core.rl.trainer.EpisodeRecord` objects (or their dicts)."""
    rows = [{"run_id": run_id, **(r if isinstance(r, dict) else r.to_dict())} for r in records]
    if rows:
        session.execute(insert(EpisodeMetric.__table__), rows)  # Core executemany: no ORM bulk path
    return len(rows)


def sha256_of(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def add_artifact(
    session: Session,
    run_id: int,
    kind: str,
    role: str,
    path: Path,
    data_dir: Path,
    criterion: str | None = None,
    metrics: dict[str, Any] | None = None,
) -> Artifact:
    """Reference a file on disk by its path relative to the data directory (when inside it)."""
    path = Path(path).resolve()
    try:
        stored = str(path.relative_to(Path(data_dir).resolve()))
    except ValueError:
        stored = str(path)
    row = Artifact(
        run_id=run_id,
        kind=kind,
        role=role,
        path=stored,
        sha256=sha256_of(path),
        size_bytes=path.stat().st_size,
        criterion=criterion,
        metrics=metrics or {},
    )
    session.add(row)
    session.flush()
    return row


def add_evaluation(
    session: Session,
    result: Any,
    policy_ref: str,
    env_config: dict[str, Any],
    run_id: int | None = None,
    policy_artifact_id: int | None = None,
) -> Evaluation:
    """Store an :class:`~lcn_core.rl.evaluation.EvalResult`."""
    mean_steps = result.mean_steps_success
    row = Evaluation(
        run_id=run_id,
        policy_artifact_id=policy_artifact_id,
        policy_ref=policy_ref,
        env_config=env_config,
        episodes=result.episodes,
        max_steps=result.max_steps,
        success_rate=result.success_rate,
        ci_low=result.ci_low,
        ci_high=result.ci_high,
        mean_steps_success=None if mean_steps != mean_steps else mean_steps,  # NaN -> NULL
        mean_return=result.mean_return,
    )
    session.add(row)
    session.flush()
    return row


def add_trajectory(
    session: Session,
    rows: Sequence[dict[str, Any]],
    target: tuple[float, float],
    stage: int,
    max_steps: int,
    evaluation_id: int | None = None,
    run_id: int | None = None,
) -> Trajectory:
    """Store a recorded episode (rows as from :func:`lcn_core.rl.evaluation.record_trajectory`)."""
    trajectory = Trajectory(
        evaluation_id=evaluation_id,
        run_id=run_id,
        stage=stage,
        target_x=target[0],
        target_y=target[1],
        max_steps=max_steps,
        outcome=rows[-1].get("termination") or "step limit",
    )
    trajectory.steps = [
        TrajectoryStep(
            step=r["step"],
            x=r["x"],
            y=r["y"],
            a=r["a"],
            action=r["action"],
            reward=r["reward"],
            laser_x=r.get("laser_x"),
            laser_y=r.get("laser_y"),
        )
        for r in rows
    ]
    session.add(trajectory)
    session.flush()
    return trajectory


def append_audit(
    session: Session,
    actor: str,
    command: str,
    arguments: dict[str, Any],
    result: str,
) -> AuditEntry:
    """The audit log's only write: entries are never updated or deleted."""
    entry = AuditEntry(actor=actor, command=command, arguments=arguments, result=result)
    session.add(entry)
    session.flush()
    return entry


def list_runs(
    session: Session,
    limit: int = 50,
    status: str | None = None,
    kind: str | None = None,
    tag: str | None = None,
    text: str | None = None,
    offset: int = 0,
    include_deleted: bool = False,
) -> list[Run]:
    """Newest first; ``tag`` matches a whole tag, ``text`` any part of the name (any case)."""
    query = _run_filters(select(Run), status, kind, tag, text, include_deleted)
    return list(session.scalars(query.order_by(Run.id.desc()).limit(limit).offset(offset)))


def count_runs(
    session: Session,
    status: str | None = None,
    kind: str | None = None,
    tag: str | None = None,
    text: str | None = None,
    include_deleted: bool = False,
) -> int:
    query = _run_filters(select(func.count()).select_from(Run), status, kind, tag, text, include_deleted)
    return session.scalar(query)


def _like_escape(value: str) -> str:
    return value.replace("\\", "\\\\").replace("%", "\\%").replace("_", "\\_")


def _run_filters(query, status, kind, tag, text, include_deleted):
    if status:
        query = query.where(Run.status == require_choice("status", status, RUN_STATUSES))
    if kind:
        query = query.where(Run.kind == require_choice("kind", kind, RUN_KINDS))
    if tag:  # tags are a JSON list; its text holds each tag in quotes on SQLite and PostgreSQL alike
        query = query.where(cast(Run.tags, String).like(f'%"{_like_escape(tag)}"%', escape="\\"))
    if text:
        query = query.where(func.lower(Run.name).like(f"%{_like_escape(text.lower())}%", escape="\\"))
    if not include_deleted:
        query = query.where(Run.deleted_at.is_(None))
    return query


def run_ids_with_status(session: Session, status: str) -> list[int]:
    """Oldest first: for queued runs, the order they will start in."""
    query = (
        select(Run.id).where(Run.status == require_choice("status", status, RUN_STATUSES)).order_by(Run.id)
    )
    return list(session.scalars(query))


def children_of(session: Session, parent_id: int) -> list[Run]:
    """A sweep's child runs, in the order they were queued."""
    return list(session.scalars(select(Run).where(Run.parent_id == parent_id).order_by(Run.id)))


def evaluations_by_run(session: Session, run_ids: Sequence[int]) -> dict[int, list[Evaluation]]:
    """Per run, its evaluations in the order they were stored (a training run's final policy
    first, then its best)."""
    out: dict[int, list[Evaluation]] = {}
    query = select(Evaluation).where(Evaluation.run_id.in_(run_ids)).order_by(Evaluation.id)
    for evaluation in session.scalars(query):
        out.setdefault(evaluation.run_id, []).append(evaluation)
    return out


def env_steps_of(session: Session, run_ids: Sequence[int]) -> dict[int, int]:
    """Per run, the env steps of its recorded episodes (the last episode's running count)."""
    query = (
        select(EpisodeMetric.run_id, func.max(EpisodeMetric.env_steps))
        .where(EpisodeMetric.run_id.in_(run_ids))
        .group_by(EpisodeMetric.run_id)
    )
    return {run_id: int(steps) for run_id, steps in session.execute(query)}


def running_sweeps(session: Session) -> list[Run]:
    return list(session.scalars(select(Run).where(Run.kind == "sweep", Run.status == "running")))


def soft_delete_run(session: Session, run_id: int) -> None:
    """Hidden from lists and lookups; its rows and files stay (an audit trail is never lost)."""
    session.execute(update(Run).where(Run.id == run_id).values(deleted_at=utcnow()))


def get_run(session: Session, run_id: int) -> Run | None:
    return session.get(Run, run_id)


def episode_count(session: Session, run_id: int) -> int:
    return session.scalar(
        select(func.count()).select_from(EpisodeMetric).where(EpisodeMetric.run_id == run_id)
    )


def episodes(session: Session, run_id: int, start: int = 0, limit: int | None = None) -> list[EpisodeMetric]:
    query = (
        select(EpisodeMetric)
        .where(EpisodeMetric.run_id == run_id, EpisodeMetric.index >= start)
        .order_by(EpisodeMetric.index)
    )
    if limit is not None:
        query = query.limit(limit)
    return list(session.scalars(query))


def evaluations_of(session: Session, run_id: int) -> list[Evaluation]:
    return list(
        session.scalars(select(Evaluation).where(Evaluation.run_id == run_id).order_by(Evaluation.id))
    )


def last_episode(session: Session, run_id: int) -> EpisodeMetric | None:
    return session.scalars(
        select(EpisodeMetric)
        .where(EpisodeMetric.run_id == run_id)
        .order_by(EpisodeMetric.index.desc())
        .limit(1)
    ).first()


EPISODE_AVERAGES = ("episode_return", "length", "average_return", "q0", "epsilon")
EPISODE_FIELDS = (
    "index",
    "stage",
    "episode_return",
    "length",
    "success",
    "average_return",
    "q0",
    "epsilon",
    "env_steps",
    "wall_time",
)


def episode_rows(session: Session, run_id: int, start: int, end: int) -> list[dict[str, Any]]:
    """Episodes ``start <= index < end`` as plain dicts (a Core query: no ORM objects to build,
    which is most of the cost of a long plot)."""
    m = EpisodeMetric
    query = (
        select(*[getattr(m, name) for name in EPISODE_FIELDS])
        .where(m.run_id == run_id, m.index >= start, m.index < end)
        .order_by(m.index)
    )
    return [dict(zip(EPISODE_FIELDS, row, strict=True)) for row in session.execute(query)]


def episode_buckets(session: Session, run_id: int, start: int, end: int, bucket: int) -> list[dict[str, Any]]:
    """Episodes ``start <= index < end`` averaged ``bucket`` at a time (for plots of long runs);
    each point carries its first index, the bucket's success rate and its last env step count."""
    m = EpisodeMetric
    group = ((m.index - start) // bucket).label("bucket")  # floor division, rendered per dialect
    query = (
        select(
            func.min(m.index).label("index"),
            func.max(m.stage).label("stage"),
            *[func.avg(getattr(m, name)).label(name) for name in EPISODE_AVERAGES],
            func.avg(cast(m.success, Integer)).label("success"),
            func.max(m.env_steps).label("env_steps"),
            func.max(m.wall_time).label("wall_time"),
        )
        .where(m.run_id == run_id, m.index >= start, m.index < end)
        .group_by(group)
        .order_by(group)
    )
    averaged = (*EPISODE_AVERAGES, "success", "wall_time")  # PostgreSQL averages come as Decimal
    rows = []
    for row in session.execute(query):
        values = dict(row._mapping)
        rows.append({k: (float(v) if k in averaged and v is not None else v) for k, v in values.items()})
    return rows


def artifacts(session: Session, kind: str | None = None, run_id: int | None = None) -> list[Artifact]:
    query = select(Artifact).join(Run).where(Run.deleted_at.is_(None)).order_by(Artifact.id.desc())
    if kind:
        query = query.where(Artifact.kind == kind)
    if run_id is not None:
        query = query.where(Artifact.run_id == run_id)
    return list(session.scalars(query))


def get_artifact(session: Session, artifact_id: int) -> Artifact | None:
    return session.get(Artifact, artifact_id)


def trajectories_of(session: Session, evaluation_run_id: int) -> list[Trajectory]:
    """Recorded episodes of an evaluation job (or a training run), in recording order."""
    return list(
        session.scalars(
            select(Trajectory).where(Trajectory.run_id == evaluation_run_id).order_by(Trajectory.id)
        )
    )


def trajectory_step_counts(session: Session, trajectory_ids: Sequence[int]) -> dict[int, int]:
    if not trajectory_ids:
        return {}
    query = (
        select(TrajectoryStep.trajectory_id, func.count())
        .where(TrajectoryStep.trajectory_id.in_(trajectory_ids))
        .group_by(TrajectoryStep.trajectory_id)
    )
    return dict(session.execute(query).all())


def runs_with_trajectories(session: Session, limit: int = 50) -> list[tuple[Run, int]]:
    """The newest visible runs that recorded episodes for replay, with how many."""
    counts = (
        select(Trajectory.run_id, func.count().label("count"))
        .where(Trajectory.run_id.is_not(None))
        .group_by(Trajectory.run_id)
        .subquery()
    )
    query = (
        select(Run, counts.c.count)
        .join(counts, counts.c.run_id == Run.id)
        .where(Run.deleted_at.is_(None))
        .order_by(Run.id.desc())
        .limit(limit)
    )
    return [(run, int(count)) for run, count in session.execute(query)]


def audit_entries(session: Session, limit: int = 50, before_id: int | None = None) -> list[AuditEntry]:
    """The audit log, newest first (``before_id`` pages further back)."""
    query = select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)
    if before_id is not None:
        query = query.where(AuditEntry.id < before_id)
    return list(session.scalars(query))


def run_figures(session: Session, run_ids: Sequence[int]) -> dict[int, tuple[int | None, float | None]]:
    """Per run: the stage of its last episode and its first evaluation's success rate (a
    training run's final policy; an evaluation's first step limit), for run tables."""
    if not run_ids:
        return {}
    last_stage = (
        select(EpisodeMetric.stage)
        .where(EpisodeMetric.run_id == Run.id)
        .order_by(EpisodeMetric.index.desc())
        .limit(1)
        .scalar_subquery()
    )
    first_success = (
        select(Evaluation.success_rate)
        .where(Evaluation.run_id == Run.id)
        .order_by(Evaluation.id)
        .limit(1)
        .scalar_subquery()
    )
    query = select(Run.id, last_stage, first_success).where(Run.id.in_(run_ids))
    return {run_id: (stage, success) for run_id, stage, success in session.execute(query)}
