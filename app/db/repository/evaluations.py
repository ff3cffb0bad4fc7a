"""Evaluations (a success rate with its interval per step limit) and the figures run tables show."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.db.models import (
    EpisodeMetric,
    Evaluation,
    Run,
)


def add_evaluation(
    session: Session,
    result: Any,
    policy_ref: str,
    env_config: dict[str, Any],
    run_id: int | None = None,
    policy_artifact_id: int | None = None,
) -> Evaluation:
    """Store an :class:`~lcn_core.rl.evaluation.EvalResult`."""
    mean_steps = result.mean_steps_success
    row = Evaluation(
        run_id=run_id,
        policy_artifact_id=policy_artifact_id,
        policy_ref=policy_ref,
        env_config=env_config,
        episodes=result.episodes,
        max_steps=result.max_steps,
        success_rate=result.success_rate,
        ci_low=result.ci_low,
        ci_high=result.ci_high,
        mean_steps_success=None if mean_steps != mean_steps else mean_steps,  # NaN -> NULL
        mean_return=result.mean_return,
    )
    session.add(row)
    session.flush()
    return row


def evaluations_by_run(session: Session, run_ids: Sequence[int]) -> dict[int, list[Evaluation]]:
    """Per run, its evaluations in the order they were stored (a training run's final policy
    first, then its best)."""
    out: dict[int, list[Evaluation]] = {}
    query = select(Evaluation).where(Evaluation.run_id.in_(run_ids)).order_by(Evaluation.id)
    for evaluation in session.scalars(query):
        out.setdefault(evaluation.run_id, []).append(evaluation)
    return out


def evaluations_of(session: Session, run_id: int) -> list[Evaluation]:
    return list(
        session.scalars(select(Evaluation).where(Evaluation.run_id == run_id).order_by(Evaluation.id))
    )


def run_figures(session: Session, run_ids: Sequence[int]) -> dict[int, tuple[int | None, float | None]]:
    """Per run: the stage of its last episode and its first evaluation's success rate (a
    training run's final policy; an evaluation's first step limit), for run tables."""
    if not run_ids:
        return {}
    last_stage = (
        select(EpisodeMetric.stage)
        .where(EpisodeMetric.run_id == Run.id)
        .order_by(EpisodeMetric.index.desc())
        .limit(1)
        .scalar_subquery()
    )
    first_success = (
        select(Evaluation.success_rate)
        .where(Evaluation.run_id == Run.id)
        .order_by(Evaluation.id)
        .limit(1)
        .scalar_subquery()
    )
    query = select(Run.id, last_stage, first_success).where(Run.id.in_(run_ids))
    return {run_id: (stage, success) for run_id, stage, success in session.execute(query)}
