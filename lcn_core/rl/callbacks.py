"""Ready-made training callbacks: periodic evaluation with the best policy kept, progress."""

from __future__ import annotations

import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from lcn_core.errors import require_int
from lcn_core.rl.evaluation import EvalResult, evaluate
from lcn_core.rl.trainer import Callback, EpisodeRecord, Trainer


@dataclass
class EvalPoint:
    env_steps: int
    episodes: int
    result: EvalResult


@dataclass
class PeriodicEvaluation(Callback):
    """Every ``every_env_steps``, evaluate the greedy policy on ``episodes`` fresh episodes of the
    trainer's current env configuration (fixed ``seed``, so snapshots meet the same episodes) and
    keep the best one (highest success, then return) as ``policy_best.pt`` in ``out_dir``.
    """

    every_env_steps: int = 10_000
    episodes: int = 2_000
    max_steps: int = 20
    seed: int = 12_345
    out_dir: Path | None = None
    points: list[EvalPoint] = field(default_factory=list)
    best: EvalPoint | None = None
    best_state: dict[str, Any] | None = None
    _next: int = 0
    _stage: int | None = None

    def __post_init__(self) -> None:
        require_int("eval_every", self.every_env_steps, low=1)
        require_int("eval_episodes", self.episodes, low=1)

    def on_start(self, trainer: Trainer) -> None:
        """A new curriculum stage starts a new comparison: bests of other stages do not count."""
        self._next = trainer.agent.env_steps + self.every_env_steps
        if self._stage != trainer.stage_index:
            self._stage = trainer.stage_index
            self.best = self.best_state = None

    def on_step(self, trainer: Trainer) -> bool | None:
        if trainer.agent.env_steps >= self._next:
            self._next += self.every_env_steps
            self.evaluate_now(trainer)
        return None

    def on_end(self, trainer: Trainer, reason: str) -> None:
        if not self.points or self.points[-1].env_steps != trainer.agent.env_steps:
            self.evaluate_now(trainer)

    def evaluate_now(self, trainer: Trainer) -> EvalPoint:
        cfg = trainer.env_config
        result = evaluate(
            trainer.policy(),
            config=cfg,
            episodes=self.episodes,
            max_steps=self.max_steps,
            seed=self.seed,
        )[self.max_steps]
        point = EvalPoint(trainer.agent.env_steps, len(trainer.history), result)
        self.points.append(point)
        key = (result.success_rate, result.mean_return)
        if self.best is None or key > (self.best.result.success_rate, self.best.result.mean_return):
            self.best = point
            self.best_state = {k: v.clone() for k, v in trainer.agent.q.state_dict().items()}
            if self.out_dir is not None:
                trainer.save_policy(
                    Path(self.out_dir) / "policy_best.pt",
                    {"eval_success": result.success_rate, "eval_episodes": self.episodes},
                )
        return point


class PeriodicCheckpoint(Callback):
    """Writes the trainer's checkpoint every ``every_env_steps`` env steps, at a step boundary,
    so a killed process loses at most that much training."""

    def __init__(self, path: Path, every_env_steps: int) -> None:
        self.path = Path(path)
        self.every = require_int("checkpoint_every", every_env_steps, low=1)
        self._next = 0

    def on_start(self, trainer: Trainer) -> None:
        self._next = trainer.agent.env_steps + self.every

    def on_step(self, trainer: Trainer) -> bool | None:
        if trainer.agent.env_steps >= self._next:
            self._next += self.every
            trainer.save_checkpoint(self.path)
        return None


class StopRequest(Callback):
    """Ends training at the next step boundary once :meth:`request` is called (from a signal
    handler, say), so the checkpoint written afterwards is exactly resumable."""

    def __init__(self) -> None:
        self.requested = False

    def request(self, *_: Any) -> None:
        self.requested = True

    def on_step(self, trainer: Trainer) -> bool | None:
        return self.requested


class ProgressBar(Callback):
    """One live line: episodes, success and average return of the last 100, epsilon, speed."""

    def __init__(self, stream: TextIO | None = None, label: str = "", every_s: float = 0.25) -> None:
        self.stream = stream or sys.stderr
        self.label = label
        self.every_s = every_s
        self.recent: deque[EpisodeRecord] = deque(maxlen=100)
        self._last = 0.0
        self._start_steps = 0
        self._start_time = 0.0
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()

    def on_start(self, trainer: Trainer) -> None:
        self._start_steps = trainer.agent.env_steps
        self._start_time = time.perf_counter()

    def on_episode(self, trainer: Trainer, record: EpisodeRecord) -> bool | None:
        self.recent.append(record)
        return None

    def on_step(self, trainer: Trainer) -> bool | None:
        now = time.perf_counter()
        if now - self._last >= (self.every_s if self.tty else 5.0):
            self._last = now
            self._print(trainer, final=False)
        return None

    def on_end(self, trainer: Trainer, reason: str) -> None:
        self._print(trainer, final=True)

    def _print(self, trainer: Trainer, final: bool) -> None:
        elapsed = max(time.perf_counter() - self._start_time, 1e-9)
        rate = (trainer.agent.env_steps - self._start_steps) / elapsed
        n = len(self.recent)
        success = sum(r.success for r in self.recent) / n if n else 0.0
        average = sum(r.episode_return for r in self.recent) / n if n else 0.0
        line = (
            f"{self.label}episodes {len(trainer.history):>6}  steps {trainer.agent.env_steps:>8,}  "
            f"success(100) {success:6.1%}  avg return {average:7.1f}  epsilon {trainer.agent.epsilon:5.3f}  "
            f"{rate:8,.0f} steps/s"
        )
        end = "\n" if final or not self.tty else ""
        self.stream.write(("\r" if self.tty else "") + line + end)
        self.stream.flush()
