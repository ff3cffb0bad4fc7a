"""Runs: launch a training run or curriculum, list, detail, episodes, live events, cancel, resume,
soft delete."""

from __future__ import annotations

import math
from typing import Annotated, Any

import orjson
from fastapi import APIRouter, Header, Query, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import HTMLResponse, StreamingResponse
from sqlalchemy.orm import Session

from app.api import events
from app.api.artifact_files import identified_model
from app.api.deps import (
    AppSettings,
    Cache,
    Factory,
    Index,
    PageLimit,
    PageOffset,
    Registry,
    RunId,
    Runner,
    visible_run,
)
from app.api.errors import responses
from app.api.schemas.runs import (
    CancelOut,
    EpisodeSeries,
    EvaluationResultOut,
    RunDetail,
    RunKind,
    RunLaunch,
    RunOut,
    RunPage,
    RunStatus,
    StageOut,
    TrajectoryOut,
    Validation,
)
from app.api.trajectories import summaries, trajectory_out
from app.api.views import artifact_out, episode_out, run_out, run_page
from app.config import Settings
from app.db import repository
from app.jobs.specs import TrainSpec
from app.jobs.specs.common import Tag

router = APIRouter(prefix="/api/runs", tags=["runs"], responses=responses(401, 422))


def train_spec(body: RunLaunch, session: Session, settings: Settings) -> TrainSpec:
    """The launch's job, with the model an identification fitted when it names one."""
    spec = body.spec()
    if body.model_run is None:
        return spec
    return spec.model_copy(update={"model": identified_model(session, settings, body.model_run)})


@router.post("", status_code=202, response_model=RunOut, responses=responses(404, 422))
async def launch_run(body: RunLaunch, runner: Runner, session: Registry, settings: AppSettings) -> RunOut:
    """Queue a training run; it starts when a job slot is free (``GET /api/jobs``)."""
    run_id = runner.submit_training(train_spec(body, session, settings), name=body.name, tags=body.tags)
    with runner.session() as session:
        return run_out(repository.get_run(session, run_id))


@router.get("/schema")
async def launch_schema() -> dict[str, Any]:
    """The JSON schema of a launch request (``POST /api/runs``): the panel builds its form from it."""
    return RunLaunch.model_json_schema()


@router.post("/validate", response_model=Validation, responses=responses(404, 422))
async def validate_launch(body: RunLaunch, session: Registry, settings: AppSettings) -> Validation:
    """Check a launch request as ``POST /api/runs`` would, and show every setting it resolves to,
    without queuing anything."""
    return Validation(
        valid=True, kind="train", resolved=train_spec(body, session, settings).plan().resolved()
    )


@router.get("", response_model=RunPage, responses=responses(422))
async def list_runs(
    session: Registry,
    status: RunStatus | None = None,
    kind: RunKind | None = None,
    tag: Tag | None = None,
    q: Annotated[str | None, Query(max_length=200, description="Part of the name, any case.")] = None,
    limit: PageLimit = 50,
    offset: PageOffset = 0,
) -> RunPage:
    """Newest first."""
    return run_page(session, limit, offset, status=status, kind=kind, tag=tag, text=q)


@router.get("/{run_id}", response_model=RunDetail, responses=responses(404))
async def get_run(run_id: RunId, session: Registry, settings: AppSettings, cache: Cache) -> Response:
    body = cache.get(run_id, "detail")
    if body is None:
        run = visible_run(session, run_id)
        last = repository.last_episode(session, run_id)
        detail = RunDetail(
            **run_out(run).model_dump(),
            config=run.config,
            package_version=run.package_version,
            git_commit=run.git_commit,
            heartbeat_at=run.heartbeat_at,
            episode_count=0 if last is None else last.index + 1,
            last_episode=None if last is None else episode_out(last),
            stages=[StageOut.model_validate(s) for s in run.stages],
            artifacts=[artifact_out(a) for a in run.artifacts],
            evaluations=[
                EvaluationResultOut.model_validate(e) for e in repository.evaluations_of(session, run_id)
            ],
            summary=settings.run_summary(run_id),
            trajectories=summaries(session, run_id),
        )
        body = detail.model_dump_json().encode()
        cache.put(run_id, "detail", run.status, body)
    return Response(body, media_type="application/json")


@router.get(
    "/{run_id}/report",
    response_class=Response,  # the page is HTML; its errors are the usual JSON
    responses={200: {"content": {"text/html": {}}, "description": "the report"}, **responses(404)},
)
async def get_report(run_id: RunId, session: Registry, settings: AppSettings) -> HTMLResponse:
    """The run as one self-contained HTML page for the lab notebook (figures inline, no network):
    settings, version, the model it trained on, curves, evaluations with the oracle's ceiling,
    recorded episodes; an analysis's angle curve and fit (``lcn report`` writes the same)."""
    from app.reports.run_report import run_report

    run = visible_run(session, run_id)
    page = await run_in_threadpool(run_report, session, settings, run)  # the ceilings take a moment
    return HTMLResponse(page, headers={"Content-Disposition": f'inline; filename="run-{run_id}-report.html"'})


