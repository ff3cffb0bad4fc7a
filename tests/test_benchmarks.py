"""Every benchmark runs, in its smoke mode: the real code path at small sizes (benchmarks/smoke.py).

A benchmark nothing runs rots unseen; this runs each one as a person would, from the repository's
root, and checks it ends with its JSON line. Its figures are not checked: a test never times.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.waiting import HANG_S

REPO = Path(__file__).resolve().parent.parent
BENCHMARKS = sorted(path.stem for path in (REPO / "benchmarks").glob("bench_*.py"))

pytestmark = pytest.mark.slow


def test_every_benchmark_is_listed_here_and_in_the_readme():
    readme = (REPO / "README.md").read_text()
    assert len(BENCHMARKS) >= 13
    assert [name for name in BENCHMARKS if f"`{name}.py`" not in readme] == []


@pytest.mark.parametrize("name", BENCHMARKS)
def test_benchmark_runs_in_its_smoke_mode(name):
    done = subprocess.run(
        [sys.executable, "-m", f"benchmarks.{name}", "--smoke"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=HANG_S,
    )
    assert done.returncode == 0, (
        f"{name} --smoke exited {done.returncode}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    )
    last = done.stdout.strip().splitlines()[-1]
    assert isinstance(json.loads(last), dict), f"{name}'s last line is not its JSON figures: {last}"
