"""The online estimator's snapshots (docs/adaptation.md): a deploy run's view of its robot over
the fires, and every run's together, so how a robot has aged is one query."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query

from app.api.deps import Registry, RunId, visible_run
from app.api.errors import NotFound, responses
from app.db import repository
from lcn_core.sim.motion import COMPONENTS, LEGS

router = APIRouter(prefix="/api", tags=["estimates"], responses=responses(401, 422))

Leg = Literal[LEGS]  # type: ignore[valid-type]  # "left", "middle", "right"
Part = Literal[COMPONENTS]  # type: ignore[valid-type]  # "pre_turn_deg", "advance", "post_turn_deg"


@router.get("/runs/{run_id}/estimates", response_model=dict[str, Any], responses=responses(404))
def run_estimates(run_id: RunId, session: Registry) -> dict[str, Any]:
    """An adaptive deploy run's estimate of each leg's parts, every 25 fires, at each alarm and
    where the run ended, beside the model in use then and the plan that was in use; oldest
    first (none for a run that did not adapt)."""
    visible_run(session, run_id)
    return {"run_id": run_id, "estimates": repository.estimates_of(session, run_id)}


@router.get("/estimates/latest", response_model=dict[str, Any], responses=responses(404))
def latest_estimate(session: Registry) -> dict[str, Any]:
    """The newest snapshot any adaptive deploy run kept, and the robot it describes as a motion
    model (each part the estimate's normal where enough fires measured it, else the model in use's):
    what the Identify page starts from instead of from scratch, ready to train on."""
    from lcn_core.identification.online import model_from_snapshot

    latest = repository.latest_estimate(session)
    if latest is None:
        raise NotFound("no estimate kept yet: an adaptive closed loop keeps one every 25 fires")
    name = f"estimate of deploy run {latest['run_id']} at fire {latest['fires']}"
    return {**latest, "model": model_from_snapshot(latest, name).to_dict()}


@router.get("/estimates", response_model=dict[str, Any])
def estimate_history(
    session: Registry,
    leg: Leg | None = None,
    part: Part | None = None,
    since: Annotated[datetime | None, Query(description="From this time (ISO 8601).")] = None,
    until: Annotated[datetime | None, Query(description="Up to this time (ISO 8601).")] = None,
    limit: Annotated[int, Query(ge=1, le=100_000)] = 10_000,
) -> dict[str, Any]:
    """Every deploy run's snapshots of a leg's part (all when not given) between two times,
    oldest first: "how has my robot aged over the last week"."""
    rows = repository.estimate_history(session, leg, part, since, until, limit)
    return {"estimates": rows}
