"""Bending-strip analyses: upload a video or an angle CSV, look at its first frame to place the
base and the axis, launch the analysis job, read its angles, figures and model fit.

An upload is the request body itself (``Content-Type: application/octet-stream``; the file name
in the query), streamed to ``DATA_DIR/uploads/ID/`` and checked there: a file OpenCV cannot read,
or a CSV without its columns, is a 422 before anything is queued. Uploads are kept: an analysis
run can always be traced back to the exact file it measured.
"""

from __future__ import annotations

import asyncio
import json
import re
import secrets
import shutil
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Query, Request
from fastapi import Path as PathParam
from fastapi.responses import FileResponse

from app.api.deps import AppSettings, Inspector, Registry, RunId, Runner, visible_run
from app.api.errors import Invalid, NotFound, responses
from app.api.schemas.analyses import AnalysisLaunch, AnalysisOut, UploadOut
from app.api.schemas.runs import RunOut
from app.api.views import run_out
from app.config import Settings
from app.db import repository
from app.jobs import analysis
from app.upload_inspector import FIRST_FRAME
from lcn_core.errors import ConfigError

router = APIRouter(prefix="/api/analyses", tags=["analyses"], responses=responses(401, 422))
MAX_UPLOAD_BYTES = 512 * 1024 * 1024
UPLOAD_ID = re.compile(r"^[A-Za-z0-9_-]{8,40}$")
FileName = Annotated[
    str,
    Query(
        min_length=1,
        max_length=120,
        pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*\.(avi|mp4|mov|mkv|webm|csv)$",
        description="The file's name: a video (.avi .mp4 .mov .mkv .webm) or an angle CSV (.csv).",
    ),
]
UploadId = Annotated[str, PathParam(pattern=UPLOAD_ID.pattern, description="The upload's id.")]
FileRole = Annotated[Literal["angles", "plot"], PathParam(description="angles (CSV) or plot (PNG).")]
UPLOAD_BODY = {
    "requestBody": {
        "required": True,
        "content": {"application/octet-stream": {"schema": {"type": "string", "format": "binary"}}},
    }
}


def upload_dir(settings: Settings, upload_id: str) -> Path:
    if not UPLOAD_ID.match(upload_id):
        raise NotFound(f"no upload {upload_id!r}")
    return Path(settings.data_dir) / "uploads" / upload_id


def uploads_size(settings: Settings) -> int:
    """Bytes the kept uploads hold (they count against ``upload_quota_mib``)."""
    root = Path(settings.data_dir) / "uploads"
    return sum(f.stat().st_size for f in root.glob("*/*") if f.is_file()) if root.is_dir() else 0


def remove_unfinished_uploads(settings: Settings) -> list[str]:
    """Upload folders without their ``upload.json`` (a server stopped mid-upload): removed at
    start, when no upload can be in progress. The ids removed."""
    root = Path(settings.data_dir) / "uploads"
    unfinished = (
        [p for p in root.iterdir() if p.is_dir() and not (p / "upload.json").exists()]
        if root.is_dir()
        else []
    )
    for folder in unfinished:
        shutil.rmtree(folder, ignore_errors=True)
    return [folder.name for folder in unfinished]


def upload_meta(settings: Settings, upload_id: str) -> dict[str, Any]:
    try:
        return json.loads((upload_dir(settings, upload_id) / "upload.json").read_text())
    except (OSError, ValueError):
        raise NotFound(f"no upload {upload_id!r} (POST /api/analyses/uploads first)") from None


@router.post("/uploads", status_code=201, response_model=UploadOut, openapi_extra=UPLOAD_BODY)
async def upload(
    request: Request, filename: FileName, settings: AppSettings, inspector: Inspector
) -> UploadOut:
    """Store a video or an angle CSV for analysis (the body is the file)."""
    quota = settings.upload_quota_mib * 2**20
    held = await asyncio.to_thread(uploads_size, settings)
    upload_id = secrets.token_urlsafe(12)
    folder = upload_dir(settings, upload_id)
    folder.mkdir(parents=True)
    path, size = folder / filename, 0
    try:
        with path.open("wb") as handle:
            async for chunk in request.stream():
                size += len(chunk)
                if size > MAX_UPLOAD_BYTES:
                    raise Invalid(f"body: the file is larger than {MAX_UPLOAD_BYTES // 2**20} MiB")
                if held + size > quota:
                    raise Invalid(
                        f"body: the kept uploads would pass their quota of {settings.upload_quota_mib} MiB "
                        f"(they hold {held / 2**20:.0f} MiB; LCN_UPLOAD_QUOTA_MIB, or remove old ones "
                        "from DATA_DIR/uploads)"
                    )
                handle.write(chunk)
    except BaseException:  # too large, or the client went away half-way: no partial file is kept
        shutil.rmtree(folder, ignore_errors=True)
        raise
    try:
        if size == 0:
            raise ConfigError("body", "the upload is empty: send the file as the request body")
        info = await inspector.inspect(path)  # in a process of its own: the e-stop never waits on it
    except ConfigError as error:
        shutil.rmtree(folder, ignore_errors=True)
        raise Invalid(str(error)) from None
    except Exception:
        shutil.rmtree(folder, ignore_errors=True)  # no orphaned upload, whatever went wrong
        raise
    meta = {"upload_id": upload_id, "filename": filename, "size_bytes": size, **info}
    (folder / "upload.json").write_text(json.dumps(meta))
    return UploadOut(**meta)


