"""How fast and how surely the rig is made safe: e-stop latency, the SC10's dead-man, shutdown.

Runs the real server (``lcn serve``, the simulated rig) whose two KDC101s and SC10 shutter
controller are this process's emulators on real TCP sockets, so the device-side moments are
read from the devices themselves (both processes share the machine's monotonic clock):

1. **e-stop latency**: a 5 s fire of the middle leg is started, and once the emulated shutter is
   open ``POST /api/rig/estop`` is sent; the latency is from just before the request to the later
   of "the SC10 shut" and "both KDC101s received MOVE_STOP". ``--trials`` times idle, then as
   many again while a ``fast`` training job runs in its worker and the largest allowed analysis
   upload (``--upload-mib``, 512 by default: the server's cap) is sent and parsed over and over;
   then while JSON bodies of 19 MiB (refused unread since the 1 MiB cap; before, parsed on the
   event loop: 1.9 s of e-stop delay) and of 1000 KiB (parsed) go to ``/api/runs/validate``;
   then while an 8000 x 8000 video is uploaded (decoded by the inspector process) and its
   ``first-frame.png`` fetched over and over (before: decoded on the event loop, 1.85 s).
2. **SIGKILL mid-fire**: a 2 s fire, the server SIGKILLed 0.5 s into it; how long the shutter
   stayed open (the SC10's own timer must shut it: goal at most the on-time + 20 ms).
3. **Shutdown**: a closed loop firing and an event stream open, then SIGINT: when the beam was
   shut after the signal (goal < 1 s) and when the process had exited (goal < 5 s).

Prints each phase and a final JSON line. Goal: e-stop p99 < 50 ms in every phase. ``--smoke``
runs every phase with a few trials and small loads (the test suite runs it so it cannot rot).
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np

from benchmarks.smoke import parse_args
from lcn_core.rig.apt.codec import MsgId
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.apt.emulator_transports import Kdc101TcpServer
from lcn_core.rig.shutter.emulator import LineTcpServer
from lcn_core.rig.shutter.sc10_model import Sc10Model
from lcn_core.rig.steering import LinearSteering
from tests.serving import start_lcn_serve
from tests.waiting import HANG_S

TOKEN = "bench-safety-token-0123456789abcdef"
Span = tuple[float, float, int]  # an upload: started, ended (monotonic s), HTTP status


class Devices:
    """Two emulated KDC101s that log when MOVE_STOP arrives, and an emulated SC10."""

    def __init__(self) -> None:
        centre = LinearSteering().to_motor(45.0, 35.0)  # the twin's workspace centre, in motor mm
        self.stops: list[list[float]] = [[], []]
        self.axes = []
        for index, (serial, start) in enumerate(zip((27000001, 27000002), centre, strict=True)):
            model = Kdc101Model(Kdc101Config(serial=serial, start_mm=start))
            handle = model.handle

            def logged(frame, handle=handle, log=self.stops[index]):
                if frame.msg_id == MsgId.MOT_MOVE_STOP:
                    log.append(time.monotonic())
                return handle(frame)

            model.handle = logged
            self.axes.append(Kdc101TcpServer(model).start())
        self.shutter = LineTcpServer(Sc10Model()).start()

    @property
    def beam(self):
        return self.shutter.model.beam

    def close(self) -> None:
        for server in (*self.axes, self.shutter):
            server.close()


def start_server(data_dir: Path, devices: Devices) -> tuple[subprocess.Popen, str]:
    rig = {"rig_x_port": devices.axes[0].url, "rig_y_port": devices.axes[1].url}
    return start_lcn_serve(data_dir, token=TOKEN, **rig, laser="sc10", laser_port=devices.shutter.url)


def client(base: str) -> httpx.Client:
    return httpx.Client(base_url=base, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=60)


def take_lease(api: httpx.Client) -> None:
    api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "bench"}).json()["lease_id"]


def wait(predicate, timeout: float, what: str) -> None:
    """Until ``predicate()`` (a guard against a hang: every time measured comes from the devices'
    own logs, so a busy machine makes a figure worse, never the benchmark fail)."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out waiting for {what}")
        time.sleep(0.0005)


