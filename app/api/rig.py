"""The rig: state, the controller lease, arm, disarm, jog, goto, fire leg k (the thesis's
``set_k``), home, stop, e-stop, reset.

Bodies are validated first (bad input is a 422 and never reaches a motor). Controlling commands
need the lease (``X-Rig-Lease``); disarm, stop and e-stop never do. A command the rig's state does
not allow (fire while disarmed, anything while e-stopped, no lease) is a 409; a hardware fault or a
missing rig a 503. Commands run on the rig's worker thread: the event loop only waits for them.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import asdict
from functools import partial
from typing import Annotated, Any, TypeVar

from fastapi import APIRouter, Header, Query, Response
from starlette.concurrency import run_in_threadpool

from app.api.artifact_files import identified_model, policy_file
from app.api.deps import Actor, AppSettings, Factory, PageLimit, Registry, RigAfterBody, RigControl, RigSlot
from app.api.errors import Conflict, Unavailable, responses
from app.api.schemas.rig import (
    AuditOut,
    CameraCalibrationOut,
    DeployLaunch,
    FireOut,
    JogHoldOut,
    LeaseOut,
    LeaseRequest,
    RigCommandOut,
    RigStateOut,
    SteeringCalibrationOut,
    SteeringOut,
    SteeringPointOut,
)
from app.api.schemas.runs import RunOut
from app.api.views import run_out
from app.db import repository
from app.jobs import deploy
from app.rig_commands import (
    CameraCalibrationRequest,
    FireRequest,
    GotoRequest,
    JogHoldRequest,
    JogRequest,
    SteeringCalibrationRequest,
)
from app.rig_service import HOLD_LAPSE_S, RigService
from lcn_core.rig.errors import RigError, RigRefused
from lcn_core.rig.steering import FittedSteering
from lcn_core.sim.params import LEGS_BY_K

router = APIRouter(prefix="/api/rig", tags=["rig"], responses=responses(401, 409, 422, 503))
LeaseHeader = Annotated[str | None, Header(alias="X-Rig-Lease", max_length=64)]
Result = TypeVar("Result")


def state_out(service: RigService) -> RigStateOut:
    """The rig's state as the API shows it: the pose as a body, the lease, and every other field
    of the schema as the rig's state has it."""
    state = service.state()
    lease = service.live_lease()
    live = lease is not None
    shown = {
        "connected": True,
        "pose": None if state.pose is None else state.pose.to_dict(),
        "lease_holder": lease.holder if live else None,
        "lease_expires_in_s": lease.expires_in() if live else None,
    }
    rest = RigStateOut.model_fields.keys() - shown.keys()
    return RigStateOut(**shown, **{name: getattr(state, name) for name in rest})


async def controlling(call: Callable[..., Result], *arguments: Any) -> Result:
    """A controlling command on the shared thread pool: refusals are 409s, faults 503s."""
    try:
        return await run_in_threadpool(call, *arguments)
    except RigRefused as error:
        raise Conflict(str(error)) from None
    except RigError as error:
        raise Unavailable(f"rig fault: {error}") from None


async def making_safe(service: RigService, call: Callable[[str], None], actor: str) -> None:
    """Disarm, stop, e-stop on the rig service's own threads: never queued behind requests."""
    try:
        await asyncio.get_running_loop().run_in_executor(service.safety_pool, call, actor)
    except RigError as error:
        raise Unavailable(f"rig fault: {error}") from None


def reply(service: RigService, command: str, fire: FireOut | None = None) -> RigCommandOut:
    return RigCommandOut(command=command, status="ok", fire=fire, state=state_out(service))


async def spot_moved(
    slot: RigSlot, move: Callable[..., object], command: str, lease_id: str | None, actor: str, *to: float
) -> RigCommandOut:
    """The spot moved by ``move`` (a jog, a goto) on the rig in ``slot``, under the lease."""
    service = slot.get()
    await controlling(lambda *arguments: move(service, *arguments), lease_id, actor, *to)
    return reply(service, command)


@router.get("/legs", response_model=dict[int, str])
async def leg_names() -> dict[int, str]:
    """The legs by the thesis's k: what ``leg`` in ``POST /api/rig/fire`` means (no rig needed)."""
    return LEGS_BY_K


@router.get("", response_model=RigStateOut)
async def rig_state(service: RigControl) -> RigStateOut:
    """The interlock state, where the laser points, the robot's pose, the lease and recent events."""
    return state_out(service)


@router.get("/audit", response_model=list[AuditOut])
async def audit_log(
    session: Registry,
    limit: PageLimit = 50,
    before_id: Annotated[int | None, Query(ge=1, le=2**62)] = None,
) -> list[AuditOut]:
    """Every rig command, refused ones included, newest first (``before_id`` pages back)."""
    return [AuditOut.model_validate(e) for e in repository.audit_entries(session, limit, before_id)]


