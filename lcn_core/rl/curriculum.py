"""Curricula: a sequence of training stages, each warm-starting from the previous one.

A stage names its environment (noise stage, target schedule, reward, step limit), its budget
(episodes and/or env steps), its stop criteria and whether the replay buffer is kept from the
stage before (the thesis kept it: ``ResetExperienceBufferBeforeTraining = 0``). The agent
(weights, optimiser, epsilon) always carries over, as the thesis continued from saved agents.

==========  ===============================================================================
preset      stages
==========  ===============================================================================
``thesis``  stages 1, 2, 3, 4 with the thesis's 500, 1,200, 2,000 and 4,500 episodes (20 steps
            each, Program 3's criteria: save at return >= 100, stop at a 5-episode average of
            300, which the reward never reaches, so the episode budgets decide)
``fast``    stage 4 with random targets for 200,000 env steps on the ``potential`` reward: the
            reference measurements found no benefit in the earlier stages for a learner that
            sees the full noise from the start
``thorough`` the same stage (the preset of that name fits more per sample, not longer)
==========  ===============================================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Annotated, Any, ClassVar, Literal

from pydantic import Field

from lcn_core.errors import ConfigError, require_choice
from lcn_core.rl.stop_criteria import StopCriteria
from lcn_core.settings import Limits, Whole, settings
from lcn_core.sim.config import SwimmerConfig, make_config
from lcn_core.sim.motion import MotionEnsemble, MotionModel
from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES
from lcn_core.sim.rewards import REWARD_PRESETS

if TYPE_CHECKING:  # the trainer (torch) only where a curriculum is trained
    from lcn_core.rl.trainer import Trainer, TrainResult


ReturnBound = Annotated[float, Limits(-1e9, 1e9)]


@settings(arbitrary_types=True)
class CurriculumStage:
    """One stage: its environment, its budget and stop criteria, and whether the replay buffer
    carries over. Each field's limits and help are the training spec's (``StageSpec`` is some of
    these, app/jobs/specs/train.py)."""

    setting_kind: ClassVar[str] = "a stage setting"
    name: Annotated[str, Field(min_length=1, max_length=100, description="The stage's name.")]
    stage: Annotated[Literal[STAGES], Field(description="Randomness stage.")]  # type: ignore[valid-type]
    target: Annotated[
        Any, Field(description="None (the stage's thesis schedule), a schedule name or an (x, y) target.")
    ] = None
    reward: Annotated[Literal[tuple(REWARD_PRESETS)], Field(description="Reward variant.")] = (  # type: ignore[valid-type]
        "thesis-code"
    )
    forward_noise: Annotated[
        Literal[FORWARD_NOISE_ORDERS],  # type: ignore[valid-type]
        Field(description="Stage 4's extra rotation: before or after the move."),
    ] = "after"
    max_episode_steps: Annotated[Whole, Limits(1, 10_000), Field(description="An episode's step limit.")] = 20
    episodes: Annotated[
        Whole | None, Limits(1, 10_000_000), Field(description="Episodes to train (budget).")
    ] = None
    env_steps: Annotated[
        Whole | None, Limits(1, 1_000_000_000), Field(description="Env steps to train (budget).")
    ] = None
    stop_average_return: Annotated[
        ReturnBound | None, Field(description="Stop when the rolling average return reaches this.")
    ] = None
    average_window: Annotated[
        Whole, Limits(1, 100_000), Field(description="Episodes in that rolling average.")
    ] = 5
    save_return_threshold: Annotated[
        ReturnBound | None, Field(description="Save a policy whenever an episode's return reaches this.")
    ] = 100.0
    keep_replay: Annotated[bool, Field(description="Keep the replay buffer from the stage before.")] = True
    motion: MotionModel | MotionEnsemble | None = None  # None: the stage's thesis noise; else its robot(s)

    def env_config(self) -> SwimmerConfig:
        return make_config(
            stage=self.stage,
            reward=self.reward,
            target=self.target,
            forward_noise=self.forward_noise,
            model=self.motion,
        )

    def criteria(self) -> StopCriteria:
        return StopCriteria(
            max_episodes=self.episodes,
            max_env_steps=self.env_steps,
            stop_average_return=self.stop_average_return,
            average_window=self.average_window,
            save_return_threshold=self.save_return_threshold,
        )

    def validate(self) -> None:
        """What the fields alone do not say: a target the stage's schedule accepts, a budget."""
        self.env_config()
        self.criteria()


