"""The server-sent-events stream of a run: its status, then every new episode as it is recorded.

The registry is polled (a short query per interval), so the stream works the
same whether the worker writes to SQLite or PostgreSQL, and however many servers read it.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from typing import Any

import orjson
from fastapi import Request
from sqlalchemy.orm import Session, sessionmaker

from app.api.cache import RunAnswerCache
from app.api.errors import NotFound
from app.api.views import episode_out
from app.db import repository
from app.db.statuses import FINISHED_STATUSES

POLL_SECONDS = 0.25
PING_SECONDS = 15.0
BATCH = 500


def format_event(kind: str, data: dict[str, Any], event_id: int | None = None) -> str:
    head = f"id: {event_id}\n" if event_id is not None else ""
    return f"{head}event: {kind}\ndata: {orjson.dumps(data, default=str).decode()}\n\n"


def _visible(factory: sessionmaker[Session], run_id: int) -> None:
    with factory.begin() as session:
        run = repository.get_run(session, run_id)
        if run is None or run.deleted_at is not None:
            raise NotFound(f"no run {run_id}")


async def check_visible(factory: sessionmaker[Session], run_id: int) -> None:
    _visible(factory, run_id)


def _poll(factory: sessionmaker[Session], run_id: int, cursor: int) -> tuple[dict[str, Any], list[dict]]:
    """The run's status, then episodes from ``cursor`` on. Status first: a worker commits its last
    episodes before it ends the run, so a finished status means the episodes read next are all."""
    with factory.begin() as session:
        run = repository.get_run(session, run_id)
        status = {"run_id": run_id, "status": run.status, "error": run.error, "exit_code": run.exit_code}
        rows = [episode_out(r) for r in repository.episode_rows(session, run_id, cursor, cursor + BATCH)]
    return status, rows


async def stream(
    request: Request, factory: sessionmaker[Session], cache: RunAnswerCache, run_id: int, cursor: int
) -> AsyncIterator[str]:
    yield "retry: 2000\n\n"
    last_status: dict[str, Any] | None = None
    last_sent = time.monotonic()
    while not await request.is_disconnected():
        status, rows = _poll(factory, run_id, cursor)  # in the loop: see app.api.deps
        if status != last_status:
            if last_status is not None:  # a cached answer from before the change is stale now
                cache.forget(run_id)
            last_status = status
            yield format_event("status", {**status, "episodes": cursor}, cursor)
        for row in rows:
            cursor = row["index"] + 1
            yield format_event("episode", row, cursor)
        if rows:
            last_sent = time.monotonic()
        if status["status"] in FINISHED_STATUSES and len(rows) < BATCH:
            yield format_event("end", {**status, "episodes": cursor}, cursor)
            return
        if len(rows) < BATCH:
            if time.monotonic() - last_sent > PING_SECONDS:
                yield ": ping\n\n"
                last_sent = time.monotonic()
            await asyncio.sleep(POLL_SECONDS)
