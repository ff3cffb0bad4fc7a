"""Missions (docs/missions.md): a mission's JSON checked as the planner will read it."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body

from app.api.errors import responses

router = APIRouter(prefix="/api/missions", tags=["missions"], responses=responses(401, 422))


@router.post("/validate", response_model=dict[str, Any], responses=responses(413))
def validate_mission(
    mission: Annotated[dict[str, Any], Body(description="The mission (docs/missions.md).")],
) -> dict[str, Any]:
    """The mission as read (every default filled in) and what it asks, or 422 naming the first
    mistake: a field out of range, a waypoint in a zone or outside the dish, zones that leave no
    way between two waypoints."""
    from lcn_core.missions.mission import Mission

    read = Mission.from_dict(mission)
    return {"mission": read.to_dict(), "summary": read.summary()}
