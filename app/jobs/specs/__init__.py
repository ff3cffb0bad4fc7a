"""One typed spec per job kind: the only description of a job's settings, their defaults and
their limits. The API's launch bodies are these settings plus a name and tags, the CLI's options
are made from them (app/cli/options.py), and the worker runs the spec it reads back from the
registry, so the three cannot drift apart (docs/architecture.md, "Job specs").

A run's ``config`` column holds :func:`registry_config` of its spec; :func:`from_registry` reads
it back (for a training job the resolved hyper-parameters ride along, for the record).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from app.jobs.specs.analysis import AnalysisSettings, AnalysisSpec
from app.jobs.specs.common import Labels
from app.jobs.specs.deploy import DeploySettings, DeploySpec
from app.jobs.specs.evaluate import EvaluateSettings, EvaluateSpec
from app.jobs.specs.identify import IdentifySettings, IdentifySpec
from app.jobs.specs.sweep import SweepSettings, SweepSpec
from app.jobs.specs.train import TrainSettings, TrainSpec
from lcn_core.errors import require_choice
from lcn_core.settings import parse

WorkerSpec = TrainSpec | EvaluateSpec | AnalysisSpec | IdentifySpec  # the kinds a worker process runs
JobSpec = WorkerSpec | DeploySpec | SweepSpec
SPECS: dict[str, type[JobSpec]] = {
    "train": TrainSpec,
    "evaluate": EvaluateSpec,
    "analysis": AnalysisSpec,
    "identify": IdentifySpec,
    "deploy": DeploySpec,
    "sweep": SweepSpec,
}
RECORD_ONLY = ("resolved", "children", "rig")  # what the registry adds to a spec: not settings


def parse_job(data: Mapping[str, Any]) -> JobSpec:
    """The spec of a job given as plain data (``job`` names the kind; a training job by default)."""
    kind = require_choice("job", data.get("job", "train"), SPECS)
    return parse(SPECS[kind], {**data, "job": kind})


def registry_config(spec: JobSpec) -> dict[str, Any]:
    """What a run's ``config`` column keeps (each spec's ``registry_config``)."""
    return spec.registry_config()


def from_registry(config: Mapping[str, Any]) -> JobSpec:
    """The spec a run's ``config`` column holds."""
    return parse_job({k: v for k, v in config.items() if k not in RECORD_ONLY})


__all__ = [
    "SPECS",
    "AnalysisSettings",
    "AnalysisSpec",
    "DeploySettings",
    "DeploySpec",
    "EvaluateSettings",
    "EvaluateSpec",
    "IdentifySettings",
    "IdentifySpec",
    "JobSpec",
    "Labels",
    "SweepSettings",
    "SweepSpec",
    "TrainSettings",
    "TrainSpec",
    "WorkerSpec",
    "from_registry",
    "parse",
    "parse_job",
    "registry_config",
]
