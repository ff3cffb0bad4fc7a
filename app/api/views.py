"""How registry rows become API bodies: runs, pages of runs, artifacts, episodes, a run's summary.

Not a router: the routers, the event stream and the viser panel all present runs the same way
through these functions, so no router needs to import another. The one list endpoint that several
routers share (a kind's runs, a page at a time) is added to the router that asks for it
(:func:`serve_runs_of_kind`).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from app.api.deps import PageLimit, PageOffset, Registry
from app.api.schemas.runs import ArtifactOut, RunListItem, RunOut, RunPage
from app.db import repository
from app.db.models import Artifact, EpisodeMetric, Run


def run_out(run: Run) -> RunOut:
    return RunOut.model_validate(run)


def artifact_out(artifact: Artifact) -> ArtifactOut:
    if artifact.kind == "analysis":
        download = f"/api/analyses/{artifact.run_id}/files/{artifact.role}"
    else:
        plural = "policies" if artifact.kind == "policy" else "checkpoints"
        download = f"/api/{plural}/{artifact.id}/download"
    fields = {k: getattr(artifact, k) for k in ArtifactOut.model_fields if k != "download"}
    return ArtifactOut.model_validate({**fields, "download": download})


def episode_out(row: EpisodeMetric | dict[str, Any]) -> dict[str, Any]:
    """An episode as the API shows it (success as a rate: a bucket's mean). Serialised with
    orjson, which writes numbers that are not finite as null."""
    values = row if isinstance(row, dict) else {k: getattr(row, k) for k in repository.EPISODE_FIELDS}
    out = {k: values[k] for k in repository.EPISODE_FIELDS}
    out["success"] = float(out["success"])
    return out


def run_page(session: Any, limit: int, offset: int, **filters: Any) -> RunPage:
    """One page of runs with the figures run tables show (stage, success)."""
    items = repository.list_runs(session, limit=limit, offset=offset, **filters)
    total = repository.count_runs(session, **filters)
    figures = repository.run_figures(session, [r.id for r in items])
    fires = repository.fire_counts(session, [r.id for r in items if r.kind == "deploy"])
    rows = [list_item(r, *figures.get(r.id, (None, None)), fires.get(r.id)) for r in items]
    return RunPage(items=rows, total=total, limit=limit, offset=offset)


def serve_runs_of_kind(router: APIRouter, kind: str, about: str) -> None:
    """``GET`` on ``router``'s own path: the runs of one ``kind``, newest first, a page at a time
    (the list endpoint of each kind's router: evaluations, identifications)."""

    async def listing(session: Registry, limit: PageLimit = 50, offset: PageOffset = 0) -> RunPage:
        return run_page(session, limit, offset, kind=kind)

    plural = router.prefix.rsplit("/", 1)[-1]
    router.get("", response_model=RunPage, name=f"list_{plural}", description=about)(listing)


def list_item(
    run: Run, stage: int | None, success_rate: float | None, fires: int | None = None
) -> RunListItem:
    if stage is None and isinstance(run.config.get("stage"), int):
        stage = run.config["stage"]
    if run.kind == "deploy":
        fires = fires or 0
    return RunListItem(**run_out(run).model_dump(), stage=stage, success_rate=success_rate, fires=fires)
