"""Engines and sessions: SQLite (embedded default, WAL, foreign keys on) or PostgreSQL."""

from __future__ import annotations

from pathlib import Path

from sqlalchemy import Engine, create_engine, event, text
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session, sessionmaker

SQLITE_POOL_SIZE = 40  # AnyIO's default thread-pool size, which runs FastAPI's sync handlers


class RegistryUnavailable(RuntimeError):
    """The database cannot be reached: one clear sentence instead of a driver traceback."""


def make_engine(url: str) -> Engine:
    """An engine for ``url``; for SQLite the folder is created and WAL + foreign keys set."""
    if url.startswith("sqlite"):
        path = url.split("///", 1)[-1]
        if path and path != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        # A pool as large as the server's thread pool: connections are reused, never churned
        # (a new connection costs file locks, and under load SQLite's busy handler sleeps).
        engine = create_engine(url, connect_args={"timeout": 30}, pool_size=SQLITE_POOL_SIZE, max_overflow=8)
        wal_checked = False

        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_connection, _record) -> None:
            nonlocal wal_checked
            cursor = dbapi_connection.cursor()
            if not wal_checked:  # WAL is a property of the file: set once, it stays
                cursor.execute("PRAGMA journal_mode=WAL")
                wal_checked = True
            cursor.execute("PRAGMA foreign_keys=ON")
            cursor.execute("PRAGMA synchronous=NORMAL")
            cursor.close()

        return engine
    return create_engine(url, pool_pre_ping=True)


def check_connection(engine: Engine) -> None:
    try:
        with engine.connect() as connection:
            connection.execute(text("SELECT 1"))
    except OperationalError as error:
        reason = str(error.orig).strip().splitlines()[0] if error.orig else str(error)
        where = engine.url.render_as_string(hide_password=True)
        raise RegistryUnavailable(f"the registry database at {where} cannot be reached: {reason}") from None


def session_factory(engine: Engine) -> sessionmaker[Session]:
    """Sessions on ``engine``; ``factory.begin()`` is a transaction (committed on success, rolled
    back on any error, closed), the way every part of the service talks to the registry."""
    return sessionmaker(engine, expire_on_commit=False)
