"""Identifications: fit the robot's motion from its fires as a background job, and read the fit
(its intervals and warnings) and the fitted model back (docs/identification.md)."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Query

from app.api.deps import AppSettings, Registry, RunId, Runner, visible_run
from app.api.errors import responses
from app.api.schemas.identifications import IdentificationLaunch, IdentificationOut
from app.api.schemas.runs import RunOut, RunPage
from app.api.views import run_out, run_page
from app.config import Settings
from app.db import repository
from app.jobs.identify import MODEL, REPORT

router = APIRouter(prefix="/api/identifications", tags=["identifications"], responses=responses(401, 422))


@router.post("", status_code=202, response_model=RunOut, responses=responses(422))
async def launch_identification(body: IdentificationLaunch, runner: Runner) -> RunOut:
    """Queue an identification of the fires named (runs' fires, fires by hand, fires given)."""
    run_id = runner.submit(body.spec(), name=body.name, tags=body.tags)
    with runner.session() as session:
        return run_out(repository.get_run(session, run_id))


@router.get("", response_model=RunPage)
async def list_identifications(
    session: Registry,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    offset: Annotated[int, Query(ge=0, le=2**31 - 1)] = 0,
) -> RunPage:
    return run_page(session, limit, offset, kind="identify")


def _read(settings: Settings, run_id: int, name: str) -> dict[str, Any] | None:
    try:
        return json.loads((settings.run_dir(run_id) / name).read_text())
    except (OSError, ValueError):
        return None


@router.get("/{run_id}", response_model=IdentificationOut, responses=responses(404))
async def get_identification(run_id: RunId, session: Registry, settings: AppSettings) -> IdentificationOut:
    """The job, what it was asked, and (once it finished) the fit and the fitted model."""
    run = visible_run(session, run_id, kind="identify")
    request = {k: v for k, v in run.config.items() if k != "fires"} | {
        "fires_given": len(run.config.get("fires", []))
    }
    return IdentificationOut(
        run=run_out(run),
        request=request,
        report=_read(settings, run_id, REPORT),
        model=_read(settings, run_id, MODEL),
    )
