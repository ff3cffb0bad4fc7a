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


def _routes(kind: str, listed: str) -> None:
    """The three routes of one kind of file: its list (``listed``: what the list's docs say),
    one file's metadata, and its download (operation ids as they were: list_policies, ...)."""
    plural = PLURAL[kind]

    async def listing(session: Registry, run_id: RunFilter = None) -> list[ArtifactOut]:
        return _list(session, kind, run_id)

    async def one(artifact_id: ArtifactId, session: Registry) -> ArtifactOut:
        return artifact_out(_artifact(session, kind, artifact_id))

    async def download(artifact_id: ArtifactId, session: Registry, settings: AppSettings) -> FileResponse:
        return _download(session, settings, kind, artifact_id)

    router.add_api_route(
        f"/api/{plural}", listing, response_model=list[ArtifactOut], name=f"list_{plural}", description=listed
    )
    router.add_api_route(
        f"/api/{plural}/{{artifact_id}}",
        one,
        response_model=ArtifactOut,
        responses=responses(404),
        name=f"get_{kind}",
    )
    router.add_api_route(
        f"/api/{plural}/{{artifact_id}}/download",
        download,
        response_class=FileResponse,
        responses=DOWNLOAD,
        name=f"download_{kind}",
    )


_routes("policy", "Policy files (final, best, saved) of every run, newest first.")
_routes("checkpoint", "Training checkpoints (what ``resume`` continues from), newest first.")
