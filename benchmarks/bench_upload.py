"""How long a person waits for a video's first frame after an upload, first upload and later ones.

Runs the real server (``lcn serve``), makes the panel's first request (the Runs page) as soon as
``/health`` answers, then uploads a 10 s strip video (383 KiB, as the browser test's)
``--uploads`` times. For each: the time from the
request to the upload's reply (the bytes go up, the inspector process reads the file and writes
its first frame) and to ``first-frame.png`` received. The baseline, measured in the same run: what
the first upload paid when the inspector was started on first use (a fresh inspector process
spawned, then the same file inspected), against an inspector already warm.

Goal: on an idle machine the first upload's frame within 1 s of the upload, as fast as the later
ones. ``--smoke`` runs two uploads (the test suite runs it so the bench cannot rot).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

from app.upload_inspector import UploadInspector
from benchmarks.smoke import parse_args
from lcn_core.vision.synthetic_strips import StripGeometry, render_strip, write_video
from tests.serving import lcn_serve

TOKEN = "bench-upload-token-0123456789abcdef"


def strip_video(folder: Path) -> Path:
    geometry = StripGeometry(base=(240.0, 260.0), axis_deg=90.0)
    t = np.arange(0.0, 10.0, 1 / 10)
    angles = np.where(
        t < 3.0, np.clip(150.0 * (t - 1.0), 0.0, 200.0), np.clip(200.0 - 40.0 * (t - 3.0), 0, 200)
    )
    return write_video([render_strip(a, geometry) for a in angles], folder / "strip.avi", fps=10.0)


def ms(seconds: float) -> str:
    return f"{seconds * 1000:.0f} ms"


def upload_once(client: httpx.Client, video: bytes) -> tuple[float, float]:
    """Seconds to the upload's reply, and to its first frame received."""
    started = time.perf_counter()
    reply = client.post("/api/analyses/uploads", params={"filename": "strip.avi"}, content=video)
    replied = time.perf_counter()
    reply.raise_for_status()
    frame = client.get(f"/api/analyses/uploads/{reply.json()['upload_id']}/first-frame.png")
    frame.raise_for_status()
    assert frame.content.startswith(b"\x89PNG")
    return replied - started, time.perf_counter() - started


def inspector_start_costs(path: Path, repeats: int) -> tuple[list[float], list[float]]:
    """Inspecting ``path`` with a freshly spawned inspector (the old first upload) and with a warm one."""

    async def measure() -> tuple[list[float], list[float]]:
        cold, warm = [], []
        for _ in range(repeats):
            inspector = UploadInspector()
            started = time.perf_counter()
            await inspector.inspect(path)  # start() on first use: spawn, import, inspect
            cold.append(time.perf_counter() - started)
            started = time.perf_counter()
            await inspector.inspect(path)
            warm.append(time.perf_counter() - started)
            inspector.close()
        return cold, warm

    return asyncio.run(measure())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--uploads", type=int, default=10)
    parser.add_argument("--baseline-repeats", type=int, default=3)
    args = parse_args(parser, uploads=2, baseline_repeats=1)
    with tempfile.TemporaryDirectory() as folder:
        video_path = strip_video(Path(folder))
        video = video_path.read_bytes()
        print(f"video: {len(video) / 1024:.0f} KiB")
        with (
            lcn_serve(Path(folder) / "data", token=TOKEN, viser="false") as base,
            httpx.Client(base_url=base, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=120) as client,
        ):
            started = time.perf_counter()
            client.get("/api/runs").raise_for_status()  # the panel's Runs page, open before any upload
            opened = time.perf_counter() - started
            times = [upload_once(client, video) for _ in range(args.uploads)]
        print(f"the panel's first request (GET /api/runs): {ms(opened)}")
        first_reply, first_frame = times[0]
        print(f"first upload after the server answered: reply {ms(first_reply)}, frame {ms(first_frame)}")
        later = [frame for _, frame in times[1:]]
        print(
            f"later uploads ({len(later)}): frame median {ms(statistics.median(later))}, max {ms(max(later))}"
        )
        cold, warm = inspector_start_costs(video_path, args.baseline_repeats)
    ratio = first_frame / statistics.median(later)
    cold_s, warm_s = statistics.median(cold), statistics.median(warm)
    print(f"baseline: inspector started on first use {ms(cold_s)}, warm {ms(warm_s)}")
    print(f"first upload's frame / later uploads' median: {ratio:.2f}")
    print(
        json.dumps(
            {
                "video_kib": round(len(video) / 1024),
                "first_request_s": round(opened, 4),
                "first_frame_s": round(first_frame, 4),
                "later_frame_median_s": round(statistics.median(later), 4),
                "first_over_later": round(ratio, 2),
                "cold_inspector_s": round(cold_s, 4),
                "warm_inspector_s": round(warm_s, 4),
            }
        )
    )


if __name__ == "__main__":
    main()
