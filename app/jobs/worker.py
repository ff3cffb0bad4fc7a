"""One background job: ``python -m app.jobs.worker RUN_ID``.

Reads the run's configuration from the registry, trains into ``DATA_DIR/runs/run-ID``,
writes episode metrics in batches with a heartbeat, and checkpoints periodically. SIGTERM (a
cancel) stops at the next step boundary with a checkpoint and ends the run as ``cancelled``.
If the server that started it dies, it stops the same way but leaves the status alone: the next
server start marks the run ``interrupted``. Any error ends the run as ``failed`` with its text.
"""

from __future__ import annotations

import contextlib
import os
import sys
import traceback
from pathlib import Path

from app.config import Settings
from app.db import repository
from app.db.session import open_registry
from app.jobs.heartbeat import ORPHAN_EXIT_CODE, WorkerHeartbeat
from app.jobs.spec import evaluation_job, training_job
from app.recorded_training import RecordedTraining
from lcn_core.errors import ConfigError
from lcn_core.rl.callbacks import StopRequest
from lcn_core.rl.training_run import run_training


def fail_run(factory, run_id: int, error: Exception) -> int:
    """Record why a job failed on its run (the traceback goes to the worker's log); exit code 1."""
    traceback.print_exc()
    with factory.begin() as session:
        why = f"{type(error).__name__}: {error}"
        repository.finish_run(session, run_id, "failed", error=why, exit_code=1)
    return 1


def run_evaluation(factory, run_id: int, job_config: dict, data_dir: Path, beat) -> int:
    """An evaluation job: one registry evaluation per step limit (an orphaned one just ends:
    nothing of it is lost that a rerun does not give back)."""
    beat.on_orphaned = lambda: os._exit(ORPHAN_EXIT_CODE)
    from lcn_core.rl.evaluation import evaluate
    from lcn_core.rl.policies import resolve_policy

    try:
        job = evaluation_job(job_config)
        target = tuple(job["target"]) if job["target"] is not None else job["schedule"]
        env = {"stage": job["stage"], "target": target, "forward_noise": job["forward_noise"]}
        for limit in job["max_steps"]:
            policy = resolve_policy(job["policy"], job["stage"], limit, job["forward_noise"])
            result = evaluate(policy, episodes=job["episodes"], max_steps=limit, seed=job["seed"], **env)[
                limit
            ]
            with factory.begin() as session:
                repository.add_evaluation(
                    session,
                    result,
                    policy_reference(job, data_dir),
                    {**env, "target": target},
                    run_id,
                    job["policy_id"],
                )
        record_replays(factory, run_id, job, env)
    except Exception as error:  # recorded on the run; the traceback goes to the log
        return fail_run(factory, run_id, error)
    with factory.begin() as session:
        repository.finish_run(session, run_id, "succeeded", exit_code=0)
    return 0


