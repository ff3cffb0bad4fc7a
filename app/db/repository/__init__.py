"""The registry's reads and writes, one module per resource (callers use this namespace:
``repository.get_run(session, ...)``). Each function is owned by its module; this file only
gathers them."""

from __future__ import annotations

from app.db.repository.artifacts import add_artifact, artifacts, get_artifact
from app.db.repository.audit import append_audit, audit_entries, deploy_audit
from app.db.repository.episodes import (
    EPISODE_AVERAGES,
    EPISODE_FIELDS,
    add_episodes,
    add_stage,
    env_steps_of,
    episode_buckets,
    episode_count,
    episode_rows,
    episodes,
    last_episode,
)
from app.db.repository.estimates import add_estimates, estimate_history, estimates_of, latest_estimate
from app.db.repository.evaluations import add_evaluation, evaluations_by_run, evaluations_of, run_figures
from app.db.repository.fires import add_fires, fire_counts, fires_of
from app.db.repository.provenance import REPO, git_commit, sha256_of
from app.db.repository.runs import (
    children_of,
    count_runs,
    create_run,
    finish_run,
    get_run,
    heartbeat,
    list_runs,
    mark_interrupted,
    mark_running,
    run_ids_with_status,
    running_sweeps,
    runs_with_status,
    soft_delete_run,
)
from app.db.repository.trajectories import (
    add_trajectory,
    runs_with_trajectories,
    trajectories_of,
    trajectory_replay,
    trajectory_step_counts,
)

__all__ = [
    "EPISODE_AVERAGES",
    "EPISODE_FIELDS",
    "REPO",
    "add_artifact",
    "add_episodes",
    "add_estimates",
    "add_evaluation",
    "add_fires",
    "add_stage",
    "add_trajectory",
    "append_audit",
    "artifacts",
    "audit_entries",
    "children_of",
    "count_runs",
    "create_run",
    "deploy_audit",
    "env_steps_of",
    "episode_buckets",
    "episode_count",
    "episode_rows",
    "episodes",
    "estimate_history",
    "estimates_of",
    "evaluations_by_run",
    "evaluations_of",
    "finish_run",
    "fire_counts",
    "fires_of",
    "get_artifact",
    "get_run",
    "git_commit",
    "heartbeat",
    "last_episode",
    "latest_estimate",
    "list_runs",
    "mark_interrupted",
    "mark_running",
    "run_figures",
    "run_ids_with_status",
    "running_sweeps",
    "runs_with_status",
    "runs_with_trajectories",
    "sha256_of",
    "soft_delete_run",
    "trajectories_of",
    "trajectory_replay",
    "trajectory_step_counts",
]
