"""Job configurations: validated before anything is queued."""

from __future__ import annotations

from typing import Any

from pydantic_core import to_jsonable_python

from lcn_core.budgets import CHECKPOINT_EVERY, EVAL_EPISODES
from lcn_core.errors import ConfigError, require_choice, require_int
from lcn_core.rl.config import DQNConfig, preset_reward, resolve_preset
from lcn_core.rl.curriculum import (
    CurriculumSpec,
    CurriculumStage,
    resolve_curriculum,
    single_stage,
    with_reward,
)
from lcn_core.sim.rewards import REWARD_PRESETS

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
    "dqn",
    "curriculum_spec",
    "stage_overrides",
    "reward",
    "final_eval_episodes",
}
STAGE_FIELDS = {f for f in CurriculumStage.__dataclass_fields__}

REPLAY_TRAJECTORIES = 3  # an evaluation job's episodes recorded step by step for replay


def reject_unknown(data: dict[str, Any], known: set[str], what: str, prefix: str = "") -> None:
    """A ConfigError naming the first key of ``data`` that is not in ``known`` (and the known ones)."""
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"{prefix}{unknown[0]}", f"is not {what}; known: {', '.join(sorted(known))}")


def training_job(config: dict[str, Any]) -> tuple[DQNConfig, CurriculumSpec, dict[str, Any]]:
    """The DQN config, the curriculum and the normalised job dict, or a ConfigError naming the field."""
    reject_unknown(config, TRAINING_KEYS, "a training job setting")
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
        "checkpoint_every": CHECKPOINT_EVERY,
        "resume_from_run": None,
        "dqn": None,
        "curriculum_spec": None,
        "stage_overrides": None,
        "reward": None,
        "final_eval_episodes": 100_000,
        **config,
    }
    require_choice("job", job["job"], ("train",))
    dqn = with_dqn_overrides(resolve_preset(job["preset"]), job["dqn"])
    require_int("seed", job["seed"], low=0, high=2**31 - 1)
    require_int("eval_every", job["eval_every"], low=1)
    require_int("eval_episodes", job["eval_episodes"], low=1)
    require_int("checkpoint_every", job["checkpoint_every"], low=1)
    require_int("final_eval_episodes", job["final_eval_episodes"], low=1, high=2_000_000)
    chosen = [key for key in ("stage", "curriculum", "curriculum_spec") if job[key] is not None]
    if len(chosen) > 1:
        raise ConfigError(chosen[1], f"give one of stage, curriculum or curriculum_spec; got {chosen}")
    if job["curriculum_spec"] is not None:
        if job["episodes"] is not None or job["steps"] is not None:
            raise ConfigError("budget", "episodes/steps go with stage; a curriculum sets its own budgets")
        curriculum = curriculum_from_dict(job["curriculum_spec"])
    elif job["stage"] is not None:
        require_choice("stage", job["stage"], (1, 2, 3, 4))
        steps = job["steps"] if job["steps"] is not None or job["episodes"] is not None else 200_000
        curriculum = single_stage(job["stage"], job["episodes"], steps, reward=preset_reward(job["preset"]))
    else:
        if job["episodes"] is not None or job["steps"] is not None:
            raise ConfigError("budget", "episodes/steps go with stage; a curriculum sets its own budgets")
        curriculum = resolve_curriculum(job["curriculum"] or job["preset"])
    if job["reward"] is not None:  # one reward variant for every stage (a sweep's usual axis)
        require_choice("reward", job["reward"], REWARD_PRESETS)
        curriculum = with_reward(curriculum, job["reward"])
    curriculum = with_stage_overrides(curriculum, job["stage_overrides"])
    for stage in curriculum.stages:
        stage.criteria()  # budgets validated now, not in the worker
    job["resolved"] = resolved_config(dqn, curriculum)
    return dqn, curriculum, job


def with_dqn_overrides(dqn: DQNConfig, overrides: Any) -> DQNConfig:
    """The preset with some hyper-parameters replaced (``network`` merges field by field)."""
    if overrides is None:
        return dqn
    if not isinstance(overrides, dict):
        raise ConfigError("dqn", f"must be an object of DQN settings; got {overrides!r}")
    base = dqn.to_dict()
    merged = {**base, **overrides}
    if isinstance(overrides.get("network"), dict):
        merged["network"] = {**base["network"], **overrides["network"]}
    try:
        return DQNConfig.from_dict(merged)
    except ConfigError as error:
        raise ConfigError(f"dqn.{error.field}", error.message) from None
    except (TypeError, ValueError) as error:  # a value of the wrong shape deeper down
        raise ConfigError("dqn", f"{type(error).__name__}: {error}") from None