@router.get(
    "/uploads/{upload_id}/first-frame.png",
    response_class=FileResponse,
    responses={200: {"content": {"image/png": {}}, "description": "the first frame"}, **responses(404)},
)
async def first_frame(upload_id: UploadId, settings: AppSettings, inspector: Inspector) -> FileResponse:
    """The video's first frame, to click the strip's base and its fixed axis on (written by the
    inspector when the video was uploaded; an older upload has it made there now)."""
    meta = upload_meta(settings, upload_id)
    if meta["kind"] != "video":
        raise NotFound(f"upload {upload_id} is a CSV: it has no frames")
    folder = upload_dir(settings, upload_id)
    picture = folder / FIRST_FRAME
    if not picture.is_file():
        try:
            await inspector.inspect(folder / meta["filename"])
        except ConfigError as error:
            raise Invalid(str(error)) from None
    return FileResponse(picture, media_type="image/png", headers={"Cache-Control": "no-cache"})


@router.post("", status_code=202, response_model=RunOut, responses=responses(404))
async def launch(body: AnalysisLaunch, runner: Runner, settings: AppSettings) -> RunOut:
    """Queue the analysis of an upload: angles per frame, figures, and (``fit``) the model."""
    meta = upload_meta(settings, body.upload_id)
    if meta["kind"] == "video":
        if body.base is None:
            raise Invalid("base: a video needs the strip's fixed base point [x, y] in pixels")
        x, y = body.base
        if not (0 <= x < meta["width"] and 0 <= y < meta["height"]):
            raise Invalid(
                f"base: must lie inside the {meta['width']} x {meta['height']} frame; got [{x:g}, {y:g}]"
            )
        if body.fps is None and not meta["fps"]:
            raise Invalid("fps: the video carries no frame rate: give fps")
    source = Path("uploads") / body.upload_id / meta["filename"]
    try:
        run_id = runner.submit(body.spec(str(source)), name=body.name, tags=body.tags)
    except ConfigError as error:
        raise Invalid(str(error)) from None
    with runner.session() as session:
        return run_out(repository.get_run(session, run_id))


@router.get("/{run_id}", response_model=AnalysisOut, responses=responses(404))
async def get_analysis(run_id: RunId, session: Registry, settings: AppSettings) -> AnalysisOut:
    """The run, its request, the angle series, the figures and the fitted model with its curve
    (null until the job has finished)."""
    run = visible_run(session, run_id, kind="analysis")
    summary = (settings.run_summary(run_id) or {}).get("analysis")
    series, curve = analysis.stored_curves(settings.run_dir(run_id), summary)
    return AnalysisOut(
        run=run_out(run),
        request=run.config,
        frames=None if summary is None else summary["frames"],
        found=None if summary is None else summary["found"],
        figures=None if summary is None else summary["figures"],
        model=None if summary is None else summary["model"],
        series=series,
        model_curve=curve,
    )


@router.get(
    "/{run_id}/files/{role}",
    response_class=FileResponse,
    responses={
        200: {"content": {"image/png": {}, "text/csv": {}}, "description": "the file"},
        **responses(404),
    },
)
async def analysis_file(
    run_id: RunId, role: FileRole, session: Registry, settings: AppSettings
) -> FileResponse:
    """``angles`` (the CSV) or ``plot`` (the PNG) of a finished analysis."""
    visible_run(session, run_id, kind="analysis")
    name, media = {"angles": ("angles.csv", "text/csv"), "plot": ("curve.png", "image/png")}[role]
    path = settings.run_dir(run_id) / name
    if not path.is_file():
        raise NotFound(f"analysis {run_id} has no {role} file (yet)")
    return FileResponse(path, media_type=media, filename=f"run-{run_id}-{name}")
