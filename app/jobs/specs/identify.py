"""The identification job: the robot's motion fitted from its fires (the fire log's, by run or
fired by hand, and fires given inline), with 95 % intervals (docs/identification.md)."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field, model_validator

from app.jobs.specs.common import ForwardNoise, JobRecord, StageNumber, Strict

RunIdList = list[Annotated[int, Field(ge=1, le=2**31 - 1)]]
# inline JSON stays under the 1 MiB body cap (app/api/security.py); more fires: the fire log
MAX_INLINE_FIRES = 5_000


class FireIn(Strict):
    """One fire: the leg (the thesis's k), the pose before and after (simulator units, degrees)."""

    leg: Literal[1, 2, 3]
    x0: float = Field(ge=-1e4, le=1e4)
    y0: float = Field(ge=-1e4, le=1e4)
    a0: float = Field(ge=-1e6, le=1e6)
    x1: float = Field(ge=-1e4, le=1e4)
    y1: float = Field(ge=-1e4, le=1e4)
    a1: float = Field(ge=-1e6, le=1e6)
    on_time_s: float | None = Field(None, gt=0, le=100)
    power_w: float | None = Field(None, ge=0, le=100)


class IdentifySettings(Strict):
    setting_kind: ClassVar[str] = "an identification setting"
    runs: RunIdList = Field(default_factory=list, max_length=100, description="Runs whose fires to fit.")
    by_hand: bool = Field(False, description="Also the fires fired by hand (panel, console, API).")
    fires: list[FireIn] = Field(
        default_factory=list,
        max_length=MAX_INLINE_FIRES,
        description="Fires given here (a lab's recordings).",
    )
    thesis_stage: StageNumber = Field(4, description="The thesis model the fit is compared with.")
    forward_noise: ForwardNoise = "after"

    @model_validator(mode="after")
    def _some_fires(self) -> IdentifySettings:
        if not (self.runs or self.by_hand or self.fires):
            raise ValueError("give runs, by_hand or fires: there is nothing to fit")
        return self


class IdentifySpec(IdentifySettings, JobRecord):
    job: Literal["identify"] = "identify"

    def default_name(self) -> str:
        sources = [f"runs {', '.join(map(str, self.runs))}"] if self.runs else []
        sources += ["fired by hand"] if self.by_hand else []
        sources += [f"{len(self.fires)} fires given"] if self.fires else []
        return f"identify ({'; '.join(sources)})"

    def check(self) -> None:
        """Nothing to load before queueing: the fire log is read when the job runs."""
