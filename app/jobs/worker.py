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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings
from app.db import repository
from app.db.session import open_registry
from app.jobs.heartbeat import ORPHAN_EXIT_CODE, WorkerHeartbeat
from app.jobs.specs import AnalysisSpec, EvaluateSpec, IdentifySpec, TrainSpec, from_registry
from app.jobs.train import train
from app.recorded_training import RecordedTraining
from lcn_core.errors import ConfigError
from lcn_core.rl.callbacks import StopRequest


def fail_run(factory: sessionmaker[Session], run_id: int, error: Exception) -> int:
    """Record why a job failed on its run (the traceback goes to the worker's log); exit code 1."""
    traceback.print_exc()
    with factory.begin() as session:
        why = f"{type(error).__name__}: {error}"
        repository.finish_run(session, run_id, "failed", error=why, exit_code=1)
    return 1


@dataclass(frozen=True)
class WorkerJob:
    """What every kind's runner is given: the run, its registry, the settings, the stop request
    and the heartbeat (each kind takes what it needs)."""

    factory: sessionmaker[Session]
    run_id: int
    settings: Settings
    stop: StopRequest
    beat: WorkerHeartbeat

    @property
    def out_dir(self) -> Path:
        return self.settings.run_dir(self.run_id)

    @property
    def data_dir(self) -> Path:
        return self.settings.data_dir


def run_evaluation(job: WorkerJob, spec: EvaluateSpec) -> int:
    """An evaluation job: one registry evaluation per step limit (an orphaned one just ends:
    nothing of it is lost that a rerun does not give back)."""
    factory, run_id, data_dir, beat = job.factory, job.run_id, job.data_dir, job.beat
    beat.on_orphaned = lambda: os._exit(ORPHAN_EXIT_CODE)
    from app.jobs import evaluate

    try:
        env = evaluate.env_settings(spec)
        for result in evaluate.results(spec, spec.policy):
            top = evaluate.ceiling(
                spec, result.max_steps
            )  # on a motion model: the oracle's ceiling beside it
            with factory.begin() as session:  # each step limit kept as soon as it is measured
                reference = policy_reference(spec.policy, data_dir)
                recorded = env if top is None else {**env, "ceiling": top}
                repository.add_evaluation(session, result, reference, recorded, run_id, spec.policy_id)
        for rows in evaluate.replays(spec, spec.policy):
            with factory.begin() as session:
                limit = spec.max_steps[0]
                repository.add_trajectory(session, rows, rows[0]["target"], spec.stage, limit, run_id=run_id)
    except Exception as error:  # recorded on the run; the traceback goes to the log
        return fail_run(factory, run_id, error)
    with factory.begin() as session:
        repository.finish_run(session, run_id, "succeeded", exit_code=0)
    return 0


def run_analysis(job: WorkerJob, spec: AnalysisSpec) -> int:
    """A bending-strip analysis: angles.csv, curve.png and summary.json (the figures and the
    model fit) in the run's folder, the files in the registry."""
    factory, run_id, out_dir, data_dir, beat = job.factory, job.run_id, job.out_dir, job.data_dir, job.beat
    beat.on_orphaned = lambda: os._exit(ORPHAN_EXIT_CODE)
    import json

    from app.jobs import analysis
    from lcn_core.vision import bending

    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        source = (Path(data_dir) / spec.source).resolve()
        if not source.is_relative_to(Path(data_dir).resolve()):  # a planted registry row
            raise ConfigError("source", "must name a file inside the data directory (an upload)")
        series = analysis.measure(spec, source)
        series.write_csv(out_dir / "angles.csv")
        result = analysis.analyse(spec, series)
        bending.plot_png(series, out_dir / "curve.png", result.figures, result.fit)
        summary = {"analysis": result.summary()}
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


def run_identification(job: WorkerJob, spec: IdentifySpec) -> int:
    """An identification: the fires gathered and fitted, identification.json and model.json in
    the run's folder, both in the registry (the report's figures on the model's row)."""
    factory, run_id, out_dir, data_dir, beat = job.factory, job.run_id, job.out_dir, job.data_dir, job.beat
    beat.on_orphaned = lambda: os._exit(ORPHAN_EXIT_CODE)
    from app.jobs import identify

    try:
        with factory.begin() as session:
            fires = identify.gather(spec, session)
        found = identify.fit(spec, fires, name=f"identified (run {run_id})")
        report, model = identify.write(found, out_dir)
        with factory.begin() as session:
            repository.add_artifact(
                session, run_id, "model", "motion", model, data_dir, metrics=found.to_dict()
            )
            repository.add_artifact(session, run_id, "identification", "report", report, data_dir)
            repository.finish_run(session, run_id, "succeeded", exit_code=0)
    except Exception as error:  # recorded on the run; the traceback goes to the log
        return fail_run(factory, run_id, error)
    return 0


def policy_reference(policy: str, data_dir: Path) -> str:
    """A baseline's name, or a policy file's path inside the data directory (not the server's
    absolute path, which API clients have no use for)."""
    try:
        return str(Path(policy).resolve().relative_to(Path(data_dir).resolve()))
    except ValueError:
        return policy


def set_niceness(niceness: int) -> None:
    """The worker's absolute niceness (``os.nice`` adds up in a Ray worker that runs many jobs)."""
    with contextlib.suppress(OSError, AttributeError):  # not allowed, or not on this platform
        os.setpriority(os.PRIO_PROCESS, 0, max(niceness, os.getpriority(os.PRIO_PROCESS, 0)))


def run_job(run_id: int, settings: Settings, factory: sessionmaker[Session] | None = None) -> int:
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
        config = dict(run.config)
        repository.mark_running(session, run_id)  # the handle is the executor's to write
    try:
        spec = from_registry(config)
    except ConfigError as error:  # a row this version cannot read
        return fail_run(factory, run_id, error)
    stop = StopRequest()
    with WorkerHeartbeat(factory, run_id, watch_parent=watch_parent, on_orphaned=stop.request) as beat:
        runner = RUNNERS.get(type(spec))
        if runner is None:
            return fail_run(factory, run_id, ConfigError("job", f"a {spec.job} job does not run in a worker"))
        return runner(WorkerJob(factory, run_id, settings, stop, beat), spec)


def run_train(job: WorkerJob, spec: TrainSpec) -> int:
    factory, run_id, settings, stop, beat = job.factory, job.run_id, job.settings, job.stop, job.beat
    recorded = RecordedTraining.attach(factory, run_id, heartbeat_seconds=1.0)
    try:
        resume = None
        if spec.resume_from_run is not None:
            resume = settings.run_dir(spec.resume_from_run) / "checkpoint.pt"
        summary = train(spec, settings.run_dir(run_id), resume, callbacks=[recorded.recorder], stop=stop)
    except Exception as error:  # the run records why it failed; the traceback goes to the log
        traceback.print_exc()
        recorded.fail(error)
        return 1
    if beat.orphaned:  # the next server start marks it interrupted; the flushed episodes stay
        recorded.recorder.flush()
        return 0
    recorded.finish(summary, settings.data_dir, stopped_status="cancelled", exit_code=0)
    return 0


RUNNERS: dict[type, Callable[[WorkerJob, Any], int]] = {
    EvaluateSpec: run_evaluation,
    AnalysisSpec: run_analysis,
    IdentifySpec: run_identification,
    TrainSpec: run_train,
}  # the kinds a worker process runs (WorkerSpec); a deploy runs in the server, a sweep is its children


def main(argv: list[str]) -> int:
    return run_job(int(argv[0]), Settings())


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
