"""Running an identification spec: gather the fires (the fire log's and those given), fit, and
keep the report and the fitted model. ``lcn identify`` and the identification worker both run
it from here."""

from __future__ import annotations

import json
from pathlib import Path

from sqlalchemy.orm import Session

from app.db import repository
from app.jobs.specs import IdentifySettings
from lcn_core.errors import ConfigError
from lcn_core.identification.fires import Fire
from lcn_core.identification.fit import Identification, identify
from lcn_core.sim.motion import thesis_model

REPORT, MODEL = "identification.json", "model.json"  # what a run's folder keeps


def gather(settings: IdentifySettings, session: Session | None) -> list[Fire]:
    """The fires the settings name: from the fire log (needs ``session``) and given inline."""
    fires = [Fire(**fire.model_dump()) for fire in settings.fires]
    if settings.runs or settings.by_hand:
        if session is None:
            raise ConfigError("runs", "reading the fire log needs the registry")
        missing = [run_id for run_id in settings.runs if repository.get_run(session, run_id) is None]
        if missing:
            raise ConfigError("runs", f"no run {', '.join(map(str, missing))} in this registry")
        fires = repository.fires_of(session, settings.runs, by_hand=settings.by_hand) + fires
    if not fires:
        raise ConfigError("fires", "no fires to fit: the runs named recorded none, and none were given")
    return fires


def fit(settings: IdentifySettings, fires: list[Fire], name: str = "identified") -> Identification:
    return identify(fires, thesis=thesis_model(settings.thesis_stage, settings.forward_noise), name=name)


def write(found: Identification, out_dir: Path) -> tuple[Path, Path]:
    """The report (identification.json) and the fitted model (model.json) in ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    report = out_dir / REPORT
    report.write_text(json.dumps(found.to_dict(with_measurements=True)))
    return report, found.save_model(out_dir / MODEL)
