"""The session and the service itself."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field

from app.jobs.specs.common import Strict


class TokenLogin(Strict):
    token: str = Field(min_length=1, max_length=512)


class SessionOut(BaseModel):
    authenticated: bool
    via: str
    csrf_token: str | None = Field(description="Send as X-CSRF-Token with changes made through the cookie.")


class VersionOut(BaseModel):
    version: str
    git_commit: str | None
    simulator: str
    python: str
    torch: str


class JobsOut(BaseModel):
    running: list[int]
    queued: list[int]
    max_parallel_jobs: int = Field(description="Jobs that run at once (on Ray: the cluster's job slots).")
    executor: Literal["local", "ray"]
    run_jobs: bool
