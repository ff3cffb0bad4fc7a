"""Runs: created, started, beating, ended, listed, hidden."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import String, cast, func, select, update
from sqlalchemy.orm import Session

import lcn_core
from app.db.models import (
    Run,
    utcnow,
)
from app.db.repository.provenance import git_commit
from app.db.statuses import ACTIVE_STATUSES, FINISHED_STATUSES, RUN_KINDS, RUN_STATUSES
from lcn_core.errors import require_choice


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


def mark_running(
    session: Session, run_id: int, executor_handle: str | None = None, alive: bool = True
) -> None:
    """A queued (or already running) run is running from now; a run that has ended stays ended.

    The runner and its worker both call this, in either order (a warm Ray worker can start
    before the runner's transaction commits), so the handle is only written when given and the
    status never goes back from an end state. ``alive``: the caller is the worker (or the rig's
    loop) itself, so the heartbeat clock starts now. The runner passes False: a job handed to an
    executor may wait for a process or a Ray worker to start (minutes on a busy machine), and
    that wait is not silence.
    """
    now = utcnow()
    values = {"status": "running", "started_at": now} | ({"heartbeat_at": now} if alive else {})
    session.execute(update(Run).where(Run.id == run_id, Run.status.in_(ACTIVE_STATUSES)).values(**values))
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


def runs_with_status(
    session: Session, status: str, limit: int | None = None, parent_id: int | None = None
) -> list[Run]:
    """Oldest first (queued runs: the order they start in); only ``parent_id``'s children if given."""
    query = select(Run).where(Run.status == require_choice("status", status, RUN_STATUSES)).order_by(Run.id)
    if parent_id is not None:
        query = query.where(Run.parent_id == parent_id)
    return list(session.scalars(query.limit(limit)))


def children_of(session: Session, parent_id: int) -> list[Run]:
    """A sweep's child runs, in the order they were queued."""
    return list(session.scalars(select(Run).where(Run.parent_id == parent_id).order_by(Run.id)))


def running_sweeps(session: Session) -> list[Run]:
    return list(session.scalars(select(Run).where(Run.kind == "sweep", Run.status == "running")))


def soft_delete_run(session: Session, run_id: int) -> None:
    """Hidden from lists and lookups; its rows and files stay (an audit trail is never lost)."""
    session.execute(update(Run).where(Run.id == run_id).values(deleted_at=utcnow()))


def get_run(session: Session, run_id: int) -> Run | None:
    return session.get(Run, run_id)
