"""A run's kinds and statuses: the one place they are spelled (the models, the API's schemas, the
CLI's choices, the runner and the sweeps import them). No SQLAlchemy here, so the CLI stays light."""

from __future__ import annotations

RUN_KINDS = ("train", "evaluate", "deploy", "analysis", "sweep", "identify")
RUN_STATUSES = ("queued", "running", "succeeded", "failed", "cancelled", "interrupted")
ACTIVE_STATUSES = ("queued", "running")  # not ended yet
FINISHED_STATUSES = ("succeeded", "failed", "cancelled", "interrupted")  # final: see finish_run
RESUMABLE_STATUSES = ("failed", "cancelled", "interrupted")  # a training run that may go on
