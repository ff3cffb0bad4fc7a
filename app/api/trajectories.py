"""Recorded episodes (an evaluation's replays, a training run's final episode) as API bodies."""

from __future__ import annotations

from sqlalchemy.orm import Session

from app.api.errors import NotFound
from app.api.schemas.runs import TrajectoryOut, TrajectorySummary
from app.db import repository
from app.db.models import Trajectory


def summaries(session: Session, run_id: int) -> list[TrajectorySummary]:
    rows = repository.trajectories_of(session, run_id)
    counts = repository.trajectory_step_counts(session, [t.id for t in rows])
    return [_summary(index, t, counts.get(t.id, 0)) for index, t in enumerate(rows)]


def _summary(index: int, trajectory: Trajectory, steps: int) -> TrajectorySummary:
    return TrajectorySummary(
        index=index,
        stage=trajectory.stage,
        target=(trajectory.target_x, trajectory.target_y),
        max_steps=trajectory.max_steps,
        outcome=trajectory.outcome,
        steps=steps,
    )


def trajectory_out(session: Session, run_id: int, index: int) -> TrajectoryOut:
    replay = repository.trajectory_replay(session, run_id, index)
    if replay is None:
        count = len(repository.trajectories_of(session, run_id))
        raise NotFound(f"run {run_id} has {count} recorded trajectories; no index {index}")
    return TrajectoryOut.model_validate(replay)
