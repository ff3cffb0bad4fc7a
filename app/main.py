"""The FastAPI application factory."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse

import lcn_core
from app.config import Settings
from app.db import repository
from app.db.engine import session_scope
from app.db.session import open_registry
from app.jobs.runner import JobRunner
from lcn_core.sim import ENV_ID

FRONTEND_DIR = Path(__file__).resolve().parent.parent / "frontend_static"
log = logging.getLogger("lcn.app")


def create_app(settings: Settings | None = None) -> FastAPI:
    """The dashboard service for ``settings`` (defaults from ``LCN_*`` variables)."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        engine, factory = open_registry(settings)
        with session_scope(factory) as session:
            interrupted = repository.mark_interrupted(session)
        if interrupted:
            log.warning("runs left running by a stopped server are now interrupted: %s", interrupted)
        app.state.registry = factory
        app.state.jobs = JobRunner(settings, factory)
        app.state.jobs.start()
        yield
        app.state.jobs.stop()
        engine.dispose()

    app = FastAPI(title="lcn-lab", version=lcn_core.__version__, lifespan=lifespan)
    app.state.settings = settings

    @app.get("/health")
    def health() -> dict[str, str]:
        """Liveness: the service answers and knows its simulator."""
        return {"status": "ok", "version": lcn_core.__version__, "simulator": ENV_ID}

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(FRONTEND_DIR / "index.html")

    return app
