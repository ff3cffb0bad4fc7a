"""A fork server for the local executor's workers: one process that has imported the worker's
code (torch, SQLAlchemy, the trainer) once, and forks a worker per job from itself.

Why: a worker started as ``python -m app.jobs.worker`` spends its first seconds importing (about
5 s of CPU on the reference machine, torch's compiler stack alone 1.7 s, which ``torch.optim``
loads at its first step); a fork of this process starts the job at once. The worker then runs as
before: its output in ``worker.log``, its environment the executor's, its parent this process,
which exits when the server's end of its pipe closes, so a worker still sees the server gone
(its parent changes) and stops (app/jobs/heartbeat.py).

The protocol is JSON lines. In, on stdin: ``{"run": ID, "log": PATH, "env": {...}, "cwd": DIR}``.
Out, on stdout: ``{"run": ID, "pid": PID}`` once forked, and ``{"pid": PID, "code": CODE}`` when a
worker ends (``CODE`` as ``Popen.returncode``: negative for a signal). The loop is one thread, so
forking it is safe; ``python -m app.jobs.launcher`` starts it.
"""

from __future__ import annotations

import json
import os
import select
import signal
import sys
import traceback
from typing import Any

REAP_EVERY_S = 0.05


def preload() -> None:
    """Import what every worker needs, and torch's compiler stack that ``torch.optim`` imports
    at a training's first step; and step the simulator once, so that its compiled loops (numba,
    from their on-disk cache) are loaded here, not in each worker: a small training's worker
    spent 2 of its 4 CPU-seconds loading them and tensorboardX."""
    import numpy as np
    import tensorboardX  # noqa: F401  (each training run writes its curves)
    import torch._dynamo  # noqa: F401

    import app.jobs.worker  # noqa: F401  (the trainer, torch, the registry)
    from lcn_core.sim.vector_env import SwimmerVectorEnv

    swimmers = SwimmerVectorEnv(num_envs=2)
    swimmers.reset(seed=0)
    swimmers.step(np.zeros(2, dtype=np.int64))


def _child(request: dict[str, Any]) -> None:
    """In the forked worker: its log as stdout and stderr, its environment, its job; never returns."""
    code = 1
    try:  # fd 1, the launcher's pipe, becomes the log: sys.stdout writes there (it holds nothing)
        log = os.open(request["log"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        null = os.open(os.devnull, os.O_RDONLY)
        os.dup2(null, 0)
        os.dup2(log, 1)
        os.dup2(log, 2)
        os.close(log)
        os.close(null)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        os.environ.clear()
        os.environ.update(request["env"])
        os.chdir(request["cwd"])
        from app.jobs.worker import main

        code = main([str(request["run"])])
    except SystemExit as exit_:
        code = exit_.code if isinstance(exit_.code, int) else 1
    except BaseException:
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _send(out: Any, message: dict[str, Any]) -> None:
    out.write(json.dumps(message) + "\n")
    out.flush()


def _reap(out: Any) -> None:
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        _send(out, {"pid": pid, "code": os.waitstatus_to_exitcode(status)})


def serve(requests: Any, out: Any) -> None:
    """Fork a worker for each request until ``requests`` ends (the server is gone)."""
    pending = b""
    fd = requests.fileno()
    while True:
        ready, _, _ = select.select([fd], [], [], REAP_EVERY_S)
        _reap(out)
        if not ready:
            continue
        chunk = os.read(fd, 65536)
        if not chunk:
            return  # the server's end closed: exit, and the workers see their parent gone
        pending += chunk
        while b"\n" in pending:
            line, pending = pending.split(b"\n", 1)
            request = json.loads(line)
            pid = os.fork()
            if pid == 0:
                _child(request)
            _send(out, {"run": request["run"], "pid": pid})


if __name__ == "__main__":
    preload()
    try:
        _send(sys.stdout, {"ready": True})
        serve(sys.stdin, sys.stdout)
    except BrokenPipeError:  # the server is gone while a reply was on its way: exit as at its close
        os._exit(0)  # no flush into the closed pipe on the way out
