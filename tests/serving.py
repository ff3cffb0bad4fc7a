"""Real ``lcn`` processes for the tests: ``lcn serve`` on a TCP port, ``lcn lab``, any command."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tests.waiting import HANG_S

REPO = Path(__file__).resolve().parent.parent
LCN = [sys.executable, "-m", "app.cli"]  # the lcn command, as a process of its own


def run_lcn(
    *args: object, env: dict[str, str] | None = None, timeout: float = HANG_S
) -> subprocess.CompletedProcess:
    """``lcn ARGS`` in a process of its own from the repository's root, its output captured as
    text (``env``: its whole environment; default this process's)."""
    command = [*LCN, *map(str, args)]
    return subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def wait_for_health(
    base: str, process: subprocess.Popen, log: Path | None = None, timeout: float = HANG_S
) -> None:
    deadline = time.monotonic() + timeout
    while True:
        try:
            urllib.request.urlopen(f"{base}/health", timeout=2).close()
            return
        except OSError:
            why = log.read_text() if log is not None and log.is_file() else "(no log)"
            assert process.poll() is None, f"lcn serve exited with {process.returncode}: {why}"
            assert time.monotonic() < deadline, f"lcn serve did not answer within {timeout} s: {why}"
            time.sleep(0.2)


def start_lcn_serve(data_dir: Path, **settings: str) -> tuple[subprocess.Popen, str]:
    """``lcn serve`` on a free port with ``LCN_*`` settings, answering /health: the process (to
    signal and end: the caller's) and its base URL. Its output goes to ``data_dir/server.log``."""
    port = free_port()
    env = {
        **os.environ,
        "LCN_DATA_DIR": str(data_dir),
        **{f"LCN_{k.upper()}": v for k, v in settings.items()},
    }
    log_path = Path(data_dir) / "server.log"
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    with log_path.open("a") as log:
        process = subprocess.Popen(
            [*LCN, "serve", "--port", str(port)],
            cwd=REPO,
            env=env,
            stdout=log,
            stderr=log,
        )
    base = f"http://127.0.0.1:{port}"
    try:
        wait_for_health(base, process, log_path)
    except BaseException:
        process.kill()
        process.wait(timeout=30)
        raise
    return process, base


@contextmanager
def lcn_serve_process(data_dir: Path, **settings: str) -> Iterator[tuple[subprocess.Popen, str]]:
    """:func:`start_lcn_serve` as a context: the process is terminated, or killed, on the way out."""
    process, base = start_lcn_serve(data_dir, **settings)
    try:
        yield process, base
    finally:
        if process.poll() is None:
            process.terminate()
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=30)


@contextmanager
def lcn_serve(data_dir: Path, **settings: str) -> Iterator[str]:
    """``lcn serve`` on a free port with ``LCN_*`` settings; yields its base URL."""
    with lcn_serve_process(data_dir, **settings) as (_, base):
        yield base


def served_module(folder: str, token: str, **settings: str) -> Any:
    """A test module's ``lcn serve`` as its ``server`` fixture (``server = served_module(...)``):
    started once on each worker that runs one of the module's tests; yields its base URL."""
    import pytest

    @pytest.fixture(scope="module")
    def server(tmp_path_factory: Any) -> Iterator[str]:
        with lcn_serve(tmp_path_factory.mktemp(folder), token=token, **settings) as base:
            yield base

    return server


@contextmanager
def dashboard(data_dir: Path, token: str, **settings: object) -> Iterator[Any]:
    """The dashboard in this process (FastAPI's TestClient, lifespan and all), its requests
    carrying ``token``; ``settings`` are :class:`app.config.Settings` fields."""
    from fastapi.testclient import TestClient

    from app.config import Settings
    from app.main import create_app

    app = create_app(Settings(data_dir=data_dir, token=token, **settings))
    with TestClient(app, base_url="http://127.0.0.1:8000") as client:
        client.headers["Authorization"] = f"Bearer {token}"
        yield client


@contextmanager
def lcn_lab(*arguments: str) -> Iterator[dict[str, str]]:
    """``lcn lab`` in its own process on free ports (``arguments`` added, e.g. ``--mirror thesis``):
    yields the ``LCN_*`` settings it printed; terminated on the way out."""
    process = subprocess.Popen(
        [*LCN, "lab", "--port-base", "0", "--env", *arguments],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        lines = []
        for line in process.stdout:  # the lab prints its devices, its settings, then that it runs
            lines.append(line.rstrip())
            if line.startswith("the lab is running"):
                break
        assert process.poll() is None, "lcn lab did not start:\n" + "\n".join(lines)
        yield dict(line.split("=", 1) for line in lines if line.startswith("LCN_"))
    finally:
        process.terminate()
        process.wait(timeout=HANG_S)


def hardware_settings(lab: dict[str, str]) -> dict[str, str]:
    """The settings that point a dashboard's hardware rig at an ``lcn lab``."""
    return {
        "rig": "hardware",
        "rig_x_port": lab["LCN_RIG_X_PORT"],
        "rig_y_port": lab["LCN_RIG_Y_PORT"],
        "laser": "sc10",
        "laser_port": lab["LCN_LASER_PORT"],
        "camera": lab["LCN_CAMERA"],
    }
