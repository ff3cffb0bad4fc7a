"""The rig: state, arm, disarm, jog, goto, fire leg k (the thesis's ``set_k``), home, stop, e-stop.

Bodies are validated before anything else (bad input is a 422 and never reaches a motor); with no
rig connected every command answers 503 and says so.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

from app.api.errors import Unavailable, responses
from app.api.schemas import FireRequest, GotoRequest, JogRequest, RigCommandOut, RigState

router = APIRouter(prefix="/api/rig", tags=["rig"], responses=responses(401, 422, 503))
NO_RIG = "no rig is connected: start the server with a rig (simulated or hardware) to use these commands"


def connected_rig(request: Request) -> Any:
    rig = getattr(request.app.state, "rig", None)
    if rig is None:
        raise Unavailable(NO_RIG)
    return rig


def command(request: Request, name: str, **arguments: Any) -> RigCommandOut:
    rig = connected_rig(request)
    status = rig.command(name, **arguments)
    return RigCommandOut(command=name, status=status, state=rig.state())


@router.get("", response_model=RigState)
async def rig_state(request: Request) -> RigState:
    return connected_rig(request).state()


@router.post("/arm", response_model=RigCommandOut)
async def arm(request: Request) -> RigCommandOut:
    return command(request, "arm")


@router.post("/disarm", response_model=RigCommandOut)
async def disarm(request: Request) -> RigCommandOut:
    return command(request, "disarm")


@router.post("/jog", response_model=RigCommandOut, responses=responses(422))
async def jog(body: JogRequest, request: Request) -> RigCommandOut:
    """Move the laser spot by (dx, dy) mm in the workspace."""
    return command(request, "jog", **body.model_dump())


@router.post("/goto", response_model=RigCommandOut, responses=responses(422))
async def goto(body: GotoRequest, request: Request) -> RigCommandOut:
    """Aim the laser spot at (x, y) mm in the workspace."""
    return command(request, "goto", **body.model_dump())


@router.post("/fire", response_model=RigCommandOut, responses=responses(409, 422))
async def fire(body: FireRequest, request: Request) -> RigCommandOut:
    """Fire leg k (1 left, 2 middle, 3 right) for ``duration_s``: needs an armed rig."""
    return command(request, "fire", **body.model_dump())


@router.post("/home", response_model=RigCommandOut)
async def home(request: Request) -> RigCommandOut:
    return command(request, "home")


@router.post("/stop", response_model=RigCommandOut)
async def stop(request: Request) -> RigCommandOut:
    """Stop both axes and close the shutter (the rig stays armed)."""
    return command(request, "stop")


@router.post("/estop", response_model=RigCommandOut)
async def estop(request: Request) -> RigCommandOut:
    """Emergency stop: shutter closed, axes stopped, disarmed; latched until reset."""
    return command(request, "estop")
