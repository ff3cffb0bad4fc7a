"""A training callback that writes episode metrics into the registry in batches."""

from __future__ import annotations

import time
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app.db import repository
from lcn_core.rl.trainer import Callback, EpisodeRecord, Trainer


class RegistryRecorder(Callback):
    """Buffers episode records and writes them, with a heartbeat, every ``flush_every`` episodes
    or ``flush_seconds`` seconds, and at the end of every stage: one short transaction per batch,
    so recording costs little and a killed process loses at most one batch."""

    def __init__(
        self,
        factory: sessionmaker[Session],
        run_id: int,
        flush_every: int = 500,
        flush_seconds: float = 2.0,
        heartbeat_seconds: float | None = None,
    ) -> None:
        """``heartbeat_seconds``: also beat (and flush) from step hooks when no episode ends."""
        self.factory = factory
        self.run_id = run_id
        self.flush_every = flush_every
        self.flush_seconds = flush_seconds
        self.pending: list[dict[str, Any]] = []
        self._last_flush = time.monotonic()
        self.flushed = 0
        self.heartbeat_seconds = heartbeat_seconds

    def on_episode(self, trainer: Trainer, record: EpisodeRecord) -> bool | None:
        self.pending.append(record.to_dict())
        if len(self.pending) >= self.flush_every or time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()
        return None

    def on_step(self, trainer: Trainer) -> bool | None:
        if (
            self.heartbeat_seconds is not None
            and time.monotonic() - self._last_flush >= self.heartbeat_seconds
        ):
            self.flush()
        return None

    def on_end(self, trainer: Trainer, reason: str) -> None:
        self.flush()

    def flush(self) -> None:
        with self.factory.begin() as session:
            self.flushed += repository.add_episodes(session, self.run_id, self.pending)
            repository.heartbeat(session, self.run_id)
        self.pending = []
        self._last_flush = time.monotonic()
