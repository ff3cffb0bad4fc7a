"""Recorded episodes, pose by pose, for replay."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.db.models import (
    Run,
    Trajectory,
    TrajectoryStep,
)


def add_trajectory(
    session: Session,
    rows: Sequence[dict[str, Any]],
    target: tuple[float, float],
    stage: int,
    max_steps: int,
    evaluation_id: int | None = None,
    run_id: int | None = None,
) -> Trajectory:
    """Store a recorded episode (rows as from :func:`lcn_core.rl.evaluation.record_trajectory`)."""
    trajectory = Trajectory(
        evaluation_id=evaluation_id,
        run_id=run_id,
        stage=stage,
        target_x=target[0],
        target_y=target[1],
        max_steps=max_steps,
        outcome=rows[-1].get("termination") or "step limit",
    )
    trajectory.steps = [
        TrajectoryStep(
            step=r["step"],
            x=r["x"],
            y=r["y"],
            a=r["a"],
            action=r["action"],
            reward=r["reward"],
            laser_x=r.get("laser_x"),
            laser_y=r.get("laser_y"),
        )
        for r in rows
    ]
    session.add(trajectory)
    session.flush()
    return trajectory


def trajectories_of(session: Session, evaluation_run_id: int) -> list[Trajectory]:
    """Recorded episodes of an evaluation job (or a training run), in recording order."""
    return list(
        session.scalars(
            select(Trajectory).where(Trajectory.run_id == evaluation_run_id).order_by(Trajectory.id)
        )
    )


def trajectory_step_counts(session: Session, trajectory_ids: Sequence[int]) -> dict[int, int]:
    """Per trajectory, its steps: the poses an action led to (the start pose has none)."""
    if not trajectory_ids:
        return {}
    query = (
        select(TrajectoryStep.trajectory_id, func.count())
        .where(TrajectoryStep.trajectory_id.in_(trajectory_ids), TrajectoryStep.action.is_not(None))
        .group_by(TrajectoryStep.trajectory_id)
    )
    return dict(session.execute(query).all())


def runs_with_trajectories(session: Session, limit: int = 50) -> list[tuple[Run, int]]:
    """The newest visible runs that recorded episodes for replay, with how many."""
    counts = (
        select(Trajectory.run_id, func.count().label("count"))
        .where(Trajectory.run_id.is_not(None))
        .group_by(Trajectory.run_id)
        .subquery()
    )
    query = (
        select(Run, counts.c.count)
        .join(counts, counts.c.run_id == Run.id)
        .where(Run.deleted_at.is_(None))
        .order_by(Run.id.desc())
        .limit(limit)
    )
    return [(run, int(count)) for run, count in session.execute(query)]


STEP_FIELDS = ("step", "x", "y", "a", "action", "reward", "laser_x", "laser_y")


def trajectory_replay(session: Session, run_id: int, index: int) -> dict[str, Any] | None:
    """The run's ``index``-th recorded episode as plain data (what a replay shows: the target,
    the outcome and every pose), or None past the last one."""
    rows = trajectories_of(session, run_id)
    if index >= len(rows):
        return None
    trajectory = rows[index]
    poses = [{field: getattr(step, field) for field in STEP_FIELDS} for step in trajectory.steps]
    return {
        "index": index,
        "stage": trajectory.stage,
        "target": (trajectory.target_x, trajectory.target_y),
        "max_steps": trajectory.max_steps,
        "outcome": trajectory.outcome,
        "steps": sum(pose["action"] is not None for pose in poses),  # fires: the first pose is the start
        "poses": poses,
    }
