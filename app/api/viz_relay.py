"""The viser page on the API's own port, and its websocket relayed to the loopback-only viser
server.

``/viser/`` is a small launcher: it asks ``POST /api/viz/ticket`` (with the CSRF header) for a
one-time ticket and goes to ``/viser/t/TICKET/``, the installed viser client, whose websocket
(``/viser/t/TICKET``, derived from the page's address) spends the ticket. A token holder's client
may connect to ``/viser`` with the token instead.

The relay is where viser gets its security: :class:`~app.api.security.AccessGuard` has already
checked the Host, the exact Origin and the token or the session's ticket before a socket reaches
it, and only the relay knows the secret viser's own port asks for (:mod:`app.viz.guarded_server`).
The client offers the ``viser-v<version>`` subprotocol; it is forwarded, or viser closes with 1002.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
from pathlib import Path
from typing import Any

import viser
import websockets
from fastapi import APIRouter, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse, HTMLResponse, RedirectResponse

from app.api.errors import Invalid, Unavailable, responses
from app.api.security import SESSION_SCOPE_KEY, TICKET_LIFETIME_S, TICKET_PATH
from app.viz.guarded_server import RELAY_HEADER

LAUNCHER = Path(__file__).resolve().parents[2] / "frontend_static" / "viser.html"

router = APIRouter(tags=["scene"])
# how a relayed socket normally ends: the page closed (uvicorn's ClientDisconnected is an OSError),
# viser went away, or the other pump was cancelled. None of them is an error worth a traceback.
NORMAL_ENDINGS = (
    asyncio.CancelledError,
    WebSocketDisconnect,
    websockets.ConnectionClosed,
    RuntimeError,
    OSError,
)


@functools.cache
def client_page() -> str:
    """The installed viser's own client (page and server must be the same version)."""
    return (Path(viser.__file__).parent / "client" / "build" / "index.html").read_text()


def dashboard_viz(request_or_socket: Any) -> Any:
    viz = request_or_socket.app.state.viz
    if viz is None:
        raise Unavailable(f"the viser scene is not running: {request_or_socket.app.state.viz_error}")
    return viz


@router.get("/viser", include_in_schema=False)
async def viser_redirect() -> RedirectResponse:
    return RedirectResponse("/viser/", status_code=307)


@router.get("/viser/", include_in_schema=False)
async def viser_launcher(request: Request) -> FileResponse:
    dashboard_viz(request)
    return FileResponse(LAUNCHER, headers={"Cache-Control": "no-store"})


@router.get(TICKET_PATH + "{ticket}/", include_in_schema=False)
async def viser_page(request: Request, ticket: str) -> HTMLResponse:
    dashboard_viz(request)
    return HTMLResponse(client_page(), headers={"Cache-Control": "no-store"})


@router.post("/api/viz/ticket", responses=responses(401, 422, 503))
async def viser_ticket(request: Request) -> dict[str, Any]:
    """A one-time ticket for the viser scene's websocket, for the browser session that asks (with
    its CSRF header): ``url`` is the scene's page, whose socket spends it within a minute."""
    dashboard_viz(request)
    session_id = request.scope.get(SESSION_SCOPE_KEY)
    if session_id is None:
        raise Invalid("session: a ticket is for a browser session; a token holder connects with the token")
    ticket = request.app.state.credentials.new_ticket(session_id)
    return {"ticket": ticket, "url": f"{TICKET_PATH}{ticket}/", "expires_in_s": TICKET_LIFETIME_S}


@router.get("/api/viz/scene", responses=responses(401, 503))
async def scene_state(request: Request) -> dict[str, Any]:
    """What the viser scene shows now: the robot's pose and legs, the target, the laser spot,
    the trail, the replay step, and how many browsers are connected."""
    return await asyncio.to_thread(dashboard_viz(request).state)


async def _pump_to_upstream(socket: WebSocket, upstream: Any) -> None:
    while True:
        message = await socket.receive()
        if message["type"] == "websocket.disconnect":
            return
        data = message.get("bytes")
        await upstream.send(data if data is not None else message.get("text", ""))


async def _pump_to_browser(socket: WebSocket, upstream: Any) -> None:
    async for data in upstream:
        if isinstance(data, bytes):
            await socket.send_bytes(data)
        else:
            await socket.send_text(data)


@router.websocket("/viser")
@router.websocket("/viser/")
@router.websocket(TICKET_PATH + "{ticket}")
async def viser_socket(socket: WebSocket) -> None:
    viz = socket.app.state.viz
    if viz is None:
        await socket.close(code=1011, reason="the viser scene is not running")
        return
    offered = list(socket.scope.get("subprotocols", []))
    try:
        upstream = await websockets.connect(
            f"ws://127.0.0.1:{viz.port}",
            subprotocols=offered or None,
            max_size=None,
            compression=None,
            additional_headers={RELAY_HEADER: viz.relay_secret},  # viser refuses anyone without it
            proxy=None,  # straight to the loopback port, whatever proxy the environment names
        )
    except (OSError, websockets.InvalidHandshake) as error:
        await socket.close(code=1011, reason=f"viser refused: {error}"[:120])
        return
    async with upstream:
        try:
            await socket.accept(subprotocol=upstream.subprotocol)
        except (OSError, RuntimeError, WebSocketDisconnect):  # the page was closed meanwhile
            return
        tasks = [
            asyncio.create_task(_pump_to_upstream(socket, upstream)),
            asyncio.create_task(_pump_to_browser(socket, upstream)),
        ]
        done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        for task in pending:
            task.cancel()
        for task in (*done, *pending):
            with contextlib.suppress(*NORMAL_ENDINGS):
                await task
    with contextlib.suppress(*NORMAL_ENDINGS):
        await socket.close()
