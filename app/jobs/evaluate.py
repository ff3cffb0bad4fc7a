"""Running an evaluation spec: the policy on ``episodes`` episodes per step limit, and the first
few episodes recorded step by step for replay. ``lcn eval`` and the evaluation worker both run it
from here."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from app.jobs.specs import EvaluateSettings
from app.jobs.specs.common import motion_model
from lcn_core.rl.evaluation import EvalResult, evaluate, record_trajectory
from lcn_core.rl.policies import resolve_policy
from lcn_core.sim.motion import MotionModel


def env_settings(spec: EvaluateSettings) -> dict[str, Any]:
    """The environment an evaluation measures in, as the registry records it (a motion model
    by its name; the run's config holds all of it)."""
    env = {"stage": spec.stage, "target": spec.env_target(), "forward_noise": spec.forward_noise}
    if spec.model is not None:
        env["model"] = motion_model(spec.model).name
    return env


def _env(spec: EvaluateSettings) -> dict[str, Any]:
    return {**env_settings(spec), "model": motion_model(spec.model)}


def results(spec: EvaluateSettings, policy: str) -> Iterator[EvalResult]:
    """One result per step limit as each is measured, all on the same episodes (same seed: the
    same targets and noise)."""
    for limit in spec.max_steps:
        chooser = resolve_policy(policy, spec.stage, limit, spec.forward_noise, motion_model(spec.model))
        measured = evaluate(chooser, episodes=spec.episodes, max_steps=limit, seed=spec.seed, **_env(spec))
        yield measured[limit]


def ceiling(spec: EvaluateSettings, limit: int) -> float | None:
    """The oracle's success ceiling within ``limit`` steps on the spec's motion model (on its
    episodes' first observations), reported beside an evaluation on that model; None without one."""
    model = motion_model(spec.model)
    if model is None:
        return None
    return oracle_ceiling(
        spec.stage, spec.env_target(), spec.forward_noise, model, spec.episodes, spec.seed, limit
    )


def oracle_ceiling(
    stage: int,
    target: Any,
    forward_noise: str,
    model: MotionModel | None,
    episodes: int,
    seed: int,
    limit: int,
) -> float:
    """The best success any controller can reach within ``limit`` steps from the first
    observations of ``episodes`` episodes (seed ``seed``) of this environment (``model`` None:
    the stage's thesis noise)."""
    from lcn_core.rl.oracle import Oracle, OracleSpec
    from lcn_core.sim.vector_env import SwimmerVectorEnv

    env = SwimmerVectorEnv(
        num_envs=episodes, stage=stage, target=target, forward_noise=forward_noise, model=model
    )
    starts, _ = env.reset(seed=seed)
    oracle = Oracle(OracleSpec(stage=stage, horizon=limit, forward_noise=forward_noise), model=model)
    return oracle.ceiling(starts)


def replays(spec: EvaluateSettings, policy: str) -> list[list[dict[str, Any]]]:
    """The first ``trajectories`` episodes at the first step limit, step by step (seeds seed,
    seed + 1, ...)."""
    limit = spec.max_steps[0]
    chooser = resolve_policy(policy, spec.stage, limit, spec.forward_noise, motion_model(spec.model))
    return [
        record_trajectory(
            chooser,
            spec.env_target(),
            stage=spec.stage,
            max_steps=limit,
            seed=spec.seed + index,
            forward_noise=spec.forward_noise,
            model=motion_model(spec.model),
        )
        for index in range(spec.trajectories)
    ]
