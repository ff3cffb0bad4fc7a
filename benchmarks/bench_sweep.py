"""The same sweep through the local executor (one job at a time, the embedded default) and through
Ray on this machine's cores: wall times and their ratio, measured in one run.

Both go through the real path: ``JobRunner.submit_sweep`` into a fresh SQLite registry, the
runner's tick loop, the worker code, every episode and evaluation written to the registry. The
clock runs from submitting the sweep to its parent run settling. The Ray instance is started
before the clock (a dashboard on Ray keeps its cluster for its lifetime); its start-up is
printed separately. Children with the same seed must reach the same results on both executors.

    python benchmarks/bench_sweep.py [--runs 8] [--episodes 60] [--cpus 2]

Final line: ``{"local_s": .., "ray_s": .., "ratio": ..}`` (ratio = ray_s / local_s).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from app.config import Settings
from app.db import repository
from app.db.session import open_registry
from app.db.statuses import FINISHED_STATUSES
from app.jobs.runner import JobRunner
from app.jobs.sweep import summarise, table
from benchmarks.smoke import parse_args


def sweep_spec(runs: int, episodes: int) -> dict:
    """``runs`` short thesis-preset runs on stage 4 with random targets, one per seed."""
    base = {
        "preset": "thesis",
        "stage": 4,
        "episodes": episodes,
        "eval_every": 10**9,
        "eval_episodes": 100,
        "final_eval_episodes": 10_000,
        "checkpoint_every": 10**9,
    }
    return {"name": f"bench {runs} seeds", "base": base, "grid": {"seed": list(range(runs))}}


def run_sweep(spec: dict, data_dir: Path, **settings_values) -> tuple[float, dict]:
    settings = Settings(data_dir=data_dir, **settings_values)
    data_dir.mkdir(parents=True, exist_ok=True)
    _, factory = open_registry(settings)
    runner = JobRunner(settings, factory, poll_interval=0.05)
    started = time.perf_counter()
    sweep_id = runner.submit_sweep(spec)
    status = runner.wait_for(sweep_id, FINISHED_STATUSES, timeout=3600)
    wall = time.perf_counter() - started
    with factory.begin() as session:
        summary = summarise(session, repository.get_run(session, sweep_id))
        episodes = sum(repository.episode_count(session, row["id"]) for row in summary["children"])
    runner.executor.close()
    if status != "succeeded":
        raise SystemExit(f"the sweep ended {status}: {[r['error'] for r in summary['children']]}")
    summary["episodes_recorded"] = episodes
    return wall, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=60, help="training episodes per run (20 steps each)")
    parser.add_argument("--cpus", type=int, default=os.cpu_count() or 2, help="CPUs of the Ray instance")
    args = parse_args(parser, runs=2, episodes=5, cpus=1)
    spec = sweep_spec(args.runs, args.episodes)
    cores = os.cpu_count()
    print(f"sweep: {args.runs} runs x {args.episodes} episodes (stage 4, thesis preset), {cores} cores")

    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as scratch:
        local_s, local = run_sweep(spec, Path(scratch) / "local", executor="local", max_parallel_jobs=1)
        print(f"local executor, 1 job at a time: {local_s:.2f} s")
        print(table(local))

        import ray

        from app.jobs.ray_executor import local_instance_options

        started = time.perf_counter()
        ray.init(**local_instance_options(Settings(), num_cpus=args.cpus))  # as the executor starts one
        ray_start_s = time.perf_counter() - started
        try:
            ray_s, on_ray = run_sweep(spec, Path(scratch) / "ray", executor="ray")
        finally:
            ray.shutdown()
        print(f"ray executor, {args.cpus} CPUs: {ray_s:.2f} s (its instance started in {ray_start_s:.2f} s)")
        print(table(on_ray))

    expected = args.runs * args.episodes
    same = {
        a["label"]: a["success_rate"] == b["success_rate"]
        for a in local["children"]
        for b in on_ray["children"]
        if a["label"] == b["label"]
    }
    print(
        f"episodes in the registry: local {local['episodes_recorded']}, ray {on_ray['episodes_recorded']} "
        f"(expected {expected}); same results per seed on both: {all(same.values())} ({sum(same.values())}"
        f" of {len(same)})"
    )
    print(
        f"per run: local {local_s / args.runs:.2f} s, ray {ray_s / args.runs:.2f} s; "
        f"ray with its start-up: {ray_s + ray_start_s:.2f} s (ratio {(ray_s + ray_start_s) / local_s:.3f})"
    )
    figures = {"local_s": round(local_s, 3), "ray_s": round(ray_s, 3), "ratio": round(ray_s / local_s, 3)}
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
