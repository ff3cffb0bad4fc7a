"""What every job spec shares: strict models, the value types, labels, a model of some of a core
settings record's fields (an override), and reading a spec from plain data (a pydantic error
becomes the project's :class:`~lcn_core.errors.ConfigError`, by lcn_core/settings.py's rule)."""

from __future__ import annotations

from typing import Annotated, Any, ClassVar, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializerFunctionWrapHandler,
    StringConstraints,
    ValidationInfo,
    create_model,
    model_serializer,
)

from lcn_core.rl.config import PRESETS
from lcn_core.rl.curriculum import CURRICULA
from lcn_core.settings import known_fields
from lcn_core.sim.motion import MotionModel
from lcn_core.sim.motion_file import MotionModelFile
from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES
from lcn_core.sim.rewards import REWARD_PRESETS
from lcn_core.sim.targets import SCHEDULE_NAMES

# Literals built from the owners' tuples, so a new preset or schedule is one edit in lcn_core.
PresetName = Literal[tuple(PRESETS)]  # type: ignore[valid-type]
CurriculumName = Literal[tuple(CURRICULA)]  # type: ignore[valid-type]
ScheduleName = Literal[SCHEDULE_NAMES]  # type: ignore[valid-type]
RewardName = Literal[tuple(REWARD_PRESETS)]  # type: ignore[valid-type]
StageNumber = Literal[STAGES]  # type: ignore[valid-type]
ForwardNoise = Literal[FORWARD_NOISE_ORDERS]  # type: ignore[valid-type]
Tag = Annotated[str, StringConstraints(min_length=1, max_length=40, pattern=r"^[A-Za-z0-9_.:-]+$")]
Seed = Annotated[int, Field(ge=0, le=2**31 - 1)]
Coordinate = Annotated[float, Field(ge=-1e4, le=1e4)]
Point = tuple[Coordinate, Coordinate]
PolicyId = Annotated[int, Field(ge=1, le=2**31 - 1, description="A policy artifact's id.")]


class Strict(BaseModel):
    """Unknown keys are errors (a typo never silently falls back to a default)."""

    model_config = ConfigDict(extra="forbid")
    setting_kind: ClassVar[str] = "a setting"  # how an unknown key's message names this model


class GivenOnly(Strict):
    """Settings that change some of another's: each field optional, and only those given are
    dumped, an explicit null among them (``"grad_clip": null``: no clipping), so an override
    changes those and leaves the rest alone, and the registry keeps what was asked."""

    @model_serializer(mode="wrap")
    def _given_only(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return {key: value for key, value in handler(self).items() if key in self.model_fields_set}


def overrides_of(
    record: type, name: str, skip: tuple[str, ...] = (), kinds: dict[str, Any] | None = None
) -> type[GivenOnly]:
    """A model of some of a core settings record's fields (lcn_core/settings.py), with the
    record's own limits and help: a nested record's fields are optional too. ``skip``: fields a
    person does not give (a stage's motion model: the spec's ``model`` sets it); ``kinds``: a
    field's type as a person gives it, where the core's is wider (a stage's target: a name or a
    point, where the core takes a schedule object too). The override's values are checked here;
    what depends on the values it meets (``lr_end <= lr``) is checked when the record is made."""
    fields: dict[str, Any] = {}
    for key, info in known_fields(record).items():
        if key in skip:
            continue
        if kinds and key in kinds:
            kind: Any = kinds[key]
        elif known_fields(info.annotation):
            kind = overrides_of(info.annotation, f"{name}{info.annotation.__name__}")
        else:
            kind = Annotated[(info.annotation, *info.metadata)] if info.metadata else info.annotation
        fields[key] = (kind | None, Field(None, description=info.description))
    model = create_model(name, __base__=GivenOnly, **fields)  # no docstring: the field describes it
    model.setting_kind = getattr(record, "setting_kind", "a setting")
    return model


class JobRecord:
    """What every job spec offers the registry (a mixin beside the spec's settings)."""

    def check(self) -> None:
        """What the fields alone cannot say, as a ConfigError; nothing to check by default."""

    def registry_config(self) -> dict[str, Any]:
        """What a run's ``config`` column keeps: the checked spec. A spec that cannot run
        raises ConfigError here."""
        self.check()
        return self.model_dump(mode="json")  # type: ignore[attr-defined]  (a pydantic spec's)


def one_of_policy_or_baseline(cls: type, policy_id: int | None, info: ValidationInfo) -> int | None:
    """A launch names a registry policy or a baseline, never both or neither (``baseline`` is
    declared before ``policy_id``, so the error names ``policy_id``)."""
    if "baseline" not in info.data:  # the baseline itself was refused: that error is the one to read
        return policy_id
    if (policy_id is None) == (info.data["baseline"] is None):
        raise ValueError("give exactly one of policy_id (a registry policy) or baseline")
    return policy_id


MotionSetting = Annotated[
    MotionModelFile | None,
    Field(
        description="The robot's motion model (lcn identify writes one; the CLI takes its file): "
        "it replaces the stage's thesis noise.",
        json_schema_extra={"x-input": "json"},  # the panel's forms take it as one JSON text
    ),
]


ModelRun = Annotated[
    int | None,
    Field(
        ge=1,
        le=2**31 - 1,
        description="An identification run whose fitted model to use as `model` (the API resolves it).",
    ),
]


def one_model(cls: type, model_run: int | None, info: ValidationInfo) -> int | None:
    """A launch names its motion model inline or by its identification run, not both."""
    if model_run is not None and info.data.get("model") is not None:
        raise ValueError("give model or model_run, not both")
    return model_run


def motion_model(record: MotionModelFile | None) -> MotionModel | None:
    """The simulator's motion model for the one a spec names (checked when the spec was read)."""
    return None if record is None else MotionModel.from_record(record)


class Labels(Strict):
    """What a person calls a launched run; not part of the work it describes."""

    name: str | None = Field(None, min_length=1, max_length=200)
    tags: list[Tag] = Field(default_factory=list, max_length=20)
