"""A training run's stages and episode metrics, and their downsampling (done in SQL)."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

from sqlalchemy import Integer, cast, func, insert, select
from sqlalchemy.orm import Session

from app.db.models import (
    EpisodeMetric,
    RunStage,
    utcnow,
)


def add_stage(
    session: Session,
    run_id: int,
    index: int,
    name: str,
    stage: int,
    episodes: int,
    env_steps: int,
    reason: str,
) -> RunStage:
    row = RunStage(
        run_id=run_id,
        index=index,
        name=name,
        stage=stage,
        episodes=episodes,
        env_steps=env_steps,
        reason=reason,
        finished_at=utcnow(),
    )
    session.add(row)
    return row


def add_episodes(session: Session, run_id: int, records: Iterable[Any]) -> int:
    """Bulk-insert :class:`~lcn_core.rl.trainer.EpisodeRecord` objects (or their dicts)."""
    rows = [{"run_id": run_id, **(r if isinstance(r, dict) else r.to_dict())} for r in records]
    if rows:
        session.execute(insert(EpisodeMetric.__table__), rows)  # Core executemany: no ORM bulk path
    return len(rows)


def episode_count(session: Session, run_id: int) -> int:
    return session.scalar(
        select(func.count()).select_from(EpisodeMetric).where(EpisodeMetric.run_id == run_id)
    )


def episodes(session: Session, run_id: int, start: int = 0, limit: int | None = None) -> list[EpisodeMetric]:
    query = (
        select(EpisodeMetric)
        .where(EpisodeMetric.run_id == run_id, EpisodeMetric.index >= start)
        .order_by(EpisodeMetric.index)
    )
    if limit is not None:
        query = query.limit(limit)
    return list(session.scalars(query))


def last_episode(session: Session, run_id: int) -> EpisodeMetric | None:
    return session.scalars(
        select(EpisodeMetric)
        .where(EpisodeMetric.run_id == run_id)
        .order_by(EpisodeMetric.index.desc())
        .limit(1)
    ).first()


EPISODE_AVERAGES = ("episode_return", "length", "average_return", "q0", "epsilon", "loss")


EPISODE_FIELDS = (
    "index",
    "stage",
    "episode_return",
    "length",
    "success",
    "average_return",
    "q0",
    "epsilon",
    "loss",
    "env_steps",
    "wall_time",
)


def episode_rows(session: Session, run_id: int, start: int, end: int) -> list[dict[str, Any]]:
    """Episodes ``start <= index < end`` as plain dicts (a Core query: no ORM objects to build,
    which is most of the cost of a long plot)."""
    m = EpisodeMetric
    query = (
        select(*[getattr(m, name) for name in EPISODE_FIELDS])
        .where(m.run_id == run_id, m.index >= start, m.index < end)
        .order_by(m.index)
    )
    return [dict(zip(EPISODE_FIELDS, row, strict=True)) for row in session.execute(query)]


def episode_buckets(session: Session, run_id: int, start: int, end: int, bucket: int) -> list[dict[str, Any]]:
    """Episodes ``start <= index < end`` averaged ``bucket`` at a time (for plots of long runs);
    each point carries its first index, the bucket's success rate and its last env step count."""
    m = EpisodeMetric
    group = ((m.index - start) // bucket).label("bucket")  # floor division, rendered per dialect
    query = (
        select(
            func.min(m.index).label("index"),
            func.max(m.stage).label("stage"),
            *[func.avg(getattr(m, name)).label(name) for name in EPISODE_AVERAGES],
            func.avg(cast(m.success, Integer)).label("success"),
            func.max(m.env_steps).label("env_steps"),
            func.max(m.wall_time).label("wall_time"),
        )
        .where(m.run_id == run_id, m.index >= start, m.index < end)
        .group_by(group)
        .order_by(group)
    )
    averaged = (*EPISODE_AVERAGES, "success", "wall_time")  # PostgreSQL averages come as Decimal
    rows = []
    for row in session.execute(query):
        values = dict(row._mapping)
        rows.append({k: (float(v) if k in averaged and v is not None else v) for k, v in values.items()})
    return rows


def env_steps_of(session: Session, run_ids: Sequence[int]) -> dict[int, int]:
    """Per run, the env steps of its recorded episodes (the last episode's running count)."""
    query = (
        select(EpisodeMetric.run_id, func.max(EpisodeMetric.env_steps))
        .where(EpisodeMetric.run_id.in_(run_ids))
        .group_by(EpisodeMetric.run_id)
    )
    return {run_id: int(steps) for run_id, steps in session.execute(query)}
