"""Training a DQN policy to fly a mission: the trainer of the swimmer (``lcn_core.rl.trainer``)
on ``LCNMission-v0``, in a curriculum from open water (the course's waypoints and wall, no
zones) to the course itself (docs/missions.md, "Learning a mission"). The pose planner's
ceiling is what the trained policy is held to (``benchmarks/bench_missions.py``)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from lcn_core.missions.batch import DONE, MissionBatch
from lcn_core.missions.env import MissionVectorEnv, observation_bounds
from lcn_core.missions.mission import Mission
from lcn_core.rl.config import DQNConfig, resolve_preset
from lcn_core.rl.policies import QPolicy
from lcn_core.rl.stop_criteria import StopCriteria
from lcn_core.rl.trainer import Trainer
from lcn_core.sim.motion import MotionModel

OPEN_WATER_SHARE = 0.3  # of the env steps, spent before the zones are put in
EVALUATIONS = 5  # greedy evaluations during the course's stage; the best is kept
EVALUATION_MISSIONS = 200  # flights an evaluation takes, on the model trained on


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


DEFAULT_PRESET = "fast"


def mission_config(mission: Mission, preset: str = DEFAULT_PRESET) -> DQNConfig:
    """The preset's DQN with its network's inputs the mission's observation."""
    config = resolve_preset(preset)
    low, high = observation_bounds(mission)
    return replace(config, network=replace(config.network, inputs=tuple(zip(low, high, strict=True))))


@dataclass
class TrainedMission:
    """What a mission's training gives: the policy it keeps (the best of its evaluations), the
    trainer and seed of the attempt it came from (its history, its last network), and that
    attempt's evaluations (env steps, success)."""

    policy: QPolicy
    trainer: Trainer
    seed: int
    evaluations: list[tuple[int, float]] = field(default_factory=list)
    best: float = -1.0  # the kept policy's evaluation


def fly_policy(policy, mission: Mission, model: MotionModel, missions: int, seed: int) -> MissionBatch:
    """``missions`` flights of ``policy`` on ``model`` (through the mission environment's
    observation), to their ends."""
    view = MissionVectorEnv(mission, model, 1)
    batch = MissionBatch(mission, model, missions, seed=seed)

    def act(flying: MissionBatch) -> np.ndarray:
        view.batch = flying
        return policy.act(view.observe())

    batch.run(act)
    return batch


def train_mission(
    mission: Mission,
    model: MotionModel,
    env_steps: int,
    preset: str = DEFAULT_PRESET,
    seed: int = 0,
    out_dir=None,
    evaluations: int = EVALUATIONS,
    attempts: int = 1,
    good_enough: float | None = None,
) -> TrainedMission:
    """Train on open water for :data:`OPEN_WATER_SHARE` of ``env_steps``, then on the course,
    evaluating the greedy policy ``evaluations`` times along the course's stage on
    :data:`EVALUATION_MISSIONS` flights of the model it trains on, and keep the best. With
    ``attempts`` > 1, seeds ``seed``, ``seed + 1``, ... in turn until one's evaluation reaches
    ``good_enough`` (the planner's ceiling, say), keeping the best of all: a DQN's outcome here
    depends on its seed (docs/missions.md, "Learning a mission")."""
    best: TrainedMission | None = None
    for attempt in range(max(attempts, 1)):
        trained = _train_once(mission, model, env_steps, preset, seed + attempt, out_dir, evaluations)
        if best is None or trained.best > best.best:
            best = trained
        if good_enough is not None and best.best >= good_enough:
            break
    return best


def _train_once(mission, model, env_steps, preset, seed, out_dir, evaluations) -> TrainedMission:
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
    course_steps = env_steps - first
    result = TrainedMission(trainer.policy(), trainer, seed)
    count = max(evaluations, 1)
    for k in range(1, count + 1):
        trainer.train(StopCriteria(max_env_steps=course_steps * k // count, save_return_threshold=None))
        policy = trainer.policy()
        flown = fly_policy(policy, mission, model, EVALUATION_MISSIONS, seed=10_000 + seed)
        success = float((flown.status == DONE).mean())
        result.evaluations.append((trainer.agent.env_steps, success))
        if success > result.best:
            result.best, result.policy = success, policy
    return result
