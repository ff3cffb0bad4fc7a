"""Deep-Q learning for the swimmer: networks, agent, trainer, curricula, evaluation, baselines."""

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
from lcn_core.rl.trainer import EpisodeRecord, StopCriteria, Trainer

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
