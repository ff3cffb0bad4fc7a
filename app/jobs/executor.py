"""Executors start, poll and stop jobs; the local one runs them as processes on this machine,
the Ray one (:mod:`app.jobs.ray_executor`) as tasks on a Ray cluster. Both run the same worker
code (:func:`app.jobs.worker.run_job`), so progress, heartbeats and failures read the same."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
from typing import Protocol

from app.config import Settings
from app.jobs.launch_client import REPO, LaunchedWorker, Launcher

log = logging.getLogger("lcn.jobs")


class Executor(Protocol):
    def submit(self, run_id: int) -> str: ...

    def poll(self, run_id: int) -> int | None: ...

    def terminate(self, run_id: int) -> None: ...

    def kill(self, run_id: int) -> None: ...

    def active(self) -> list[int]: ...

    def tracked(self) -> list[int]: ...

    def forget(self, run_id: int) -> None: ...

    def capacity(self) -> int: ...

    def describe(self, run_id: int, code: int) -> str: ...

    def close(self) -> None: ...


def describe_exit(code: int) -> str:
    return f"killed by signal {-code}" if code < 0 else f"exited with code {code}"


class LocalExecutor:
    """One worker process per job, its output in ``worker.log`` beside the run's files: forked
    from the launcher (app/jobs/launcher.py, a process that has imported the worker once), or,
    where the launcher cannot run (no ``fork``), ``python -m app.jobs.worker RUN_ID``."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.processes: dict[int, subprocess.Popen | LaunchedWorker] = {}
        self.launcher = Launcher.shared() if hasattr(os, "fork") else None

    def submit(self, run_id: int) -> str:
        folder = self.settings.run_dir(run_id)
        folder.mkdir(parents=True, exist_ok=True)
        env = {
            **os.environ,
            "LCN_DATA_DIR": str(self.settings.data_dir.resolve()),
            "LCN_DATABASE_URL": self.settings.resolved_database_url(),
            "LCN_WORKER_NICE": str(self.settings.worker_nice),
        }
        worker_log = folder / "worker.log"
        process: subprocess.Popen | LaunchedWorker | None = None
        if self.launcher is not None:
            try:
                process = self.launcher.start(run_id, worker_log, env, REPO)
            except (OSError, RuntimeError) as error:
                log.warning("the job launcher failed (%s): run %d starts as its own process", error, run_id)
        if process is None:
            with worker_log.open("ab") as out:
                process = subprocess.Popen(
                    [sys.executable, "-m", "app.jobs.worker", str(run_id)],
                    cwd=REPO,
                    env=env,
                    stdout=out,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                )
        self.processes[run_id] = process
        return f"local:pid:{process.pid}"

    def poll(self, run_id: int) -> int | None:
        process = self.processes.get(run_id)
        return None if process is None else process.poll()

    def terminate(self, run_id: int) -> None:
        self._signal(run_id, signal.SIGTERM)

    def kill(self, run_id: int) -> None:
        self._signal(run_id, signal.SIGKILL)

    def _signal(self, run_id: int, sig: int) -> None:
        process = self.processes.get(run_id)
        if process is not None and process.poll() is None:
            process.send_signal(sig)

    def active(self) -> list[int]:
        return [run_id for run_id, process in self.processes.items() if process.poll() is None]

    def tracked(self) -> list[int]:
        """Every job started here and not yet forgotten, running or exited."""
        return list(self.processes)

    def forget(self, run_id: int) -> None:
        self.processes.pop(run_id, None)

    def capacity(self) -> int:
        return self.settings.max_parallel_jobs

    def describe(self, run_id: int, code: int) -> str:
        return f"the worker {describe_exit(code)}"

    def close(self) -> None:
        """Workers outlive the server on purpose: they see it gone, checkpoint and stop (the
        launcher, shared by the process's executors, exits with the process: its pipe closes)."""
