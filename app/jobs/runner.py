"""The job runner: a FIFO queue persisted in the registry, at most ``max_parallel_jobs`` at once.

Queued runs start in the order they were submitted. Each tick the runner reaps finished workers
(a worker that exited without ending its run is marked ``failed`` with its exit code), fails
workers whose heartbeat went silent, escalates cancels from SIGTERM to SIGKILL after the grace
period, and starts queued runs while there is room.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Sequence
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings
from app.db import repository
from app.db.engine import session_scope
from app.db.models import Run, utcnow
from app.jobs.executor import Executor, LocalExecutor
from app.jobs.spec import training_job, validate_job
from lcn_core.errors import ConfigError

RESUMABLE = ("failed", "cancelled", "interrupted")


def describe_exit(code: int) -> str:
    return f"killed by signal {-code}" if code < 0 else f"exited with code {code}"


class JobRunner:
    def __init__(
        self,
        settings: Settings,
        factory: sessionmaker[Session],
        executor: Executor | None = None,
        poll_interval: float = 0.5,
    ) -> None:
        self.settings = settings
        self.factory = factory
        self.executor = executor or LocalExecutor(settings)
        self.poll_interval = poll_interval
        self._cancel_deadlines: dict[int, float] = {}
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()

    def session(self):
        """A registry transaction (committed when the block ends)."""
        return session_scope(self.factory)

    # -- requests ----------------------------------------------------------------------------
    def submit(
        self, config: dict[str, Any], name: str | None = None, tags: Sequence[str] = (), **links: Any
    ) -> int:
        """Validate a training or an evaluation job and queue it; a bad config raises
        ConfigError and queues nothing."""
        kind, job = validate_job(config)
        if name is None:
            if kind == "train":
                name = training_job(job)[1].name
            elif kind == "analysis":
                name = f"bend {Path(job['source']).name}"
            else:
                name = f"evaluate {job['policy']}"
        with session_scope(self.factory) as session:
            return repository.create_run(session, kind, name, job, tags=tags, status="queued", **links).id

    def submit_training(
        self, config: dict[str, Any], name: str | None = None, tags: Sequence[str] = (), **links: Any
    ) -> int:
        return self.submit({**config, "job": "train"}, name, tags, **links)

    def cancel(self, run_id: int) -> str:
        """Queued: cancelled at once. Running: SIGTERM now, SIGKILL after the grace period."""
        with self._lock, session_scope(self.factory) as session:
            run = repository.get_run(session, run_id)
            if run is None:
                raise ConfigError("run_id", f"no run {run_id}")
            if run.status == "queued":
                repository.finish_run(session, run_id, "cancelled")
                return "cancelled"
            if run.status != "running":
                raise ConfigError("run_id", f"run {run_id} is {run.status}, not queued or running")
        self._cancel_deadlines[run_id] = time.monotonic() + self.settings.cancel_grace_s
        self.executor.terminate(run_id)
        return "cancelling"

    def resume(self, run_id: int) -> int:
        """A new queued run that continues ``run_id`` from its last checkpoint."""
        with session_scope(self.factory) as session:
            run = repository.get_run(session, run_id)
            if run is None or run.kind != "train":
                raise ConfigError("run_id", f"no training run {run_id}")
            if run.status not in RESUMABLE:
                raise ConfigError(
                    "run_id", f"run {run_id} is {run.status}; only {', '.join(RESUMABLE)} runs resume"
                )
            config = dict(run.config)
            name, tags = run.name, list(run.tags)
        checkpoint = self.settings.data_dir / "runs" / f"run-{run_id}" / "checkpoint.pt"
        if not checkpoint.is_file():
            raise ConfigError("run_id", f"run {run_id} left no checkpoint to resume from")
        config["resume_from_run"] = run_id
        return self.submit_training(config, name=f"{name} (resumed)", tags=tags, resumed_from_id=run_id)

    # -- the loop ----------------------------------------------------------------------------
    def tick(self) -> None:
        with self._lock:
            self._reap()
            self._escalate_cancels()
            self._check_heartbeats()
            self._start_queued()

    def _reap(self) -> None:
        for run_id in self.executor.tracked():
            code = self.executor.poll(run_id)
            if code is None:
                continue
            self.executor.forget(run_id)
            cancelled = self._cancel_deadlines.pop(run_id, None) is not None
            with session_scope(self.factory) as session:
                run = repository.get_run(session, run_id)
                if run is not None and run.status in ("queued", "running"):
                    if cancelled:
                        repository.finish_run(session, run_id, "cancelled", exit_code=code)
                    else:
                        repository.finish_run(
                            session,
                            run_id,
                            "failed",
                            error=f"the worker {describe_exit(code)}",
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
        with session_scope(self.factory) as session:
            for run in session.scalars(select(Run).where(Run.status == "running")):
                if run.id in active and run.heartbeat_at is not None and _aware(run.heartbeat_at) < limit:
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
        room = self.settings.max_parallel_jobs - len(self.executor.active())
        if room <= 0:
            return
        with session_scope(self.factory) as session:
            queued = list(
                session.scalars(select(Run).where(Run.status == "queued").order_by(Run.id).limit(room))
            )
            for run in queued:
                handle = self.executor.submit(run.id)
                repository.mark_running(session, run.id, handle)

    # -- background thread -------------------------------------------------------------------
    def start(self) -> None:
        self._stopping.clear()
        self._thread = threading.Thread(target=self._loop, name="lcn-jobs", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stopping.set()
        if self._thread is not None:
            self._thread.join(timeout=10)

    def _loop(self) -> None:
        while not self._stopping.is_set():
            self.tick()
            self._stopping.wait(self.poll_interval)

    def wait_for(self, run_id: int, statuses: tuple[str, ...], timeout: float = 120.0) -> str:
        """Tick (if no thread runs) until ``run_id`` reaches one of ``statuses``; returns it."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._thread is None:
                self.tick()
            with session_scope(self.factory) as session:
                status = repository.get_run(session, run_id).status
            if status in statuses:
                return status
            time.sleep(self.poll_interval)
        raise TimeoutError(f"run {run_id} did not reach {statuses} within {timeout} s (now {status})")


def _aware(moment: datetime) -> datetime:
    """SQLite returns naive datetimes for timezone columns; they are UTC."""
    return moment if moment.tzinfo is not None else moment.replace(tzinfo=UTC)