def run_analysis(factory, run_id: int, job: dict, out_dir: Path, data_dir: Path, beat) -> int:
    """A bending-strip analysis: angles.csv, curve.png and summary.json (the figures and the
    model fit) in the run's folder, the files in the registry."""
    beat.on_orphaned = lambda: os._exit(ORPHAN_EXIT_CODE)
    import json

    from lcn_core.vision import bending

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        source = (Path(data_dir) / job["source"]).resolve()
        if not source.is_relative_to(Path(data_dir).resolve()):  # a planted registry row
            raise ConfigError("source", "must name a file inside the data directory (an upload)")
        if source.suffix.lower() == ".csv":
            series = bending.AngleSeries.read_csv(source)
        else:
            frames, video_fps = bending.read_frames(source)
            fps = job["fps"] or video_fps
            if fps is None:
                raise ConfigError("fps", "images carry no frame rate: give fps")
            series = bending.measure_angles(frames, tuple(job["base"]), job["axis_deg"], fps)
        series.write_csv(out_dir / "angles.csv")
        figures = bending.analyse(series, job["light_on_s"], job["light_off_s"])
        fit = None
        if job["fit"]:
            schedule = [(figures.light_on_s, figures.light_off_s)]
            fit = bending.fit_model(series, schedule, contact=job["contact"])
        bending.plot_png(series, out_dir / "curve.png", figures, fit)
        summary = {
            "analysis": {
                "frames": len(series.found),
                "found": int(series.found.sum()),
                "figures": figures.to_dict(),
                "model": None if fit is None else fit.to_dict(),
            }
        }
        (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
        with factory.begin() as session:
            for role, name in (("angles", "angles.csv"), ("plot", "curve.png")):
                # the figures and the fit ride on the angles' registry row, not only in summary.json
                metrics = summary["analysis"] if role == "angles" else {}
                repository.add_artifact(
                    session, run_id, "analysis", role, out_dir / name, data_dir, metrics=metrics
                )
            repository.finish_run(session, run_id, "succeeded", exit_code=0)
    except Exception as error:  # recorded on the run; the traceback goes to the log
        return fail_run(factory, run_id, error)
    return 0


def policy_reference(job: dict, data_dir: Path) -> str:
    """A baseline's name, or a policy file's path inside the data directory (not the server's
    absolute path, which API clients have no use for)."""
    path = Path(job["policy"])
    try:
        return str(path.resolve().relative_to(Path(data_dir).resolve()))
    except ValueError:
        return job["policy"]


def record_replays(factory, run_id: int, job: dict, env: dict) -> None:
    """The first ``trajectories`` episodes step by step (seeds seed, seed+1, ...), for replay."""
    from lcn_core.rl.evaluation import record_trajectory
    from lcn_core.rl.policies import resolve_policy

    limit = job["max_steps"][0]
    policy = resolve_policy(job["policy"], job["stage"], limit, job["forward_noise"])
    for index in range(job["trajectories"]):
        rows = record_trajectory(
            policy,
            env["target"],
            stage=job["stage"],
            max_steps=limit,
            seed=job["seed"] + index,
            forward_noise=job["forward_noise"],
        )
        with factory.begin() as session:
            repository.add_trajectory(session, rows, rows[0]["target"], job["stage"], limit, run_id=run_id)


def set_niceness(niceness: int) -> None:
    """The worker's absolute niceness (``os.nice`` adds up in a Ray worker that runs many jobs)."""
    with contextlib.suppress(OSError, AttributeError):  # not allowed, or not on this platform
        os.setpriority(os.PRIO_PROCESS, 0, max(niceness, os.getpriority(os.PRIO_PROCESS, 0)))


def run_job(run_id: int, settings: Settings, factory=None) -> int:
    """Run one queued job to its end; the exit code (0 also when a cancel stopped it).

    The local executor calls this in a fresh process; the Ray executor calls it in a Ray worker
    that keeps ``factory`` (the registry's sessions) from one job to the next.
    """
    set_niceness(settings.worker_nice)  # the dashboard's requests come before a training step
    watch_parent = factory is None  # a process of the local executor; a Ray worker outlives the server
    if factory is None:
        _, factory = open_registry(settings)
    with factory.begin() as session:
        run = repository.get_run(session, run_id)
        if run is None:
            print(f"no run {run_id}", file=sys.stderr)
            return 2
        job_config = dict(run.config)
        repository.mark_running(session, run_id)  # the handle is the executor's to write
    stop = StopRequest()
    with WorkerHeartbeat(factory, run_id, watch_parent=watch_parent, on_orphaned=stop.request) as beat:
        if job_config.get("job") == "evaluate":
            return run_evaluation(factory, run_id, job_config, settings.data_dir, beat)
        if job_config.get("job") == "analysis":
            return run_analysis(
                factory, run_id, job_config, settings.run_dir(run_id), settings.data_dir, beat
            )
        return run_train(factory, run_id, job_config, settings, stop, beat)


def run_train(factory, run_id: int, job_config: dict, settings: Settings, stop: StopRequest, beat) -> int:
    recorded = RecordedTraining.attach(factory, run_id, heartbeat_seconds=1.0)
    try:
        dqn, curriculum, job = training_job(job_config)
        resume = None
        if job["resume_from_run"] is not None:
            resume = settings.run_dir(job["resume_from_run"]) / "checkpoint.pt"
        summary = run_training(
            dqn,
            curriculum,
            settings.run_dir(run_id),
            seed=job["seed"],
            resume=resume,
            eval_every=job["eval_every"],
            eval_episodes=job["eval_episodes"],
            final_eval_episodes=job["final_eval_episodes"],
            progress=False,
            extra_callbacks=[recorded.recorder],
            checkpoint_every=job["checkpoint_every"],
            stop=stop,
        )
    except Exception as error:  # the run records why it failed; the traceback goes to the log
        traceback.print_exc()
        recorded.fail(error)
        return 1
    if beat.orphaned:  # the next server start marks it interrupted; the flushed episodes stay
        recorded.recorder.flush()
        return 0
    recorded.finish(summary, settings.data_dir, stopped_status="cancelled", exit_code=0)
    return 0


def main(argv: list[str]) -> int:
    return run_job(int(argv[0]), Settings())


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
