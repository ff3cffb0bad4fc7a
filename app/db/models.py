"""Registry models (SQLAlchemy 2, typed). Alembic owns the schema built from them.

Large artifacts (checkpoints, policies) stay on disk under the data directory; the registry
keeps their relative path and sha256. The audit log is append-only: the repository offers no
update or delete for it.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any, ClassVar

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Dialect,
    Float,
    ForeignKey,
    Index,
    Integer,
    String,
    Text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship
from sqlalchemy.types import TypeDecorator


def utcnow() -> datetime:
    return datetime.now(UTC)


class UtcDateTime(TypeDecorator[datetime]):
    """A timezone-aware column whose values always come back aware, in UTC: the one place that
    knows SQLite gives them back naive (PostgreSQL keeps the zone)."""

    impl = DateTime(timezone=True)
    cache_ok = True

    def process_result_value(self, value: datetime | None, dialect: Dialect) -> datetime | None:
        return value if value is None or value.tzinfo is not None else value.replace(tzinfo=UTC)


class Base(DeclarativeBase):
    type_annotation_map: ClassVar[dict[Any, Any]] = {dict[str, Any]: JSON, list[str]: JSON}


class Run(Base):
    __tablename__ = "runs"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))
    name: Mapped[str] = mapped_column(String(200))
    tags: Mapped[list[str]] = mapped_column(default=list)
    status: Mapped[str] = mapped_column(String(16), default="queued", index=True)
    config: Mapped[dict[str, Any]] = mapped_column(default=dict)
    package_version: Mapped[str] = mapped_column(String(40))
    git_commit: Mapped[str | None] = mapped_column(String(40))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UtcDateTime())
    finished_at: Mapped[datetime | None] = mapped_column(UtcDateTime())
    heartbeat_at: Mapped[datetime | None] = mapped_column(UtcDateTime())
    executor_handle: Mapped[str | None] = mapped_column(String(100))
    exit_code: Mapped[int | None] = mapped_column(Integer)
    error: Mapped[str | None] = mapped_column(Text)
    parent_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="SET NULL"))
    resumed_from_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="SET NULL"))
    deleted_at: Mapped[datetime | None] = mapped_column(UtcDateTime())  # soft delete

    stages: Mapped[list[RunStage]] = relationship(back_populates="run", order_by="RunStage.index")
    artifacts: Mapped[list[Artifact]] = relationship(back_populates="run", order_by="Artifact.id")


class RunStage(Base):
    """One curriculum stage of a training run."""

    __tablename__ = "run_stages"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    index: Mapped[int] = mapped_column(Integer)
    name: Mapped[str] = mapped_column(String(100))
    stage: Mapped[int] = mapped_column(Integer)
    episodes: Mapped[int] = mapped_column(Integer, default=0)
    env_steps: Mapped[int] = mapped_column(BigInteger, default=0)
    reason: Mapped[str | None] = mapped_column(String(40))
    finished_at: Mapped[datetime | None] = mapped_column(UtcDateTime())

    run: Mapped[Run] = relationship(back_populates="stages")


class EpisodeMetric(Base):
    """Everything the trainer records per episode (:class:`lcn_core.rl.trainer.EpisodeRecord`)."""

    __tablename__ = "episode_metrics"

    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), primary_key=True)
    index: Mapped[int] = mapped_column(Integer, primary_key=True)
    stage: Mapped[int] = mapped_column(Integer)
    episode_return: Mapped[float | None] = mapped_column(Float, nullable=True)  # null: a closed loop's
    length: Mapped[int] = mapped_column(Integer)
    success: Mapped[bool] = mapped_column(Boolean)
    termination: Mapped[str] = mapped_column(String(16))
    average_return: Mapped[float | None] = mapped_column(Float, nullable=True)  # null: a closed loop's
    q0: Mapped[float | None] = mapped_column(Float, nullable=True)  # null: a closed loop's
    epsilon: Mapped[float | None] = mapped_column(Float, nullable=True)  # null: a closed loop's
    env_steps: Mapped[int] = mapped_column(BigInteger)
    wall_time: Mapped[float] = mapped_column(Float)
    saved: Mapped[bool] = mapped_column(Boolean, default=False)
    loss: Mapped[float | None] = mapped_column(Float, nullable=True)


class Artifact(Base):
    """A checkpoint or policy file under the data directory."""

    __tablename__ = "artifacts"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))  # checkpoint | policy | analysis
    role: Mapped[str] = mapped_column(String(16))  # final | best | saved | checkpoint | angles | plot
    path: Mapped[str] = mapped_column(String(500))
    sha256: Mapped[str] = mapped_column(String(64))
    size_bytes: Mapped[int] = mapped_column(BigInteger)
    criterion: Mapped[str | None] = mapped_column(String(100))
    metrics: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)

    run: Mapped[Run] = relationship(back_populates="artifacts")


class Evaluation(Base):
    __tablename__ = "evaluations"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    policy_artifact_id: Mapped[int | None] = mapped_column(ForeignKey("artifacts.id", ondelete="SET NULL"))
    policy_ref: Mapped[str] = mapped_column(String(500))
    env_config: Mapped[dict[str, Any]] = mapped_column(default=dict)
    episodes: Mapped[int] = mapped_column(Integer)
    max_steps: Mapped[int] = mapped_column(Integer)
    success_rate: Mapped[float] = mapped_column(Float)
    ci_low: Mapped[float] = mapped_column(Float)
    ci_high: Mapped[float] = mapped_column(Float)
    mean_steps_success: Mapped[float | None] = mapped_column(Float)
    mean_return: Mapped[float | None] = mapped_column(Float, nullable=True)  # a closed loop has none
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)


class Trajectory(Base):
    """One recorded episode for replay."""

    __tablename__ = "trajectories"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    evaluation_id: Mapped[int | None] = mapped_column(
        ForeignKey("evaluations.id", ondelete="CASCADE"), index=True
    )
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    stage: Mapped[int] = mapped_column(Integer)
    target_x: Mapped[float] = mapped_column(Float)
    target_y: Mapped[float] = mapped_column(Float)
    max_steps: Mapped[int] = mapped_column(Integer)
    outcome: Mapped[str] = mapped_column(String(16))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)

    steps: Mapped[list[TrajectoryStep]] = relationship(
        order_by="TrajectoryStep.step", cascade="all, delete-orphan"
    )


class TrajectoryStep(Base):
    __tablename__ = "trajectory_steps"

    trajectory_id: Mapped[int] = mapped_column(
        ForeignKey("trajectories.id", ondelete="CASCADE"), primary_key=True
    )
    step: Mapped[int] = mapped_column(Integer, primary_key=True)
    x: Mapped[float] = mapped_column(Float)
    y: Mapped[float] = mapped_column(Float)
    a: Mapped[float] = mapped_column(Float)
    action: Mapped[int | None] = mapped_column(Integer)
    reward: Mapped[float] = mapped_column(Float)
    laser_x: Mapped[float | None] = mapped_column(Float)
    laser_y: Mapped[float | None] = mapped_column(Float)


class AuditEntry(Base):
    """Append-only record of every hardware command."""

    __tablename__ = "audit_log"
    __table_args__ = (Index("ix_audit_log_at", "at"),)

    id: Mapped[int] = mapped_column(BigInteger().with_variant(Integer, "sqlite"), primary_key=True)
    at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    actor: Mapped[str] = mapped_column(String(100))
    command: Mapped[str] = mapped_column(String(100))
    arguments: Mapped[dict[str, Any]] = mapped_column(default=dict)
    result: Mapped[str] = mapped_column(String(200))


class FireRecord(Base):
    """One fire of a leg on the rig, as a measurement: the pose before and after in simulator
    units and degrees (what identification reads, docs/identification.md), kept for every fire
    whoever asked for it (panel, console, API, closed loop) or imported from a lab's CSV."""

    __tablename__ = "fires"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int | None] = mapped_column(ForeignKey("runs.id", ondelete="SET NULL"), index=True)
    at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    source: Mapped[str] = mapped_column(String(100))  # who fired: the audit log's actor, or "csv"
    leg: Mapped[int] = mapped_column(Integer)  # the thesis's k: 1 left, 2 middle, 3 right
    hit: Mapped[str | None] = mapped_column(String(16))  # the leg the spot landed on, when known
    on_time_s: Mapped[float | None] = mapped_column(Float)
    power_w: Mapped[float | None] = mapped_column(Float)
    x0: Mapped[float] = mapped_column(Float)
    y0: Mapped[float] = mapped_column(Float)
    a0: Mapped[float] = mapped_column(Float)
    x1: Mapped[float] = mapped_column(Float)
    y1: Mapped[float] = mapped_column(Float)
    a1: Mapped[float] = mapped_column(Float)


