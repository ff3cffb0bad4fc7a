"""Settings: ``LCN_*`` environment variables, with defaults that need nothing installed."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Where the dashboard listens and where it keeps its data.

    The defaults run on a laptop with nothing else installed: the dashboard on
    http://127.0.0.1:8000 and everything it writes under ``./lcn-data``.
    """

    model_config = SettingsConfigDict(env_prefix="LCN_", env_file=".env", extra="ignore")

    host: str = Field("127.0.0.1", description="Interface to listen on (127.0.0.1 = this computer only).")
    port: int = Field(8000, ge=1, le=65535, description="TCP port of the dashboard.")
    data_dir: Path = Field(Path("lcn-data"), description="Folder for the registry, policies and logs.")
    database_url: str | None = Field(
        None,
        description="Registry database; default: SQLite at DATA_DIR/registry.sqlite3. "
        "PostgreSQL: postgresql+psycopg://user@host:5432/name",
    )

    max_parallel_jobs: int = Field(
        1, ge=1, le=64, description="Background jobs running at once (1 on 2 cores)."
    )
    heartbeat_timeout_s: float = Field(60.0, gt=0, description="A worker silent this long is marked failed.")
    cancel_grace_s: float = Field(20.0, gt=0, description="Seconds between SIGTERM and SIGKILL on cancel.")

    def resolved_database_url(self) -> str:
        from app.db.engine import default_url

        return self.database_url or default_url(self.data_dir)
