"""The swimmer simulator of the thesis (Appendix C) as gymnasium environments."""

from __future__ import annotations

import gymnasium as gym

from lcn_core.sim.config import RESET_MODES, SwimmerConfig, make_config
from lcn_core.sim.env import SwimmerEnv
from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES, NoiseSpec, noise_for_stage
from lcn_core.sim.params import DEFAULT_PARAMS, LEG_NAMES, Action, SwimmerParams, from_thesis_k, thesis_k
from lcn_core.sim.rewards import REWARD_PRESETS, RewardSpec
from lcn_core.sim.targets import SIX_TARGETS, FixedTarget, RandomTargets, TargetCycle
from lcn_core.sim.vector_env import SwimmerVectorEnv

ENV_ID = "LCNSwimmer-v0"
MISSION_ENV_ID = "LCNMission-v0"  # lcn_core.missions.env: a mission's budget ends its episodes
DEFAULT_MAX_EPISODE_STEPS = 20


def register_envs() -> None:
    """Register ``LCNSwimmer-v0`` and ``LCNMission-v0`` (single and native vector entry
    points) once."""
    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="lcn_core.sim.env:SwimmerEnv",
        vector_entry_point="lcn_core.sim.vector_env:SwimmerVectorEnv",
        max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
    )
    gym.register(
        id=MISSION_ENV_ID,
        entry_point="lcn_core.missions.env:MissionEnv",
        vector_entry_point="lcn_core.missions.env:MissionVectorEnv",
    )


__all__ = [
    "DEFAULT_MAX_EPISODE_STEPS",
    "DEFAULT_PARAMS",
    "ENV_ID",
    "FORWARD_NOISE_ORDERS",
    "LEG_NAMES",
    "MISSION_ENV_ID",
    "RESET_MODES",
    "REWARD_PRESETS",
    "SIX_TARGETS",
    "STAGES",
    "Action",
    "FixedTarget",
    "NoiseSpec",
    "RandomTargets",
    "RewardSpec",
    "SwimmerConfig",
    "SwimmerEnv",
    "SwimmerParams",
    "SwimmerVectorEnv",
    "TargetCycle",
    "from_thesis_k",
    "make_config",
    "noise_for_stage",
    "register_envs",
    "thesis_k",
]
