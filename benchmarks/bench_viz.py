"""How quickly the viser scene shows a rig change, through the dashboard's relay.

A real ``lcn serve`` (simulated rig). A websocket client watches the scene through the
dashboard's authenticated relay at ``/viser`` (viser's own port answers only the relay, which
holds its secret in memory: docs/safety.md). Each of ``--jogs`` REST jogs of the laser moves the
spot; the latency is from the jog's HTTP reply to the first scene message after it (the scene's
clock follows the rig every 100 ms, so about 50 ms is expected on average). The baseline is the
jog's own HTTP round trip, measured on the same requests.

Final JSON line ``{"jog_to_scene_ms": {...}, "jog_reply_ms": {...}, "scene_over_reply_p50": ..}``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import websockets

from app.console import RigClient
from benchmarks.smoke import parse_args
from tests.serving import lcn_serve
from tests.waiting import HANG_S

TOKEN = "bench-viz-token-0123456789"
PROTOCOL = "viser-v1.1.1"


async def drain(socket, seconds: float) -> None:
    """Read whatever arrives within ``seconds`` (the scene's replay on connect, stragglers)."""
    deadline = time.perf_counter() + seconds
    while (left := deadline - time.perf_counter()) > 0:
        try:
            await asyncio.wait_for(socket.recv(), left)
        except TimeoutError:
            return


async def first_message_after(socket, timeout: float = HANG_S) -> float:
    await asyncio.wait_for(socket.recv(), timeout)
    return time.perf_counter()


async def measure(base: str, jogs: int) -> dict[str, np.ndarray]:
    client = RigClient(base, TOKEN)
    client.take_lease("bench", join=False)
    ws_base = base.replace("http://", "ws://")
    relay = await websockets.connect(
        f"{ws_base}/viser",
        subprotocols=[PROTOCOL],
        additional_headers={"Authorization": f"Bearer {TOKEN}"},
        max_size=None,
    )
    latencies: dict[str, list[float]] = {"scene": [], "reply": []}
    phases = np.random.default_rng(0).uniform(0.0, 0.1, jogs)
    try:
        await drain(relay, 2.0)
        for i in range(jogs):
            step = 0.2 if i % 2 == 0 else -0.2
            waiting = asyncio.create_task(first_message_after(relay))
            sent = time.perf_counter()
            await asyncio.to_thread(client.call, "POST", "/api/rig/jog", {"dx_mm": step, "dy_mm": 0.0})
            replied = time.perf_counter()
            arrived = await waiting
            latencies["reply"].append((replied - sent) * 1000)
            latencies["scene"].append(max(0.0, arrived - replied) * 1000)
            await drain(relay, 0.25)
            await asyncio.sleep(float(phases[i]))  # a random phase against the scene's 100 ms clock
    finally:
        await relay.close()
    return {k: np.asarray(v) for k, v in latencies.items()}


def figures(values: np.ndarray) -> dict[str, float]:
    return {
        "p50": round(float(np.percentile(values, 50)), 2),
        "p99": round(float(np.percentile(values, 99)), 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jogs", type=int, default=200)
    args = parse_args(parser, jogs=5)
    with tempfile.TemporaryDirectory() as data, lcn_serve(Path(data), token=TOKEN) as base:
        latencies = asyncio.run(measure(base, args.jogs))
    scene, reply = figures(latencies["scene"]), figures(latencies["reply"])
    ratio = round(scene["p50"] / reply["p50"], 3) if reply["p50"] else float("nan")
    print(f"jog -> scene message through the relay, {args.jogs} jogs")
    print(f"  the jog's HTTP round trip (baseline): p50 {reply['p50']:7.2f} ms  p99 {reply['p99']:7.2f} ms")
    print(f"  reply -> scene message:                p50 {scene['p50']:7.2f} ms  p99 {scene['p99']:7.2f} ms")
    print(f"  scene / reply (p50): {ratio}")
    print(json.dumps({"jog_to_scene_ms": scene, "jog_reply_ms": reply, "scene_over_reply_p50": ratio}))


if __name__ == "__main__":
    main()
