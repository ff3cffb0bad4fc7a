"""Running the dashboard under uvicorn so that a signal makes the rig safe before anything else.

uvicorn's own shutdown waits for open responses (an event stream never ends by itself) and a
second Ctrl-C skips the application's shutdown altogether. Here every SIGINT or SIGTERM first
makes the rig safe (laser off, axes stopped, the closed loop ended, the queue cancelled: an e-stop
that latches), on a thread of its own and within :data:`SAFE_WITHIN_S`; then open responses get
:data:`GRACE_S` to end before they are cancelled, and the process exits. docs/safety.md.
"""

from __future__ import annotations

import gc
import logging
import signal
import threading
from types import FrameType
from typing import Any

import uvicorn

SAFE_WITHIN_S = 1.0
GRACE_S = 1.5  # open responses (event streams) after the signal; then they are cancelled
log = logging.getLogger("lcn.server")


def make_rig_safe(app: Any, reason: str) -> bool:
    """E-stop the app's rig now; True when it was done within SAFE_WITHIN_S."""
    service = app.state.rig
    if service is None:
        return True
    worker = threading.Thread(target=service.make_safe, args=(reason,), name="rig-make-safe", daemon=True)
    worker.start()
    worker.join(SAFE_WITHIN_S)
    if worker.is_alive():
        log.error("the rig did not confirm safe within %.1f s (%s)", SAFE_WITHIN_S, reason)
        return False
    return True


class SafeServer(uvicorn.Server):
    def __init__(self, config: uvicorn.Config) -> None:
        super().__init__(config)
        self.dashboard = config.app

    def handle_exit(self, sig: int, frame: FrameType | None) -> None:
        make_rig_safe(self.dashboard, f"the server got {signal.Signals(sig).name}")
        super().handle_exit(sig, frame)


def serve(app: Any, host: str, port: int) -> None:
    config = uvicorn.Config(
        app,
        host=host,
        port=port,
        log_level="info",
        workers=1,
        server_header=False,
        timeout_graceful_shutdown=GRACE_S,
        log_config=access_log_without_queries(),
    )
    try:
        SafeServer(config).run()
    finally:
        # the application's shutdown has run (the rig safe, the registry closed): what is left is
        # the interpreter's own exit, whose last garbage collections walked every object torch,
        # scipy and the app had made, 2.7 s on the 2-core machine; frozen, they are not walked
        gc.freeze()


def access_log_without_queries() -> dict[str, Any]:
    """uvicorn's logging, with the access log's paths cut at the query (``/?token=...`` is how
    a browser logs in: no token in any log)."""
    from uvicorn.config import LOGGING_CONFIG

    config = {key: value for key, value in LOGGING_CONFIG.items()}
    config["filters"] = {"no_query": {"()": "app.server.DropQueryString"}}
    config["handlers"] = {name: dict(handler) for name, handler in LOGGING_CONFIG["handlers"].items()}
    config["handlers"]["access"]["filters"] = ["no_query"]
    return config


class DropQueryString(logging.Filter):
    """uvicorn's access record carries (client, method, path with query, http version, status)."""

    def filter(self, record: logging.LogRecord) -> bool:
        args = record.args
        if isinstance(args, tuple) and len(args) >= 3 and isinstance(args[2], str) and "?" in args[2]:
            record.args = (*args[:2], args[2].split("?", 1)[0] + "?...", *args[3:])
        return True
