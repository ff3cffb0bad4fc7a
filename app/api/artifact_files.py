"""The file behind a registry artifact, which must lie inside ``LCN_DATA_DIR``.

Not a router: evaluations, downloads, closed-loop runs and launches on an identified model all
resolve files here.
"""

from __future__ import annotations

import json
from pathlib import Path

from sqlalchemy.orm import Session

from app.api.errors import NotFound
from app.config import Settings
from app.db import repository
from app.db.models import Artifact
from app.jobs.identify import MODEL
from lcn_core.settings import parse
from lcn_core.sim.motion_file import MotionModelFile


def policy_file(session, settings: Settings, policy_id: int) -> str:
    artifact = repository.get_artifact(session, policy_id)
    if artifact is None or artifact.kind != "policy" or artifact.run.deleted_at is not None:
        raise NotFound(f"no policy {policy_id} (see GET /api/policies)")
    path = artifact_path(settings, artifact)
    if not path.is_file():
        raise NotFound(f"policy {policy_id}'s file {artifact.path} is missing from the data directory")
    return str(path)


def artifact_path(settings: Settings, artifact: Artifact):
    """The artifact's file, which must lie inside ``LCN_DATA_DIR``: a registry row that points
    elsewhere (whoever can write to a shared registry could make it name any file) is refused."""
    root = Path(settings.data_dir).resolve()
    path = (root / artifact.path).resolve()  # an absolute artifact.path replaces root here
    if not path.is_relative_to(root):
        raise NotFound(f"{artifact.kind} {artifact.id}'s file lies outside the data directory; refused")
    return path


def identified_model(session: Session, settings: Settings, run_id: int) -> MotionModelFile:
    """The motion model an identification run fitted (its model.json), for a launch's ``model``."""
    run = repository.get_run(session, run_id)
    if run is None or run.kind != "identify" or run.deleted_at is not None:
        raise NotFound(f"no identification {run_id} (see GET /api/identifications)")
    path = settings.run_dir(run_id) / MODEL
    try:
        return parse(MotionModelFile, json.loads(path.read_text()), "model.", whole="model")
    except (OSError, ValueError):
        raise NotFound(f"identification {run_id} has no fitted model (it is {run.status})") from None
