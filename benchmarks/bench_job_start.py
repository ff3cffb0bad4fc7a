"""How long a job waits for its worker: from the runner handing it over to the worker's first
heartbeat (the worker's imports and set-up before the job runs), and the whole job, for a worker
forked from the launcher (app/jobs/launcher.py) and, the baseline in the same run, a fresh
``python -m app.jobs.worker`` process; the two alternate, ``--trials`` of each.

The job is the test suite's small training (tests/budgets.py: the thesis preset, 20 episodes of
stage 1, a final evaluation of 1,000 episodes). The launcher's own start (its imports, once per
server) is timed apart. Prints each trial and a final JSON line with the medians and the ratio
(fresh process / launcher); goal: a forked worker's first beat well under a second.

    python -m benchmarks.bench_job_start            # 5 trials of each
    python -m benchmarks.bench_job_start --smoke    # 1
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from benchmarks.smoke import parse_args
from tests.budgets import QUICK


def one_job(runner, factory, launcher) -> dict[str, float]:
    """Submit one job on ``launcher`` (None: a fresh process); seconds to its first beat and end."""
    from app.db import repository

    runner.executor.launcher = launcher
    run_id = runner.submit_training(QUICK)
    handed = None
    first_beat = None
    while True:
        started = time.monotonic()
        runner.tick()
        with factory.begin() as session:
            run = repository.get_run(session, run_id)
            status, beat = run.status, run.heartbeat_at
        if handed is None and status == "running":
            handed = started
        if handed is not None and first_beat is None and beat is not None:
            first_beat = time.monotonic()
        if status in ("succeeded", "failed", "cancelled"):
            assert status == "succeeded", run.error
            return {"first_beat_s": first_beat - handed, "job_s": time.monotonic() - handed}
        time.sleep(0.01)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=5, help="jobs of each kind of worker")
    args = parse_args(parser, trials=1)

    from app.config import Settings
    from app.db.session import open_registry
    from app.jobs.launch_client import Launcher
    from app.jobs.runner import JobRunner

    with tempfile.TemporaryDirectory() as folder:
        settings = Settings(data_dir=Path(folder), max_parallel_jobs=1)
        _, factory = open_registry(settings)
        runner = JobRunner(settings, factory, poll_interval=0.01)
        launcher = Launcher()
        started = time.monotonic()
        launcher.start_process()
        own_start = time.monotonic() - started
        print(f"the launcher's own start (once per server): {own_start:.2f} s")
        trials: dict[str, list[dict[str, float]]] = {"fresh process": [], "launcher": []}
        for trial in range(args.trials):
            for kind, used in (("fresh process", None), ("launcher", launcher)):
                result = one_job(runner, factory, used)
                trials[kind].append(result)
                print(
                    f"trial {trial + 1} {kind:13s}: first beat {result['first_beat_s']:.2f} s, "
                    f"job {result['job_s']:.2f} s"
                )
    medians = {
        kind: {key: round(statistics.median(r[key] for r in rows), 3) for key in ("first_beat_s", "job_s")}
        for kind, rows in trials.items()
    }
    out = {
        "trials": args.trials,
        "launcher_start_s": round(own_start, 2),
        **medians,
        "first_beat_ratio": round(
            medians["fresh process"]["first_beat_s"] / max(medians["launcher"]["first_beat_s"], 1e-6), 1
        ),
    }
    print(
        f"median first beat: fresh process {medians['fresh process']['first_beat_s']:.2f} s, launcher "
        f"{medians['launcher']['first_beat_s']:.2f} s ({out['first_beat_ratio']}x); the job: "
        f"{medians['fresh process']['job_s']:.2f} s against {medians['launcher']['job_s']:.2f} s"
    )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
