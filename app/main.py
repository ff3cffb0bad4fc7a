"""The FastAPI application factory."""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse

import lcn_core
from app.config import Settings
from lcn_core.sim import ENV_ID

FRONTEND_DIR = Path(__file__).resolve().parent.parent / "frontend_static"


def create_app(settings: Settings | None = None) -> FastAPI:
    """The dashboard service for ``settings`` (defaults from ``LCN_*`` variables)."""
    settings = settings or Settings()
    app = FastAPI(title="lcn-lab", version=lcn_core.__version__)
    app.state.settings = settings

    @app.get("/health")
    def health() -> dict[str, str]:
        """Liveness: the service answers and knows its simulator."""
        return {"status": "ok", "version": lcn_core.__version__, "simulator": ENV_ID}

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(FRONTEND_DIR / "index.html")

    return app
