"""The registry as the service and the CLI open it: settings -> engine -> migrated -> sessions."""

from __future__ import annotations

import sys
from pathlib import Path

from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings
from app.db import migrate
from app.db.engine import check_connection, make_engine, session_factory
from lcn_core.errors import ConfigError


def open_existing_registry(settings: Settings) -> tuple[Engine, sessionmaker[Session]]:
    """For a command that reads runs: the registry, said on stderr, and never an empty one made
    by mistake (the embedded file is found relative to the folder the command runs in)."""
    url = settings.resolved_database_url()
    if settings.database_url is None and not Path(url.removeprefix("sqlite:///")).is_file():
        raise ConfigError(
            "registry",
            f"no registry at {url.removeprefix('sqlite:///')}: run the command in the folder the "
            "dashboard runs in, or set LCN_DATA_DIR to its data folder (or LCN_DATABASE_URL)",
        )
    engine, factory = open_registry(settings)
    print(f"registry: {engine.url.render_as_string(hide_password=True)}", file=sys.stderr)
    return engine, factory


def open_registry(settings: Settings, upgrade_embedded: bool = True) -> tuple[Engine, sessionmaker[Session]]:
    """Connect (one clear :class:`RegistryUnavailable` if that fails) and, on the embedded SQLite
    default, bring the schema to head. A PostgreSQL registry is migrated with ``lcn db upgrade``."""
    url = settings.resolved_database_url()
    if settings.database_url is None:  # the embedded file: the owner's alone (docs/safety.md)
        registry = Path(url.removeprefix("sqlite:///"))
        registry.parent.mkdir(parents=True, exist_ok=True)
        registry.touch(mode=0o600, exist_ok=True)
        registry.chmod(0o600)
    engine = make_engine(url)
    check_connection(engine)
    if upgrade_embedded and url.startswith("sqlite"):
        migrate.upgrade(engine)
    return engine, session_factory(engine)
