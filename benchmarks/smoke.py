"""Every benchmark's ``--smoke``: the same code path at sizes that take seconds.

A benchmark that nothing runs rots (bench_sweep once failed on an import for weeks), so the test
suite runs each one with ``--smoke`` (tests/test_benchmarks.py). Smoke figures prove the path
runs, not its speed: quote only full runs.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from typing import Any

from lcn_core.rl.curriculum import CurriculumSpec


def parse_args(parser: argparse.ArgumentParser, **smoke_sizes: Any) -> argparse.Namespace:
    """``parser``'s arguments plus ``--smoke``, which replaces the named ones by ``smoke_sizes``."""
    sizes = ", ".join(f"{name.replace('_', '-')} {value}" for name, value in smoke_sizes.items())
    parser.add_argument(
        "--smoke", action="store_true", help=f"the real code path at small sizes ({sizes}): seconds"
    )
    args = parser.parse_args()
    if args.smoke:
        for name, value in smoke_sizes.items():
            setattr(args, name, value)
    return args


def shrunk(spec: CurriculumSpec, episodes: int | None = None, env_steps: int | None = None) -> CurriculumSpec:
    """``spec`` with every stage's budget replaced (a curriculum of seconds for ``--smoke``)."""
    stages = tuple(replace(stage, episodes=episodes, env_steps=env_steps) for stage in spec.stages)
    return replace(spec, stages=stages)
