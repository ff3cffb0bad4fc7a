"""The server with the simulated rig: the lease, firing legs over HTTP, the audit log, and
``lcn console`` driven through a pseudo-terminal against a real server."""

from __future__ import annotations

import math
import os
import pty
import re
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select as sql_select

from app.config import Settings
from app.db import repository
from app.db.models import AuditEntry
from app.main import create_app
from tests.serving import dashboard, lcn_serve
from tests.waiting import HANG_S

REPO = Path(__file__).resolve().parent.parent
TOKEN = "rig-token-0123456789abcdef"


@pytest.fixture
def api(tmp_path):
    with dashboard(tmp_path, TOKEN, run_jobs=False) as client:
        yield client


def audit(api) -> list[tuple[str, str, str]]:
    with api.app.state.factory() as session:
        rows = session.scalars(sql_select(AuditEntry).order_by(AuditEntry.id)).all()
        return [(row.actor, row.command, row.result) for row in rows]


@pytest.mark.slow
def test_fire_each_leg_through_the_api(api):
    state = api.get("/api/rig").json()
    assert state["kind"] == "simulated" and state["interlock"] == "disarmed" and state["lease_holder"] is None
    refused = api.post("/api/rig/fire", json={"leg": 2, "duration_s": 0.05})
    assert refused.status_code == 409 and "take the rig lease first" in refused.json()["message"]

    lease = api.post("/api/rig/lease", json={"holder": "alice"}).json()
    other = api.post("/api/rig/lease", json={"holder": "bob"})
    assert other.status_code == 409 and "'alice' controls the rig" in other.json()["message"]
    headers = {"X-Rig-Lease": lease["lease_id"]}
    disarmed = api.post("/api/rig/fire", json={"leg": 2, "duration_s": 0.05}, headers=headers)
    assert disarmed.status_code == 409 and "disarmed" in disarmed.json()["message"]
    assert api.post("/api/rig/arm", headers=headers).json()["state"]["interlock"] == "armed"

    start = api.get("/api/rig").json()["pose"]
    forward = api.post("/api/rig/fire", json={"leg": 2, "duration_s": 0.05}, headers=headers).json()
    assert forward["fire"]["hit"] == "middle"
    assert math.dist(forward["state"]["pose"]["middle"], start["middle"]) == pytest.approx(2.0)
    left = api.post("/api/rig/fire", json={"leg": 1, "duration_s": 0.05}, headers=headers).json()
    assert left["fire"]["hit"] == "left" and left["state"]["pose"]["angle_deg"] == pytest.approx(-70.0)
    right = api.post("/api/rig/fire", json={"leg": 3, "duration_s": 0.05}, headers=headers).json()
    assert right["fire"]["hit"] == "right" and right["state"]["pose"]["angle_deg"] == pytest.approx(-45.0)
    assert right["state"]["fires"] == 3 and right["state"]["lease_holder"] == "alice"

    bad = api.post("/api/rig/goto", json={"x_mm": 99.0, "y_mm": 10.0}, headers=headers)
    assert bad.status_code == 422 and "reachable workspace" in bad.json()["message"]
    assert api.post("/api/rig/fire", json={"leg": 7}, headers=headers).status_code == 422
    spot = api.get("/api/rig").json()["spot_mm"]
    assert math.dist(spot, right["fire"]["spot_mm"]) < 1e-6  # refused input moved nothing

    # anyone may make the rig safe, lease or not
    stopped = api.post("/api/rig/estop")
    assert stopped.status_code == 200 and stopped.json()["state"]["interlock"] == "estopped"
    again = api.post("/api/rig/arm", headers=headers)
    assert again.status_code == 409 and "estopped" in again.json()["message"]
    assert api.post("/api/rig/reset", headers=headers).json()["state"]["interlock"] == "disarmed"

    entries = audit(api)
    commands = [(command, result.split(":")[0]) for _, command, result in entries]
    assert ("fire", "LeaseConflict") in commands and ("fire", "RigRefused") in commands
    assert commands.count(("fire", "ok")) == 3 and ("goto", "ConfigError") in commands
    assert ("estop", "ok") in commands and ("lease", "granted") in commands
    assert all(actor == "alice" for actor, command, result in entries if command == "fire" and result == "ok")


def test_without_a_rig_the_endpoints_say_so(tmp_path):
    settings = Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False, rig="none")
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as api:
        api.headers["Authorization"] = f"Bearer {TOKEN}"
        response = api.post("/api/rig/estop")
        assert response.status_code == 503 and "LCN_RIG=none" in response.json()["message"]
        assert api.post("/api/rig/fire", json={"leg": 9}).status_code == 422  # still validated first


@pytest.mark.slow
def test_lcn_console_in_a_terminal(tmp_path):
    env = {**os.environ, "LCN_DATA_DIR": str(tmp_path), "LCN_TOKEN": TOKEN, "LCN_RUN_JOBS": "false"}
    with lcn_serve(tmp_path, token=TOKEN, run_jobs="false") as base:
        leader, follower = pty.openpty()
        console = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "app.cli",
                "console",
                "--url",
                base,
                "--duration",
                "0.05",
                "--holder",
                "pty",
            ],
            cwd=REPO,
            env={**env, "TERM": "xterm"},
            stdin=follower,
            stdout=follower,
            stderr=follower,
        )
        os.close(follower)
        screen = Screen(leader)
        screen.wait_for("interlock: DISARMED")
        assert "lease: pty" in screen.wait_for("lease: pty")
        body_before = screen.body()
        screen.send("a")
        screen.wait_for("interlock: ARMED")
        screen.send("l")  # hold to move: one press, no repeats, moves until the repeats would come
        screen.wait_for("holding l: the spot moves until the key is let go")
        screen.wait_for("hold released")
        screen.send("2")
        screen.wait_for("fire middle leg: hit middle")
        assert screen.body() != body_before  # the robot moved forward
        screen.send("1")
        screen.wait_for("fire left leg: hit left")
        screen.wait_for("angle -70.0 deg")
        screen.send(" ")
        screen.wait_for("interlock: ESTOPPED")
        screen.send("1")
        screen.wait_for("fire left leg: 409")  # refused while e-stopped
        screen.send("q")
        assert console.wait(20) == 0
        screen.drain()
        assert "console closed" in screen.text
        os.close(leader)


