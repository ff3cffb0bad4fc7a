"""Deep-Q learning for the swimmer: networks, agent, trainer, curricula, evaluation, baselines.

The names below are imported on first use (PEP 562), not with the package: the dashboard, the
job specs and ``lcn runs`` read presets and curricula without torch or SciPy, which take
seconds to import (every server start and every ``lcn`` command paid them).
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

_HOME = {
    "Policy": "acting",
    "PRESETS": "config",
    "DQNConfig": "config",
    "resolve_preset": "config",
    "CURRICULA": "curriculum",
    "CurriculumSpec": "curriculum",
    "CurriculumStage": "curriculum",
    "resolve_curriculum": "curriculum",
    "run_curriculum": "curriculum",
    "EvalResult": "evaluation",
    "evaluate": "evaluation",
    "record_trajectory": "evaluation",
    "Oracle": "oracle",
    "OraclePolicy": "oracle",
    "OracleSpec": "oracle",
    "GreedyTurnPolicy": "policies",
    "PolicyFileError": "policies",
    "QPolicy": "policies",
    "RandomPolicy": "policies",
    "load_policy": "policies",
    "save_policy": "policies",
    "StopCriteria": "stop_criteria",
    "EpisodeRecord": "trainer",
    "Trainer": "trainer",
}

__all__ = [
    "CURRICULA",
    "PRESETS",
    "CurriculumSpec",
    "CurriculumStage",
    "DQNConfig",
    "EpisodeRecord",
    "EvalResult",
    "GreedyTurnPolicy",
    "Oracle",
    "OraclePolicy",
    "OracleSpec",
    "Policy",
    "PolicyFileError",
    "QPolicy",
    "RandomPolicy",
    "StopCriteria",
    "Trainer",
    "evaluate",
    "load_policy",
    "record_trajectory",
    "resolve_curriculum",
    "resolve_preset",
    "run_curriculum",
    "save_policy",
]


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module 'lcn_core.rl' has no attribute {name!r}")
    value = getattr(import_module(f"lcn_core.rl.{_HOME[name]}"), name)
    globals()[name] = value
    return value


if TYPE_CHECKING:
    from lcn_core.rl.acting import Policy
    from lcn_core.rl.config import PRESETS, DQNConfig, resolve_preset
    from lcn_core.rl.curriculum import (
        CURRICULA,
        CurriculumSpec,
        CurriculumStage,
        resolve_curriculum,
        run_curriculum,
    )
    from lcn_core.rl.evaluation import EvalResult, evaluate, record_trajectory
    from lcn_core.rl.oracle import Oracle, OraclePolicy, OracleSpec
    from lcn_core.rl.policies import (
        GreedyTurnPolicy,
        PolicyFileError,
        QPolicy,
        RandomPolicy,
        load_policy,
        save_policy,
    )
    from lcn_core.rl.stop_criteria import StopCriteria
    from lcn_core.rl.trainer import EpisodeRecord, Trainer