def estop_trials(api: httpx.Client, devices: Devices, trials: int) -> list[float]:
    take_lease(api)  # a phase before may have outlasted the lease (a 512 MiB upload takes minutes)
    latencies = []
    for _ in range(trials):
        api.post("/api/rig/reset")
        if api.post("/api/rig/arm").status_code != 200:
            raise RuntimeError("could not arm the rig")
        fire = threading.Thread(
            target=api.post, args=("/api/rig/fire",), kwargs={"json": {"leg": 2, "duration_s": 5}}
        )
        fire.start()
        wait(lambda: devices.beam.open, HANG_S, "the shutter to open")
        stops_before = [len(log) for log in devices.stops]
        started = time.monotonic()
        answer = api.post("/api/rig/estop")
        if answer.status_code != 200:
            raise RuntimeError(f"e-stop answered {answer.status_code}: {answer.text}")
        wait(
            lambda before=stops_before: (
                not devices.beam.open
                and all(len(log) > n for log, n in zip(devices.stops, before, strict=True))
            ),
            HANG_S,
            "laser off and both axes stopped",
        )
        closed = devices.beam.openings[-1][1]
        stopped = [log[n] for log, n in zip(devices.stops, stops_before, strict=True)]
        latencies.append((max(closed, *stopped) - started) * 1000)
        fire.join(30)
    return latencies


def summary(latencies: list[float]) -> dict[str, float]:
    values = np.asarray(latencies)
    return {
        "trials": len(values),
        "p50_ms": round(float(np.percentile(values, 50)), 2),
        "p99_ms": round(float(np.percentile(values, 99)), 2),
        "max_ms": round(float(values.max()), 2),
    }


def keep_uploading(
    base: str, path: Path, stop: threading.Event, spans: list[tuple[float, float, int]]
) -> None:
    """Upload ``path`` again and again until ``stop``; (started, ended, status) of each upload."""
    with client(base) as api:
        while not stop.is_set():
            started = time.monotonic()
            with path.open("rb") as body:
                answer = api.post(
                    "/api/analyses/uploads",
                    params={"filename": "load.csv"},
                    content=body,
                    headers={"Content-Type": "application/octet-stream"},
                    timeout=900,
                )
            spans.append((started, time.monotonic(), answer.status_code))


def keep_posting_json(base: str, stop: threading.Event, counts: dict[int, int], big_mib: int) -> None:
    """Alternate a ``big_mib`` MiB JSON body and one just under the cap to /api/runs/validate."""
    big = b'{"preset": "fast", "tags": ["' + b"x" * (big_mib * 2**20) + b'"]}'
    fits = b'{"preset": "fast", "tags": ["' + b"x" * (1000 * 1024 - 64) + b'"]}'
    with client(base) as api:
        for body in itertools.cycle((big, fits)):
            if stop.is_set():
                return
            try:
                code = api.post(
                    "/api/runs/validate", content=body, headers={"Content-Type": "application/json"}
                ).status_code
            except httpx.HTTPError:  # refused before the body was all sent: the server closed
                code = 0
            counts[code] = counts.get(code, 0) + 1


def make_big_video(path: Path, side: int) -> None:
    import cv2

    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (side, side), False)
    ramp = (np.add.outer(np.arange(side), np.arange(side)) % 256).astype(np.uint8)
    for _ in range(3):
        writer.write(ramp)
    writer.release()


