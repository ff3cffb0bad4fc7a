"""The job queue: which runs hold a slot and which wait."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.deps import AppSettings, Registry, Runner
from app.api.errors import responses
from app.api.schemas.service import JobsOut
from app.db import repository

router = APIRouter(tags=["jobs"], responses=responses(401))


@router.get("/api/jobs", response_model=JobsOut)
async def jobs(session: Registry, settings: AppSettings, runner: Runner) -> JobsOut:
    """Which runs hold a job slot and which wait for one, in the order they will start."""
    return JobsOut(
        running=repository.run_ids_with_status(session, "running"),
        queued=repository.run_ids_with_status(session, "queued"),
        max_parallel_jobs=runner.executor.capacity(),
        executor=settings.executor,
        run_jobs=settings.run_jobs,
    )
