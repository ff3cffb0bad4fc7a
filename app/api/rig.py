"""The rig: state, the controller lease, arm, disarm, jog, goto, fire leg k (the thesis's
``set_k``), home, stop, e-stop, reset.

Bodies are validated first (bad input is a 422 and never reaches a motor). Controlling commands
need the lease (``X-Rig-Lease``); disarm, stop and e-stop never do. A command the rig's state does
not allow (fire while disarmed, anything while e-stopped, no lease) is a 409; a hardware fault or a
missing rig a 503. Commands run on the rig's worker thread: the event loop only waits for them.
"""

from __future__ import annotations

import asyncio
import functools
from dataclasses import asdict
from typing import Annotated, Any

from fastapi import APIRouter, Header, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from app.api.errors import Conflict, Invalid, Unavailable, responses
from app.api.schemas import (
    AuditOut,
    DeployLaunch,
    FireOut,
    FireRequest,
    GotoRequest,
    JogRequest,
    LeaseOut,
    LeaseRequest,
    RigCommandOut,
    RigStateOut,
    RunOut,
)
from app.api.security import AUTH_SCOPE_KEY
from app.db import repository
from app.rig_service import MAKE_SAFE, RigService
from lcn_core.rig.apt.kdc101 import RigError
from lcn_core.rig.laser import RigRefused

router = APIRouter(prefix="/api/rig", tags=["rig"], responses=responses(401, 409, 422, 503))
LeaseHeader = Annotated[str | None, Header(alias="X-Rig-Lease", max_length=64)]


def rig_service(request: Request) -> RigService:
    service = request.app.state.rig
    if service is None:
        raise Unavailable(f"no rig is connected: {request.app.state.rig_error}")
    return service


def state_out(service: RigService) -> RigStateOut:
    state = service.state()
    lease = service.lease
    live = lease is not None and lease.expires_in() > 0
    return RigStateOut(
        connected=True,
        kind=state.kind,
        interlock=state.interlock,
        reason=state.reason,
        armed=state.armed,
        spot_mm=state.spot_mm,
        motor_mm=state.motor_mm,
        homed=state.homed,
        pose=None if state.pose is None else state.pose.to_dict(),
        fires=state.fires,
        watchdog_trips=state.watchdog_trips,
        commands=state.commands,
        last_error=state.last_error,
        events=state.events,
        lease_holder=lease.holder if live else None,
        lease_expires_in_s=lease.expires_in() if live else None,
    )


async def command(request: Request, name: str, lease_id: str | None, **arguments: Any) -> RigCommandOut:
    service = rig_service(request)
    actor = f"api ({request.scope.get(AUTH_SCOPE_KEY, '?')})"
    try:
        if name in MAKE_SAFE:  # its own threads: never queued behind the shared pool's requests
            loop = asyncio.get_running_loop()
            call = functools.partial(service.run, name, lease_id, actor, **arguments)
            result = await loop.run_in_executor(service.safety_pool, call)
        else:
            result = await run_in_threadpool(service.run, name, lease_id, actor, **arguments)
    except RigRefused as error:
        raise Conflict(str(error)) from None
    except RigError as error:
        raise Unavailable(f"rig fault: {error}") from None
    fire = FireOut(**asdict(result)) if name == "fire" else None
    return RigCommandOut(command=name, status="ok", fire=fire, state=state_out(service))


@router.get("", response_model=RigStateOut)
async def rig_state(request: Request) -> RigStateOut:
    """The interlock state, where the laser points, the robot's pose, the lease and recent events."""
    return state_out(rig_service(request))


@router.get("/audit", response_model=list[AuditOut])
async def audit_log(
    request: Request,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
    before_id: Annotated[int | None, Query(ge=1, le=2**62)] = None,
) -> list[AuditOut]:
    """Every rig command, refused ones included, newest first (``before_id`` pages back)."""
    with request.app.state.registry.begin() as session:
        return [AuditOut.model_validate(e) for e in repository.audit_entries(session, limit, before_id)]


@router.post("/lease", response_model=LeaseOut)
async def take_lease(body: LeaseRequest, request: Request, lease_id: LeaseHeader = None) -> LeaseOut:
    """Take control of the rig (or renew your lease: send its X-Rig-Lease)."""
    service = rig_service(request)
    try:
        lease = service.acquire(body.holder, lease_id, join=body.join)
    except RigRefused as error:
        raise Conflict(str(error)) from None
    return LeaseOut(lease_id=lease.lease_id, holder=lease.holder, expires_in_s=lease.expires_in())


