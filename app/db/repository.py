"""Registry reads and writes. Route handlers, the CLI and workers call these, never raw SQL."""

from __future__ import annotations

import hashlib
import subprocess
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from sqlalchemy import func, insert, select, update
from sqlalchemy.orm import Session

import lcn_core
from app.db.models import (
    FINISHED_STATUSES,
    RUN_KINDS,
    RUN_STATUSES,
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
from lcn_core.errors import require_choice

REPO = Path(__file__).resolve().parents[2]


def git_commit() -> str | None:
    """The checkout's commit, or None outside a git checkout."""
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
    now = utcnow()
    session.execute(
        update(Run)
        .where(Run.id == run_id)
        .values(status="running", started_at=now, heartbeat_at=now, executor_handle=executor_handle)
    )


def heartbeat(session: Session, run_id: int) -> None:
    session.execute(update(Run).where(Run.id == run_id).values(heartbeat_at=utcnow()))


def finish_run(
    session: Session, run_id: int, status: str, error: str | None = None, exit_code: int | None = None
) -> None:
    require_choice("status", status, FINISHED_STATUSES)
    session.execute(
        update(Run)
        .where(Run.id == run_id)
        .values(status=status, finished_at=utcnow(), error=error, exit_code=exit_code)
    )


def mark_interrupted(session: Session) -> list[int]:
    """Runs left ``running`` by a server that died: now ``interrupted``; returns their ids."""
    ids = list(session.scalars(select(Run.id).where(Run.status == "running")))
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
    rig_run_id: int | None = None,
) -> AuditEntry:
    """The audit log's only write: entries are never updated or deleted."""
    entry = AuditEntry(
        actor=actor, command=command, arguments=arguments, result=result, rig_run_id=rig_run_id
    )
    session.add(entry)
    session.flush()
    return entry


def list_runs(
    session: Session, limit: int = 50, status: str | None = None, kind: str | None = None
) -> list[Run]:
    query = select(Run).order_by(Run.id.desc()).limit(limit)
    if status:
        query = query.where(Run.status == require_choice("status", status, RUN_STATUSES))
    if kind:
        query = query.where(Run.kind == require_choice("kind", kind, RUN_KINDS))
    return list(session.scalars(query))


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
