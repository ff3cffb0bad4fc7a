"""Shared fixtures: registry engines on SQLite and on the real PostgreSQL server."""

from __future__ import annotations

import os
import uuid

import pytest
from sqlalchemy import create_engine, text

from app.db.engine import make_engine

# Job workers run at the dashboard's priority here: a lab machine's workers yield to the dashboard
# (LCN_WORKER_NICE, default 10), but beside other work at normal priority (a shared CI machine)
# a niced worker gets a twentieth of a core, and the suite would test the machine's load, not
# the code. Set before any Settings is read; the servers the tests start inherit it.
os.environ.setdefault("LCN_WORKER_NICE", "0")


POSTGRES_URL = os.environ.get("LCN_TEST_POSTGRES_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test")


def _postgres_reason() -> str | None:
    """None when the server answers, else why not."""
    try:
        engine = create_engine(POSTGRES_URL, connect_args={"connect_timeout": 3})
        with engine.connect() as connection:
            connection.execute(text("SELECT 1"))
        engine.dispose()
    except Exception as error:  # any failure to connect means: no server to test against
        return (
            f"no PostgreSQL reachable at {POSTGRES_URL}: {type(error).__name__}: {str(error).splitlines()[0]}"
        )
    return None


POSTGRES_UNAVAILABLE = _postgres_reason()


@pytest.fixture(params=["sqlite", "postgresql"])
def database_url(request, tmp_path):
    """A fresh, empty database per test, as a URL any process can open: a SQLite file, or a
    private schema on the PostgreSQL server (selected through the connection's search_path)."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'registry.sqlite3'}"
        return
    if POSTGRES_UNAVAILABLE:
        if os.environ.get("LCN_REQUIRE_POSTGRES") == "1":
            pytest.fail(POSTGRES_UNAVAILABLE + " (LCN_REQUIRE_POSTGRES=1)")
        pytest.skip(POSTGRES_UNAVAILABLE)
    schema = f"t_{uuid.uuid4().hex[:12]}"
    admin = create_engine(POSTGRES_URL)
    with admin.begin() as connection:
        connection.execute(text(f'CREATE SCHEMA "{schema}"'))
    yield f"{POSTGRES_URL}?options=-csearch_path%3D{schema}"
    with admin.begin() as connection:
        connection.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
    admin.dispose()


@pytest.fixture
def engine(database_url):
    engine = make_engine(database_url)
    yield engine
    engine.dispose()


def pytest_unconfigure(config):
    """The session is over: each worker's exit need not walk every object the tests made in its
    last garbage collections (seconds a process, at the very end of the suite's wall time)."""
    import gc

    gc.freeze()
