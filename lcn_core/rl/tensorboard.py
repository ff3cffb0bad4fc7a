"""A training run's curves as TensorBoard event files (tensorboardX, no TensorFlow), where labs
that train controllers keep them (README, "TensorBoard").

One point per ``EPISODES_PER_POINT`` episodes, the mean over them, at the last one's env step:
the same buckets the registry averages for a long plot (``app.db.repository.episode_buckets``),
so a run written live and one exported from the registry later (``lcn export --tensorboard``)
draw the same curves. A point per episode would cost a tenth of the training loop's time.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from lcn_core.rl.callbacks import PeriodicEvaluation
from lcn_core.rl.trainer import Callback, EpisodeRecord, Trainer

EPISODES_PER_POINT = 10
FOLDER = "tensorboard"  # beside the run's other files

# TensorBoard tag: the episode field averaged over a point's episodes
EPISODE_SCALARS = {
    "episode/return": "episode_return",
    "episode/success_rate": "success",
    "episode/average_return": "average_return",
    "episode/q0": "q0",
    "episode/loss": "loss",
    "episode/epsilon": "epsilon",
    "episode/length": "length",
}


def bucket_means(records: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """One point: each field's mean over the records that have it (as SQL's ``avg`` skips
    nulls), and the last env step."""
    rows = list(records)
    point: dict[str, Any] = {"env_steps": max(int(r["env_steps"]) for r in rows)}
    for field in EPISODE_SCALARS.values():
        values = [float(r[field]) for r in rows if r.get(field) is not None]
        point[field] = sum(values) / len(values) if values else None
    return point


class ScalarWriter:
    """The event files of one run's folder."""

    def __init__(self, folder: str | Path) -> None:
        from tensorboardX import SummaryWriter  # imported by the runs that write, not by every import

        self.folder = Path(folder)
        self.writer = SummaryWriter(str(self.folder), max_queue=1_000, flush_secs=5)

    def add_point(self, point: Mapping[str, Any]) -> None:
        step = int(point["env_steps"])
        for tag, field in EPISODE_SCALARS.items():
            value = point.get(field)
            if value is not None and math.isfinite(value):
                self.writer.add_scalar(tag, float(value), step)

    def add_evaluation(self, env_steps: int, success_rate: float, mean_return: float) -> None:
        self.writer.add_scalar("evaluation/success_rate", success_rate, env_steps)
        if math.isfinite(mean_return):
            self.writer.add_scalar("evaluation/mean_return", mean_return, env_steps)

    def close(self) -> None:
        self.writer.close()


class TensorBoardLog(Callback):
    """Writes the points while training runs, and the periodic evaluations' results as they come
    (``evaluation``, the run's periodic evaluation)."""

    def __init__(self, folder: str | Path, evaluation: PeriodicEvaluation | None = None) -> None:
        self.out = ScalarWriter(folder)
        self.evaluation = evaluation
        self._bucket: list[dict[str, Any]] = []
        self._evaluations_written = 0

    def on_episode(self, trainer: Trainer, record: EpisodeRecord) -> bool | None:
        if (
            self._bucket
            and record.index // EPISODES_PER_POINT != self._bucket[0]["index"] // EPISODES_PER_POINT
        ):
            self._write_bucket()
        self._bucket.append(record.to_dict())
        return None

    def on_step(self, trainer: Trainer) -> bool | None:
        self._write_evaluations()
        return None

    def on_end(self, trainer: Trainer, reason: str) -> None:
        self._write_evaluations()

    def close(self) -> None:
        """The last, partial point, then the files closed (the end of the whole run)."""
        if self._bucket:
            self._write_bucket()
        self._write_evaluations()
        self.out.close()

    def _write_bucket(self) -> None:
        self.out.add_point(bucket_means(self._bucket))
        self._bucket = []

    def _write_evaluations(self) -> None:
        points = self.evaluation.points if self.evaluation is not None else []
        for point in points[self._evaluations_written :]:
            self.out.add_evaluation(point.env_steps, point.result.success_rate, point.result.mean_return)
        self._evaluations_written = len(points)