@router.post("/lease", response_model=LeaseOut)
async def take_lease(body: LeaseRequest, slot: RigAfterBody, lease_id: LeaseHeader = None) -> LeaseOut:
    """Take control of the rig (or renew your lease: send its X-Rig-Lease)."""
    service = slot.get()
    try:
        lease = service.acquire(body.holder, lease_id, join=body.join)
    except RigRefused as error:
        raise Conflict(str(error)) from None
    return LeaseOut(lease_id=lease.lease_id, holder=lease.holder, expires_in_s=lease.expires_in())


@router.delete("/lease", status_code=204)
async def release_lease(service: RigControl, lease_id: LeaseHeader = None) -> Response:
    service.release(lease_id)
    return Response(status_code=204)


Command = Callable[[RigService, str], Any]


def _command(path: str, method: Command, *, leased: bool, description: str | None = None) -> None:
    """A command with no body, the service's ``method``: a ``leased`` one needs the caller's
    lease; the others only make the rig safer, so they need none."""
    if leased:

        async def command(service: RigControl, actor: Actor, lease_id: LeaseHeader = None) -> RigCommandOut:
            await controlling(partial(method, service), lease_id, actor)
            return reply(service, method.__name__)

    else:

        async def command(service: RigControl, actor: Actor) -> RigCommandOut:  # type: ignore[misc]
            await making_safe(service, partial(method, service), actor)
            return reply(service, method.__name__)

    router.add_api_route(
        path,
        command,
        methods=["POST"],
        response_model=RigCommandOut,
        name=method.__name__,
        description=description,
    )


_command("/arm", RigService.arm, leased=True)
_command("/home", RigService.home, leased=True)
_command(
    "/reset",
    RigService.reset,
    leased=True,
    description="Clear a latched e-stop or fault; the rig comes back disarmed.",
)
_command(
    "/robot/reset",
    RigService.reset_robot,
    leased=True,
    description="Simulated rig only: put the robot back at its start pose.",
)
_command(
    "/disarm",
    RigService.disarm,
    leased=False,
    description="Laser output off and disarmed (no lease needed).",
)
_command(
    "/stop",
    RigService.stop,
    leased=False,
    description="Stop both axes and turn the laser off (the rig stays armed; no lease needed).",
)
_command(
    "/estop",
    RigService.estop,
    leased=False,
    description="Emergency stop: laser off, axes stopped, disarmed; latched until reset (no lease needed).",
)


@router.post("/jog", response_model=RigCommandOut)
async def jog(
    body: JogRequest, slot: RigAfterBody, actor: Actor, lease_id: LeaseHeader = None
) -> RigCommandOut:
    """Move the laser spot by (dx, dy) mm in the workspace."""
    return await spot_moved(slot, RigService.jog, "jog", lease_id, actor, body.dx_mm, body.dy_mm)


@router.post("/jog/hold", response_model=JogHoldOut, responses=responses(409, 422, 503))
async def jog_hold(
    body: JogHoldRequest, slot: RigAfterBody, actor: Actor, lease_id: LeaseHeader = None
) -> JogHoldOut:
    """Press and hold: move the spot in (dx, dy) at ``speed_mm_s`` until released (DELETE), the
    renewals stop (the page closed), a stop or e-stop, or the edge of the mirror's allowed area."""
    service = slot.get()
    hold_id = await controlling(service.hold_jog, lease_id, actor, body.dx, body.dy, body.speed_mm_s)
    return JogHoldOut(hold_id=hold_id, renew_within_s=HOLD_LAPSE_S)


@router.post("/jog/hold/{hold_id}", responses=responses(409, 503))
async def renew_jog_hold(hold_id: str, service: RigControl) -> dict[str, bool]:
    """Still pressed: keep the held jog going (409 once it has ended)."""
    ended = service.renew_jog(hold_id)
    if ended is not None:
        raise Conflict(f"held jog {hold_id} has ended: {ended}")
    return {"held": True}


@router.delete("/jog/hold/{hold_id}", status_code=204, responses=responses(503))
async def release_jog_hold(hold_id: str, service: RigControl) -> None:
    """Released: the spot stops where it is."""
    service.release_jog(hold_id)


@router.post("/goto", response_model=RigCommandOut)
async def goto(
    body: GotoRequest, slot: RigAfterBody, actor: Actor, lease_id: LeaseHeader = None
) -> RigCommandOut:
    """Aim the laser spot at (x, y) mm in the workspace."""
    return await spot_moved(slot, RigService.goto, "goto", lease_id, actor, body.x_mm, body.y_mm)


@router.post("/fire", response_model=RigCommandOut)
async def fire(
    body: FireRequest, slot: RigAfterBody, actor: Actor, lease_id: LeaseHeader = None
) -> RigCommandOut:
    """Fire leg k (1 left, 2 middle, 3 right) for ``duration_s``: aims at the leg, waits for the
    mirror to settle, then opens the laser. Needs an armed rig."""
    service = slot.get()
    result = await controlling(service.fire, lease_id, actor, body.leg, body.duration_s)
    return reply(service, "fire", fire=FireOut(**asdict(result)))


