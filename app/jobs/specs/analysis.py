"""The bending-strip analysis job: the strip's angle per frame of a video (or a CSV of angles),
the thesis's figures, and optionally the photothermal model fitted to the curve."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field

from app.jobs.specs.common import JobRecord, Strict

Pixel = Annotated[float, Field(ge=0, le=20_000)]


class AnalysisSettings(Strict):
    """How a curve is measured and fitted (``lcn bend``'s options are made from this)."""

    setting_kind: ClassVar[str] = "an analysis setting"
    base: tuple[Pixel, Pixel] | None = Field(
        None, description="The strip's fixed base, pixels [x, y] (videos)."
    )
    axis_deg: float = Field(90.0, ge=0, lt=360, description="The fixed axis: 0 = image right, 90 = up.")
    fps: float | None = Field(None, gt=0, le=10_000, description="Frame rate (default: the video's).")
    light_on_s: float | None = Field(None, ge=0, le=1e6, description="Light on, s (default: found).")
    light_off_s: float | None = Field(None, ge=0, le=1e6, description="Light off, s (default: found).")
    fit: bool = Field(True, description="Fit the photothermal strip model.")
    contact: bool = Field(False, description="The model may touch the substrate.")


class AnalysisSpec(AnalysisSettings, JobRecord):
    """The analysis the worker runs: ``source`` is a path inside the data folder."""

    job: Literal["analysis"] = "analysis"
    source: str = Field(min_length=1, description="An uploaded video, image folder or angle CSV.")

    def default_name(self) -> str:
        from pathlib import PurePath

        return f"bend {PurePath(self.source).name}"

    def check(self) -> None:
        from lcn_core.errors import ConfigError

        if not self.source.lower().endswith(".csv") and self.base is None:
            raise ConfigError("base", "a video needs the strip's fixed base point (x, y) in pixels")
