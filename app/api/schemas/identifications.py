"""Launching an identification and reading its fit back."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

from app.api.schemas.runs import RunOut
from app.jobs.specs import IdentifySettings, IdentifySpec, Labels


class IdentificationLaunch(IdentifySettings, Labels):
    """Fit the robot's motion from the fire log (``runs``, ``by_hand``) and fires given here."""

    def spec(self) -> IdentifySpec:
        return IdentifySpec.model_validate(self.model_dump(exclude={"name", "tags"}))


class IdentificationOut(BaseModel):
    run: RunOut
    request: dict[str, Any] = Field(
        description="What was asked (fires given inline are counted, not repeated)."
    )
    report: dict[str, Any] | None = Field(
        description="Per leg and part: mean, sd and their 95 % intervals; held-out log-likelihood; warnings."
    )
    model: dict[str, Any] | None = Field(
        description="The fitted motion model (the `model` of a training launch)."
    )
