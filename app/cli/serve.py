"""``lcn serve``: the dashboard on the embedded defaults (or the LCN_* settings)."""

from __future__ import annotations

import argparse
import sys


def add(commands: argparse._SubParsersAction) -> None:
    serve = commands.add_parser("serve", help="start the dashboard (FastAPI) on the embedded defaults")
    serve.add_argument("--host", help="interface to listen on (default LCN_HOST or 127.0.0.1)")
    serve.add_argument("--port", type=int, help="TCP port (default LCN_PORT or 8000)")
    serve.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.db.session import open_registry
    from app.main import create_app
    from app.server import serve

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port)) if v is not None}
    settings = Settings(**overrides)
    if not settings.is_loopback():
        print(
            f"warning: listening on {settings.host}, so other computers can reach this dashboard; "
            "anyone with the token can drive the rig",
            file=sys.stderr,
        )
        if settings.token is None:
            print(
                "lcn serve: refusing to listen beyond this computer without a token you chose: "
                "set LCN_TOKEN (16+ characters) and LCN_ALLOWED_HOSTS (the names clients use)",
                file=sys.stderr,
            )
            return 2
    if settings.executor == "ray":
        from app.jobs.ray_executor import require_ray

        require_ray()  # a missing extra: one clear line, before uvicorn
    settings.make_data_dir()
    open_registry(settings)[0].dispose()  # an unreachable registry: one clear line, before uvicorn
    app = create_app(settings)
    shown = "127.0.0.1" if settings.host in ("0.0.0.0", "::", "") else settings.host
    shown = f"[{shown}]" if ":" in shown else shown
    print(f"lcn-lab dashboard (data in {settings.data_dir.resolve()})")
    print(f"    open http://{shown}:{settings.port}/?token={app.state.credentials.token}", flush=True)
    serve(app, settings.host, settings.port)  # a signal makes the rig safe first (app/server.py)
    return 0
