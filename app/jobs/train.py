"""Running a training spec: its plan (hyper-parameters and curriculum) trained into a folder with
the spec's evaluation and checkpoint cadence. ``lcn train`` and the training worker both run it
from here."""

from __future__ import annotations

from pathlib import Path

from app.jobs.specs import TrainSettings
from lcn_core.rl.callbacks import StopRequest
from lcn_core.rl.trainer import Callback
from lcn_core.rl.training_run import RunSummary, run_training


def train(
    spec: TrainSettings,
    out_dir: Path,
    resume: Path | None = None,
    progress: bool = False,
    callbacks: list[Callback] | None = None,
    stop: StopRequest | None = None,
) -> RunSummary:
    plan = spec.plan()
    return run_training(
        plan.dqn,
        plan.curriculum,
        out_dir,
        seed=spec.seed,
        resume=resume,
        eval_every=spec.eval_every,
        eval_episodes=spec.eval_episodes,
        final_eval_episodes=spec.final_eval_episodes,
        progress=progress,
        extra_callbacks=callbacks,
        checkpoint_every=spec.checkpoint_every,
        stop=stop,
    )
