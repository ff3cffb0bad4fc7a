"""Liveness (no token needed), the version, and the job queue."""

from __future__ import annotations

import platform

from fastapi import APIRouter
from sqlalchemy import select

import lcn_core
from app.api.deps import AppSettings, Registry, Runner
from app.api.errors import responses
from app.api.schemas import JobsOut, VersionOut
from app.db.models import Run
from app.db.repository import git_commit
from lcn_core.sim import ENV_ID

router = APIRouter(tags=["service"])


@router.get("/health")
async def health() -> dict[str, str]:
    """The service answers and knows its simulator (open to all: monitoring needs no token)."""
    return {"status": "ok", "version": lcn_core.__version__, "simulator": ENV_ID}


@router.get("/version", response_model=VersionOut, responses=responses(401))
async def version() -> VersionOut:
    import torch

    return VersionOut(
        version=lcn_core.__version__,
        git_commit=git_commit(),
        simulator=ENV_ID,
        python=platform.python_version(),
        torch=torch.__version__,
    )


@router.get("/api/jobs", response_model=JobsOut, responses=responses(401))
async def jobs(session: Registry, runner: Runner, settings: AppSettings) -> JobsOut:
    """Which runs hold a job slot and which wait for one, in the order they will start."""
    running = list(session.scalars(select(Run.id).where(Run.status == "running").order_by(Run.id)))
    queued = list(session.scalars(select(Run.id).where(Run.status == "queued").order_by(Run.id)))
    return JobsOut(
        running=running,
        queued=queued,
        max_parallel_jobs=settings.max_parallel_jobs,
        run_jobs=settings.run_jobs,
    )