def keep_fetching_frames(base: str, video: Path, stop: threading.Event, counts: dict[int, int]) -> None:
    """Upload ``video``, then fetch its first frame over and over, uploading it again now and then."""
    with client(base) as api:
        while not stop.is_set():
            upload = api.post(
                "/api/analyses/uploads",
                params={"filename": "big.avi"},
                content=video.read_bytes(),
                headers={"Content-Type": "application/octet-stream"},
                timeout=900,
            )
            counts[upload.status_code] = counts.get(upload.status_code, 0) + 1
            if upload.status_code != 201:
                continue
            for _ in range(5):
                if stop.is_set():
                    return
                frame = api.get(f"/api/analyses/uploads/{upload.json()['upload_id']}/first-frame.png")
                counts[frame.status_code] = counts.get(frame.status_code, 0) + 1


def under_load(api, devices, trials: int, load, name: str) -> dict[str, object]:
    """E-stop trials while ``load(stop)`` runs on a thread of its own."""
    stop = threading.Event()
    loader = threading.Thread(target=load, args=(stop,), daemon=True)
    loader.start()
    time.sleep(1.0)  # the load is under way
    latencies = estop_trials(api, devices, trials)
    stop.set()
    loader.join(900)
    result = summary(latencies)
    print(f"e-stop, {name}:", result, flush=True)
    return result


def busy_share(spans: list[Span], start: float, end: float) -> float:
    """The share of [start, end] during which an upload was being sent or parsed (a span still
    open at ``end`` counts to ``end``)."""
    covered = sum(max(0.0, min(b, end) - max(a, start)) for a, b, _ in spans)
    return covered / (end - start)


def make_csv(path: Path, mib: int) -> None:
    rows = "".join(f"{i * 0.001:.3f},{51 + (i % 240) * 0.5:.2f}\n" for i in range(50_000)).encode()
    target = mib * 2**20 - 64
    with path.open("wb") as handle:
        handle.write(b"time_s,angle_deg\n")
        written = 0
        while written + len(rows) <= target:
            handle.write(rows)
            written += len(rows)


@contextlib.contextmanager
def armed_server(data_dir: Path) -> Iterator[tuple[subprocess.Popen, str, httpx.Client, Devices]]:
    """A server on fresh emulated devices, with the lease taken and the rig armed."""
    devices = Devices()
    process, base = start_server(data_dir, devices)
    try:
        with client(base) as api:
            take_lease(api)
            api.post("/api/rig/arm")
            yield process, base, api, devices
    finally:
        if process.poll() is None:
            process.kill()
        devices.close()


def sigkill_mid_fire(data_dir: Path) -> dict[str, float]:
    with armed_server(data_dir) as (process, _, api, devices):
        threading.Thread(
            target=lambda: _ignore(api.post, "/api/rig/fire", json={"leg": 2, "duration_s": 2.0}),
            daemon=True,
        ).start()
        wait(lambda: devices.beam.open, HANG_S, "the shutter to open")
        time.sleep(0.5)
        process.send_signal(signal.SIGKILL)
        process.wait(10)
        wait(lambda: not devices.beam.open, HANG_S, "the SC10 to shut by itself")
        opened, closed = devices.beam.openings[-1]
        return {
            "on_time_s": 2.0,
            "open_s": round(closed - opened, 4),
            "over_ms": round((closed - opened - 2.0) * 1000, 2),
        }


def _ignore(call, *args, **kwargs) -> None:
    with contextlib.suppress(httpx.HTTPError):
        call(*args, **kwargs)


