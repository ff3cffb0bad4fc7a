"""The rig's audit log: append-only (nothing here updates or deletes it)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import (
    AuditEntry,
)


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


def audit_entries(session: Session, limit: int = 50, before_id: int | None = None) -> list[AuditEntry]:
    """The audit log, newest first (``before_id`` pages further back)."""
    query = select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit)
    if before_id is not None:
        query = query.where(AuditEntry.id < before_id)
    return list(session.scalars(query))


def deploy_audit(session: Session, run_id: int, commands: tuple[str, ...]) -> list[AuditEntry]:
    """A deploy run's own entries of these commands, oldest first (their result names the run:
    "deploy run N..." as the closed loop writes it)."""
    query = (
        select(AuditEntry)
        .where(AuditEntry.command.in_(commands), AuditEntry.result.like(f"deploy run {run_id}:%"))
        .order_by(AuditEntry.id)
    )
    return list(session.scalars(query))
