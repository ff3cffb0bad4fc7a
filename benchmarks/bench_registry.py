"""What recording a run costs: the same training run bare, into the registry, into TensorBoard.

Trains the ``"fast"`` preset on stage 4 (``--steps`` env steps, no periodic evaluation, so
only training is timed) ``--repeats`` times each way, alternating, in one process: bare (the
baseline), with a :class:`RegistryRecorder` writing every episode into a fresh SQLite registry
(the embedded default), and with the :class:`TensorBoardLog` every training run writes (one
point per 10 episodes). Prints the best of each, the ratios to the bare run, and a final JSON
line ``{"without_registry_s": .., "with_registry_s": .., "ratio": .., "with_tensorboard_s": ..,
"tensorboard_ratio": ..}``. Goal: each ratio <= 1.05.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from app.config import Settings
from app.db import repository
from app.db.recorder import RegistryRecorder
from app.db.session import open_registry
from benchmarks.smoke import parse_args
from lcn_core.rl import PRESETS, StopCriteria, Trainer
from lcn_core.rl.tensorboard import TensorBoardLog
from lcn_core.sim import make_config


def train_once(steps: int, record_into: Path | None, tensorboard: Path | None = None) -> tuple[float, int]:
    callbacks: list = [TensorBoardLog(tensorboard)] if tensorboard is not None else []
    if record_into is not None:
        _, factory = open_registry(Settings(data_dir=record_into))
        with factory.begin() as session:
            run_id = repository.create_run(session, "train", "bench", {}).id
        callbacks.append(RegistryRecorder(factory, run_id))
    trainer = Trainer(PRESETS["fast"], make_config(stage=4), seed=0, callbacks=callbacks)
    started = time.perf_counter()
    trainer.train(StopCriteria(max_env_steps=steps, save_return_threshold=None))
    wall = time.perf_counter() - started
    for callback in callbacks:
        if isinstance(callback, TensorBoardLog):
            callback.close()
    if record_into is not None:
        with factory.begin() as session:
            assert repository.episode_count(session, run_id) == len(trainer.history)
    return wall, len(trainer.history)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parse_args(parser, steps=2_000, repeats=1)
    without, with_registry, with_tensorboard = [], [], []
    for i in range(args.repeats):
        without.append(train_once(args.steps, None))
        with tempfile.TemporaryDirectory() as data_dir:
            with_registry.append(train_once(args.steps, Path(data_dir)))
        with tempfile.TemporaryDirectory() as folder:
            with_tensorboard.append(train_once(args.steps, None, Path(folder)))
        print(
            f"round {i + 1}: bare {without[-1][0]:.2f} s, registry {with_registry[-1][0]:.2f} s "
            f"({with_registry[-1][1]:,} episodes recorded), TensorBoard {with_tensorboard[-1][0]:.2f} s"
        )
    best_without = min(w for w, _ in without)
    best_with = min(w for w, _ in with_registry)
    best_tensorboard = min(w for w, _ in with_tensorboard)
    ratio, tb_ratio = best_with / best_without, best_tensorboard / best_without
    for what, value in (("registry", ratio), ("TensorBoard", tb_ratio)):
        print(
            f"best of {args.repeats}: {what} / bare {value:.3f} "
            f"({'goal met' if value <= 1.05 else 'GOAL NOT MET'}: <= 1.05)"
        )
    print(f"bare {best_without:.2f} s, registry {best_with:.2f} s, TensorBoard {best_tensorboard:.2f} s")
    print(
        json.dumps(
            {
                "without_registry_s": round(best_without, 3),
                "with_registry_s": round(best_with, 3),
                "ratio": round(ratio, 4),
                "with_tensorboard_s": round(best_tensorboard, 3),
                "tensorboard_ratio": round(tb_ratio, 4),
            }
        )
    )


if __name__ == "__main__":
    main()
