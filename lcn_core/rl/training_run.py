"""A complete training run into a folder: what ``lcn train`` and the job runner execute.

The folder receives ``checkpoint.pt`` (after every stage, and when interrupted),
``policy_final.pt``, ``policy_best.pt`` (best periodic evaluation of the last stage),
``policy_saved.pt`` (the latest episode whose return reached the save threshold, Program 3's
criterion), ``history.csv`` (one row per episode), ``summary.json`` and ``tensorboard/`` (the curves as
TensorBoard event files: :mod:`lcn_core.rl.tensorboard`).
"""

from __future__ import annotations

import csv
import json
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lcn_core.budgets import CHECKPOINT_EVERY
from lcn_core.rl.callbacks import EvalPoint, PeriodicCheckpoint, PeriodicEvaluation, ProgressBar, StopRequest
from lcn_core.rl.config import DQNConfig
from lcn_core.rl.curriculum import CurriculumSpec, StageOutcome, make_trainer, run_curriculum
from lcn_core.rl.evaluation import evaluate, record_trajectory
from lcn_core.rl.tensorboard import FOLDER as TENSORBOARD_FOLDER
from lcn_core.rl.tensorboard import TensorBoardLog
from lcn_core.rl.trainer import Callback, Trainer

THESIS_EVALUATION_TARGET = (250.0, 450.0)


@dataclass
class RunSummary:
    out_dir: Path
    stages: list[dict[str, Any]] = field(default_factory=list)
    final_eval: dict[str, Any] = field(default_factory=dict)
    best_eval: dict[str, Any] | None = None
    wall_time: float = 0.0
    interrupted: bool = False
    checkpoint_metrics: dict[str, Any] = field(default_factory=dict)
    trajectory: tuple[tuple[float, float], list[dict[str, Any]]] | None = None

    def table(self) -> str:
        head = (
            f"{'stage':<10} {'reason':<15} {'episodes':>8} {'env steps':>10} "
            f"{'success (last 100)':>19} {'avg return':>10}"
        )
        lines = [head, "-" * len(head)]
        for s in self.stages:
            lines.append(
                f"{s['name']:<10} {s['reason']:<15} {s['episodes']:>8,} {s['env_steps']:>10,} "
                f"{s['success_last_100']:>19.1%} {s['average_return_last_100']:>10.1f}"
            )
        if self.final_eval:
            f = self.final_eval
            lines.append(
                f"final policy: success@{f['max_steps']} {f['success_rate']:.2%} "
                f"[{f['ci_low']:.2%}, {f['ci_high']:.2%}] over {f['episodes']:,} episodes"
            )
        if self.best_eval:
            b = self.best_eval
            lines.append(
                f"best policy:  success@{b['max_steps']} {b['success_rate']:.2%} "
                f"[{b['ci_low']:.2%}, {b['ci_high']:.2%}] (snapshot at {b['env_steps']:,} env steps)"
            )
        lines.append(f"wall time {self.wall_time:.1f} s; files in {self.out_dir}")
        return "\n".join(lines)


def evaluation_row(point: EvalPoint) -> dict[str, Any]:
    """A periodic evaluation as summary.json keeps it (``lcn export`` reads it back)."""
    result = point.result
    return {
        "env_steps": point.env_steps,
        "episodes": point.episodes,
        "success_rate": result.success_rate,
        "mean_return": result.mean_return,
    }


def _stage_row(outcome: StageOutcome, stage: int) -> dict[str, Any]:
    last = outcome.result.history[-100:]
    n = max(len(last), 1)
    return {
        "name": outcome.name,
        "stage": stage,
        "reason": outcome.result.reason,
        "episodes": outcome.result.episodes,
        "env_steps": outcome.result.env_steps,
        "success_last_100": sum(r.success for r in last) / n,
        "average_return_last_100": sum(r.episode_return for r in last) / n,
    }


