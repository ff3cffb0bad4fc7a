"""Batched roll-outs: the first episode of every env of a vector env, under any action rule."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from lcn_core.errors import require_int
from lcn_core.sim import dynamics
from lcn_core.sim.config import make_config
from lcn_core.sim.env import SwimmerEnv
from lcn_core.sim.vector_env import SwimmerVectorEnv

ActionRule = Callable[[np.ndarray], np.ndarray]
TimedActionRule = Callable[[np.ndarray, int], np.ndarray]


@dataclass(frozen=True)
class EpisodeBatch:
    """Outcome of one episode per env: return, length and termination code."""

    returns: np.ndarray
    lengths: np.ndarray
    outcomes: np.ndarray

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.outcomes == dynamics.OUTCOME_TARGET))

    def rate(self, outcome: int) -> float:
        return float(np.mean(self.outcomes == outcome))

    def table(self) -> str:
        """A short plain-text summary for the terminal."""
        n = len(self.returns)
        ok = self.outcomes == dynamics.OUTCOME_TARGET
        lines = [
            f"episodes          {n}",
            f"reached target    {self.success_rate:7.2%}",
            f"left the circle   {self.rate(dynamics.OUTCOME_BOUNDARY):7.2%}",
            f"hit step limit    {self.rate(dynamics.OUTCOME_TRUNCATED):7.2%}",
            f"mean return       {self.returns.mean():8.2f}",
            f"mean steps (all)  {self.lengths.mean():8.2f}",
        ]
        if ok.any():
            lines.append(f"mean steps (hit)  {self.lengths[ok].mean():8.2f}")
        return "\n".join(lines)


def first_episodes(
    env: SwimmerVectorEnv,
    act: ActionRule | None,
    seed: int | None,
    options: dict | None = None,
    act_at: TimedActionRule | None = None,
) -> EpisodeBatch:
    """Step ``env`` until each of its envs has finished one episode; later episodes are ignored.

    ``act_at(obs, step)`` replaces ``act`` for rules that depend on the step index (all first
    episodes start together, so the index is the same for every env still running).
    """
    n = env.num_envs
    obs, _ = env.reset(seed=seed, options=options)
    returns = np.zeros(n)
    lengths = np.zeros(n, np.int64)
    outcomes = np.zeros(n, np.int8)
    running = np.ones(n, np.bool_)
    step = 0
    while running.any():
        actions = act_at(obs, step) if act_at is not None else act(obs)
        obs, reward, terminated, truncated, info = env.step(actions)
        step += 1
        returns += np.where(running, reward, 0.0)
        done = (terminated | truncated) & running
        lengths[done] = info["steps"][done]
        outcomes[done] = info["termination"][done]
        running &= ~done
    return EpisodeBatch(returns, lengths, outcomes)


def run_random_episodes(
    stage: int = 1,
    episodes: int = 1000,
    max_steps: int = 20,
    seed: int = 0,
    render_path: str | None = None,
    **env_kwargs: Any,
) -> EpisodeBatch:
    """Uniformly random actions for ``episodes`` episodes (a floor every policy must beat)."""
    episodes = require_int("episodes", episodes, low=1)
    max_steps = require_int("max_steps", max_steps, low=1)
    config = make_config(stage=stage, **env_kwargs)
    env = SwimmerVectorEnv(num_envs=episodes, max_episode_steps=max_steps, config=config)
    rng = np.random.default_rng(seed)
    result = first_episodes(env, lambda obs: rng.integers(0, 3, len(obs)), seed)
    env.close()
    if render_path:
        draw_random_episode(config, max_steps, seed, render_path)
    return result


def draw_random_episode(config, max_steps: int, seed: int, path: str) -> None:
    """Write a PNG of one random-action episode (the Figure 25 view with its trajectory)."""
    import cv2

    single = SwimmerEnv(config=config, render_mode="rgb_array")
    single.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(max_steps):
        _, _, terminated, _, _ = single.step(int(rng.integers(0, 3)))
        if terminated:
            break
    if not cv2.imwrite(path, cv2.cvtColor(single.render(), cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