def shutdown(data_dir: Path) -> dict[str, float]:
    with armed_server(data_dir) as (process, base, api, devices):
        launch = {"baseline": "greedy", "episodes": 100, "fire_duration_s": 1.5, "frame_period_s": 5.0}
        run = api.post("/api/rig/runs", json=launch).json()
        with httpx.stream(
            "GET",
            f"{base}/api/runs/{run['id']}/events",
            headers={"Authorization": f"Bearer {TOKEN}"},
            timeout=30,
        ) as events:
            next(events.iter_lines())
            wait(lambda: devices.beam.open, HANG_S, "a closed-loop fire")
            signalled = time.monotonic()
            process.send_signal(signal.SIGINT)
            wait(lambda: not devices.beam.open, HANG_S, "the beam to shut")
            shut = devices.beam.openings[-1][1] - signalled
            process.wait(HANG_S)
            exited = time.monotonic() - signalled
        reopened = any(opened > signalled for opened, _ in devices.beam.openings)
        return {
            "beam_shut_after_s": round(shut, 4),
            "exited_after_s": round(exited, 3),
            "opened_after_signal": reopened,
        }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--upload-mib", type=int, default=512)
    parser.add_argument("--json-mib", type=int, default=19, help="the large JSON body of the body load")
    parser.add_argument("--frame-side", type=int, default=8000, help="the big video's frame, pixels")
    args = parse_args(parser, trials=5, upload_mib=8, json_mib=2, frame_side=1000)
    results: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        devices = Devices()
        (root / "estop").mkdir()
        process, base = start_server(root / "estop", devices)
        try:
            with client(base) as api:
                take_lease(api)
                idle = estop_trials(api, devices, args.trials)
                results["estop_idle"] = summary(idle)
                print("e-stop, idle:", results["estop_idle"], flush=True)

                job = api.post("/api/runs", json={"preset": "fast", "stage": 4, "steps": 50_000_000})
                if job.status_code != 202:
                    raise RuntimeError(f"training launch answered {job.status_code}: {job.text}")
                csv = root / "load.csv"
                make_csv(csv, args.upload_mib)
                stop, spans = threading.Event(), []
                uploader = threading.Thread(target=keep_uploading, args=(base, csv, stop, spans), daemon=True)
                uploader.start()
                wait(
                    lambda: api.get(f"/api/runs/{job.json()['id']}").json()["status"] == "running",
                    HANG_S,
                    "the job",
                )
                time.sleep(3.0)  # the upload is being parsed, the worker is training
                began = time.monotonic()
                loaded = estop_trials(api, devices, args.trials)
                ended = time.monotonic()
                stop.set()
                uploader.join(900)
                results["estop_loaded"] = {
                    **summary(loaded),
                    "upload_mib": args.upload_mib,
                    "uploads_s_and_status": [[round(b - a, 1), code] for a, b, code in spans],
                    "upload_busy_share": round(busy_share(spans, began, ended), 3),
                    "phase_s": round(ended - began, 1),
                }
                print("e-stop, training + upload parsing:", results["estop_loaded"], flush=True)
                api.post(f"/api/runs/{job.json()['id']}/cancel")

                bodies: dict[int, int] = {}
                results["estop_large_bodies"] = {
                    **under_load(
                        api,
                        devices,
                        args.trials,
                        lambda stop: keep_posting_json(base, stop, bodies, args.json_mib),
                        f"JSON bodies of {args.json_mib} MiB and 1000 KiB",
                    ),
                    "answers": bodies,
                }
                video, frames = root / "big.avi", {}
                make_big_video(video, args.frame_side)
                results["estop_frame_decode"] = {
                    **under_load(
                        api,
                        devices,
                        args.trials,
                        lambda stop: keep_fetching_frames(base, video, stop, frames),
                        f"{args.frame_side} x {args.frame_side} uploads and first frames",
                    ),
                    "answers": frames,
                    "video_mib": round(video.stat().st_size / 2**20, 1),
                }
        finally:
            process.send_signal(signal.SIGINT)
            process.wait(30)
            devices.close()
        (root / "kill").mkdir()
        results["sigkill_mid_fire"] = sigkill_mid_fire(root / "kill")
        print("SIGKILL mid-fire:", results["sigkill_mid_fire"], flush=True)
        (root / "shutdown").mkdir()
        results["shutdown"] = shutdown(root / "shutdown")
        print("SIGINT with a stream and a closed loop:", results["shutdown"], flush=True)
    print(json.dumps(results))


if __name__ == "__main__":
    main()
