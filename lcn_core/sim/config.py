"""One validated configuration object shared by the scalar and the batch simulator."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lcn_core.errors import ConfigError, require_choice
from lcn_core.sim.motion import MotionEnsemble, MotionModel, load_motion, thesis_model
from lcn_core.sim.motion_plan import MotionPlan, compile_plan
from lcn_core.sim.noise import DEFAULT_FORWARD_NOISE_ORDER, STAGES, NoiseSpec, noise_for_stage
from lcn_core.sim.params import DEFAULT_PARAMS, SwimmerParams
from lcn_core.sim.rewards import DEFAULT_REWARD, RewardSpec, resolve_reward
from lcn_core.sim.targets import TargetSchedule, resolve_schedule

RESET_MODES = ("thesis", "clean")
DEFAULT_RESET_MODE = "thesis"


@dataclass(frozen=True)
class SwimmerConfig:
    """Everything that decides the simulated episodes.

    ``reset_mode``: ``"thesis"`` (default) performs the listing's forward action (with the
    stage's forward noise) before the first observation, as Program 2's ``reset`` does;
    ``"clean"`` returns the start pose itself. The pre-step does not count towards the step
    limit.

    ``motion``: how a fire of each leg moves the robot (:mod:`lcn_core.sim.motion`); None, the
    stage's thesis noise (``noise``) as a motion model. A given model replaces the stage's
    noise; ``stage`` then only chooses the thesis's target schedule. A
    :class:`~lcn_core.sim.motion.MotionEnsemble` moves each episode by one of its variants.
    """

    stage: int = 1
    reward: RewardSpec = field(default_factory=RewardSpec)
    noise: NoiseSpec = field(default_factory=NoiseSpec)
    schedule: TargetSchedule = field(default_factory=lambda: resolve_schedule(None, 1, DEFAULT_PARAMS))
    reset_mode: str = DEFAULT_RESET_MODE
    params: SwimmerParams = DEFAULT_PARAMS
    motion: MotionModel | MotionEnsemble | None = None

    def motion_model(self) -> MotionModel:
        """The robot the dynamics move by: the given model (an ensemble's nominal one), or the
        stage's thesis one; what an oracle plans for."""
        if isinstance(self.motion, MotionEnsemble):
            return self.motion.nominal
        if self.motion is not None:
            return self.motion
        return thesis_model(self.stage, self.noise.forward_noise_order, self.params)

    def plan(self) -> MotionPlan:
        """The motion (every variant of an ensemble) compiled for the dynamics (cached per model)."""
        return compile_plan(self.motion if isinstance(self.motion, MotionEnsemble) else self.motion_model())


def make_config(
    stage: Any = 1,
    reward: str | RewardSpec = DEFAULT_REWARD,
    reset_mode: str = DEFAULT_RESET_MODE,
    target: Any = None,
    forward_noise: str = DEFAULT_FORWARD_NOISE_ORDER,
    params: SwimmerParams | None = None,
    model: MotionModel | MotionEnsemble | str | Path | None = None,
) -> SwimmerConfig:
    """Validate the environment's keyword arguments into a :class:`SwimmerConfig`.

    ``target`` is ``None`` (the stage's thesis schedule), an ``(x, y)`` pair, a schedule name
    (``"fixed"``, ``"six"``, ``"random"``) or a schedule spec. ``model``: a motion model (or
    the path of one's JSON file) that replaces the stage's thesis noise.
    """
    if isinstance(stage, bool) or stage not in STAGES:
        raise ConfigError("stage", f"must be one of 1, 2, 3, 4; got {stage!r}")
    stage = int(stage)
    params = DEFAULT_PARAMS if params is None else params
    if not isinstance(params, SwimmerParams):
        raise ConfigError("params", f"must be a SwimmerParams; got {type(params).__name__}")
    require_choice("reset_mode", reset_mode, RESET_MODES)
    if model is not None and not isinstance(model, MotionModel | MotionEnsemble | str | Path):
        raise ConfigError(
            "model", f"must be a MotionModel, a MotionEnsemble or the path of its JSON file; got {model!r}"
        )
    if not isinstance(reward, str | RewardSpec):
        raise ConfigError("reward", f"must be a preset name or a RewardSpec; got {reward!r}")
    return SwimmerConfig(
        stage=stage,
        reward=resolve_reward(reward),
        noise=noise_for_stage(stage, forward_noise),
        schedule=resolve_schedule(target, stage, params),
        reset_mode=reset_mode,
        params=params,
        motion=load_motion(model) if isinstance(model, str | Path) else model,
    )
