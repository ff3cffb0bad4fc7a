"""Does a training job slow the dashboard's API down? Latency under load, with and without one.

Starts the real server (``lcn serve``: uvicorn, one worker, the embedded SQLite registry) on a
free port in a fresh data directory, trains a short run so there is a run with episodes to read,
then twice puts 32 concurrent keep-alive clients on it for ``--seconds`` each, every client
alternating ``GET /api/runs/{id}`` and ``GET /api/runs/{id}/episodes``: first with no job running
(the baseline), then while a ``fast``-preset training job runs in its worker process. The clients
are a small asyncio HTTP/1.1 client in this process (a full HTTP library would take CPU the server
needs on a 2-core machine and so measure itself).

A finished run's answers are served from the server's answer cache, as they would be for any
client; a third phase, for information, puts the same load on the running job itself, whose
answers are recomputed from the registry at most every 0.5 s (the cache's lifetime for live runs).

Prints the phases and a final JSON line
``{"idle": {"p50_ms": .., "p99_ms": .., "rps": ..}, "with_job": {...}, "p99_ratio": ..}``.
Goal: p99 < 50 ms and p99 ratio (with job / idle) < 2.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import tempfile
import time
import urllib.request
from pathlib import Path

import numpy as np

from benchmarks.smoke import parse_args
from tests.serving import start_lcn_serve
from tests.waiting import HANG_S

TOKEN = "bench-token-0123456789abcdef"


def call(port: int, method: str, path: str, body: dict | None = None) -> dict:
    request = urllib.request.Request(
        f"http://127.0.0.1:{port}{path}",
        method=method,
        data=None if body is None else json.dumps(body).encode(),
        headers={"Authorization": f"Bearer {TOKEN}", "Content-Type": "application/json"},
    )
    with urllib.request.urlopen(request, timeout=30) as reply:
        return json.loads(reply.read() or b"null")


def wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise TimeoutError(what)
        time.sleep(0.2)


def run_status(port: int, run_id: int) -> dict:
    return call(port, "GET", f"/api/runs/{run_id}")


async def client(port: int, paths: list[bytes], stop_at: float, latencies: list[float]) -> None:
    """One keep-alive connection sending the requests one after another, timing each."""
    reader, writer = await asyncio.open_connection("127.0.0.1", port)
    turn = 0
    while time.perf_counter() < stop_at:
        started = time.perf_counter()
        writer.write(paths[turn % len(paths)])
        turn += 1
        head = await reader.readuntil(b"\r\n\r\n")
        status = int(head.split(b" ", 2)[1])
        length = next(
            int(line.split(b":", 1)[1])
            for line in head.split(b"\r\n")
            if line.lower().startswith(b"content-length")
        )
        await reader.readexactly(length)
        if status != 200:
            raise RuntimeError(f"HTTP {status}")
        latencies.append(time.perf_counter() - started)
    writer.close()


def load(port: int, run_id: int, clients: int, seconds: float) -> dict[str, float]:
    paths = [
        f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nAuthorization: Bearer {TOKEN}\r\n\r\n".encode()
        for path in (f"/api/runs/{run_id}", f"/api/runs/{run_id}/episodes")
    ]
    latencies: list[float] = []

    async def main() -> None:
        stop_at = time.perf_counter() + seconds
        await asyncio.gather(*(client(port, paths, stop_at, latencies) for _ in range(clients)))

    started = time.perf_counter()
    asyncio.run(main())
    wall = time.perf_counter() - started
    ms = np.asarray(latencies) * 1000
    return {
        "p50_ms": round(float(np.percentile(ms, 50)), 2),
        "p99_ms": round(float(np.percentile(ms, 99)), 2),
        "rps": round(len(ms) / wall, 1),
        "requests": len(ms),
    }


def line(figures: dict[str, float]) -> str:
    return f"p50 {figures['p50_ms']:7.2f} ms   p99 {figures['p99_ms']:7.2f} ms   {figures['rps']:8.1f} req/s"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clients", type=int, default=32)
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument(
        "--reference-episodes", type=int, default=300, help="episodes of the run the clients read"
    )
    args = parse_args(parser, clients=4, seconds=0.5, reference_episodes=20)

    data = Path(tempfile.mkdtemp(prefix="lcn-bench-api-"))
    server, base = start_lcn_serve(data, token=TOKEN)
    port = int(base.rsplit(":", 1)[1])
    try:
        # a finished run with a realistic number of episodes to read
        read_id = call(
            port,
            "POST",
            "/api/runs",
            {"preset": "thesis", "stage": 1, "episodes": args.reference_episodes, "eval_every": 10**6},
        )["id"]
        wait_for(
            lambda: run_status(port, read_id)["status"] == "succeeded",
            HANG_S,
            "the reference run did not finish",
        )
        episodes = run_status(port, read_id)["episode_count"]
        print(f"server on port {port}; reading run {read_id} ({episodes} episodes); {args.clients} clients")

        idle = load(port, read_id, args.clients, args.seconds)
        print(f"idle      {line(idle)}")

        job_id = call(port, "POST", "/api/runs", {"preset": "fast", "seed": 1})["id"]
        wait_for(
            lambda: run_status(port, job_id)["episode_count"] > 0, HANG_S, "the training job did not start"
        )
        busy = load(port, read_id, args.clients, args.seconds)
        still = run_status(port, job_id)
        assert still["status"] == "running", f"the job ended during the measurement: {still['status']}"
        print(f"with job  {line(busy)}   (job {job_id}: {still['episode_count']} episodes recorded so far)")
        live = load(port, job_id, args.clients, args.seconds)  # a live run: answers at most 0.5 s old
        print(
            f"live run  {line(live)}"
            "   (reading the running job itself, answers recomputed every 0.5 s; no goal)"
        )
        call(port, "POST", f"/api/runs/{job_id}/cancel")
        ratio = round(busy["p99_ms"] / idle["p99_ms"], 3)
        print(f"p99 ratio (with job / idle): {ratio}")
        result = {
            "idle": {k: idle[k] for k in ("p50_ms", "p99_ms", "rps")},
            "with_job": {k: busy[k] for k in ("p50_ms", "p99_ms", "rps")},
            "p99_ratio": ratio,
        }
        print(json.dumps(result))
    finally:
        server.terminate()
        server.wait(timeout=30)


if __name__ == "__main__":
    main()
