"""What route handlers share: a registry session per request, the job runner, the settings."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, Path, Request
from sqlalchemy.orm import Session

from app.api.errors import NotFound
from app.config import Settings
from app.db import repository
from app.db.models import Run
from app.jobs.runner import JobRunner


async def registry_session(request: Request) -> AsyncIterator[Session]:
    """One transaction per request, on the event loop like the handlers themselves.

    The handlers are ``async`` and query the registry in the loop's thread on purpose: the
    queries take a millisecond or two, and SQLite's driver hands the GIL back and forth for every
    row it steps, which with a pool of threads under load turns 2 ms into 100 ms (a GIL convoy).
    """
    with request.app.state.registry.begin() as session:
        yield session


async def job_runner(request: Request) -> JobRunner:  # async: no thread-pool hop for a lookup
    return request.app.state.jobs


async def settings(request: Request) -> Settings:
    return request.app.state.settings


Registry = Annotated[Session, Depends(registry_session)]
Runner = Annotated[JobRunner, Depends(job_runner)]
AppSettings = Annotated[Settings, Depends(settings)]
RunId = Annotated[int, Path(ge=1, le=2**31 - 1, description="A run's id.")]
ArtifactId = Annotated[int, Path(ge=1, le=2**31 - 1, description="An artifact's id.")]
Index = Annotated[int, Path(ge=0, le=10_000, description="Position in recording order, from 0.")]


def visible_run(session: Session, run_id: int, kind: str | None = None) -> Run:
    """The run, or 404 when it does not exist, was deleted, or is not of ``kind``."""
    run = repository.get_run(session, run_id)
    if run is None or run.deleted_at is not None or (kind is not None and run.kind != kind):
        what = {"train": "train run", "evaluate": "evaluation", "analysis": "analysis", "sweep": "sweep"}.get(
            kind or "", "run"
        )
        raise NotFound(f"no {what} {run_id}")
    return run