@router.delete("/lease", status_code=204)
async def release_lease(request: Request, lease_id: LeaseHeader = None) -> Response:
    rig_service(request).release(lease_id)
    return Response(status_code=204)


@router.post("/arm", response_model=RigCommandOut)
async def arm(request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    return await command(request, "arm", lease_id)


@router.post("/disarm", response_model=RigCommandOut)
async def disarm(request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    """Laser output off and disarmed (no lease needed)."""
    return await command(request, "disarm", lease_id)


@router.post("/jog", response_model=RigCommandOut)
async def jog(body: JogRequest, request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    """Move the laser spot by (dx, dy) mm in the workspace."""
    return await command(request, "jog", lease_id, **body.model_dump())


@router.post("/goto", response_model=RigCommandOut)
async def goto(body: GotoRequest, request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    """Aim the laser spot at (x, y) mm in the workspace."""
    return await command(request, "goto", lease_id, **body.model_dump())


@router.post("/fire", response_model=RigCommandOut)
async def fire(body: FireRequest, request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    """Fire leg k (1 left, 2 middle, 3 right) for ``duration_s``: aims at the leg, waits for the
    mirror to settle, then opens the laser. Needs an armed rig."""
    return await command(request, "fire", lease_id, **body.model_dump())


@router.post("/home", response_model=RigCommandOut)
async def home(request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    return await command(request, "home", lease_id)


@router.post("/stop", response_model=RigCommandOut)
async def stop(request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    """Stop both axes and turn the laser off (the rig stays armed; no lease needed)."""
    return await command(request, "stop", lease_id)


@router.post("/estop", response_model=RigCommandOut)
async def estop(request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    """Emergency stop: laser off, axes stopped, disarmed; latched until reset (no lease needed)."""
    return await command(request, "estop", lease_id)


@router.post("/reset", response_model=RigCommandOut)
async def reset(request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    """Clear a latched e-stop or fault; the rig comes back disarmed."""
    return await command(request, "reset", lease_id)


@router.post("/robot/reset", response_model=RigCommandOut)
async def reset_robot(request: Request, lease_id: LeaseHeader = None) -> RigCommandOut:
    """Simulated rig only: put the robot back at its start pose."""
    return await command(request, "reset_robot", lease_id)


@router.post("/runs", status_code=202, response_model=RunOut, responses=responses(404))
async def launch_deploy(body: DeployLaunch, request: Request, lease_id: LeaseHeader = None) -> RunOut:
    """A closed-loop run (a "deploy" run in the registry, with its trajectories and audit entries):
    observe -> the policy's action -> fire that leg -> settle, episode after episode. Needs the
    lease and an armed rig; one runs at a time (a second is a 409 naming it);
    ``POST /api/runs/ID/cancel`` or a stop ends it (laser off)."""
    service = rig_service(request)
    if (body.policy_id is None) == (body.baseline is None):
        raise Invalid("give exactly one of policy_id (a registry policy) or baseline")
    try:
        holder = service.claim_deploy(lease_id)  # one closed loop at a time, checked atomically
    except RigRefused as error:
        raise Conflict(str(error)) from None
    try:
        return await start_claimed_deploy(request, service, body, holder)
    finally:
        service.release_deploy()  # a no-op once the run started


async def start_claimed_deploy(
    request: Request, service: RigService, body: DeployLaunch, holder: str
) -> RunOut:
    from app.api.artifact_files import policy_file
    from app.api.views import run_out
    from lcn_core.rig.closed_loop import EdgeRule
    from lcn_core.rl.policies import resolve_policy

    factory = request.app.state.registry
    with factory.begin() as session:
        reference = body.baseline or policy_file(session, request.app.state.settings, body.policy_id)
    if body.baseline == "edge":
        policy = EdgeRule()
    else:
        policy = await run_in_threadpool(resolve_policy, reference, service.stage, body.max_steps)
    job = {
        "job": "deploy",
        **body.model_dump(exclude={"name", "tags"}),
        "policy": reference,
        "targets": [list(t) for t in body.targets] if body.targets else None,
    }
    what = body.baseline or f"policy {body.policy_id}"
    name = body.name or f"deploy {what} on the {service.rig.kind} rig"
    with factory.begin() as session:
        # created running: the job runner only starts queued runs, and this one is the rig service's
        run_id = repository.create_run(session, "deploy", name, job, tags=body.tags, status="running").id
    service.start_deploy(run_id, job, policy, holder)
    with factory.begin() as session:
        return run_out(repository.get_run(session, run_id))
