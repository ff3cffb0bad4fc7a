"""Policies and checkpoints: the files training left, with their metadata, for download."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.responses import FileResponse

from app.api.artifact_files import artifact_path
from app.api.deps import AppSettings, ArtifactId, Registry
from app.api.errors import NotFound, responses
from app.api.schemas.runs import ArtifactOut
from app.api.views import artifact_out
from app.db import repository

router = APIRouter(tags=["policies"], responses=responses(401, 422))
KINDS = {"policies": "policy", "checkpoints": "checkpoint"}
PLURAL = {kind: plural for plural, kind in KINDS.items()}


def _artifact(session, kind: str, artifact_id: int):
    artifact = repository.get_artifact(session, artifact_id)
    if artifact is None or artifact.kind != kind or artifact.run.deleted_at is not None:
        raise NotFound(f"no {kind} {artifact_id} (see GET /api/{PLURAL[kind]})")
    return artifact


def _list(session, kind: str, run_id: int | None) -> list[ArtifactOut]:
    return [artifact_out(a) for a in repository.artifacts(session, kind=kind, run_id=run_id)]


def _download(session, settings: AppSettings, kind: str, artifact_id: int) -> FileResponse:
    artifact = _artifact(session, kind, artifact_id)
    path = artifact_path(settings, artifact)
    if not path.is_file():
        raise NotFound(f"{kind} {artifact_id}'s file {artifact.path} is missing from the data directory")
    filename = f"run-{artifact.run_id}-{artifact.role}.pt"
    return FileResponse(
        path, media_type="application/octet-stream", filename=filename, headers={"X-SHA256": artifact.sha256}
    )


RunFilter = Annotated[int | None, Query(ge=1, le=2**31 - 1, description="Only this run's files.")]
DOWNLOAD = {200: {"content": {"application/octet-stream": {}}, "description": "the file"}, **responses(404)}


@router.get("/api/policies", response_model=list[ArtifactOut])
async def list_policies(session: Registry, run_id: RunFilter = None) -> list[ArtifactOut]:
    """Policy files (final, best, saved) of every run, newest first."""
    return _list(session, "policy", run_id)


@router.get("/api/policies/{artifact_id}", response_model=ArtifactOut, responses=responses(404))
async def get_policy(artifact_id: ArtifactId, session: Registry) -> ArtifactOut:
    return artifact_out(_artifact(session, "policy", artifact_id))


@router.get("/api/policies/{artifact_id}/download", response_class=FileResponse, responses=DOWNLOAD)
async def download_policy(artifact_id: ArtifactId, session: Registry, settings: AppSettings) -> FileResponse:
    return _download(session, settings, "policy", artifact_id)


@router.get("/api/checkpoints", response_model=list[ArtifactOut])
async def list_checkpoints(session: Registry, run_id: RunFilter = None) -> list[ArtifactOut]:
    """Training checkpoints (what ``resume`` continues from), newest first."""
    return _list(session, "checkpoint", run_id)


@router.get("/api/checkpoints/{artifact_id}", response_model=ArtifactOut, responses=responses(404))
async def get_checkpoint(artifact_id: ArtifactId, session: Registry) -> ArtifactOut:
    return artifact_out(_artifact(session, "checkpoint", artifact_id))


@router.get("/api/checkpoints/{artifact_id}/download", response_class=FileResponse, responses=DOWNLOAD)
async def download_checkpoint(
    artifact_id: ArtifactId, session: Registry, settings: AppSettings
) -> FileResponse:
    return _download(session, settings, "checkpoint", artifact_id)
