"""Liveness (no token needed) and the version."""

from __future__ import annotations

import platform

from fastapi import APIRouter

import lcn_core
from app.api.errors import responses
from app.api.schemas.service import VersionOut
from app.db.repository import git_commit
from lcn_core.sim import ENV_ID

router = APIRouter(tags=["service"])


@router.get("/health")
async def health() -> dict[str, str]:
    """The service answers and knows its simulator (open to all: monitoring needs no token)."""
    return {"status": "ok", "version": lcn_core.__version__, "simulator": ENV_ID}


@router.get("/version", response_model=VersionOut, responses=responses(401))
async def version() -> VersionOut:
    import torch

    return VersionOut(
        version=lcn_core.__version__,
        git_commit=git_commit(),
        simulator=ENV_ID,
        python=platform.python_version(),
        torch=torch.__version__,
    )
