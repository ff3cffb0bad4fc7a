"""Where the running dashboard is and how to talk to it: for the ``lcn`` commands that act
through the server that owns the rig (the console, the mirror's calibration)."""

from __future__ import annotations

from app.config import Settings
from lcn_core.errors import ConfigError

TOKEN_HELP = (
    "The access token is read from LCN_TOKEN, else from the token file the dashboard wrote in the "
    "data folder (LCN_DATA_DIR/token); it is never an option, which anyone could read in `ps`."
)


def dashboard_address(url: str | None) -> tuple[str, str]:
    """The dashboard's URL (default http://127.0.0.1:LCN_PORT) and its access token (``LCN_TOKEN``,
    or the token file the server wrote in the data folder: never a command-line option)."""
    settings = Settings()
    token = settings.token.get_secret_value() if settings.token else None
    if token is None:
        path = settings.data_dir / "token"
        if not path.is_file():
            raise ConfigError("token", f"set LCN_TOKEN, or start the server once so {path} exists")
        token = path.read_text().strip()
    return url or f"http://127.0.0.1:{settings.port}", token