def _stage(data: Any, where: str) -> CurriculumStage:
    if not isinstance(data, dict):
        raise ConfigError(where, f"must be an object of stage settings; got {data!r}")
    reject_unknown(data, STAGE_FIELDS, "a stage setting", f"{where}.")
    if "stage" not in data:
        raise ConfigError(f"{where}.stage", "is required (1, 2, 3 or 4)")
    values = dict(data)
    values.setdefault("name", f"stage {values['stage']}")
    if isinstance(values.get("target"), list):
        values["target"] = tuple(values["target"])
    try:
        return CurriculumStage(**values)
    except ConfigError as error:
        raise ConfigError(f"{where}.{error.field}", error.message) from None


def curriculum_from_dict(data: Any) -> CurriculumSpec:
    """A full curriculum given inline: ``{"name": ..., "stages": [{"stage": 1, "episodes": 500}, ...]}``."""
    if not isinstance(data, dict) or not isinstance(data.get("stages"), list):
        raise ConfigError("curriculum_spec", "must be an object with a list of stages")
    reject_unknown(data, {"name", "stages"}, "a curriculum setting", "curriculum_spec.")
    stages = tuple(_stage(s, f"curriculum_spec.stages[{i}]") for i, s in enumerate(data["stages"]))
    try:
        return CurriculumSpec(str(data.get("name") or "custom"), stages)
    except ConfigError as error:
        raise ConfigError(f"curriculum_spec.{error.field}", error.message) from None


def with_stage_overrides(curriculum: CurriculumSpec, overrides: Any) -> CurriculumSpec:
    """``{stage index: {setting: value}}`` applied to a curriculum's stages (budgets, targets, ...)."""
    from dataclasses import asdict

    if not overrides:
        return curriculum
    if not isinstance(overrides, dict):
        raise ConfigError("stage_overrides", f"must map stage indices to settings; got {overrides!r}")
    stages = list(curriculum.stages)
    for key, changes in overrides.items():
        index = require_int("stage_overrides", int(key) if str(key).isdigit() else key, 0, len(stages) - 1)
        if not isinstance(changes, dict):
            raise ConfigError(
                f"stage_overrides.{key}", f"must be an object of stage settings; got {changes!r}"
            )
        stages[index] = _stage({**asdict(stages[index]), **changes}, f"stage_overrides.{key}")
    return CurriculumSpec(curriculum.name, tuple(stages))


def resolved_config(dqn: DQNConfig, curriculum: CurriculumSpec) -> dict[str, Any]:
    """Every hyper-parameter and stage as the run used them, for the registry."""

    return {"dqn": dqn.to_dict(), "curriculum": to_jsonable_python(curriculum)}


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
    "trajectories",
    "policy_id",
}


def evaluation_job(config: dict[str, Any]) -> dict[str, Any]:
    """The normalised evaluation job, checked by building its policy and environment now."""
    from lcn_core.rl.policies import resolve_policy
    from lcn_core.sim.config import make_config

    reject_unknown(config, EVALUATION_KEYS, "an evaluation job setting")
    job = {
        "job": "evaluate",
        "policy": None,
        "stage": 4,
        "schedule": None,
        "target": None,
        "episodes": EVAL_EPISODES,
        "max_steps": [20, 50],
        "seed": 7,
        "forward_noise": "after",
        "trajectories": REPLAY_TRAJECTORIES,
        "policy_id": None,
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
    require_int("trajectories", job["trajectories"], low=0, high=50)
    target = job["target"] if job["target"] is not None else job["schedule"]
    make_config(stage=job["stage"], target=target, forward_noise=job["forward_noise"])
    if job["policy"] != "oracle":  # the oracle is solved in the worker; files and rules load now
        resolve_policy(job["policy"], job["stage"], job["max_steps"][0], job["forward_noise"])
    return job


ANALYSIS_KEYS = {"job", "source", "base", "axis_deg", "fps", "light_on_s", "light_off_s", "fit", "contact"}


def analysis_job(config: dict[str, Any]) -> dict[str, Any]:
    """A bending-strip analysis: ``source`` (a video, an image folder or an angle CSV, as a path
    the worker can open), the strip's ``base`` pixel and fixed axis, and what to fit."""
    reject_unknown(config, ANALYSIS_KEYS, "an analysis setting")
    job = {
        "job": "analysis",
        "source": None,
        "base": None,
        "axis_deg": 90.0,
        "fps": None,
        "light_on_s": None,
        "light_off_s": None,
        "fit": True,
        "contact": False,
        **config,
    }
    if not isinstance(job["source"], str) or not job["source"]:
        raise ConfigError("source", "must name the uploaded video, image folder or angle CSV")
    if not job["source"].lower().endswith(".csv") and job["base"] is None:
        raise ConfigError("base", "a video needs the strip's fixed base point (x, y) in pixels")
    return job


def validate_job(config: dict[str, Any]) -> tuple[str, dict[str, Any]]:
    """(kind, normalised config) for a training, an evaluation or an analysis job."""
    if config.get("job", "train") == "evaluate":
        return "evaluate", evaluation_job(config)
    if config.get("job") == "analysis":
        return "analysis", analysis_job(config)
    return "train", training_job(config)[2]
