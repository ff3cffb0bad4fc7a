"""A run and what it recorded: its stages, episodes, artifacts, evaluations and trajectories."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.db.statuses import RUN_KINDS, RUN_STATUSES
from app.jobs.specs import Labels, TrainSettings, TrainSpec
from app.jobs.specs.common import ModelRun, one_model

RunStatus = Literal[RUN_STATUSES]  # the owner's tuple: app/db/statuses.py


RunKind = Literal[RUN_KINDS]


class RunOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    kind: str
    name: str
    tags: list[str]
    status: str
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    error: str | None
    exit_code: int | None
    parent_id: int | None
    resumed_from_id: int | None


class RunListItem(RunOut):
    stage: int | None = Field(None, description="The stage of the last episode (an evaluation's stage).")
    success_rate: float | None = Field(
        None, description="First evaluation's success rate (a training run's final policy)."
    )
    fires: int | None = Field(None, description="A closed loop's fires on the rig (an explore run's yield).")


class RunPage(BaseModel):
    items: list[RunListItem]
    total: int
    limit: int
    offset: int


class StageOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    index: int
    name: str
    stage: int
    episodes: int
    env_steps: int
    reason: str | None


class ArtifactOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    run_id: int
    kind: str
    role: str
    sha256: str
    size_bytes: int
    criterion: str | None
    metrics: dict[str, Any]
    created_at: datetime
    download: str = Field(description="Path of the download endpoint.")


class EpisodeOut(BaseModel):
    """One episode, or the mean of a bucket of them (numbers that are not finite come as null)."""

    index: int
    stage: int
    episode_return: float | None
    length: float | None
    success: float = Field(description="1/0 per episode; the success rate of a bucket when downsampled.")
    average_return: float | None
    q0: float | None
    epsilon: float | None
    loss: float | None = Field(
        None, description="The TD loss of the last gradient step; null before learning."
    )
    env_steps: int
    wall_time: float | None


class EpisodeSeries(BaseModel):
    run_id: int
    total: int = Field(description="Episodes recorded so far.")
    start: int
    end: int = Field(description="One past the last index covered.")
    bucket: int = Field(description="Episodes averaged per point (1: every episode).")
    episodes: list[EpisodeOut]


class CancelOut(BaseModel):
    run_id: int
    status: Literal["cancelled", "cancelling"]


class EvaluationResultOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    policy_ref: str
    env_config: dict[str, Any]
    episodes: int
    max_steps: int
    success_rate: float
    ci_low: float
    ci_high: float
    mean_steps_success: float | None
    mean_return: float | None = Field(
        description="null where no reward is computed (a closed loop on the rig)."
    )


class TrajectorySummary(BaseModel):
    index: int
    stage: int
    target: tuple[float, float]
    max_steps: int
    outcome: str
    steps: int = Field(description="Actions taken (fires on the rig): one fewer than the poses.")


class TrajectoryStepOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    step: int
    x: float
    y: float
    a: float
    action: int | None
    reward: float
    laser_x: float | None
    laser_y: float | None


class TrajectoryOut(TrajectorySummary):
    poses: list[TrajectoryStepOut]


class RunDetail(RunOut):
    config: dict[str, Any]
    package_version: str
    git_commit: str | None
    heartbeat_at: datetime | None
    episode_count: int
    last_episode: EpisodeOut | None
    stages: list[StageOut]
    artifacts: list[ArtifactOut]
    evaluations: list[EvaluationResultOut]
    summary: dict[str, Any] | None = Field(description="The run's summary.json, once it finished.")
    trajectories: list[TrajectorySummary] = Field(
        default_factory=list, description="Recorded episodes (GET .../trajectories/INDEX replays one)."
    )


class Validation(BaseModel):
    valid: bool
    kind: str
    resolved: dict[str, Any]


class RunLaunch(TrainSettings, Labels):
    """A training run to queue: the job's settings (app/jobs/specs/train.py), a name and tags."""

    model_run: ModelRun = None

    _one_model = field_validator("model_run")(one_model)

    def spec(self) -> TrainSpec:
        return TrainSpec.model_validate(self.model_dump(exclude={"name", "tags", "model_run"}))
