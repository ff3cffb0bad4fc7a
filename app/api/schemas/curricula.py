"""What can be launched: presets and curricula."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class PresetOut(BaseModel):
    name: str
    config: dict[str, Any]
    reward: str = Field(description="The reward a single-stage run of this preset learns from.")


class CurriculumOut(BaseModel):
    name: str
    stages: list[dict[str, Any]]
