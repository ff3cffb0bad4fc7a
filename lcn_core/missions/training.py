"""Training a DQN policy to fly a mission: the trainer of the swimmer (``lcn_core.rl.trainer``)
on ``LCNMission-v0``, in a curriculum from open water (the course's waypoints and wall, no
zones) to the course itself (docs/missions.md, "Learning a mission"). The pose planner's
ceiling is what the trained policy is held to (``benchmarks/bench_missions.py``)."""

from __future__ import annotations

from dataclasses import dataclass, replace

from lcn_core.missions.env import MissionVectorEnv, observation_bounds
from lcn_core.missions.mission import Mission
from lcn_core.rl.config import DQNConfig, resolve_preset
from lcn_core.sim.motion import MotionModel

OPEN_WATER_SHARE = 0.3  # of the env steps, spent before the zones are put in


@dataclass(frozen=True)
class MissionTraining:
    """One stage of a mission's curriculum, as the trainer's environment configuration."""

    mission: Mission
    model: MotionModel
    stage: int = 1  # 0 open water, 1 the course (what the trainer's episode records call stage)
    reward: str = "potential"


def open_water(mission: Mission) -> Mission:
    """The course without its keep-out zones: the waypoints, the wall and the budget."""
    return replace(mission, zones=())


DEFAULT_PRESET = "thorough"  # four gradient steps a vector step: "fast" failed one seed in three on a tour


def mission_config(mission: Mission, preset: str = DEFAULT_PRESET) -> DQNConfig:
    """The preset's DQN with its network's inputs the mission's observation."""
    config = resolve_preset(preset)
    low, high = observation_bounds(mission)
    return replace(config, network=replace(config.network, inputs=tuple(zip(low, high, strict=True))))


def train_mission(
    mission: Mission,
    model: MotionModel,
    env_steps: int,
    preset: str = DEFAULT_PRESET,
    seed: int = 0,
    out_dir=None,
):
    """Train on open water for :data:`OPEN_WATER_SHARE` of ``env_steps``, then on the course;
    returns the trainer (its :meth:`~lcn_core.rl.trainer.Trainer.policy` flies the mission)."""
    from lcn_core.rl.stop_criteria import StopCriteria
    from lcn_core.rl.trainer import Trainer

    first = int(env_steps * OPEN_WATER_SHARE)
    trainer = Trainer(
        mission_config(mission, preset),
        MissionTraining(open_water(mission), model, 0),
        seed,
        out_dir=out_dir,
        env_type=MissionVectorEnv,
    )
    trainer.train(StopCriteria(max_env_steps=first, save_return_threshold=None))
    trainer.stage_index = 1
    trainer.set_env(MissionTraining(mission, model, 1))
    trainer.train(StopCriteria(max_env_steps=env_steps - first, save_return_threshold=None))
    return trainer
