"""A sweep run to its end by this process (``lcn sweep``), beside or without a dashboard: a job
runner that starts only this sweep's children, reporting each change of the counts."""

from __future__ import annotations

import time
from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings
from app.db import repository
from app.jobs.runner import JobRunner
from app.jobs.sweep import summarise


def run_sweep_here(
    settings: Settings, factory: sessionmaker[Session], sweep_id: int, report: Callable[[str], None]
) -> str:
    """Run the queued sweep's children until it ends; its final status. Ctrl-C cancels the
    sweep and its running children (waiting for them to stop) and raises KeyboardInterrupt."""
    runner = JobRunner(settings, factory, only_parent=sweep_id)
    started, shown, status = time.monotonic(), None, "running"
    try:
        while status == "running":
            runner.tick()
            with factory.begin() as session:
                sweep = repository.get_run(session, sweep_id)
                status, counts = sweep.status, summarise(session, sweep)["counts"]
            line = ", ".join(f"{n} {state}" for state, n in counts.items() if n)
            if line != shown:
                report(f"[{time.monotonic() - started:7.1f} s] {line}")
                shown = line
            time.sleep(runner.poll_interval)
    except KeyboardInterrupt:
        runner.cancel(sweep_id)
        while runner.executor.active():
            runner.tick()
            time.sleep(runner.poll_interval)
        runner.tick()
        raise
    finally:
        runner.executor.close()
    return status
