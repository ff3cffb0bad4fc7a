"""What route handlers share, as dependencies (no handler reads ``request.app.state`` itself): a
registry session per request, the registry's session factory, the job runner, the settings, the
rig service, the upload inspector, the answer cache, the credentials, and who is asking."""

from __future__ import annotations

from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, Path, Query, Request
from sqlalchemy.orm import Session, sessionmaker

from app.api.cache import RunAnswerCache
from app.api.errors import NotFound, Unavailable
from app.api.security import AUTH_SCOPE_KEY, Credentials
from app.config import Settings
from app.db import repository
from app.db.models import Run
from app.jobs.runner import JobRunner
from app.rig_service import RigService
from app.upload_inspector import UploadInspector


async def registry_session(request: Request) -> AsyncIterator[Session]:
    """One transaction per request, on the event loop like the handlers themselves.

    The handlers are ``async`` and query the registry in the loop's thread on purpose: the
    queries take a millisecond or two, and SQLite's driver hands the GIL back and forth for every
    row it steps, which with a pool of threads under load turns 2 ms into 100 ms (a GIL convoy).
    """
    with request.app.state.factory.begin() as session:
        yield session


async def job_runner(request: Request) -> JobRunner:  # async: no thread-pool hop for a lookup
    return request.app.state.jobs


async def settings(request: Request) -> Settings:
    return request.app.state.settings


async def session_factory(request: Request) -> sessionmaker[Session]:
    return request.app.state.factory


async def rig_control(request: Request) -> RigService:
    """The rig service, or 503 naming why there is none."""
    service = request.app.state.rig
    if service is None:
        raise Unavailable(f"no rig is connected: {request.app.state.rig_error}")
    return service


@dataclass(frozen=True)
class RigSlot:
    """The rig service or why there is none, for routes whose body is checked first (a
    dependency that raised would answer 503 before a bad body's 422)."""

    service: RigService | None
    missing: str | None

    def get(self) -> RigService:
        if self.service is None:
            raise Unavailable(f"no rig is connected: {self.missing}")
        return self.service


async def rig_slot(request: Request) -> RigSlot:
    return RigSlot(request.app.state.rig, request.app.state.rig_error)


async def answer_cache(request: Request) -> RunAnswerCache:
    return request.app.state.run_cache


async def upload_inspector(request: Request) -> UploadInspector:
    return request.app.state.inspector


async def credentials(request: Request) -> Credentials:
    return request.app.state.credentials


async def actor(request: Request) -> str:
    """Who asks, as the audit log names it."""
    return f"api ({request.scope.get(AUTH_SCOPE_KEY, '?')})"


Registry = Annotated[Session, Depends(registry_session)]
Factory = Annotated[sessionmaker[Session], Depends(session_factory)]
RigControl = Annotated[RigService, Depends(rig_control)]
RigAfterBody = Annotated[RigSlot, Depends(rig_slot)]
Cache = Annotated[RunAnswerCache, Depends(answer_cache)]
AppCredentials = Annotated[Credentials, Depends(credentials)]
Actor = Annotated[str, Depends(actor)]
Runner = Annotated[JobRunner, Depends(job_runner)]
AppSettings = Annotated[Settings, Depends(settings)]
Inspector = Annotated[UploadInspector, Depends(upload_inspector)]
RunId = Annotated[int, Path(ge=1, le=2**31 - 1, description="A run's id.")]
ArtifactId = Annotated[int, Path(ge=1, le=2**31 - 1, description="An artifact's id.")]
Index = Annotated[int, Path(ge=0, le=10_000, description="Position in recording order, from 0.")]
PageLimit = Annotated[int, Query(ge=1, le=500, description="At most this many rows.")]
PageOffset = Annotated[int, Query(ge=0, le=2**31 - 1, description="Skip this many rows first.")]


def visible_run(session: Session, run_id: int, kind: str | None = None) -> Run:
    """The run, or 404 when it does not exist, was deleted, or is not of ``kind``."""
    run = repository.get_run(session, run_id)
    if run is None or run.deleted_at is not None or (kind is not None and run.kind != kind):
        what = {
            "train": "train run",
            "evaluate": "evaluation",
            "analysis": "analysis",
            "sweep": "sweep",
            "identify": "identification",
        }.get(kind or "", "run")
        raise NotFound(f"no {what} {run_id}")
    return run
