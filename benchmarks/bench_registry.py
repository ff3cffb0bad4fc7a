"""What recording into the registry costs: the same training run with and without it.

Trains the ``"fast"`` preset on stage 4 (``--steps`` env steps, no periodic evaluation, so
only training is timed) twice without and twice with a :class:`RegistryRecorder` writing every
episode into a fresh SQLite registry (the embedded default), alternating, in one process.
Prints the best of each, the ratio, and a final JSON line
``{"without_registry_s": .., "with_registry_s": .., "ratio": ..}``. Goal: ratio <= 1.05.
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
from lcn_core.sim import make_config


def train_once(steps: int, record_into: Path | None) -> tuple[float, int]:
    callbacks = []
    if record_into is not None:
        _, factory = open_registry(Settings(data_dir=record_into))
        with factory.begin() as session:
            run_id = repository.create_run(session, "train", "bench", {}).id
        callbacks.append(RegistryRecorder(factory, run_id))
    trainer = Trainer(PRESETS["fast"], make_config(stage=4), seed=0, callbacks=callbacks)
    started = time.perf_counter()
    trainer.train(StopCriteria(max_env_steps=steps, save_return_threshold=None))
    wall = time.perf_counter() - started
    if record_into is not None:
        with factory.begin() as session:
            assert repository.episode_count(session, run_id) == len(trainer.history)
    return wall, len(trainer.history)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parse_args(parser, steps=2_000, repeats=1)
    without, with_registry = [], []
    for i in range(args.repeats):
        without.append(train_once(args.steps, None))
        with tempfile.TemporaryDirectory() as data_dir:
            with_registry.append(train_once(args.steps, Path(data_dir)))
        print(
            f"round {i + 1}: without {without[-1][0]:.2f} s, with {with_registry[-1][0]:.2f} s "
            f"({with_registry[-1][1]:,} episodes recorded)"
        )
    best_without = min(w for w, _ in without)
    best_with = min(w for w, _ in with_registry)
    ratio = best_with / best_without
    print(
        f"best of {args.repeats}: without {best_without:.2f} s, with {best_with:.2f} s, ratio {ratio:.3f} "
        f"({'goal met' if ratio <= 1.05 else 'GOAL NOT MET'}: <= 1.05)"
    )
    print(
        json.dumps(
            {
                "without_registry_s": round(best_without, 3),
                "with_registry_s": round(best_with, 3),
                "ratio": round(ratio, 4),
            }
        )
    )


if __name__ == "__main__":
    main()
