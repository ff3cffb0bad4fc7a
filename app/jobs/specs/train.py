"""The training job: a preset's curriculum, a named curriculum, a full inline one, or one stage,
with the DQN's hyper-parameters and the evaluation and checkpoint cadence.

``TrainSettings`` is what a person chooses (the API's launch body adds a name and tags to it, the
CLI's ``lcn train`` options are made from it); ``TrainSpec`` is the job the worker runs.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Annotated, Any, ClassVar, Literal

from pydantic import Field, StringConstraints
from pydantic_core import to_jsonable_python

from app.jobs.specs.common import (
    CurriculumName,
    GivenOnly,
    JobRecord,
    MotionSetting,
    Point,
    PresetName,
    RewardName,
    ScheduleName,
    Seed,
    StageNumber,
    Strict,
    motion_model,
    overrides_of,
)
from lcn_core.budgets import CHECKPOINT_EVERY, EVAL_EPISODES
from lcn_core.errors import ConfigError
from lcn_core.identification.uncertainty import MAX_MODEL_SAMPLES, plausible_models
from lcn_core.rl.config import DQNConfig, preset_reward, resolve_preset
from lcn_core.rl.curriculum import (
    CurriculumSpec,
    CurriculumStage,
    resolve_curriculum,
    single_stage,
    with_motion,
    with_reward,
)

SINGLE_STAGE_STEPS = 200_000  # a single stage given no budget trains this many env steps
PERIODIC_EVAL_EPISODES = 10_000  # the episodes of each evaluation that picks the best policy


StageSpec = overrides_of(
    CurriculumStage, "StageSpec", skip=("motion",), kinds={"target": ScheduleName | Point}
)
"""One curriculum stage, given in full (``stage`` required) or, in ``stage_overrides``, just the
settings to change: the core's stage with its limits (lcn_core/rl/curriculum.py)."""


class InlineCurriculum(Strict):
    setting_kind: ClassVar[str] = "a curriculum setting"
    name: str = Field("custom", min_length=1, max_length=100)
    stages: list[StageSpec] = Field(min_length=1, max_length=20)  # type: ignore[valid-type]


DQNOverrides = overrides_of(DQNConfig, "DQNOverrides")

StageIndex = Annotated[str, StringConstraints(pattern=r"^[0-9]{1,2}$")]


@dataclass(frozen=True)
class TrainPlan:
    """A training job resolved: the hyper-parameters and the stages it trains through."""

    dqn: DQNConfig
    curriculum: CurriculumSpec

    def resolved(self) -> dict[str, Any]:
        """Every hyper-parameter and stage as the run uses them, for the registry."""
        return {"dqn": self.dqn.to_dict(), "curriculum": to_jsonable_python(self.curriculum)}