def write_history(trainer: Trainer, path: Path) -> None:
    rows = [r.to_dict() for r in trainer.history]
    with path.open("w", newline="") as handle:
        if not rows:
            return
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def run_training(
    config: DQNConfig,
    curriculum: CurriculumSpec,
    out_dir: str | Path,
    seed: int = 0,
    resume: str | Path | None = None,
    eval_every: int = 10_000,
    eval_episodes: int = 10_000,
    final_eval_episodes: int = 100_000,
    progress: bool = True,
    extra_callbacks: list[Callback] | None = None,
    checkpoint_every: int | None = CHECKPOINT_EVERY,
    stop: StopRequest | None = None,
) -> RunSummary:
    """Train ``curriculum`` into ``out_dir``; see the module docstring for the files.

    ``checkpoint_every`` env steps (and at every stage end) the checkpoint is rewritten. SIGINT
    and SIGTERM (or ``stop.request()``) end the run at the next step boundary.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    evaluation = PeriodicEvaluation(every_env_steps=eval_every, episodes=eval_episodes, out_dir=out)
    stop = stop or StopRequest()
    scalars = TensorBoardLog(out / TENSORBOARD_FOLDER, evaluation)
    callbacks: list[Callback] = [evaluation, stop, scalars, *(extra_callbacks or [])]
    if checkpoint_every is not None:
        callbacks.append(PeriodicCheckpoint(out / "checkpoint.pt", checkpoint_every))
    if progress:
        callbacks.append(ProgressBar())
    if resume is not None:
        trainer = Trainer.from_checkpoint(resume, out_dir=out, callbacks=callbacks)
    else:
        trainer = make_trainer(config, curriculum, seed=seed, out_dir=out, callbacks=callbacks)
    summary = RunSummary(out)
    started = time.perf_counter()

    def stage_done(index: int, stage: Any, outcome: StageOutcome) -> None:
        summary.stages.append(_stage_row(outcome, stage.stage))
        trainer.save_checkpoint(out / "checkpoint.pt")

    # Ctrl-C and SIGTERM end the run at the next step boundary, with a resumable checkpoint
    handled = (signal.SIGINT, signal.SIGTERM)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {sig: signal.signal(sig, stop.request) for sig in handled} if main_thread else {}
    try:
        run_curriculum(trainer, curriculum, start_stage=trainer.stage_index, on_stage_end=stage_done)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        scalars.close()
    summary.interrupted = stop.requested
    summary.wall_time = time.perf_counter() - started
    trainer.save_policy(out / "policy_final.pt")
    write_history(trainer, out / "history.csv")
    summary.checkpoint_metrics = {"env_steps": trainer.agent.env_steps, "episodes": len(trainer.history)}
    if not summary.interrupted:
        # the thesis's evaluation listing: target (250, 450), 50 steps, for replay
        target = THESIS_EVALUATION_TARGET
        rows = record_trajectory(trainer.policy(), target, max_steps=50, config=trainer.env_config)
        summary.trajectory = (target, rows)
        final = evaluate(
            trainer.policy(), config=trainer.env_config, episodes=final_eval_episodes, max_steps=20
        )[20]
        summary.final_eval = final.to_dict()
        if evaluation.best_state is not None:
            # re-measured on the final evaluation's episodes, not the ones it was selected on
            best_policy = trainer.policy()
            best_policy.network.load_state_dict(evaluation.best_state)
            best = evaluate(
                best_policy, config=trainer.env_config, episodes=final_eval_episodes, max_steps=20
            )[20]
            summary.best_eval = {**best.to_dict(), "env_steps": evaluation.best.env_steps}
    (out / "summary.json").write_text(
        json.dumps(
            {
                "stages": summary.stages,
                "final_eval": summary.final_eval,
                "best_eval": summary.best_eval,
                "evaluations": [evaluation_row(point) for point in evaluation.points],
                "wall_time": summary.wall_time,
                "interrupted": summary.interrupted,
                "config": config.to_dict(),
                "curriculum": curriculum.name,
                "seed": seed,
            },
            indent=2,
            default=str,
        )
    )
    return summary
