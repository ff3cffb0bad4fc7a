"""The job runner: a FIFO queue persisted in the registry, as many at once as the executor has
room for (``max_parallel_jobs`` locally).

Queued runs start in the order they were submitted; a sweep queues its children in one go and
ends (succeeded, failed, ...) when the last of them has. Each tick the runner reaps finished workers
(a worker that exited without ending its run is marked ``failed`` with its exit code), fails
workers whose heartbeat went silent, escalates cancels from SIGTERM to SIGKILL after the grace
period, and starts queued runs while there is room.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from datetime import timedelta
from typing import Any

from pydantic import BaseModel
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings
from app.db import repository
from app.db.models import Run, utcnow
from app.db.statuses import ACTIVE_STATUSES, RESUMABLE_STATUSES
from app.jobs.errors import RunConflict
from app.jobs.executor import Executor, LocalExecutor
from app.jobs.specs import SweepSpec, TrainSpec, WorkerSpec, from_registry, parse, parse_job, registry_config
from app.jobs.sweep import queue_sweep, rejoin_sweep, settled_status
from lcn_core.errors import ConfigError

log = logging.getLogger("lcn.jobs")


def make_executor(settings: Settings) -> Executor:
    """The executor ``settings.executor`` names (Ray is imported only when chosen)."""
    if settings.executor == "ray":
        from app.jobs.ray_executor import RayExecutor

        return RayExecutor(settings)
    return LocalExecutor(settings)


class JobRunner:
    def __init__(
        self,
        settings: Settings,
        factory: sessionmaker[Session],
        executor: Executor | None = None,
        poll_interval: float = 0.5,
        only_parent: int | None = None,
    ) -> None:
        """``only_parent``: start only that sweep's children (``lcn sweep`` beside a dashboard)."""
        self.settings = settings
        self.factory = factory
        self.executor = executor or make_executor(settings)
        self.poll_interval = poll_interval
        self.only_parent = only_parent
        self._cancel_deadlines: dict[int, float] = {}
        self._elsewhere: dict[str, Callable[[int], bool]] = {}
        self._lock = threading.Lock()
        self._resume_lock = (
            threading.Lock()
        )  # one resume per run, and a sweep's config written by one at a time
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()

    def session(self):
        """A registry transaction (committed when the block ends)."""
        return self.factory.begin()

    # -- requests ----------------------------------------------------------------------------
    def submit(
        self,
        spec: WorkerSpec | Mapping[str, Any],
        name: str | None = None,
        tags: Sequence[str] = (),
        **links: Any,
    ) -> int:
        """Check a training, evaluation or analysis job and queue it; a job that cannot run
        raises ConfigError and queues nothing. Plain data is read as its spec first."""
        job = spec if isinstance(spec, BaseModel) else parse_job(spec)
        if not isinstance(job, WorkerSpec):
            raise ConfigError("job", f"a {job.job} job does not run in a worker")
        config = registry_config(job)
        with self.factory.begin() as session:
            return repository.create_run(
                session, job.job, name or job.default_name(), config, tags=tags, status="queued", **links
            ).id

    def submit_training(
        self,
        spec: TrainSpec | Mapping[str, Any],
        name: str | None = None,
        tags: Sequence[str] = (),
        **links: Any,
    ) -> int:
        return self.submit(
            spec if isinstance(spec, TrainSpec) else parse(TrainSpec, spec), name, tags, **links
        )

    def submit_sweep(self, spec: SweepSpec | Mapping[str, Any], tags: Sequence[str] = ()) -> int:
        """Validate every child of a sweep spec, then queue them under one parent run."""
        return queue_sweep(self.factory, spec, tags)

    def run_elsewhere(self, kind: str, cancel: Callable[[int], bool]) -> None:
        """Runs of ``kind`` run outside the executor (the closed loop, on the rig service's
        thread); ``cancel(run_id)`` stops one and says whether it was running there."""
        self._elsewhere[kind] = cancel

    def cancel(self, run_id: int) -> str:
        """Queued: cancelled at once. Running: SIGTERM now, SIGKILL after the grace period. A
        sweep: cancelled at once, and each of its children that has not ended."""
        with self._lock, self.factory.begin() as session:
            run = repository.get_run(session, run_id)
            if run is None:
                raise RunConflict(f"no run {run_id}")
            if run.status not in ACTIVE_STATUSES:
                raise RunConflict(
                    f"run {run_id} is {run.status}; only queued or running runs can be cancelled"
                )
            if run.kind in self._elsewhere:
                if self._elsewhere[run.kind](run_id):
                    return "cancelling"
                # nothing runs it here (its thread ended and could not record how, a registry
                # write failing): it is ended now, so it can be deleted, never left "running"
                repository.finish_run(
                    session,
                    run_id,
                    "cancelled",
                    error=f"{run.kind} run {run_id} was not running on this server",
                )
                return "cancelled"
            if run.kind == "sweep":
                repository.finish_run(session, run_id, "cancelled")
                children = repository.children_of(session, run_id)
                running = [child.id for child in children if child.status == "running"]
                for child in children:
                    if child.status == "queued":
                        repository.finish_run(session, child.id, "cancelled")
            elif run.status == "queued":
                repository.finish_run(session, run_id, "cancelled")
                return "cancelled"
            else:
                running = [run_id]
        for stopping in running:
            self._cancel_deadlines[stopping] = time.monotonic() + self.settings.cancel_grace_s
            self.executor.terminate(stopping)
        return "cancelling" if running else "cancelled"

    def resume(self, run_id: int) -> int:
        """A new queued run that continues ``run_id`` from its last checkpoint; once per run (a
        second resume, even at the same moment, names the first's run)."""
        with self._resume_lock:
            return self._resume(run_id)

    def _resume(self, run_id: int) -> int:
        with self.factory.begin() as session:
            run = repository.get_run(session, run_id)
            if run is None or run.kind != "train":
                what = "no run" if run is None else f"a {run.kind} run"
                raise RunConflict(f"run {run_id} is {what}; only training runs resume from a checkpoint")
            if run.status not in RESUMABLE_STATUSES:
                only = ", ".join(RESUMABLE_STATUSES)
                raise RunConflict(f"run {run_id} is {run.status}; only {only} runs can be resumed")
            earlier = session.scalar(
                select(Run.id).where(Run.resumed_from_id == run_id).order_by(Run.id).limit(1)
            )
            if earlier is not None:
                raise RunConflict(f"run {run_id} was resumed already, as run {earlier}")
            spec = from_registry(run.config)
            name, tags, sweep_id = run.name, list(run.tags), run.parent_id
        checkpoint = self.settings.run_dir(run_id) / "checkpoint.pt"
        if not checkpoint.is_file():
            raise RunConflict(f"run {run_id} left no checkpoint to resume from")
        new_id = self.submit_training(
            spec.model_copy(update={"resume_from_run": run_id}),
            name=f"{name} (resumed)",
            tags=tags,
            resumed_from_id=run_id,
            parent_id=sweep_id,
        )
        if sweep_id is not None:
            with self.factory.begin() as session:
                rejoin_sweep(session, sweep_id, run_id, new_id)
        return new_id

    def delete(self, run_id: int) -> list[int]:
        """Hide an ended run from lists (its rows and files stay); a sweep with its children.
        The ids hidden."""
        with self.factory.begin() as session:
            run = repository.get_run(session, run_id)
            if run is None:
                raise RunConflict(f"no run {run_id}")
            if run.status in ACTIVE_STATUSES:
                raise RunConflict(f"run {run_id} is {run.status}; cancel it before deleting it")
            hidden = [run_id]
            if run.kind == "sweep":  # a sweep goes with its children (all ended once the sweep has)
                hidden += [child.id for child in repository.children_of(session, run_id)]
            for hiding in hidden:
                repository.soft_delete_run(session, hiding)
        return hidden

    # -- the loop ----------------------------------------------------------------------------
    def tick(self) -> None:
        with self._lock:
            self._reap()
            self._escalate_cancels()
            self._check_heartbeats()
            self._start_queued()
            self._settle_sweeps()

    def _reap(self) -> None:
        for run_id in self.executor.tracked():
            code = self.executor.poll(run_id)
            if code is None:
                continue
            why = self.executor.describe(run_id, code)
            self.executor.forget(run_id)
            cancelled = self._cancel_deadlines.pop(run_id, None) is not None
            with self.factory.begin() as session:
                run = repository.get_run(session, run_id)
                if run is not None and run.status in ACTIVE_STATUSES:
                    if cancelled:
                        repository.finish_run(session, run_id, "cancelled", exit_code=code)
                    else:
                        repository.finish_run(
                            session,
                            run_id,
                            "failed",
                            error=why,
                            exit_code=code,
                        )

    def _escalate_cancels(self) -> None:
        now = time.monotonic()
        for run_id, deadline in list(self._cancel_deadlines.items()):
            if now >= deadline:
                self.executor.kill(run_id)

    def _check_heartbeats(self) -> None:
        limit = utcnow() - timedelta(seconds=self.settings.heartbeat_timeout_s)
        active = set(self.executor.active())
        with self.factory.begin() as session:
            for run in repository.runs_with_status(session, "running"):
                if run.id in active and run.heartbeat_at is not None and run.heartbeat_at < limit:
                    self.executor.kill(run.id)
                    repository.finish_run(
                        session,
                        run.id,
                        "failed",
                        error=f"no heartbeat for {self.settings.heartbeat_timeout_s:g} s",
                    )

    def _start_queued(self) -> None:
        if not self.settings.run_jobs:
            return
        room = self.executor.capacity() - len(self.executor.active())
        if room <= 0:
            return
        with self.factory.begin() as session:
            queued = repository.runs_with_status(session, "queued", limit=room, parent_id=self.only_parent)
            for run in queued:
                handle = self.executor.submit(run.id)
                repository.mark_running(session, run.id, handle, alive=False)  # its worker beats

    def _settle_sweeps(self) -> None:
        with self.factory.begin() as session:
            for sweep in repository.running_sweeps(session):
                if self.only_parent is not None and sweep.id != self.only_parent:
                    continue
                settled = settled_status([c.status for c in repository.children_of(session, sweep.id)])
                if settled is not None:
                    repository.finish_run(session, sweep.id, settled[0], error=settled[1])

    # -- background thread -------------------------------------------------------------------
    def start(self) -> None:
        self._stopping.clear()
        self._thread = threading.Thread(target=self._loop, name="lcn-jobs", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
        self.executor.close()

    def _loop(self) -> None:
        while not self._stopping.is_set():
            try:
                self.tick()
            except Exception:  # a registry or cluster hiccup: logged, and the next tick tries again
                log.exception("the job runner's tick failed; retrying in %.1f s", self.poll_interval)
            self._stopping.wait(self.poll_interval)

    def wait_for(self, run_id: int, statuses: tuple[str, ...], timeout: float = 120.0) -> str:
        """Tick (if no thread runs) until ``run_id`` reaches one of ``statuses``; returns it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._thread is None:
                self.tick()
            with self.factory.begin() as session:
                status = repository.get_run(session, run_id).status
            if status in statuses:
                return status
            time.sleep(self.poll_interval)
        raise TimeoutError(f"run {run_id} did not reach {statuses} within {timeout} s (now {status})")
