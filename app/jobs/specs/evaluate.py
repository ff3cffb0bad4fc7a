"""The evaluation job: a policy (a file or a baseline) on many episodes of one environment, a
success rate with its interval per step limit, and a few episodes recorded for replay."""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from pydantic import Field, ValidationInfo, field_validator

from app.jobs.specs.common import (
    ForwardNoise,
    JobRecord,
    MotionSetting,
    Point,
    PolicyId,
    ScheduleName,
    Seed,
    StageNumber,
    Strict,
    motion_model,
)
from lcn_core.budgets import EVAL_EPISODES

REPLAY_TRAJECTORIES = 3  # an evaluation job's episodes recorded step by step for replay
BASELINE_PATTERN = r"^(random|oracle|greedy(:[0-9]{1,3}(\.[0-9]+)?)?)$"
StepLimit = Annotated[int, Field(ge=1, le=10_000)]


class EvaluateSettings(Strict):
    """Where and how long a policy is measured (``lcn eval``'s options are made from this)."""

    setting_kind: ClassVar[str] = "an evaluation job setting"
    stage: StageNumber = Field(4, description="Randomness stage.")
    schedule: ScheduleName | None = Field(None, description="Target schedule (default: the stage's).")
    target: Point | None = Field(None, description="One fixed (x, y) target instead of a schedule.")
    episodes: int = Field(EVAL_EPISODES, ge=1, le=2_000_000, description="Episodes per step limit.")
    max_steps: list[StepLimit] = Field([20, 50], min_length=1, max_length=8, description="Step limits.")
    seed: Seed = 7
    forward_noise: ForwardNoise = Field("after", description="Forward noise before or after the move.")
    trajectories: int = Field(
        REPLAY_TRAJECTORIES, ge=0, le=50, description="Episodes recorded step by step for replay."
    )
    model: MotionSetting = None

    @field_validator("target")
    @classmethod
    def _one_target(cls, target: Point | None, info: ValidationInfo) -> Point | None:
        if target is not None and info.data.get("schedule") is not None:
            raise ValueError("give a target or a schedule, not both")
        return target

    def env_target(self) -> tuple[float, float] | str | None:
        """What the environment's ``target`` setting gets: the point, the schedule, or None."""
        return tuple(self.target) if self.target is not None else self.schedule


class EvaluateSpec(EvaluateSettings, JobRecord):
    """The evaluation job the worker runs: ``policy`` is a file or a baseline name."""

    job: Literal["evaluate"] = "evaluate"
    policy: str = Field(
        min_length=1, description="A policy file or a baseline (random, greedy, greedy:DEG, oracle)."
    )
    policy_id: PolicyId | None = None

    def default_name(self) -> str:
        return f"evaluate {'policy ' + str(self.policy_id) if self.policy_id else self.policy}"

    def check(self) -> None:
        """Build its environment and policy now, so a bad job is refused before it queues (the
        oracle is solved in the worker: that takes seconds)."""
        from lcn_core.rl.policies import resolve_policy
        from lcn_core.sim.config import make_config

        model = motion_model(self.model)
        make_config(stage=self.stage, target=self.env_target(), forward_noise=self.forward_noise, model=model)
        if self.policy != "oracle":
            resolve_policy(self.policy, self.stage, self.max_steps[0], self.forward_noise, model)
