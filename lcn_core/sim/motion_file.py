"""A motion model's JSON as typed records: the file ``lcn identify`` writes, a job spec's
``model``, a ``--truth`` file (docs/identification.md, "The motion model's file").

Each distribution is one of four kinds with its own parameters (a normal's ``sd`` at least 0, every
number finite); a leg has all three parts, the model all three legs. The records check a file
once, here, and the job specs use them as they are, so the API's schema and its 422s say the
same ranges. :mod:`lcn_core.sim.motion` turns a checked record into the simulator's model.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag

from lcn_core.settings import Limits
from lcn_core.sim.distribution import Distribution

Finite = Annotated[float, Limits()]
NotNegative = Annotated[float, Limits(0.0)]


class _Record(BaseModel):
    """Unknown keys are errors: a misspelt ``sdd`` never leaves a part at a default."""

    model_config = ConfigDict(extra="forbid", frozen=True, serialize_by_alias=True, validate_by_name=True)
    setting_kind: ClassVar[str] = "a key of a motion model"


class PointFile(_Record):
    kind: Literal["point"]
    value: Finite

    def distribution(self) -> Distribution:
        return Distribution.point(self.value)


class UniformFile(_Record):
    kind: Literal["uniform"]
    start: Finite = Field(alias="from")
    to: Finite

    def distribution(self) -> Distribution:
        return Distribution.uniform(self.start, self.to)


class TriangularFile(_Record):
    kind: Literal["triangular"]
    centre: Finite
    half_width: NotNegative

    def distribution(self) -> Distribution:
        return Distribution.triangular(self.centre, self.half_width)


class NormalFile(_Record):
    kind: Literal["normal"]
    mean: Finite
    sd: NotNegative

    def distribution(self) -> Distribution:
        return Distribution.normal(self.mean, self.sd)


KINDS = ("point", "uniform", "triangular", "normal")


def _kind_tag(value: Any) -> str | None:
    """The member a distribution's ``kind`` picks, tagged so an error's path leaves it out
    (``legs.left.advance.sd``, not ``...advance.normal.sd``: lcn_core/settings.py drops it)."""
    kind = value.get("kind") if isinstance(value, dict) else getattr(value, "kind", None)
    return f"kind={kind}" if kind in KINDS else None


DistributionFile = Annotated[
    Annotated[PointFile, Tag("kind=point")]
    | Annotated[UniformFile, Tag("kind=uniform")]
    | Annotated[TriangularFile, Tag("kind=triangular")]
    | Annotated[NormalFile, Tag("kind=normal")],
    Discriminator(
        _kind_tag,
        custom_error_type="distribution_kind",
        custom_error_message=f"must have a kind: one of {', '.join(KINDS)}",
    ),
    Field(
        description="point (value), uniform (from, to), triangular (centre, half_width), normal (mean, sd)"
    ),
]


class LegFile(_Record):
    """One fire of a leg: a turn (degrees), an advance along the new heading (simulator units),
    a turn after it."""

    pre_turn_deg: DistributionFile
    advance: DistributionFile
    post_turn_deg: DistributionFile


class LegsFile(_Record):
    left: LegFile
    middle: LegFile
    right: LegFile


class MotionModelFile(_Record):
    """A robot's motion model. ``intervals``: a fit's 95 % intervals per leg and part, which a
    training's ``model_samples`` draws plausible robots from (an identification writes them)."""

    name: str = Field("model", max_length=200)
    legs: LegsFile
    intervals: dict[str, dict[str, dict[str, Any]]] | None = None


class MotionEnsembleFile(MotionModelFile):
    """Plausible robots, one drawn per episode, beside the nominal model."""

    variants: list[MotionModelFile] = Field(min_length=1)
