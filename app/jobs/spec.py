"""Job configurations: validated before anything is queued."""

from __future__ import annotations

from typing import Any

from lcn_core.errors import ConfigError, require_choice, require_int
from lcn_core.rl.config import DQNConfig, resolve_preset
from lcn_core.rl.curriculum import CurriculumSpec, resolve_curriculum, single_stage

TRAINING_KEYS = {
    "job",
    "preset",
    "curriculum",
    "stage",
    "episodes",
    "steps",
    "seed",
    "eval_every",
    "eval_episodes",
    "checkpoint_every",
    "resume_from_run",
    "resolved",
}


def training_job(config: dict[str, Any]) -> tuple[DQNConfig, CurriculumSpec, dict[str, Any]]:
    """The DQN config, the curriculum and the normalised job dict, or a ConfigError naming the field."""
    unknown = sorted(set(config) - TRAINING_KEYS)
    if unknown:
        raise ConfigError(
            unknown[0], f"is not a training job setting; known: {', '.join(sorted(TRAINING_KEYS))}"
        )
    job = {
        "job": "train",
        "preset": "fast",
        "curriculum": None,
        "stage": None,
        "episodes": None,
        "steps": None,
        "seed": 0,
        "eval_every": 10_000,
        "eval_episodes": 10_000,
        "checkpoint_every": 20_000,
        "resume_from_run": None,
        **config,
    }
    require_choice("job", job["job"], ("train",))
    dqn = resolve_preset(job["preset"])
    require_int("seed", job["seed"], low=0, high=2**31 - 1)
    require_int("eval_every", job["eval_every"], low=1)
    require_int("eval_episodes", job["eval_episodes"], low=1)
    require_int("checkpoint_every", job["checkpoint_every"], low=1)
    if job["stage"] is not None:
        if job["curriculum"] is not None:
            raise ConfigError("curriculum", "give either curriculum or stage, not both")
        require_choice("stage", job["stage"], (1, 2, 3, 4))
        steps = job["steps"] if job["steps"] is not None or job["episodes"] is not None else 200_000
        curriculum = single_stage(job["stage"], job["episodes"], steps)
    else:
        if job["episodes"] is not None or job["steps"] is not None:
            raise ConfigError("budget", "episodes/steps go with stage; a curriculum sets its own budgets")
        curriculum = resolve_curriculum(job["curriculum"] or job["preset"])
    curriculum.stages[0].criteria()  # budgets validated now, not in the worker
    job["resolved"] = resolved_config(dqn, curriculum)
    return dqn, curriculum, job


def resolved_config(dqn: DQNConfig, curriculum: CurriculumSpec) -> dict[str, Any]:
    """Every hyper-parameter and stage as the run used them, for the registry."""
    from dataclasses import asdict

    return {"dqn": dqn.to_dict(), "curriculum": json_safe(asdict(curriculum))}


def json_safe(value: Any) -> Any:
    """Dataclass dumps as plain JSON values (tuples to lists, specs to their fields)."""
    from dataclasses import asdict, is_dataclass

    if is_dataclass(value) and not isinstance(value, type):
        return json_safe(asdict(value))
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


EVALUATION_KEYS = {
    "job",
    "policy",
    "stage",
    "schedule",
    "target",
    "episodes",
    "max_steps",
    "seed",
    "forward_noise",
}


def evaluation_job(config: dict[str, Any]) -> dict[str, Any]:
    """The normalised evaluation job, checked by building its policy and environment now."""
    from lcn_core.rl.policies import resolve_policy
    from lcn_core.sim.config import make_config

    unknown = sorted(set(config) - EVALUATION_KEYS)
    if unknown:
        raise ConfigError(
            unknown[0], f"is not an evaluation job setting; known: {', '.join(sorted(EVALUATION_KEYS))}"
        )
    job = {
        "job": "evaluate",
        "policy": None,
        "stage": 4,
        "schedule": None,
        "target": None,
        "episodes": 100_000,
        "max_steps": [20, 50],
        "seed": 7,
        "forward_noise": "after",
        **config,
    }
    if not isinstance(job["policy"], str) or not job["policy"]:
        raise ConfigError(
            "policy", "must name a policy file or a baseline (random, greedy, greedy:DEG, oracle)"
        )
    require_int("episodes", job["episodes"], low=1, high=2_000_000)
    limits = job["max_steps"] if isinstance(job["max_steps"], list) else [job["max_steps"]]
    job["max_steps"] = [require_int("max_steps", m, low=1, high=10_000) for m in limits]
    require_int("seed", job["seed"], low=0, high=2**31 - 1)
    target = job["target"] if job["target"] is not None else job["schedule"]
    make_config(stage=job["stage"], target=target, forward_noise=job["forward_noise"])
    if job["policy"] != "oracle":  # the oracle is solved in the worker; files and rules load now
        resolve_policy(job["policy"], job["stage"], job["max_steps"][0], job["forward_noise"])
    return job


def validate_job(config: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """(kind, normalised config) for a training or an evaluation job."""
    if config.get("job", "train") == "evaluate":
        return "evaluate", evaluation_job(config)
    return "train", training_job(config)[2]
