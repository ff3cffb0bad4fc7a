"""A worker's heartbeat, beaten from a thread of its own whatever the job is doing (a long final
evaluation, a bending analysis, a replay recording), and the watch for the server going away.

The runner fails a run whose heartbeat is older than ``heartbeat_timeout_s``; beating from the
job's own loop left long stretches without one. A worker whose parent (the server that started
it) is gone is orphaned: ``on_orphaned`` runs once (training stops at its next step with a
checkpoint), and a worker still alive ``orphan_grace_s`` later exits all the same, leaving the run
for the next server start to mark ``interrupted``.
"""

from __future__ import annotations

import logging
import os
import threading
from collections.abc import Callable

from sqlalchemy.orm import Session, sessionmaker

from app.db import repository

BEAT_EVERY_S = 1.0
ORPHAN_GRACE_S = 30.0
ORPHAN_EXIT_CODE = 3
log = logging.getLogger("lcn.worker")


class WorkerHeartbeat:
    def __init__(
        self,
        factory: sessionmaker[Session],
        run_id: int,
        watch_parent: bool,
        on_orphaned: Callable[[], None] = lambda: None,
        orphan_grace_s: float = ORPHAN_GRACE_S,
    ) -> None:
        self.factory, self.run_id = factory, run_id
        self.parent = os.getppid() if watch_parent else None
        self.on_orphaned = on_orphaned
        self.orphan_grace_s = orphan_grace_s
        self.orphaned = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"heartbeat-{run_id}", daemon=True)

    def __enter__(self) -> WorkerHeartbeat:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        orphaned_at = None
        while not self._stop.wait(BEAT_EVERY_S):
            if self.parent is not None and os.getppid() != self.parent:
                if not self.orphaned:
                    self.orphaned, orphaned_at = True, 0.0
                    log.warning("run %s: the server that started this worker is gone; stopping", self.run_id)
                    self.on_orphaned()
                orphaned_at += BEAT_EVERY_S
                if orphaned_at >= self.orphan_grace_s:
                    os._exit(ORPHAN_EXIT_CODE)
                continue  # no beats for a server that is not there
            try:
                with self.factory.begin() as session:
                    repository.heartbeat(session, self.run_id)
            except Exception:  # a registry hiccup: the next beat tries again
                log.exception("run %s: heartbeat failed", self.run_id)
