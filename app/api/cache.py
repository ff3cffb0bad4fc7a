"""Answers about finished runs, kept once computed.

A run that ended as succeeded, failed or cancelled never changes again in the registry (only a
soft delete through this server, which drops its entries), so its detail and episode series are
served from memory: a dashboard with many viewers, or a script polling a finished run, costs the
registry nothing. Running, queued and interrupted runs are always read afresh (an interrupted
run's orphaned worker may still flush its last episodes).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Hashable

FINAL_STATUSES = ("succeeded", "failed", "cancelled")


class FinishedRunCache:
    def __init__(self, max_entries: int = 512) -> None:
        self.max_entries = max_entries
        self._entries: OrderedDict[tuple[int, Hashable], bytes] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, run_id: int, key: Hashable) -> bytes | None:
        with self._lock:
            body = self._entries.get((run_id, key))
            if body is not None:
                self._entries.move_to_end((run_id, key))
            return body

    def put(self, run_id: int, key: Hashable, status: str, body: bytes) -> None:
        """Keep ``body`` if the run, as read in the transaction that built it, had ended for good."""
        if status not in FINAL_STATUSES:
            return
        with self._lock:
            self._entries[(run_id, key)] = body
            self._entries.move_to_end((run_id, key))
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)

    def forget(self, run_id: int) -> None:
        with self._lock:
            for entry in [e for e in self._entries if e[0] == run_id]:
                del self._entries[entry]
