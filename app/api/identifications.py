"""Identifications: fit the robot's motion from its fires as a background job, and read the fit
(its intervals and warnings) and the fitted model back (docs/identification.md)."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, Query

from app.api.deps import AppSettings, Registry, RunId, Runner, visible_run
from app.api.errors import responses
from app.api.schemas.identifications import FiresCsv, FiresRead, IdentificationLaunch, IdentificationOut
from app.api.schemas.runs import RunOut
from app.api.views import run_out, serve_runs_of_kind
from app.config import Settings
from app.db import repository
from app.jobs.identify import MODEL, REPORT
from app.jobs.specs.identify import FireIn
from lcn_core.errors import ConfigError

router = APIRouter(prefix="/api/identifications", tags=["identifications"], responses=responses(401, 422))


@router.post("", status_code=202, response_model=RunOut, responses=responses(413, 422))
async def launch_identification(body: IdentificationLaunch, runner: Runner) -> RunOut:
    """Queue an identification of the fires named (runs' fires, fires by hand, fires given)."""
    run_id = runner.submit(body.spec(), name=body.name, tags=body.tags)
    with runner.session() as session:
        return run_out(repository.get_run(session, run_id))


@router.post("/fires-csv", response_model=FiresRead, responses=responses(413, 422))
async def read_fires_csv(body: FiresCsv) -> FiresRead:
    """A lab's CSV of fires read into fires for a launch (the panel sends the file's text here):
    a bad row is a 422 naming the line and the column."""
    from lcn_core.identification.fires import parse_fires_csv

    return FiresRead(fires=[FireIn(**vars(fire)) for fire in parse_fires_csv(body.text, body.name)])


@router.get("/widths", response_model=dict[str, Any], responses=responses(404))
def identification_widths(
    session: Registry,
    runs: Annotated[list[int], Query(max_length=100, description="Runs whose fires to fit.")] = [],  # noqa: B006
    by_hand: bool = False,
) -> dict[str, Any]:
    """How wide each part's interval is with the fires so far (an explore run still collecting
    them): per leg and part the fires, the mean and its 95 % interval's half-width, and whether
    every leg has the fires to train on (``enough_per_leg``, docs/identification.md)."""
    from app.jobs.identify import gather
    from app.jobs.specs import IdentifySettings, parse
    from lcn_core.identification.fit import widths

    settings = parse(IdentifySettings, {"runs": runs, "by_hand": by_hand})
    try:
        fires = gather(settings, session)
    except ConfigError as error:
        if error.field == "fires":  # none yet: nothing measured
            return widths([])
        raise
    return widths(fires)


serve_runs_of_kind(router, "identify", "Identification runs, newest first.")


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
    report, model = _read(settings, run_id, REPORT), _read(settings, run_id, MODEL)
    return IdentificationOut(
        run=run_out(run), request=request, report=report, model=model, curves=_curves(report, model)
    )


def _curves(report: dict[str, Any] | None, model: dict[str, Any] | None) -> dict[str, Any] | None:
    if not report or not model or "measured" not in report:
        return None
    from lcn_core.identification.curves import density_curves
    from lcn_core.sim.motion import MotionModel

    thesis = MotionModel.from_dict(report["thesis"]) if report.get("thesis") else None
    return density_curves(report["measured"], MotionModel.from_dict(model), thesis)
