"""Real ``lcn serve`` processes for the tests that need a server on a TCP port."""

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

from tests.waiting import HANG_S

REPO = Path(__file__).resolve().parent.parent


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


@contextmanager
def lcn_serve_process(data_dir: Path, **settings: str) -> Iterator[tuple[subprocess.Popen, str]]:
    """``lcn serve`` on a free port with ``LCN_*`` settings, answering /health; yields the process
    (to signal it) and its base URL. It is terminated, or killed, on the way out."""
    port = free_port()
    env = {
        **os.environ,
        "LCN_DATA_DIR": str(data_dir),
        **{f"LCN_{k.upper()}": v for k, v in settings.items()},
    }
    log_path = Path(data_dir) / "server.log"
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    with log_path.open("w") as log:
        process = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "serve", "--port", str(port)],
            cwd=REPO,
            env=env,
            stdout=log,
            stderr=log,
        )
    base = f"http://127.0.0.1:{port}"
    try:
        wait_for_health(base, process, log_path)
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
