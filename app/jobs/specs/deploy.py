"""The closed-loop job on the rig: a policy or a controller fires the legs it chooses, episode
after episode, from the robot's tracked pose."""

from __future__ import annotations

import re
from typing import Annotated, Any, ClassVar, Literal

from pydantic import AfterValidator, Field, ValidationInfo, field_validator

from app.jobs.specs.common import JobRecord, MotionSetting, Point, PolicyId, Seed, Strict
from lcn_core.errors import ConfigError
from lcn_core.missions.mission import Mission

CONTROLLERS = ("greedy", "random", "oracle", "edge", "explore")  # what may run instead of a trained policy
GREEDY_THRESHOLD = re.compile(r"greedy:(\d+(?:\.\d+)?)")  # greedy:DEGREES, as lcn eval takes it


def controller_name(value: str) -> str:
    """One of :data:`CONTROLLERS`, or ``greedy:DEGREES`` with a threshold in [0, 180]."""
    threshold = GREEDY_THRESHOLD.fullmatch(value)
    if value in CONTROLLERS or (threshold and float(threshold[1]) <= 180):
        return value
    raise ValueError(
        f"must be one of {', '.join(CONTROLLERS)}, or greedy:DEGREES with a threshold in [0, 180]"
    )


Controller = Annotated[
    str,
    AfterValidator(controller_name),
    Field(json_schema_extra={"examples": [*CONTROLLERS, "greedy:30"]}),
]


class DeploySettings(Strict):
    setting_kind: ClassVar[str] = "a closed-loop setting"
    episodes: int = Field(5, ge=1, le=500)
    max_steps: int = Field(20, ge=1, le=500)
    fire_duration_s: float = Field(0.5, gt=0, le=10, description="Laser on-time per fire, s.")
    frame_period_s: float = Field(
        0.04, gt=0, le=10, description="A pose older than two periods stops the run."
    )
    targets: list[Point] | None = Field(
        None, max_length=100, description="Targets in mm, in turn (default: the marker)."
    )
    random_targets: bool = Field(
        False,
        description="A target drawn for each episode as stage-4 training draws them (seeded by seed + "
        "episode), so a twin's result compares with the simulator's; not with targets.",
    )
    seed: Seed = 0
    adaptive: bool = Field(
        False,
        description="With the oracle: estimate the robot from every fire, and re-plan on the estimate "
        "when it changes (docs/adaptation.md).",
    )

    @field_validator("random_targets")
    @classmethod
    def _targets_or_random(cls, random_targets: bool, info: ValidationInfo) -> bool:
        if random_targets and info.data.get("targets"):
            raise ValueError("give targets or random_targets, not both")
        return random_targets

    model: MotionSetting = Field(
        None, description="The robot's motion model the oracle baseline plans for (default: the rig's stage)."
    )
    mission: dict[str, Any] | None = Field(
        None,
        description="A mission to fly instead of targets (docs/missions.md): waypoints, keep-out zones, "
        "the wall's margin and a budget, in simulator units; flown `episodes` times by the oracle "
        "(the pose planner, on `model`).",
    )

    @field_validator("mission")
    @classmethod
    def _a_mission(cls, mission: dict[str, Any] | None) -> dict[str, Any] | None:
        """The mission, read as `lcn mission check` reads it (its mistake named), with its
        defaults filled in."""
        if mission is None:
            return None
        try:
            return Mission.from_dict(mission).to_dict()
        except ConfigError as error:
            raise ValueError(f"{error.field}: {error.message}") from None


class DeploySpec(DeploySettings, JobRecord):
    """The closed loop the rig's job thread runs: ``policy`` is a file or the controller's name."""

    job: Literal["deploy"] = "deploy"
    policy: str = Field(min_length=1)
    policy_id: PolicyId | None = None
    baseline: Controller | None = None

    def check(self) -> None:
        """A mission is the pose planner's to fly (a trained mission policy is not a registry
        policy yet), and it is not re-planned while it flies."""
        if self.mission is not None and self.baseline != "oracle":
            raise ConfigError(
                "baseline",
                f'a mission is flown by the oracle (the pose planner): give "oracle"; got {self.policy!r}',
            )
        if self.mission is not None and self.adaptive:
            raise ConfigError("adaptive", "a mission is not re-planned while it flies; leave adaptive off")
