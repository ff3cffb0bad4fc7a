"""Recording a training run in the registry: what ``lcn train`` (and later the workers) do."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings
from app.db import repository
from app.db.recorder import RegistryRecorder
from app.db.session import open_registry
from lcn_core.rl.evaluation import EvalResult
from lcn_core.rl.policies import load_policy
from lcn_core.rl.training_run import RunSummary

ARTIFACTS = (
    ("policy", "final", "policy_final.pt", "end of training"),
    ("policy", "best", "policy_best.pt", "best periodic evaluation"),
    ("policy", "saved", "policy_saved.pt", "episode return >= threshold"),
    ("checkpoint", "checkpoint", "checkpoint.pt", "end of stage or interrupt"),
)


@dataclass
class RecordedTraining:
    factory: sessionmaker[Session]
    run_id: int
    recorder: RegistryRecorder

    @classmethod
    def start(cls, settings: Settings, name: str, config: dict[str, Any]) -> RecordedTraining:
        _, factory = open_registry(settings)
        with factory.begin() as session:
            run = repository.create_run(session, "train", name, config, status="queued")
            repository.mark_running(session, run.id, f"pid:{os.getpid()}")
            run_id = run.id
        return cls(factory, run_id, RegistryRecorder(factory, run_id))

    @classmethod
    def attach(cls, factory: sessionmaker[Session], run_id: int, heartbeat_seconds: float | None = None):
        """For a run that already exists (a queued job picked up by a worker)."""
        return cls(factory, run_id, RegistryRecorder(factory, run_id, heartbeat_seconds=heartbeat_seconds))

    def finish(
        self,
        summary: RunSummary,
        data_dir: Path,
        stopped_status: str = "interrupted",
        exit_code: int | None = None,
    ) -> None:
        """Stages, files (path + sha256), evaluations and the final status (``stopped_status``
        when the run was stopped before its budgets)."""
        self.recorder.flush()
        with self.factory.begin() as session:
            for index, stage in enumerate(summary.stages):
                repository.add_stage(
                    session,
                    self.run_id,
                    index,
                    stage["name"],
                    int(stage.get("stage", 0)),
                    stage["episodes"],
                    stage["env_steps"],
                    stage["reason"],
                )
            artifacts = {}
            for kind, role, filename, criterion in ARTIFACTS:
                path = summary.out_dir / filename
                if path.is_file():
                    metrics = load_policy(path).meta if kind == "policy" else summary.checkpoint_metrics
                    artifacts[role] = repository.add_artifact(
                        session, self.run_id, kind, role, path, data_dir, criterion=criterion, metrics=metrics
                    )
            for role, figures in (("final", summary.final_eval), ("best", summary.best_eval)):
                if figures and role in artifacts:
                    result = EvalResult(**{k: figures[k] for k in EvalResult.__dataclass_fields__})
                    repository.add_evaluation(
                        session, result, f"policy_{role}.pt", {}, self.run_id, artifacts[role].id
                    )
            if summary.trajectory:
                target, rows = summary.trajectory
                repository.add_trajectory(
                    session, rows, target, summary.stages[-1]["stage"], 50, run_id=self.run_id
                )
            status = stopped_status if summary.interrupted else "succeeded"
            if exit_code is None:  # the CLI's convention: 130 after Ctrl-C
                exit_code = 130 if summary.interrupted else 0
            repository.finish_run(session, self.run_id, status, exit_code=exit_code)

    def fail(self, error: BaseException) -> None:
        try:
            self.recorder.flush()
        finally:
            with self.factory.begin() as session:
                repository.finish_run(
                    session, self.run_id, "failed", error=f"{type(error).__name__}: {error}"
                )
