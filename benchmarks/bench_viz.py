"""How quickly the viser scene shows a rig change, and what the dashboard's relay costs.

A real ``lcn serve`` (simulated rig). Two websocket clients watch the scene at once: one
connected straight to viser's loopback port (the baseline), one through the dashboard's
authenticated relay at ``/viser``. Each of ``--jogs`` REST jogs of the laser moves the spot; the
latency is from the jog's HTTP reply to the first scene message each client receives after it
(the scene's clock follows the rig every 100 ms, so about 50 ms is expected on average). The ratio
relay / direct is what the relay adds.

Final JSON line ``{"jog_to_scene_ms": {"direct": {...}, "relay": {...}}, "relay_ratio_p50": ..}``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import websockets

from app.console import RigClient

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # the tests' real-server helper
from tests.serving import lcn_serve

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


async def first_message_after(socket, timeout: float = 2.0) -> float:
    await asyncio.wait_for(socket.recv(), timeout)
    return time.perf_counter()


async def measure(base: str, jogs: int) -> dict[str, np.ndarray]:
    client = RigClient(base, TOKEN)
    client.take_lease("bench", join=False)
    viser_port = client.call("GET", "/api/viz/scene")["port"]
    ws_base = base.replace("http://", "ws://")
    direct = await websockets.connect(f"ws://127.0.0.1:{viser_port}", subprotocols=[PROTOCOL], max_size=None)
    relay = await websockets.connect(
        f"{ws_base}/viser",
        subprotocols=[PROTOCOL],
        additional_headers={"Authorization": f"Bearer {TOKEN}"},
        max_size=None,
    )
    latencies: dict[str, list[float]] = {"direct": [], "relay": []}
    phases = np.random.default_rng(0).uniform(0.0, 0.1, jogs)
    try:
        await asyncio.gather(drain(direct, 2.0), drain(relay, 2.0))
        for i in range(jogs):
            step = 0.2 if i % 2 == 0 else -0.2
            waiting = [asyncio.create_task(first_message_after(s)) for s in (direct, relay)]
            await asyncio.to_thread(client.call, "POST", "/api/rig/jog", {"dx_mm": step, "dy_mm": 0.0})
            replied = time.perf_counter()
            arrived = await asyncio.gather(*waiting)
            for name, moment in zip(("direct", "relay"), arrived, strict=True):
                latencies[name].append(max(0.0, moment - replied) * 1000)
            await asyncio.gather(drain(direct, 0.25), drain(relay, 0.25))
            await asyncio.sleep(float(phases[i]))  # a random phase against the scene's 100 ms clock
    finally:
        await direct.close()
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
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as data, lcn_serve(Path(data), token=TOKEN) as base:
        latencies = asyncio.run(measure(base, args.jogs))
    direct, relay = figures(latencies["direct"]), figures(latencies["relay"])
    ratio = round(relay["p50"] / direct["p50"], 3) if direct["p50"] else float("nan")
    print(f"jog -> scene message, {args.jogs} jogs")
    print(f"  direct to viser (baseline): p50 {direct['p50']:7.2f} ms  p99 {direct['p99']:7.2f} ms")
    print(f"  through the relay:          p50 {relay['p50']:7.2f} ms  p99 {relay['p99']:7.2f} ms")
    print(f"  relay / direct (p50): {ratio}")
    print(json.dumps({"jog_to_scene_ms": {"direct": direct, "relay": relay}, "relay_ratio_p50": ratio}))


if __name__ == "__main__":
    main()