@router.get("/{run_id}/episodes", response_model=EpisodeSeries, responses=responses(404, 422))
async def get_episodes(
    run_id: RunId,
    session: Registry,
    cache: Cache,
    start: Annotated[int, Query(ge=0, le=2**31 - 1)] = 0,
    end: Annotated[int | None, Query(ge=0, le=2**31 - 1, description="One past the last index.")] = None,
    max_points: Annotated[int, Query(ge=1, le=10_000, description="Average into at most this many.")] = 500,
) -> Response:
    """Episode metrics in ``[start, end)``, averaged in equal buckets when there are more than
    ``max_points`` (a plot of a long run stays small). Poll with ``start`` = the last ``end`` to
    follow a live run cheaply, or use the events stream."""
    key = ("episodes", start, end, max_points)
    body = cache.get(run_id, key)
    if body is None:
        run = visible_run(session, run_id)
        last = repository.last_episode(session, run_id)
        total = 0 if last is None else last.index + 1
        stop = total if end is None else min(end, total)
        first = min(start, stop)
        bucket = max(1, math.ceil((stop - first) / max_points))
        if bucket == 1:
            rows = repository.episode_rows(session, run_id, first, stop)
        else:
            rows = repository.episode_buckets(session, run_id, first, stop, bucket)
        series = {"run_id": run_id, "total": total, "start": first, "end": stop, "bucket": bucket}
        series["episodes"] = [episode_out(r) for r in rows]
        body = orjson.dumps(series)  # built directly: the endpoint a live plot polls
        cache.put(run_id, key, run.status, body)
    return Response(body, media_type="application/json")


@router.get(
    "/{run_id}/events",
    response_class=StreamingResponse,
    responses={
        200: {"content": {"text/event-stream": {}}, "description": "episode, status and end events"},
        **responses(404),
    },
)
async def run_events(
    run_id: RunId,
    request: Request,
    factory: Factory,
    cache: Cache,
    last_event_id: Annotated[str | None, Header(max_length=20)] = None,
    since: Annotated[
        int, Query(ge=0, le=2**31 - 1, description="Start after this many episodes (a plot has them).")
    ] = 0,
) -> StreamingResponse:
    """Server-sent events: ``status`` (now and on every change), ``episode`` (each new one; the
    event id counts episodes, so reconnecting with ``Last-Event-ID`` resumes without gaps or
    repeats) and ``end`` once the run has finished and every episode was sent. ``since`` is the
    first connection's ``Last-Event-ID`` (a browser's EventSource cannot set the header)."""
    await events.check_visible(factory, run_id)
    cursor = int(last_event_id) if last_event_id and last_event_id.isdigit() else since
    return StreamingResponse(
        events.stream(request, factory, cache, run_id, cursor),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"},
    )


@router.post("/{run_id}/cancel", status_code=202, response_model=CancelOut, responses=responses(404, 409))
async def cancel_run(run_id: RunId, runner: Runner, cache: Cache) -> CancelOut:
    """Queued: cancelled at once. Running: stopped at the next step with a checkpoint (a closed
    loop: at its next step, laser off)."""
    with runner.session() as session:
        visible_run(session, run_id)
    outcome = runner.cancel(run_id)
    cache.forget(run_id)
    return CancelOut(run_id=run_id, status=outcome)


@router.post("/{run_id}/resume", status_code=202, response_model=RunOut, responses=responses(404, 409))
async def resume_run(run_id: RunId, runner: Runner) -> RunOut:
    """A new queued run that continues this one from its last checkpoint."""
    with runner.session() as session:
        visible_run(session, run_id)
    new_id = runner.resume(run_id)
    with runner.session() as session:
        return run_out(repository.get_run(session, new_id))


@router.delete("/{run_id}", status_code=204, responses=responses(404, 409))
async def delete_run(run_id: RunId, runner: Runner, cache: Cache) -> Response:
    """Hide a finished run from lists (its rows and files stay on disk); a sweep, with its children."""
    with runner.session() as session:
        visible_run(session, run_id)
    for hidden in runner.delete(run_id):
        cache.forget(hidden)
    return Response(status_code=204)


@router.get("/{run_id}/trajectories/{index}", response_model=TrajectoryOut, responses=responses(404))
async def get_trajectory(run_id: RunId, index: Index, session: Registry) -> TrajectoryOut:
    """A recorded episode of this run, pose by pose, for replay."""
    visible_run(session, run_id)
    return trajectory_out(session, run_id, index)
