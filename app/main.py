"""The FastAPI application factory."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from sqlalchemy.orm import Session, sessionmaker

import lcn_core
from app.api import (
    analyses,
    curricula,
    estimates,
    evaluations,
    health,
    identifications,
    jobs,
    missions,
    policies,
    rig,
    runs,
    session,
    sweeps,
    viz_relay,
)
from app.api.cache import RunAnswerCache
from app.api.errors import install_error_handlers
from app.api.security import AccessGuard, Credentials, SecurityHeaders, load_or_create_token
from app.config import Settings
from app.db import repository
from app.db.session import open_registry
from app.jobs.runner import JobRunner
from app.rig_factory import open_rig
from app.rig_service import RigService
from app.upload_inspector import UploadInspector
from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigError

if TYPE_CHECKING:
    from app.viz.service import DashboardViz

FRONTEND_DIR = Path(__file__).resolve().parent.parent / "frontend_static"
log = logging.getLogger("lcn.app")

DESCRIPTION = """Control software for light-driven liquid-crystal-network micro-robots.

Every endpoint but `/health` and the login page needs the access token (`lcn serve` prints it):
`Authorization: Bearer TOKEN`, or the session cookie `POST /api/session` sets, with the
`X-CSRF-Token` header on changes. Errors share one format: `status`, `error`, `message`, `fields`.
"""


def open_rig_service(
    settings: Settings, factory: sessionmaker[Session]
) -> tuple[RigService | None, str | None]:
    """The rig service, or None and why (the server still starts: runs and data stay reachable)."""
    try:
        rig = open_rig(settings)
    except (RigError, ConfigError, OSError) as error:
        log.error("the rig could not be opened: %s", error)
        return None, f"the rig could not be opened: {error}"
    if rig is None:
        return None, "no rig is configured (LCN_RIG=none)"
    return RigService(rig, factory, lease_s=settings.rig_lease_s), None


async def start_viz(
    app: FastAPI, settings: Settings, factory: sessionmaker[Session]
) -> tuple[DashboardViz | None, str | None]:
    """The viser scene, or None and why (the API works without it)."""
    if not settings.viser:
        return None, "it is switched off (LCN_VISER=false)"
    from app.viz.guarded_server import UnguardedViser
    from app.viz.service import DashboardViz

    try:
        viz = DashboardViz(factory, lambda: app.state.rig, app.state.jobs.submit_training)
        return await asyncio.to_thread(viz.start), None
    except (OSError, UnguardedViser) as error:
        log.error("the viser scene could not start: %s", error)
        return None, f"it could not start: {error}"


async def warm_inspector(inspector: UploadInspector, timeout_s: float = 60.0) -> None:
    """Answer only once the upload inspector has imported what it needs, so the first upload is
    read as fast as the next (its spawn and imports took seconds on a busy machine)."""
    assert inspector.warmed is not None
    try:
        await asyncio.wait_for(asyncio.wrap_future(inspector.warmed), timeout_s)
    except Exception as error:  # uploads still work: the pool starts again on the next one
        log.warning("the upload inspector did not start: %r", error)


def create_app(settings: Settings | None = None) -> FastAPI:
    """The dashboard service for ``settings`` (defaults from ``LCN_*`` variables)."""
    settings = settings or Settings()
    credentials = Credentials(load_or_create_token(settings))

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        settings.make_data_dir()
        if removed := analyses.remove_unfinished_uploads(settings):
            log.warning("removed uploads a stopped server left unfinished: %s", removed)
        engine, factory = open_registry(settings)
        with factory.begin() as db:
            interrupted = repository.mark_interrupted(db)
        if interrupted:
            log.warning("runs left running by a stopped server are now interrupted: %s", interrupted)
        app.state.factory = factory
        app.state.jobs = JobRunner(settings, factory)
        app.state.inspector.start()  # its process imports while the rest starts
        app.state.jobs.start()
        app.state.rig, app.state.rig_error = open_rig_service(settings, factory)
        if app.state.rig is not None:  # closed loops run on the rig service's thread, not a worker
            app.state.jobs.run_elsewhere("deploy", app.state.rig.cancel_deploy)
        app.state.viz, app.state.viz_error = await start_viz(app, settings, factory)
        await warm_inspector(app.state.inspector)
        yield
        if app.state.rig is not None:  # the rig first: laser off and axes stopped before the rest
            await asyncio.to_thread(app.state.rig.close)
        if app.state.viz is not None:
            await asyncio.to_thread(app.state.viz.stop)
        await asyncio.to_thread(app.state.jobs.stop)
        app.state.inspector.close()
        engine.dispose()

    app = FastAPI(
        title="lcn-lab",
        version=lcn_core.__version__,
        description=DESCRIPTION,
        lifespan=lifespan,
        docs_url=None,  # served below from the vendored Swagger UI, not a CDN
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.credentials = credentials
    app.state.run_cache = RunAnswerCache()
    app.state.inspector = UploadInspector()
    app.state.rig, app.state.rig_error = None, "the rig is not started yet"
    app.state.viz, app.state.viz_error = None, "it is not started yet"
    install_error_handlers(app)
    for module in (
        health,
        session,
        runs,
        sweeps,
        jobs,
        curricula,
        evaluations,
        identifications,
        estimates,
        missions,
        policies,
        rig,
        analyses,
        viz_relay,
    ):
        app.include_router(module.router)
    app.mount("/static", StaticFiles(directory=FRONTEND_DIR), name="static")

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(FRONTEND_DIR / "index.html", headers={"Cache-Control": "no-cache"})

    @app.get("/docs", include_in_schema=False)
    def docs() -> FileResponse:
        return FileResponse(FRONTEND_DIR / "docs.html", headers={"Cache-Control": "no-cache"})

    app.add_middleware(AccessGuard, credentials=credentials, allowed_hosts=settings.host_allow_list())
    app.add_middleware(SecurityHeaders)  # outermost: every answer has them, refusals included
    return app