def steering_out(steering: Any, file: str | None = None) -> SteeringOut:
    if not isinstance(steering, FittedSteering):
        return SteeringOut(kind="thesis")
    data = steering.to_dict()
    return SteeringOut(
        kind="fitted",
        model=data["model"],
        matrix=data["matrix"],
        rms_residual_mm=data["rms_residual_mm"],
        max_residual_mm=data["max_residual_mm"],
        file=file,
    )


@router.get("/steering/schema", response_model=dict[str, Any])
async def steering_schema() -> dict[str, Any]:
    """The calibration's settings as JSON schema (the Rig page builds its form from it)."""
    return SteeringCalibrationRequest.model_json_schema()


@router.get("/steering", response_model=SteeringOut)
async def get_steering(service: RigControl, settings: AppSettings) -> SteeringOut:
    """The mirror's map the rig aims by now: the thesis's constants, or a fitted calibration."""
    fitted = isinstance(service.rig.steering, FittedSteering)
    return steering_out(service.rig.steering, str(settings.steering_path()) if fitted else None)


@router.post("/steering/calibrate", response_model=SteeringCalibrationOut)
async def calibrate_steering(
    body: SteeringCalibrationRequest,
    slot: RigAfterBody,
    actor: Actor,
    settings: AppSettings,
    lease_id: LeaseHeader = None,
) -> SteeringCalibrationOut:
    """Calibrate the mirror from the camera: aim over a grid of the area the camera sees, flash
    the laser briefly at each aim, find the spot, fit the map, save it (``LCN_STEERING_FILE``, or
    DATA_DIR/steering.json) and aim by it. Needs the lease, an armed rig and a camera; a stop or
    an e-stop ends it with the laser off. Set the laser to low power (or take the camera's laser
    filter out) first, and keep the robot out of the aims' way."""
    service = slot.get()
    path = settings.steering_path()
    result = await controlling(
        service.calibrate_steering, lease_id, actor, body.columns, body.rows, body.flash_s, body.model, path
    )
    data = result.to_dict()
    return SteeringCalibrationOut(
        steering=steering_out(result.steering, str(path)),
        seen=data["seen"],
        points=[SteeringPointOut(**p) for p in data["points"]],
        applied=True,
    )


@router.get("/camera/schema", response_model=dict[str, Any])
async def camera_calibration_schema() -> dict[str, Any]:
    """The camera calibration's settings as JSON schema (the Rig page builds its form from it)."""
    return CameraCalibrationRequest.model_json_schema()


@router.post("/camera/calibrate", response_model=CameraCalibrationOut)
async def calibrate_camera(
    body: CameraCalibrationRequest,
    slot: RigAfterBody,
    actor: Actor,
    settings: AppSettings,
    lease_id: LeaseHeader = None,
) -> CameraCalibrationOut:
    """Calibrate the camera from the dot-grid plate in its view (lay it over the dish first):
    the frames are fitted, the calibration saved (``LCN_CALIBRATION_FILE``, or
    DATA_DIR/calibration.json) and the robot tracked by it from now on. Needs the lease and a
    hardware rig's camera; nothing moves and the laser stays off. A view without the grid is a
    422 naming ``images``."""
    service = slot.get()
    path = settings.calibration_path()
    pattern = (body.columns, body.rows)
    calibration = await controlling(
        service.calibrate_camera,
        lease_id,
        actor,
        (body.origin_x_mm, body.origin_y_mm),
        pattern,
        body.pitch_mm,
        body.frames,
        path,
    )
    return CameraCalibrationOut(
        file=str(path),
        reprojection_error_px=calibration.reprojection_error_px,
        worst_grid_error_mm=calibration.worst_grid_error_mm,
        px_per_mm=calibration.px_per_mm(),
        warnings=list(calibration.warnings),
    )


@router.post("/runs", status_code=202, response_model=RunOut, responses=responses(404))
async def launch_deploy(
    body: DeployLaunch,
    slot: RigAfterBody,
    factory: Factory,
    settings: AppSettings,
    lease_id: LeaseHeader = None,
) -> RunOut:
    """A closed-loop run (a "deploy" run in the registry, with its trajectories and audit entries):
    observe -> the policy's action -> fire that leg -> settle, episode after episode. Needs the
    lease and an armed rig; one runs at a time (a second is a 409 naming it);
    ``POST /api/runs/ID/cancel`` or a stop ends it (laser off)."""
    service = slot.get()
    with factory.begin() as session:
        policy = body.baseline or policy_file(session, settings, body.policy_id)
        spec = body.spec(policy)
        if body.model_run is not None:
            spec = spec.model_copy(update={"model": identified_model(session, settings, body.model_run)})
    run_id = await controlling(deploy.launch, service, factory, spec, lease_id, body.name, body.tags)
    with factory.begin() as session:
        return run_out(repository.get_run(session, run_id))
