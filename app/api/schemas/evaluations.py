"""Launching an evaluation and reading one back."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, Field, StringConstraints, field_validator

from app.api.schemas.runs import EvaluationResultOut, RunOut, TrajectorySummary
from app.jobs.specs import EvaluateSettings, EvaluateSpec, Labels
from app.jobs.specs.common import ModelRun, PolicyId, one_model, one_of_policy_or_baseline
from app.jobs.specs.evaluate import BASELINE_PATTERN


class EvaluationOut(BaseModel):
    run: RunOut
    request: dict[str, Any]
    results: list[EvaluationResultOut]
    trajectories: list[TrajectorySummary]


class EvaluationLaunch(EvaluateSettings, Labels):
    """Evaluate a registry policy (``policy_id``) or a baseline (``baseline``)."""

    model_run: ModelRun = None

    _one_model = field_validator("model_run")(one_model)

    baseline: Annotated[str, StringConstraints(pattern=BASELINE_PATTERN)] | None = Field(
        None, description="random, greedy, greedy:DEGREES or oracle."
    )
    policy_id: PolicyId | None = Field(None, validate_default=True)

    _one_policy = field_validator("policy_id")(one_of_policy_or_baseline)

    def spec(self, policy: str) -> EvaluateSpec:
        """The job, ``policy`` being the file ``policy_id`` names (or the baseline)."""
        settings = self.model_dump(exclude={"name", "tags", "baseline", "model_run"})
        return EvaluateSpec.model_validate({**settings, "policy": policy})
