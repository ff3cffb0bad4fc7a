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

pytestmark = pytest.mark.slow
TOKEN = "deadman-token-0123456789abcdef"


@contextmanager
def serve_with_sc10(tmp_path: Path) -> Iterator[tuple[subprocess.Popen, httpx.Client, Sc10Model]]:
    shutter = LineTcpServer(Sc10Model()).start()
    settings = {"token": TOKEN, "laser": "sc10", "laser_port": shutter.url, "viser": "false"}
    try:
        with (
            lcn_serve_process(tmp_path, **settings) as (process, base),
            httpx.Client(base_url=base, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=30) as api,
        ):
            api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "t"}).json()["lease_id"]
            assert api.post("/api/rig/arm").status_code == 200
            yield process, api, shutter.model
    finally:
        shutter.close()


def wait_open(model: Sc10Model, timeout: float = 20.0) -> float:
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
        process.wait(10)
        time.sleep(2.2)
        _, closed = model.openings[-1]
        assert closed is not None, "the beam stayed on after the host died"
        assert closed - opened <= 2.0 + 0.02
        firing.join(10)


@pytest.mark.parametrize("second_signal", [False, True])
def test_sigint_with_a_stream_open_and_a_closed_loop_running(tmp_path, second_signal):
    with serve_with_sc10(tmp_path) as (process, api, model):
        launch = {"baseline": "greedy", "episodes": 100, "fire_duration_s": 1.5, "frame_period_s": 5.0}
        run = api.post("/api/rig/runs", json=launch)
        assert run.status_code == 202, run.text
        stream = httpx.stream(
            "GET",
            f"{api.base_url}/api/runs/{run.json()['id']}/events",
            headers={"Authorization": f"Bearer {TOKEN}"},
            timeout=30,
        )
        with stream as events:
            next(events.iter_lines())  # the stream is open
            wait_open(model)
            signalled = time.monotonic()
            process.send_signal(signal.SIGINT)
            if second_signal:
                time.sleep(0.2)
                process.send_signal(signal.SIGINT)  # impatient: the rig's shutdown must not be skipped
            deadline = signalled + 1.0
            while model.beam.open:
                assert time.monotonic() < deadline, "the beam was still on a second after SIGINT"
                time.sleep(0.005)
            process.wait(timeout=5 - (time.monotonic() - signalled))
        exited = time.monotonic() - signalled
        assert exited < 5, f"the server took {exited:.1f} s to exit"
        assert all(closed is not None and closed <= signalled + 1.0 for _, closed in model.openings)
        assert model.openings[-1][0] < signalled  # nothing opened after the signal
