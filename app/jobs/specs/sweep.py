"""The sweep: one base training job and the settings to vary (app/jobs/sweep.py plans it)."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import Field, StringConstraints

from app.jobs.specs.common import JobRecord, Strict
from app.jobs.specs.train import TrainSettings

MAX_CHILDREN = 1000
SweepKey = Annotated[
    str, StringConstraints(max_length=100, pattern=r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*$")
]


class SweepSettings(Strict):
    """A base training run and what to vary: every point crossed with every grid combination."""

    setting_kind: ClassVar[str] = "a sweep setting"
    name: str | None = Field(None, min_length=1, max_length=200)
    base: TrainSettings = Field(
        default_factory=TrainSettings, description="The training run each child starts from."
    )
    grid: dict[SweepKey, Annotated[list[Any], Field(min_length=1)]] = Field(  # children counted in the plan
        default_factory=dict,
        max_length=10,
        description='Settings and their values, all combinations: {"seed": [0, 1], "dqn.lr": [0.01, 0.001]}.',
    )
    points: list[dict[SweepKey, Any]] | None = Field(
        None, max_length=MAX_CHILDREN, description="Settings for one child each (crossed with the grid)."
    )


class SweepSpec(SweepSettings, JobRecord):
    job: Literal["sweep"] = "sweep"