class TrainSettings(Strict):
    """A training run: a preset's curriculum, a named curriculum, a full spec, or one stage."""

    setting_kind: ClassVar[str] = "a training job setting"
    preset: PresetName = Field("fast", description="DQN hyper-parameter preset (and default curriculum).")
    dqn: DQNOverrides | None = Field(  # type: ignore[valid-type]
        None, description='Hyper-parameters that replace the preset\'s, e.g. {"lr": 0.001}.'
    )
    curriculum: CurriculumName | None = Field(None, description="A named curriculum (default: the preset's).")
    curriculum_spec: InlineCurriculum | None = Field(None, description="A full curriculum given inline.")
    stage: StageNumber | None = Field(None, description="Train one stage (with episodes and/or steps).")
    episodes: int | None = Field(None, ge=1, le=10_000_000, description="With stage: episodes to train.")
    steps: int | None = Field(
        None, ge=1, le=1_000_000_000, description=f"With stage: env steps (default {SINGLE_STAGE_STEPS:,})."
    )
    stage_overrides: dict[StageIndex, StageSpec] | None = Field(  # type: ignore[valid-type]
        None, description='Settings to change per stage index, e.g. {"0": {"episodes": 100}}.'
    )
    seed: Seed = 0
    reward: RewardName | None = Field(
        None, description="One reward variant for every stage (default: each stage's own)."
    )
    eval_every: int = Field(
        10_000, ge=1, le=1_000_000_000, description="Env steps between evaluations (the best policy)."
    )
    eval_episodes: int = Field(
        PERIODIC_EVAL_EPISODES, ge=1, le=1_000_000, description="Episodes per periodic evaluation."
    )
    final_eval_episodes: int = Field(
        EVAL_EPISODES, ge=1, le=2_000_000, description="Episodes of the final policy's evaluation."
    )
    checkpoint_every: int = Field(
        CHECKPOINT_EVERY, ge=1, le=1_000_000_000, description="Env steps between checkpoints."
    )
    model: MotionSetting = None
    model_samples: int = Field(
        0,
        ge=0,
        le=MAX_MODEL_SAMPLES,
        description="Train on this many robots drawn from the identified model's 95 % intervals, one "
        "per episode, so the policy is robust to what the fires have not pinned down (0: the fitted "
        "model alone). Needs `model` (or `model_run`) from an identification.",
    )

    def plan(self) -> TrainPlan:
        """The DQN config and the curriculum, or a ConfigError naming the setting."""
        dqn = _with_dqn_overrides(resolve_preset(self.preset), self.dqn)
        chosen = [key for key in ("stage", "curriculum", "curriculum_spec") if getattr(self, key) is not None]
        if len(chosen) > 1:
            raise ConfigError(chosen[1], f"give one of stage, curriculum or curriculum_spec; got {chosen}")
        budget = self.episodes is not None or self.steps is not None
        if budget and self.stage is None:
            raise ConfigError("budget", "episodes/steps go with stage; a curriculum sets its own budgets")
        if self.curriculum_spec is not None:
            stages = tuple(
                _stage(s.model_dump(), f"curriculum_spec.stages[{i}]")
                for i, s in enumerate(self.curriculum_spec.stages)
            )
            curriculum = _curriculum(self.curriculum_spec.name, stages, "curriculum_spec")
        elif self.stage is not None:
            steps = self.steps if budget else SINGLE_STAGE_STEPS
            curriculum = single_stage(self.stage, self.episodes, steps, reward=preset_reward(self.preset))
        else:
            curriculum = resolve_curriculum(self.curriculum or self.preset)
        if self.reward is not None:  # one reward variant for every stage (a sweep's usual axis)
            curriculum = with_reward(curriculum, self.reward)
        curriculum = self._with_stage_overrides(curriculum)
        motion = motion_model(self.model)
        if self.model_samples:
            if self.model is None:
                raise ConfigError(
                    "model_samples", "needs a model from an identification (model or model_run)"
                )
            motion = plausible_models(self.model.model_dump(), self.model_samples, seed=self.seed)
        if motion is not None:  # every stage trains for this robot (or these)
            curriculum = with_motion(curriculum, motion)
        for stage in curriculum.stages:
            stage.criteria()  # budgets validated now, not in the worker
        return TrainPlan(dqn, curriculum)

    def _with_stage_overrides(self, curriculum: CurriculumSpec) -> CurriculumSpec:
        if not self.stage_overrides:
            return curriculum
        stages = list(curriculum.stages)
        for key, changes in self.stage_overrides.items():
            index = int(key)
            if index >= len(stages):
                raise ConfigError("stage_overrides", f"must name stages 0 to {len(stages) - 1}; got {key!r}")
            try:
                stages[index] = replace(stages[index], **_given(changes.model_dump()))
            except ConfigError as error:
                raise error.within(f"stage_overrides.{key}") from None
        return CurriculumSpec(curriculum.name, tuple(stages))


class TrainSpec(TrainSettings, JobRecord):
    """The training job the worker runs (``resume_from_run``: continue that run's checkpoint)."""

    job: Literal["train"] = "train"
    resume_from_run: int | None = Field(None, ge=1, le=2**31 - 1)

    def default_name(self) -> str:
        return self.plan().curriculum.name

    def registry_config(self) -> dict[str, Any]:
        """The spec with its resolved hyper-parameters and stages, for the record."""
        return {**self.model_dump(mode="json"), "resolved": self.plan().resolved()}


def _with_dqn_overrides(dqn: DQNConfig, overrides: GivenOnly | None) -> DQNConfig:
    """The preset with some hyper-parameters replaced (``network`` merges field by field); each
    value was checked by the override's model, what depends on the preset (``lr_end <= lr``) is
    checked here."""
    if overrides is None:
        return dqn
    given = overrides.model_dump()
    if given.get("network") is not None:
        given["network"] = replace(dqn.network, **given["network"])
    try:
        return replace(dqn, **given)
    except ConfigError as error:
        raise error.within("dqn") from None


def _given(values: dict[str, Any]) -> dict[str, Any]:
    """A stage's settings as JSON gave them, for the core's stage (a point's list as a tuple)."""
    if isinstance(values.get("target"), list):
        values = {**values, "target": tuple(values["target"])}
    return values


def _stage(values: dict[str, Any], where: str) -> CurriculumStage:
    if values.get("stage") is None:
        raise ConfigError(f"{where}.stage", "is required (1, 2, 3 or 4)")
    values = {**_given(values), "name": values.get("name") or f"stage {values['stage']}"}
    try:
        return CurriculumStage(**values)
    except ConfigError as error:
        raise error.within(where) from None


def _curriculum(name: str, stages: tuple[CurriculumStage, ...], where: str) -> CurriculumSpec:
    try:
        return CurriculumSpec(name, stages)
    except ConfigError as error:
        raise error.within(where) from None
