"""The beam is shut by the device when the host dies, and by the host first when it is told to
stop: a real ``lcn serve`` driving the twin's rig through the SC10 emulator on a real socket."""

from __future__ import annotations

import signal
import subprocess
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import pytest

from lcn_core.rig.shutter.emulator import LineTcpServer
from lcn_core.rig.shutter.sc10_model import Sc10Model
from tests.serving import lcn_serve_process
from tests.waiting import HANG_S, eventually

pytestmark = pytest.mark.slow
TOKEN = "deadman-token-0123456789abcdef"


@contextmanager
def serve_with_sc10(tmp_path: Path) -> Iterator[tuple[subprocess.Popen, httpx.Client, Sc10Model]]:
    shutter = LineTcpServer(Sc10Model()).start()
    settings = {"token": TOKEN, "laser": "sc10", "laser_port": shutter.url, "viser": "false"}
    try:
        with (
            lcn_serve_process(tmp_path, **settings) as (process, base),
            httpx.Client(base_url=base, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=HANG_S) as api,
        ):
            api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "t"}).json()["lease_id"]
            assert api.post("/api/rig/arm").status_code == 200
            yield process, api, shutter.model
    finally:
        shutter.close()


def wait_open(model: Sc10Model, timeout: float = HANG_S) -> float:
    deadline = time.monotonic() + timeout
    while not model.beam.open:
        assert time.monotonic() < deadline, "the shutter never opened"
        time.sleep(0.002)
    return model.openings[-1][0]


def test_sigkill_mid_fire_the_controller_shuts_the_beam_on_time(tmp_path):
    with serve_with_sc10(tmp_path) as (process, api, model):

        def fire() -> None:
            with pytest.raises(httpx.RemoteProtocolError):  # the server dies before it answers
                api.post("/api/rig/fire", json={"leg": 2, "duration_s": 2.0})

        firing = threading.Thread(target=fire)
        firing.start()
        opened = wait_open(model)
        time.sleep(0.3)
        process.send_signal(signal.SIGKILL)  # no handler, no shutdown: the host is simply gone
        process.wait(HANG_S)
        _, closed = eventually(  # on the emulated device's own clock: the timer it was given
            lambda: model.openings[-1][1] is not None and model.openings[-1],
            what="the shutter closing by itself after the host died",
        )
        assert closed - opened <= 2.0 + 0.02
        firing.join(10)


@pytest.mark.parametrize("second_signal", [False, True])
def test_sigint_with_a_stream_open_and_a_closed_loop_running(tmp_path, second_signal):
    with serve_with_sc10(tmp_path) as (process, api, model):
        # fires far longer than a shutdown takes: a beam shut before its device timer was shut by it
        fire_s = 8.0
        launch = {"baseline": "greedy", "episodes": 100, "fire_duration_s": fire_s, "frame_period_s": 5.0}
        run = api.post("/api/rig/runs", json=launch)
        assert run.status_code == 202, run.text
        stream = httpx.stream(
            "GET",
            f"{api.base_url}/api/runs/{run.json()['id']}/events",
            headers={"Authorization": f"Bearer {TOKEN}"},
            timeout=HANG_S,
        )
        with stream as events:
            next(events.iter_lines())  # the stream is open
            wait_open(model)
            signalled = time.monotonic()
            process.send_signal(signal.SIGINT)
            if second_signal:
                time.sleep(0.2)
                process.send_signal(signal.SIGINT)  # impatient: the rig's shutdown must not be skipped
            opened = model.openings[-1][0]
            eventually(lambda: not model.beam.open, what="the beam shutting after SIGINT", interval=0.005)
            process.wait(timeout=HANG_S)  # how fast it goes is bench_safety's to measure
        assert all(closed is not None for _, closed in model.openings)
        closed = model.openings[-1][1]
        assert closed < opened + fire_s - 1.0, (
            "the beam ran to its device timer: the shutdown did not shut it"
        )
        assert model.openings[-1][0] < signalled  # nothing opened after the signal
