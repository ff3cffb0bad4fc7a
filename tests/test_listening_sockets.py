"""No socket a running ``lcn serve`` listens on accepts a rig-controlling connection without the
API's credentials: every listening socket of the process is found from /proc and offered an
unauthenticated websocket from a foreign Origin."""

from __future__ import annotations

import asyncio
import os
import time
from pathlib import Path

import httpx
import pytest
import viser
import websockets

from tests.serving import lcn_serve_process
from tests.waiting import HANG_S, eventually

pytestmark = [pytest.mark.slow, pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs /proc")]
TOKEN = "sockets-token-0123456789abcdef"
LISTEN = "0A"


def listening_ports(pid: int) -> set[int]:
    """TCP ports in LISTEN state whose socket is one of ``pid``'s open files."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    ports = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            if fields[3] == LISTEN and fields[9] in inodes:
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


async def try_websocket(port: int, path: str = "/") -> str:
    """'accepted' or why the handshake was refused."""
    try:
        async with websockets.connect(
            f"ws://127.0.0.1:{port}{path}",
            origin="http://evil.example",
            subprotocols=[f"viser-v{viser.__version__}"],
            proxy=None,
            open_timeout=5,
        ) as socket:
            await asyncio.wait_for(socket.recv(), timeout=3)  # viser sends its scene at once
            return "accepted"
    except websockets.InvalidStatus as refused:
        return f"refused with HTTP {refused.response.status_code}"
    except (websockets.ConnectionClosed, OSError, TimeoutError) as error:
        return f"refused: {type(error).__name__}"


def test_every_listening_socket_but_the_api_refuses_an_unauthenticated_websocket(tmp_path):
    with lcn_serve_process(tmp_path, token=TOKEN) as (process, base):
        port = int(base.rsplit(":", 1)[1])
        headers = {"Authorization": f"Bearer {TOKEN}"}
        deadline = time.monotonic() + HANG_S
        while httpx.get(f"{base}/api/viz/scene", headers=headers).status_code != 200:
            assert time.monotonic() < deadline, "the viser scene did not start"
            time.sleep(0.3)
        viser_port = httpx.get(f"{base}/api/viz/scene", headers=headers).json()["port"]
        ports = listening_ports(process.pid)
        assert port in ports and viser_port in ports  # the search finds both servers
        others = ports - {port}
        results = {p: asyncio.run(try_websocket(p)) for p in others}
        assert all(result.startswith("refused") for result in results.values()), results
        assert asyncio.run(try_websocket(port, "/viser")).startswith("refused")  # the relay wants the token
        page = httpx.get(f"http://127.0.0.1:{viser_port}/")  # viser's page on its own port: refused too
        assert page.status_code == 403
        httpx.get(f"{base}/?token={TOKEN}")  # how a browser logs in
        time.sleep(0.3)
        log = (tmp_path / "server.log").read_text()
        assert f":{viser_port}" not in log  # no banner with the bare port
        logged = [line for line in log.splitlines() if TOKEN in line]
        assert all(line.strip().startswith("open http") for line in logged), logged  # only the login URL


async def drop_relayed_socket(port: int, token: str) -> int:
    """Open the relay with the token, take the scene's first message, then drop the connection
    without a close frame (a browser tab killed); the bytes received."""
    async with websockets.connect(
        f"ws://127.0.0.1:{port}/viser",
        additional_headers={"Authorization": f"Bearer {token}"},
        subprotocols=[f"viser-v{viser.__version__}"],
        proxy=None,
        open_timeout=30,
    ) as socket:
        first = await asyncio.wait_for(socket.recv(), timeout=30)
        socket.transport.abort()
    return len(first)


def test_a_page_closed_abruptly_ends_its_relay_without_an_error(tmp_path):
    """Before: closing the Rig page logged 'ERROR: Exception in ASGI application' (uvicorn's
    ClientDisconnected, then WebSocketDisconnect, out of the relay): a normal end is no error."""
    with lcn_serve_process(tmp_path, token=TOKEN) as (_, base):
        port = int(base.rsplit(":", 1)[1])
        headers = {"Authorization": f"Bearer {TOKEN}"}
        eventually(lambda: httpx.get(f"{base}/api/viz/scene", headers=headers).status_code == 200)
        for _ in range(3):
            assert asyncio.run(drop_relayed_socket(port, TOKEN)) > 0
        # the relay has seen each end once the scene counts no client
        eventually(lambda: httpx.get(f"{base}/api/viz/scene", headers=headers).json()["clients"] == 0)
        time.sleep(0.5)
    log = (tmp_path / "server.log").read_text()
    assert "Exception in ASGI application" not in log and "Traceback" not in log, log[-3000:]
