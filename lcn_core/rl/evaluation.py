"""Batched evaluation: success rate with a 95 % interval, steps on success, mean return.

One episode per env of a native vector env, so 100,000 episodes are a few dozen batched steps.
Every policy evaluated with the same ``seed`` meets the same targets and the same noise draws
(the simulator draws its uniforms at a fixed rate, whatever the actions), which makes
comparisons between policies much sharper than independent runs would be.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lcn_core.budgets import EVAL_EPISODES
from lcn_core.confidence import Z_95
from lcn_core.errors import require_int
from lcn_core.rl.acting import TimedPolicy, choose
from lcn_core.sim import dynamics
from lcn_core.sim.config import SwimmerConfig, make_config
from lcn_core.sim.env import SwimmerEnv
from lcn_core.sim.rollout import first_episodes
from lcn_core.sim.vector_env import SwimmerVectorEnv


def wilson_interval(successes: int, n: int) -> tuple[float, float]:
    """Wilson score 95 % interval for a binomial proportion (sound near 0 and 1, unlike p +- z se);
    (0, 1) when there is nothing to count. Its closed form, the same numbers as scipy's
    ``binomtest(...).proportion_ci(method="wilson")`` without the 2 s of importing scipy.stats
    into every evaluation and closed loop that counts one."""
    if n == 0:
        return 0.0, 1.0
    p, z2 = successes / n, Z_95**2
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z_95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    low = 0.0 if successes == 0 else max(0.0, centre - half)  # exactly, not 1e-19 of rounding
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


@dataclass(frozen=True)
class EvalResult:
    """Figures of one evaluation at one step limit."""

    max_steps: int
    episodes: int
    success_rate: float
    ci_low: float
    ci_high: float
    mean_steps_success: float
    mean_return: float | None  # None where no reward is computed (a closed loop on the rig)
    boundary_rate: float
    truncated_rate: float

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def evaluate(
    policy: Any,
    stage: int = 4,
    target: Any = None,
    targets: np.ndarray | None = None,
    episodes: int = EVAL_EPISODES,
    max_steps: tuple[int, ...] | int = (20, 50),
    seed: int = 7,
    config: SwimmerConfig | None = None,
    **env_kwargs: Any,
) -> dict[int, EvalResult]:
    """Evaluate ``policy`` (anything with ``act(obs)``) for each step limit in ``max_steps``.

    ``target`` is a schedule as for the environment (the stage's thesis schedule by default);
    ``targets`` (an (episodes, 2) array, or one (x, y) pair for all) fixes each episode's target.
    Policies with ``act_at(obs, step)`` (the oracle) get the step index. A ready ``config``
    replaces ``stage``, ``target`` and the other environment arguments.
    """
    episodes = require_int("episodes", episodes, low=1, high=2_000_000)
    limits = (max_steps,) if isinstance(max_steps, int) else tuple(max_steps)
    config = config or make_config(stage=stage, target=target, **env_kwargs)
    options = None if targets is None else {"targets": targets}
    results = {}
    for limit in limits:
        limit = require_int("max_steps", limit, low=1, high=10_000)
        env = SwimmerVectorEnv(num_envs=episodes, max_episode_steps=limit, config=config)
        act_at = policy.act_at if isinstance(policy, TimedPolicy) else None
        batch = first_episodes(env, None if act_at else policy.act, seed, options, act_at=act_at)
        env.close()
        ok = batch.outcomes == dynamics.OUTCOME_TARGET
        low, high = wilson_interval(int(ok.sum()), episodes)
        results[limit] = EvalResult(
            max_steps=limit,
            episodes=episodes,
            success_rate=float(ok.mean()),
            ci_low=low,
            ci_high=high,
            mean_steps_success=float(batch.lengths[ok].mean()) if ok.any() else float("nan"),
            mean_return=float(batch.returns.mean()),
            boundary_rate=batch.rate(dynamics.OUTCOME_BOUNDARY),
            truncated_rate=batch.rate(dynamics.OUTCOME_TRUNCATED),
        )
    return results


def format_results(rows: dict[str, dict[int, EvalResult]]) -> str:
    """A table, one line per (policy, step limit)."""
    head = (
        f"{'policy':<16} {'max':>4} {'episodes':>9} {'success':>8} {'95% CI':>17} "
        f"{'steps|ok':>8} {'return':>8} {'left':>6}"
    )
    lines = [head, "-" * len(head)]
    for name, by_limit in rows.items():
        for limit, r in by_limit.items():
            lines.append(
                f"{name:<16} {limit:>4} {r.episodes:>9,} {r.success_rate:>8.2%} "
                f"{f'[{r.ci_low:.2%}, {r.ci_high:.2%}]':>17} {r.mean_steps_success:>8.2f} "
                f"{'-' if r.mean_return is None else format(r.mean_return, '.2f'):>8} "
                f"{r.boundary_rate:>6.2%}"
            )
    return "\n".join(lines)


def record_trajectory(
    policy: Any,
    target: Any,
    stage: int = 1,
    max_steps: int = 50,
    seed: int = 0,
    **env_kwargs: Any,
) -> list[dict[str, Any]]:
    """One episode toward ``target`` with the scalar env: pose, action, reward per step (for replay).

    The first row is the first observation (no action yet) and names the episode's ``target``
    (``target`` may be a schedule name, which picks it).
    """
    config = env_kwargs.pop("config", None)
    if config is not None:  # a ready config: its schedule, with this episode's target
        config = make_config(
            stage=config.stage,
            reward=config.reward,
            target=target,
            forward_noise=config.noise.forward_noise_order,
            reset_mode=config.reset_mode,
            params=config.params,
            model=config.motion,
        )
    env = SwimmerEnv(stage=stage, target=target, config=config, **env_kwargs)
    obs, _ = env.reset(seed=seed)

    def row(step: int, action: int | None, reward: float, termination: str | None) -> dict[str, Any]:
        x, y, a = env.pose
        return {
            "step": step,
            "x": x,
            "y": y,
            "a": a,
            "d": float(obs[0]),
            "angle": float(obs[1]),
            "action": action,
            "reward": reward,
            "termination": termination,
        }

    rows = [{**row(0, None, 0.0, None), "target": env.target}]
    for step in range(max_steps):
        action = int(choose(policy, obs[None, :], step)[0])
        obs, reward, terminated, _, info = env.step(action)
        rows.append(row(step + 1, action, float(reward), info["termination"]))
        if terminated:
            break
    return rows
