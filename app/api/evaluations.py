"""Evaluations: launch one (a registry policy or a baseline) as a background job; its results and
its recorded trajectories."""

from __future__ import annotations

from fastapi import APIRouter

from app.api.artifact_files import identified_model, policy_file
from app.api.deps import AppSettings, Index, Registry, RunId, Runner, visible_run
from app.api.errors import responses
from app.api.schemas.evaluations import EvaluationLaunch, EvaluationOut
from app.api.schemas.runs import EvaluationResultOut, RunOut, TrajectoryOut
from app.api.trajectories import summaries, trajectory_out
from app.api.views import run_out, serve_runs_of_kind
from app.db import repository

router = APIRouter(prefix="/api/evaluations", tags=["evaluations"], responses=responses(401, 422))


@router.post("", status_code=202, response_model=RunOut, responses=responses(404, 422))
async def launch_evaluation(body: EvaluationLaunch, runner: Runner, settings: AppSettings) -> RunOut:
    """Queue an evaluation job: success rate with its 95 % interval per step limit."""
    with runner.session() as session:
        policy = body.baseline or policy_file(session, settings, body.policy_id)
        spec = body.spec(policy)
        if body.model_run is not None:
            spec = spec.model_copy(update={"model": identified_model(session, settings, body.model_run)})
    run_id = runner.submit(spec, name=body.name or spec.default_name(), tags=body.tags)
    with runner.session() as session:
        return run_out(repository.get_run(session, run_id))


serve_runs_of_kind(router, "evaluate", "Evaluation runs, newest first.")


@router.get("/{run_id}", response_model=EvaluationOut, responses=responses(404))
async def get_evaluation(run_id: RunId, session: Registry) -> EvaluationOut:
    """The job, what it was asked, one result per step limit (once it finished) and its replays."""
    run = visible_run(session, run_id, kind="evaluate")
    request = {k: v for k, v in run.config.items() if k != "policy" or run.config.get("policy_id") is None}
    return EvaluationOut(
        run=run_out(run),
        request=request,
        results=[EvaluationResultOut.model_validate(e) for e in repository.evaluations_of(session, run_id)],
        trajectories=summaries(session, run_id),
    )


@router.get("/{run_id}/trajectories/{index}", response_model=TrajectoryOut, responses=responses(404))
async def get_evaluation_trajectory(run_id: RunId, index: Index, session: Registry) -> TrajectoryOut:
    visible_run(session, run_id, kind="evaluate")
    return trajectory_out(session, run_id, index)
