"""The local executor's side of the launcher (app/jobs/launcher.py): one launcher per server
process, shared by its executors, started at the first job and kept until the process ends (its
pipe then closes and the launcher exits, leaving the workers to see their parent gone).

A forked worker is a :class:`LaunchedWorker`: a pid, its exit code as the launcher reaped it,
and signals sent by pid, so the executor treats it as it treats a ``Popen``.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import threading
from pathlib import Path
from typing import ClassVar

REPO = Path(__file__).resolve().parents[2]
READY_TIMEOUT_S = 300.0  # the launcher's imports, on a starved machine
LOST_EXIT_CODE = 1  # a worker whose launcher died before it: gone, with no code to read


class LaunchedWorker:
    def __init__(self, pid: int, launcher: Launcher) -> None:
        self.pid = pid
        self._launcher = launcher

    def poll(self) -> int | None:
        return self._launcher.exit_code(self.pid)

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            with contextlib.suppress(ProcessLookupError):  # it ended between the two
                os.kill(self.pid, sig)


class Launcher:
    _shared: ClassVar[Launcher | None] = None
    _shared_lock: ClassVar[threading.Lock] = threading.Lock()

    @classmethod
    def shared(cls) -> Launcher:
        with cls._shared_lock:
            if cls._shared is None:
                cls._shared = cls()
            return cls._shared

    def __init__(self) -> None:
        self._process: subprocess.Popen | None = None
        self._codes: dict[int, int] = {}
        self._pids: dict[int, int] = {}  # run id -> the pid its latest start was given
        self._mine: set[int] = set()  # pids the running launcher forked
        self._lost: set[int] = set()  # pids of a launcher that died before them
        self._changed = threading.Condition()
        self._starting = threading.Lock()

    def start(self, run_id: int, log: Path, env: dict[str, str], cwd: Path) -> LaunchedWorker:
        """Fork a worker for ``run_id``; its pid once the launcher has forked it."""
        with self._starting:
            process = self.start_process()
            with self._changed:
                self._pids.pop(run_id, None)
            request = {"run": run_id, "log": str(log), "env": env, "cwd": str(cwd)}
            process.stdin.write((json.dumps(request) + "\n").encode())
            process.stdin.flush()
            with self._changed:
                if not self._changed.wait_for(lambda: run_id in self._pids, timeout=READY_TIMEOUT_S):
                    raise RuntimeError(f"the job launcher did not start run {run_id}")
                return LaunchedWorker(self._pids[run_id], self)

    def exit_code(self, pid: int) -> int | None:
        with self._changed:
            if pid in self._codes:
                return self._codes[pid]
            if pid not in self._lost:
                return None
        try:
            os.kill(pid, 0)  # an orphan of a dead launcher: alive until it is not
            return None
        except ProcessLookupError:
            return LOST_EXIT_CODE

    def start_process(self) -> subprocess.Popen:
        """The launcher's process, started (and its imports done) if it is not running."""
        if self._process is not None and self._process.poll() is None:
            return self._process
        with self._changed:
            self._lost |= self._mine - set(self._codes)
            self._mine = set()
        process = subprocess.Popen(
            [sys.executable, "-m", "app.jobs.launcher"],
            cwd=REPO,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )
        ready = threading.Event()
        threading.Thread(target=self._read, args=(process, ready), name="lcn-launcher", daemon=True).start()
        if not ready.wait(READY_TIMEOUT_S):
            process.kill()
            raise RuntimeError("the job launcher did not start")
        self._process = process
        return process

    def _read(self, process: subprocess.Popen, ready: threading.Event) -> None:
        for line in process.stdout:
            message = json.loads(line)
            with self._changed:
                if "ready" in message:
                    ready.set()
                elif "run" in message:
                    self._pids[message["run"]] = message["pid"]
                    self._mine.add(message["pid"])
                else:
                    self._codes[message["pid"]] = message["code"]
                self._changed.notify_all()
        with self._changed:  # the launcher is gone: its workers still running end as orphans
            self._lost |= self._mine - set(self._codes)
            self._changed.notify_all()