@dataclass(frozen=True)
class CurriculumSpec:
    name: str
    stages: tuple[CurriculumStage, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not self.stages:
            raise ConfigError("curriculum", "must have at least one stage")
        for stage in self.stages:
            stage.validate()


def _thesis_stage(stage: int, episodes: int) -> CurriculumStage:
    return CurriculumStage(
        name=f"stage {stage}",
        stage=stage,
        episodes=episodes,
        stop_average_return=300.0,
        average_window=5,
        save_return_threshold=100.0,
        keep_replay=True,
    )


CURRICULA: dict[str, CurriculumSpec] = {
    "thesis": CurriculumSpec(
        "thesis",
        (_thesis_stage(1, 500), _thesis_stage(2, 1200), _thesis_stage(3, 2000), _thesis_stage(4, 4500)),
    ),
    "fast": CurriculumSpec(
        "fast",
        (
            # the thesis's save threshold of 100 is a thesis-reward return; this reward's best
            # policy is kept by the periodic evaluations instead
            CurriculumStage(
                name="stage 4", stage=4, reward="potential", env_steps=200_000, save_return_threshold=None
            ),
        ),
    ),
}
CURRICULA["thorough"] = replace(CURRICULA["fast"], name="thorough")


def resolve_curriculum(name: str) -> CurriculumSpec:
    return CURRICULA[require_choice("curriculum", name, CURRICULA)]


def single_stage(stage: int, episodes: int | None, env_steps: int | None, **kwargs: Any) -> CurriculumSpec:
    """A one-stage curriculum (``lcn train --stage N`` with a budget)."""
    if episodes is None and env_steps is None:
        raise ConfigError("budget", "give --episodes or --steps (or both)")
    return CurriculumSpec(
        f"stage {stage}",
        (CurriculumStage(f"stage {stage}", stage, episodes=episodes, env_steps=env_steps, **kwargs),),
    )


def with_reward(spec: CurriculumSpec, reward: str) -> CurriculumSpec:
    """``spec`` with every stage learning from ``reward`` (a preset name)."""
    return CurriculumSpec(spec.name, tuple(replace(stage, reward=reward) for stage in spec.stages))


def with_motion(spec: CurriculumSpec, motion: MotionModel | MotionEnsemble) -> CurriculumSpec:
    """``spec`` with every stage's robot moving by ``motion`` (an identified model) instead of
    the stage's thesis noise; the stages keep their target schedules and budgets."""
    return CurriculumSpec(spec.name, tuple(replace(stage, motion=motion) for stage in spec.stages))


def make_trainer(config: Any, spec: CurriculumSpec, seed: int = 0, **kwargs: Any) -> Trainer:
    """A trainer set up for the first stage of ``spec``."""
    from lcn_core.rl.trainer import Trainer

    first = spec.stages[0]
    return Trainer(config, first.env_config(), seed=seed, max_episode_steps=first.max_episode_steps, **kwargs)


@dataclass
class StageOutcome:
    name: str
    result: TrainResult


def run_curriculum(
    trainer: Trainer, spec: CurriculumSpec, start_stage: int = 0, on_stage_end: Any = None
) -> list[StageOutcome]:
    """Train ``trainer`` through ``spec``'s stages from ``start_stage`` (to resume a curriculum).

    The trainer must have been made with the first stage's environment (see :func:`make_trainer`)
    or restored from a checkpoint of this curriculum; a stage it is already in continues where it
    stopped. ``on_stage_end(index, stage, outcome)`` runs after each stage. A stage ended by a
    callback (a stop request, an interrupt) ends the curriculum there.
    """
    outcomes = []
    for index in range(start_stage, len(spec.stages)):
        stage = spec.stages[index]
        if index != trainer.stage_index:
            trainer.stage_index = index
            trainer.set_env(stage.env_config(), stage.max_episode_steps, keep_replay=stage.keep_replay)
        outcome = StageOutcome(stage.name, trainer.train(stage.criteria()))
        outcomes.append(outcome)
        if on_stage_end is not None:
            on_stage_end(index, stage, outcome)
        if outcome.result.reason == "callback":  # a callback asked to stop: not just this stage
            break
    return outcomes


__all__ = [
    "CURRICULA",
    "CurriculumSpec",
    "CurriculumStage",
    "StageOutcome",
    "make_trainer",
    "resolve_curriculum",
    "run_curriculum",
    "single_stage",
    "with_reward",
]
