"""viser's own server, started so that only the dashboard's relay can talk to it.

viser listens on a TCP port with no authentication and no Origin check; any local user, or a
web page that finds the port, could press its buttons (fire a leg). viser cannot listen on a Unix
socket, so its handshake is guarded instead: a per-start secret (32 random bytes, kept in this
process's memory only, never logged or written) must arrive in the ``X-Lcn-Relay`` header of
every request to viser's port, page or websocket; anything else is answered 403 before a
websocket opens. Only :mod:`app.api.viz_relay`, behind the API's token or session check, sends it.

The guard wraps the ``process_request`` hook that viser passes to ``websockets`` (viser has no
setting for one), for the few milliseconds of ``ViserServer()`` in which viser binds its socket;
if viser ever stops going through that call, :func:`start_guarded_viser` refuses to start the
scene rather than run it open. viser's start-up banner, which names the bare port, is muted.
"""

from __future__ import annotations

import hmac
import http
import secrets
import threading
from typing import Any

import rich
import viser
import websockets.asyncio.server

RELAY_HEADER = "X-Lcn-Relay"
_patching = threading.Lock()


class UnguardedViser(RuntimeError):
    """viser did not bind through the hook the guard needs: the scene stays off."""


def start_guarded_viser(label: str) -> tuple[viser.ViserServer, str]:
    """A loopback viser server that refuses every request without the secret; (server, secret)."""
    secret = secrets.token_urlsafe(32)
    original = websockets.asyncio.server.serve
    guarded: list[bool] = []

    def checked(viser_hook: Any) -> Any:
        def process_request(connection: Any, request: Any) -> Any:
            offered = request.headers.get(RELAY_HEADER, "")
            if not hmac.compare_digest(offered.encode(), secret.encode()):
                return connection.respond(http.HTTPStatus.FORBIDDEN, "only the lcn-lab relay may connect\n")
            return viser_hook(connection, request) if viser_hook is not None else None

        return process_request

    def serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
        guarded.append(True)
        return original(handler, *args, process_request=checked(process_request), **kwargs)

    console = rich.get_console()
    with _patching:
        websockets.asyncio.server.serve = serve
        quiet, console.quiet = console.quiet, True
        try:
            server = viser.ViserServer(host="127.0.0.1", port=0, label=label, verbose=False)
        finally:
            websockets.asyncio.server.serve = original
            console.quiet = quiet
    if not guarded:
        server.stop()
        raise UnguardedViser("viser did not bind through websockets.asyncio.server.serve; scene not started")
    return server, secret
