"""Launching an identification and reading its fit back."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field

from app.api.schemas.runs import RunOut
from app.jobs.specs import IdentifySettings, IdentifySpec, Labels
from app.jobs.specs.identify import FireIn


class IdentificationLaunch(IdentifySettings, Labels):
    """Fit the robot's motion from the fire log (``runs``, ``by_hand``) and fires given here."""

    def spec(self) -> IdentifySpec:
        return IdentifySpec.model_validate(self.model_dump(exclude={"name", "tags"}))


class FiresCsv(BaseModel):
    """A lab's CSV of fires, as text, to be read by the server's one parser."""

    name: str = Field("the CSV", max_length=200, description="The file's name, for the error messages.")
    text: str = Field(max_length=900_000, description="leg,x0,y0,a0,x1,y1,a1[,on_time_s,power_w] rows.")


class FiresRead(BaseModel):
    fires: list[FireIn]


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
    curves: dict[str, Any] | None = Field(
        None,
        description="Per leg and part, what a histogram draws: its range, and the fitted and the thesis's "
        "densities over it (lcn_core/identification/curves.py).",
    )
