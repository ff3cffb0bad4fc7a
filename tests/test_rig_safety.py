"""Rig safety against a real ``lcn serve`` on the simulated rig: stop and e-stop cancel the queue,
one closed loop at a time on an armed rig only."""

from __future__ import annotations

import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from tests.serving import served_module
from tests.waiting import HANG_S

TOKEN = "safety-token-0123456789abcdef"
pytestmark = pytest.mark.slow


server = served_module("safety", TOKEN, viser="false")


@pytest.fixture
def api(server):
    with httpx.Client(
        base_url=server, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=HANG_S
    ) as client:
        lease = client.post("/api/rig/lease", json={"holder": "safety-test"}).json()["lease_id"]
        client.headers["X-Rig-Lease"] = lease
        client.post("/api/rig/reset")
        yield client
        client.post("/api/rig/stop")
        client.post("/api/rig/disarm")
        client.delete("/api/rig/lease")


def in_background(pool: ThreadPoolExecutor, api: httpx.Client, path: str, body: dict):
    """POST in the background and wait until the rig has it (running or queued), so the
    commands queue in this order whatever the machine's load."""
    queued = api.get("/api/rig").json()["commands"]
    future = pool.submit(api.post, path, json=body)
    deadline = time.monotonic() + HANG_S
    while api.get("/api/rig").json()["commands"] <= queued:
        assert time.monotonic() < deadline and not future.done(), "the command never reached the rig"
        time.sleep(0.01)
    return future


def test_stop_cancels_queued_fires_which_answer_409(api):
    assert api.post("/api/rig/arm").status_code == 200
    before = api.get("/api/rig").json()["fires"]
    with ThreadPoolExecutor(3) as pool:
        fires = [in_background(pool, api, "/api/rig/fire", {"leg": 2, "duration_s": 2.0}) for _ in range(3)]
        stopped = api.post("/api/rig/stop")
        assert stopped.status_code == 200
        answers = [future.result() for future in fires]
    assert [a.status_code for a in answers] == [409, 409, 409]
    assert all("cancelled by stop" in a.json()["message"] for a in answers)
    time.sleep(2.5)  # long enough for the queued 2 s fires to have run, had they not been cancelled
    state = api.get("/api/rig").json()
    assert state["fires"] - before <= 1 and state["interlock"] == "armed"  # only the first opened


def test_estop_cancels_queued_moves_and_keeps_its_reason(api):
    assert api.post("/api/rig/arm").status_code == 200
    with ThreadPoolExecutor(4) as pool:
        gotos = [
            in_background(pool, api, "/api/rig/goto", {"x_mm": x, "y_mm": 70.0}) for x in (80.0, 25.0, 80.0)
        ]
        assert api.post("/api/rig/estop").status_code == 200
        after = api.get("/api/rig").json()["motor_mm"]
        answers = [future.result() for future in gotos]
    assert [a.status_code for a in answers] == [409, 409, 409]
    assert all("cancelled by e-stop" in a.json()["message"] for a in answers)
    time.sleep(0.5)
    state = api.get("/api/rig").json()
    assert state["motor_mm"] == pytest.approx(after, abs=1e-3)  # nothing moved after the e-stop's reply
    assert state["interlock"] == "estopped" and state["reason"] == "e-stop pressed"


def test_one_closed_loop_at_a_time_and_only_on_an_armed_rig(api):
    launch = {"baseline": "greedy", "episodes": 50, "fire_duration_s": 0.05}
    refused = api.post("/api/rig/runs", json=launch)
    assert refused.status_code == 409 and "needs an armed rig" in refused.json()["message"]
    assert api.get("/api/rig").json()["interlock"] == "disarmed"  # it did not arm by itself
    assert api.post("/api/rig/arm").status_code == 200
    barrier = threading.Barrier(2)

    def launch_one() -> httpx.Response:
        barrier.wait()
        return api.post("/api/rig/runs", json=launch)

    with ThreadPoolExecutor(2) as pool:
        answers = list(pool.map(lambda _: launch_one(), range(2)))
    codes = sorted(a.status_code for a in answers)
    assert codes == [202, 409], [a.text for a in answers]
    running = next(a for a in answers if a.status_code == 202).json()["id"]
    second = next(a for a in answers if a.status_code == 409).json()["message"]
    assert (
        f"closed-loop run {running} is running" in second or "another closed-loop run is starting" in second
    )
    assert api.post("/api/rig/stop").status_code == 200  # a stop ends the closed loop
    deadline = time.monotonic() + HANG_S
    while (run := api.get(f"/api/runs/{running}").json())["status"] == "running":
        assert time.monotonic() < deadline, "the closed loop kept running after the stop"
        time.sleep(0.2)
    assert run["status"] == "cancelled"
