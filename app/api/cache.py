"""Answers about runs, kept once computed.

A run that ended as succeeded, failed or cancelled never changes again in the registry (only a
soft delete through this server, which drops its entries), so its detail and episode series are
kept until evicted: a dashboard with many viewers, or a script polling a finished run, costs the
registry nothing. Answers about a live run (queued, running, interrupted) are kept for
``live_ttl_s`` only: many viewers polling a running curriculum's plot cost one registry query
per half second, and the events stream is there for anyone who needs every episode as it comes.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Hashable

FINAL_STATUSES = ("succeeded", "failed", "cancelled")


class RunAnswerCache:
    def __init__(self, max_entries: int = 512, live_ttl_s: float = 0.5) -> None:
        self.max_entries = max_entries
        self.live_ttl_s = live_ttl_s
        self._entries: OrderedDict[tuple[int, Hashable], tuple[float, bytes]] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, run_id: int, key: Hashable) -> bytes | None:
        with self._lock:
            entry = self._entries.get((run_id, key))
            if entry is None:
                return None
            expires, body = entry
            if expires < time.monotonic():
                del self._entries[(run_id, key)]
                return None
            self._entries.move_to_end((run_id, key))
            return body

    def put(self, run_id: int, key: Hashable, status: str, body: bytes) -> None:
        """Keep ``body``: for good if the run, as read in the transaction that built it, had
        ended; for ``live_ttl_s`` otherwise."""
        expires = float("inf") if status in FINAL_STATUSES else time.monotonic() + self.live_ttl_s
        with self._lock:
            self._entries[(run_id, key)] = (expires, body)
            self._entries.move_to_end((run_id, key))
            while len(self._entries) > self.max_entries:
                self._entries.popitem(last=False)

    def forget(self, run_id: int) -> None:
        with self._lock:
            for entry in [e for e in self._entries if e[0] == run_id]:
                del self._entries[entry]
