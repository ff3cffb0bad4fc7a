"""Files a run left (policies, checkpoints, analyses): their path inside the data folder and sha256."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import (
    Artifact,
    Run,
)
from app.db.repository.provenance import sha256_of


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


def artifacts(session: Session, kind: str | None = None, run_id: int | None = None) -> list[Artifact]:
    query = select(Artifact).join(Run).where(Run.deleted_at.is_(None)).order_by(Artifact.id.desc())
    if kind:
        query = query.where(Artifact.kind == kind)
    if run_id is not None:
        query = query.where(Artifact.run_id == run_id)
    return list(session.scalars(query))


def get_artifact(session: Session, artifact_id: int) -> Artifact | None:
    return session.get(Artifact, artifact_id)