class Screen:
    """What the console wrote to its terminal."""

    def __init__(self, fd: int) -> None:
        self.fd, self.text = fd, ""

    def send(self, keys: str) -> None:
        os.write(self.fd, keys.encode())

    def drain(self, wait: float = 0.2) -> None:
        while select.select([self.fd], [], [], wait)[0]:
            try:
                chunk = os.read(self.fd, 65536)
            except OSError:
                return
            if not chunk:
                return
            self.text += chunk.decode(errors="replace")

    def wait_for(self, fragment: str, timeout: float = HANG_S) -> str:
        deadline = time.monotonic() + timeout
        while fragment not in self.last_frame():
            assert time.monotonic() < deadline, (
                f"{fragment!r} never appeared; last screen:\n{self.last_frame()}"
            )
            self.drain(0.1)
        return self.last_frame()

    def last_frame(self) -> str:
        return self.text.rsplit("\x1b[2J", 1)[-1]

    def body(self) -> str:
        found = re.search(r"robot: body \(([^)]*)\)", self.last_frame())
        return found.group(1) if found else ""


@pytest.mark.slow
def test_a_deploy_run_is_recorded_cancellable_and_replayable(tmp_path):
    settings = Settings(
        data_dir=tmp_path, token=TOKEN, run_jobs=False, rig_stage=4, rig_time_scale=20.0, rig_camera=True
    )
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as api:
        api.headers["Authorization"] = f"Bearer {TOKEN}"
        launch = {
            "baseline": "greedy",
            "episodes": 3,
            "fire_duration_s": 0.01,
            "frame_period_s": 5.0,
            "seed": 4,
        }
        assert api.post("/api/rig/runs", json=launch).status_code == 409  # no lease
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "deployer"}).json()[
            "lease_id"
        ]
        assert api.post("/api/rig/runs", json={**launch, "policy_id": 3}).status_code == 422  # not both
        disarmed = api.post("/api/rig/runs", json=launch)
        assert disarmed.status_code == 409 and "needs an armed rig" in disarmed.json()["message"]
        assert api.post("/api/rig/arm").status_code == 200  # arming is the operator's act
        started = api.post("/api/rig/runs", json=launch)
        assert started.status_code == 202, started.text
        run = started.json()
        assert run["kind"] == "deploy" and run["status"] == "running"
        busy = api.post("/api/rig/fire", json={"leg": 1, "duration_s": 0.01})
        assert busy.status_code == 409 and "is using the rig" in busy.json()["message"]
        deadline = time.monotonic() + HANG_S
        while (detail := api.get(f"/api/runs/{run['id']}").json())["status"] == "running":
            assert time.monotonic() < deadline
            time.sleep(0.3)
        assert detail["status"] == "succeeded", detail["error"]
        resume = api.post(f"/api/runs/{run['id']}/resume")
        assert resume.status_code == 409 and "only training runs resume" in resume.json()["message"]
        [result] = detail["evaluations"]
        assert result["episodes"] == 3 and 0 <= result["success_rate"] <= 1
        replay = api.get(f"/api/runs/{run['id']}/trajectories/0").json()
        assert replay["steps"] >= 2 and replay["poses"][1]["action"] in (0, 1, 2)
        assert replay["poses"][1]["laser_x"] is not None
        fires = [e for e in audit(api) if e[1] == "fire" and e[2].startswith("deploy run")]
        replays = [api.get(f"/api/runs/{run['id']}/trajectories/{i}").json() for i in range(3)]
        assert len(fires) == sum(1 for r in replays for pose in r["poses"] if pose["action"] is not None)
        assert all(actor == "deployer" for actor, _, _ in fires)
        with api.app.state.factory.begin() as session:  # and each is a measurement in the fire log
            logged = repository.fires_of(session, [run["id"]])
        assert len(logged) == len(fires) and all(f.on_time_s == 0.01 for f in logged)

        long = api.post("/api/rig/runs", json={**launch, "episodes": 200})
        time.sleep(1.0)
        cancel = api.post(f"/api/runs/{long.json()['id']}/cancel")
        assert cancel.status_code == 202 and cancel.json()["status"] == "cancelling"
        while (stopped := api.get(f"/api/runs/{long.json()['id']}").json())["status"] == "running":
            time.sleep(0.2)
        assert stopped["status"] == "cancelled"
        assert api.get("/api/rig").json()["interlock"] in ("armed", "disarmed")  # laser off, rig usable


def test_the_twin_refuses_a_camera_calibration_in_words(api):
    """The twin's synthetic camera is calibrated on its own grid: asking for a plate's calibration
    (any of its options, as the API passes them) is a 409 that says so, and nothing is saved."""
    lease = {"X-Rig-Lease": api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]}
    body = {"origin_x_mm": 20.0, "origin_y_mm": 15.0, "columns": 6, "rows": 5, "pitch_mm": 5.0, "frames": 2}
    refused = api.post("/api/rig/camera/calibrate", json=body, headers=lease)
    assert refused.status_code == 409, refused.text
    assert "the simulated rig has no camera of its own to calibrate" in refused.json()["message"]
    assert not (api.app.state.settings.data_dir / "calibration.json").exists()
