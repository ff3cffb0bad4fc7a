"""Bending-strip uploads and analyses."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, Field

from app.api.schemas.runs import RunOut
from app.jobs.specs import AnalysisSettings, AnalysisSpec, Labels


class UploadOut(BaseModel):
    upload_id: str
    filename: str
    size_bytes: int
    kind: Literal["video", "csv"]
    frames: int | None = Field(description="Rows of a CSV (a video's count is known once measured).")
    fps: float | None = Field(description="The video's frame rate, when it records one.")
    width: int | None
    height: int | None


class AnalysisOut(BaseModel):
    run: RunOut
    request: dict[str, Any]
    frames: int | None
    found: int | None = Field(description="Frames where the strip was found.")
    figures: dict[str, Any] | None = Field(description="Light on/off, total bend, rates, times.")
    model: dict[str, Any] | None = Field(description="Fitted parameters, their standard errors, RMS.")
    series: dict[str, list[Any]] | None = Field(description="time_s, angle_deg (null: not found), found.")
    model_curve: list[float] | None = Field(description="The fitted model at each time_s.")


class AnalysisLaunch(AnalysisSettings, Labels):
    """Analyse an upload: the strip's fixed base and axis (videos), the light period (found from
    the curve when not given) and whether to fit the photothermal model."""

    upload_id: str = Field(pattern=r"^[A-Za-z0-9_-]{8,40}$", description="From POST /api/analyses/uploads.")

    def spec(self, source: str) -> AnalysisSpec:
        settings = self.model_dump(exclude={"name", "tags", "upload_id"})
        return AnalysisSpec.model_validate({**settings, "source": source})
