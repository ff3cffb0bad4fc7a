"""Launching a sweep and its ranked summary."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

from app.api.schemas.runs import RunOut, RunStatus
from app.jobs.specs import SweepSettings, SweepSpec
from app.jobs.specs.common import Tag


class SweepChild(BaseModel):
    id: int
    label: str = Field(description="What this child varied, e.g. seed=1 reward=thesis-text.")
    overrides: dict[str, Any]
    status: RunStatus
    error: str | None
    env_steps: int
    wall_s: float | None
    episodes_evaluated: int | None = Field(description="Episodes of the final policy's evaluation.")
    max_steps: int | None
    success_rate: float | None
    ci_low: float | None = Field(description="95 % interval of the success rate (Wilson).")
    ci_high: float | None
    mean_steps_success: float | None
    best_success_rate: float | None = Field(
        description="The run's best periodic policy, re-measured on the final evaluation's episodes."
    )
    best_ci_low: float | None
    best_ci_high: float | None
    rank: int | None = Field(description="1 = the best success; None until evaluated.")
    tied_with_best: bool = Field(description="Its interval overlaps the best child's.")


class SweepGroup(BaseModel):
    label: str
    overrides: dict[str, Any]
    runs: list[int]
    evaluated: int
    mean_success: float | None = Field(description="Mean success over the seeds evaluated.")
    ci_low: float | None = Field(description="95 % t interval across seeds (needs 2 or more).")
    ci_high: float | None


class SweepDetail(BaseModel):
    run: RunOut
    spec: dict[str, Any]
    counts: dict[str, int]
    children: list[SweepChild] = Field(description="Best first.")
    groups: list[SweepGroup] = Field(description="Children that differ only in their seed, pooled.")


class SweepLaunch(SweepSettings):
    """A sweep to queue: its settings (app/jobs/specs/sweep.py) and tags for it and its children."""

    tags: list[Tag] = Field(default_factory=list, max_length=20)

    def spec(self) -> SweepSpec:
        return SweepSpec.model_validate(self.model_dump(exclude={"tags"}, exclude_unset=True))