class EstimateSnapshot(Base):
    """One part of one leg as a deployed closed loop's online estimator had it at one fire,
    beside the model in use then (docs/adaptation.md): the robot's ageing, kept per deploy run
    so that "how has my robot aged over the last week" is a query."""

    __tablename__ = "estimates"
    __table_args__ = (Index("ix_estimates_leg_part_at", "leg", "part", "at"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    run_id: Mapped[int] = mapped_column(ForeignKey("runs.id", ondelete="CASCADE"), index=True)
    at: Mapped[datetime] = mapped_column(UtcDateTime(), default=utcnow)
    fire: Mapped[int] = mapped_column(Integer)  # the fires the estimator had seen in this run
    plan: Mapped[int] = mapped_column(Integer)  # the plan in use (0: the one the run started with)
    leg: Mapped[str] = mapped_column(String(8))  # left | middle | right
    part: Mapped[str] = mapped_column(String(16))  # pre_turn_deg | advance | post_turn_deg
    mean: Mapped[float | None] = mapped_column(Float)  # null: no fire measured it yet
    sd: Mapped[float | None] = mapped_column(Float)
    ci_low: Mapped[float | None] = mapped_column(Float)  # the mean's 95 % interval
    ci_high: Mapped[float | None] = mapped_column(Float)
    weight: Mapped[float] = mapped_column(Float)  # the fires' weight after forgetting
    in_use_mean: Mapped[float] = mapped_column(Float)  # the model the plan in use was made for
    in_use_sd: Mapped[float] = mapped_column(Float)
