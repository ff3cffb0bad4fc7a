"""Executors start, poll and stop job processes; the local one runs them on this machine."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path
from typing import Protocol

from app.config import Settings

REPO = Path(__file__).resolve().parents[2]


class Executor(Protocol):
    def submit(self, run_id: int) -> str: ...

    def poll(self, run_id: int) -> int | None: ...

    def terminate(self, run_id: int) -> None: ...

    def kill(self, run_id: int) -> None: ...

    def active(self) -> list[int]: ...

    def tracked(self) -> list[int]: ...

    def forget(self, run_id: int) -> None: ...


class LocalExecutor:
    """One ``python -m app.jobs.worker RUN_ID`` subprocess per job, its output in ``worker.log``
    beside the run's files."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.processes: dict[int, subprocess.Popen] = {}

    def submit(self, run_id: int) -> str:
        folder = self.settings.data_dir / "runs" / f"run-{run_id}"
        folder.mkdir(parents=True, exist_ok=True)
        env = {
            **os.environ,
            "LCN_DATA_DIR": str(self.settings.data_dir.resolve()),
            "LCN_DATABASE_URL": self.settings.resolved_database_url(),
            "LCN_WORKER_NICE": str(self.settings.worker_nice),
        }
        with (folder / "worker.log").open("ab") as log:
            process = subprocess.Popen(
                [sys.executable, "-m", "app.jobs.worker", str(run_id)],
                cwd=REPO,
                env=env,
                stdout=log,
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
