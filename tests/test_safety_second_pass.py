"""The safety review's second pass (docs/safety.md, "Faults and what they do"): each finding,
reproduced as it was found, through the server where it was seen through it."""

from __future__ import annotations

import itertools
import stat
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select as sql_select

from app.config import Settings
from app.db import repository
from app.db.models import Run
from app.main import create_app
from lcn_core.errors import ConfigError
from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import MsgId
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.apt.emulator_transports import register_emulator as register_kdc101
from lcn_core.rig.apt.kdc101 import Kdc101
from lcn_core.rig.errors import RigError, RigRefused
from lcn_core.rig.laser import Interlock, SimulatedLaser
from lcn_core.rig.shutter.emulator import register_emulator
from lcn_core.rig.shutter.sc10 import Sc10Shutter
from lcn_core.rig.shutter.sc10_model import Sc10Model
from tests.waiting import HANG_S, eventually

TOKEN = "safety-two-token-0123456789abcdef"
_names = itertools.count()


@pytest.fixture
def api(tmp_path):
    settings = Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False, viser=False)
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as client:
        client.headers["Authorization"] = f"Bearer {TOKEN}"
        lease = client.post("/api/rig/lease", json={"holder": "operator"}).json()["lease_id"]
        client.headers["X-Rig-Lease"] = lease
        assert client.post("/api/rig/arm").status_code == 200
        yield client


def deploy_runs(api) -> list[Run]:
    with api.app.state.factory() as session:
        return list(session.scalars(sql_select(Run).where(Run.kind == "deploy").order_by(Run.id)))


# -- 2. a stop during a closed-loop launch ------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("command", ["stop", "estop", "disarm"])
def test_a_stop_while_a_closed_loop_launches_ends_it_before_anything_fires(api, monkeypatch, command):
    """Before: start_deploy made a new stop event after the claim, so a stop while the controller
    resolved (2 s for the oracle at 20 steps, 63 s at 500) set the old one, and the loop fired on."""
    from app.jobs import deploy

    resolving, release, real = threading.Event(), threading.Event(), deploy.controller

    def slow_controller(spec, stage):
        resolving.set()
        assert release.wait(HANG_S)
        return real(spec, stage)

    monkeypatch.setattr(deploy, "controller", slow_controller)
    launch = {"baseline": "greedy", "episodes": 5, "fire_duration_s": 0.05}
    with ThreadPoolExecutor(1) as pool:
        launched = pool.submit(api.post, "/api/rig/runs", json=launch)
        assert resolving.wait(HANG_S)
        fires_before = api.get("/api/rig").json()["fires"]
        assert api.post(f"/api/rig/{command}").status_code == 200
        release.set()
        answer = launched.result(HANG_S)
    assert answer.status_code == 409 and "cancelled by a stop" in answer.json()["message"], answer.text
    [run] = deploy_runs(api)
    assert run.status == "cancelled"
    assert not api.app.state.rig.deploying()
    time.sleep(0.5)  # had it started, it would have fired by now
    assert api.get("/api/rig").json()["fires"] == fires_before


@pytest.mark.slow
def test_a_closed_loop_fire_queued_after_a_stop_never_runs(api):
    """The loop checks its stop before it fires; a stop between that check and the queueing
    would let the fire through after the stop's reply. The fire carries the loop's stop event,
    which the queue checks under its gate."""
    rig = api.app.state.rig.rig
    stopped = threading.Event()
    stopped.set()  # the stop has happened; the loop's thread has not seen it yet
    with pytest.raises(RigError, match="cancelled"):
        rig.fire(2, 0.05, unless=stopped.is_set).wait(HANG_S)
    assert rig.interlock.fires == 0


# -- 3. a fire the API reports as failed ------------------------------------------------------------
@pytest.mark.slow
def test_a_fire_that_answers_failed_never_fires(api):
    """Before: 8 concurrent 10 s fires, three answered 503 after 60 s and fired afterwards (none in
    the fire log). A command that cannot start in time is taken off the queue."""
    service = api.app.state.rig
    service.command_timeout_s = 0.5  # the 60 s of the finding, scaled to a 2 s fire
    laser = service.rig.interlock.laser
    with ThreadPoolExecutor(4) as pool:
        answers = list(
            pool.map(lambda _: api.post("/api/rig/fire", json={"leg": 2, "duration_s": 2.0}), range(4))
        )
    codes = [a.status_code for a in answers]
    assert set(codes) <= {200, 503} and 503 in codes, codes
    assert all("will not happen" in a.json()["message"] for a in answers if a.status_code == 503)
    eventually(lambda: service.rig.commands.pending == 0, what="the queue emptying")
    time.sleep(2.5)  # long enough for a cancelled fire to have run, had it stayed queued
    done = codes.count(200)
    assert len(laser.pulses) == done and service.rig.interlock.fires == done
    with api.app.state.factory() as session:
        assert len(repository.fires_of(session, [], by_hand=True)) == done  # every fire is logged


# -- 4. a failed disarm on the SC10 ------------------------------------------------------------------
def test_a_failed_disarm_latches_a_fault_and_no_fire_opens_untimed():
    """Before: dropping the reply to disarm's final mode=1 left the interlock armed, the SC10 in
    manual mode, and the next fire opened the beam with no device timer (closes_at None)."""
    model = Sc10Model()
    shutter = Sc10Shutter(register_emulator(f"sc10-two-{next(_names)}", model), timeout_s=0.2)
    interlock = Interlock(shutter, max_on_s=10)
    interlock.arm()
    original, seen = model.handle, []

    def drop_the_last_mode_1(command: str) -> str:
        seen.append(command)
        if command == "mode=1" and seen.count("mode=1") == 2:  # output(False)'s, then disarm's own
            original(command)
            return ""
        return original(command)

    model.handle = drop_the_last_mode_1
    with pytest.raises(RigError):
        interlock.disarm()
    model.handle = original
    assert interlock.state == "fault"
    with pytest.raises(RigRefused, match="fault"):
        interlock.begin_fire(2.0)
    assert not model.beam.open and len(model.openings) == 0
    shutter.close()


def test_an_sc10_fire_confirms_single_mode_right_before_it_opens():
    model = Sc10Model()
    shutter = Sc10Shutter(register_emulator(f"sc10-two-{next(_names)}", model))
    interlock = Interlock(shutter, max_on_s=10)
    interlock.arm()
    model.values["mode"] = 1  # the controller left single mode behind our back (a front-panel key)
    with pytest.raises(RigError, match="not single"):
        interlock.begin_fire(2.0)
    assert not model.beam.open and not model.openings and interlock.state == "fault"
    shutter.close()


# -- 6. a malformed frame and the KDC101 reader --------------------------------------------------------
@pytest.mark.slow
def test_a_malformed_frame_is_skipped_and_the_reader_lives_on():
    """Before: a 6-byte MOT_GET_DCSTATUSUPDATE with no data raised TypeError in the reader thread,
    which died: every later move and status timed out."""
    model = Kdc101Model(Kdc101Config(serial=27000101))
    driver = Kdc101(register_kdc101(f"bad-frame-{next(_names)}", model), name="x").connect()
    try:
        driver.enable()
        # from the cube, a status's header and no data: read as a frame, its data refused
        model.inject(codec.short(MsgId.MOT_GET_DCSTATUSUPDATE, 1, 0, to_device=False))
        eventually(lambda: driver.bad_frames == 1, what="the bad frame being skipped")
        # the same with the host's route, which no cube sends: not a header, its bytes passed
        # over (the last five once the next frame shows they start none)
        model.inject(codec.short(MsgId.MOT_GET_DCSTATUSUPDATE, 1, 0))
        eventually(
            lambda: driver.status().enabled and driver.skipped_bytes == 6, what="six bytes passed over"
        )
        assert driver.move_to(0.5).wait(HANG_S) == pytest.approx(0.5, abs=1e-4)
    finally:
        driver.close()


# -- 8. the output and its watchdog ---------------------------------------------------------------------
class FailingAfterOn(SimulatedLaser):
    """A gate that turns on and then fails to confirm (a line dropping mid-command)."""

    def output_for(self, seconds: float) -> None:
        self.output(True)
        raise ConfigError("duration_s", "the device refused its timer")


def test_a_fire_that_fails_after_the_output_went_on_turns_it_off():
    """Before: the output went on before its watchdog existed; a failure between left the laser
    on with nothing to turn it off."""
    laser = FailingAfterOn()
    interlock = Interlock(laser, max_on_s=1.0)
    interlock.arm()
    with pytest.raises(ConfigError):
        interlock.begin_fire(0.5)
    assert not laser.on and interlock.state == "armed" and interlock.fires == 0
    assert len(laser.pulses) == 1


# -- 5. large bodies and the event loop ---------------------------------------------------------------
def test_a_large_json_body_is_refused_before_it_is_parsed(api):
    """Before: a 19 MiB body to /api/runs/validate held the event loop (and the e-stop) 1.9 s."""
    big = b'{"preset": "fast", "tags": ["' + b"x" * (2 * 1024 * 1024) + b'"]}'
    refused = api.post("/api/runs/validate", content=big, headers={"Content-Type": "application/json"})
    assert refused.status_code == 413 and "larger than 1024 KiB" in refused.json()["message"]
    assert api.post("/api/rig/estop").status_code == 200


# -- 7. a closed loop on a rig that cannot put the robot back -----------------------------------------
@pytest.mark.slow
def test_a_closed_loop_on_hardware_starts_where_the_robot_is_and_waits_to_see_it(api):
    """Before: every episode began with rig.reset_robot, which a hardware rig refuses: episode 0
    failed. Here the twin plays a real robot: nobody puts it back, the loop waits until the
    camera sees it inside the workspace, and says so; the operator's hands then place it."""
    from app.jobs import deploy
    from app.jobs.specs import DeploySpec
    from app.rig_service import RigService
    from lcn_core.rig.rig import Rig
    from lcn_core.rig.twin import SimulatedRig

    class RealRobot(SimulatedRig):
        kind = "hardware"

        def __init__(self) -> None:
            super().__init__(stage=1)
            self.hidden_frames, self.placed_by_hand = 3, 0

        def begin_episode(self, seed, target_mm):
            return Rig.begin_episode(self, seed, target_mm)  # nobody puts a real robot back

        def reset_robot(self, seed=None, target_mm=None):
            raise RigRefused("only the simulated rig has a robot to put back")

        def observe(self):
            if self.hidden_frames:  # out of the camera's view at first
                self.hidden_frames -= 1
                self.last_pose = None
                return None
            return super().observe()

        def note(self, text: str) -> None:
            super().note(text)
            if "waiting for the robot" in text:  # the operator's hands, asked by the loop
                self.placed_by_hand += 1
                SimulatedRig.reset_robot(self, self.placed_by_hand)

    rig = RealRobot()
    service = RigService(rig, api.app.state.factory)
    try:
        lease = service.acquire("operator").lease_id
        service.arm(lease, "operator")
        spec = DeploySpec(
            policy="greedy", baseline="greedy", episodes=3, fire_duration_s=0.05, frame_period_s=0.01
        )
        run_id = deploy.launch(service, api.app.state.factory, spec, lease)
        eventually(lambda: not service.deploying(), what="the closed loop ending")
        with api.app.state.factory() as session:
            run = repository.get_run(session, run_id)
            assert run.status == "succeeded", run.error
            assert len(repository.trajectories_of(session, run_id)) == 3
        assert rig.placed_by_hand >= 1
        assert any("waiting for the robot to be seen inside the workspace" in e for e in rig.events)
    finally:
        service.close()


# -- 11. the smaller findings ---------------------------------------------------------------------------
@pytest.mark.slow
def test_rig_commands_take_strict_types_and_refuse_without_firing(api):
    for body, field in (
        ({"leg": True}, "leg"),
        ({"leg": 2.0}, "leg"),
        ({"leg": 2, "duration_s": "0.01"}, "duration_s"),
    ):
        refused = api.post("/api/rig/fire", json=body)
        assert refused.status_code == 422 and refused.json()["fields"][0]["field"] == field, refused.text
    assert api.post("/api/rig/goto", json={"x_mm": "10", "y_mm": 10}).status_code == 422
    assert api.get("/api/rig").json()["fires"] == 0
    assert api.post("/api/rig/fire", json={"leg": 2, "duration_s": 1}).status_code == 200  # an int is a float


@pytest.mark.slow
def test_every_page_says_what_it_may_load_and_who_may_frame_it(api):
    for path in ("/", "/docs", "/login", "/api/runs", "/static/js/app.js", "/viser/"):
        answer = api.get(path)
        policy = answer.headers["content-security-policy"]
        assert "frame-ancestors 'self'" in policy and "default-src 'self'" in policy, path
        assert answer.headers["x-frame-options"] == "SAMEORIGIN", path
    docs = api.get("/docs").text
    assert "http://" not in docs and "https://" not in docs and "/static/vendor/swagger-ui/" in docs
    assert api.get("/static/vendor/swagger-ui/swagger-ui-bundle.js").status_code == 200
    assert api.get("/health", headers={"Authorization": ""}).headers["x-frame-options"] == "SAMEORIGIN"


def test_the_data_folder_and_registry_are_the_owners_alone(api, tmp_path):
    assert stat.S_IMODE(tmp_path.stat().st_mode) == 0o700
    assert stat.S_IMODE((tmp_path / "registry.sqlite3").stat().st_mode) == 0o600


def test_an_upload_a_stopped_server_left_unfinished_is_removed_at_start(tmp_path):
    partial = tmp_path / "uploads" / "unfinished-upload-1"
    partial.mkdir(parents=True)
    (partial / "strip.avi").write_bytes(b"\0" * 1000)
    kept = tmp_path / "uploads" / "finished-upload-01"
    kept.mkdir()
    (kept / "upload.json").write_text("{}")
    with TestClient(create_app(Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False, viser=False))):
        assert not partial.exists() and kept.exists()


def test_the_token_is_never_a_command_line_option(capsys):
    from app.cli import main

    for command in (["console", "--help"], ["rig", "calibrate-steering", "--help"]):
        with pytest.raises(SystemExit):
            main(command)
        shown = capsys.readouterr().out
        assert "--token" not in shown and "LCN_TOKEN" in shown and "ps" in shown


@pytest.mark.slow
def test_uploads_have_a_quota(tmp_path):
    settings = Settings(data_dir=tmp_path, token=TOKEN, run_jobs=False, viser=False, upload_quota_mib=1)
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as client:
        client.headers["Authorization"] = f"Bearer {TOKEN}"

        def upload(rows: int):
            body = (
                "time_s,angle_deg\n" + "".join(f"{i * 0.01:.2f},{i % 90}.0\n" for i in range(rows))
            ).encode()
            return client.post(
                "/api/analyses/uploads",
                params={"filename": "a.csv"},
                content=body,
                headers={"Content-Type": "application/octet-stream"},
            )

        assert upload(60_000).status_code == 201  # about 700 KiB
        refused = upload(60_000)
        assert refused.status_code == 422 and "quota of 1 MiB" in refused.json()["message"]
        assert len(list((tmp_path / "uploads").iterdir())) == 1  # nothing of the refused one kept


def test_a_closed_loop_run_whose_end_was_never_recorded_can_be_cancelled_and_deleted(api):
    """Before: a deploy whose registry write failed in its except stayed 'running' and could be
    neither cancelled ("not running on this server") nor deleted."""
    with api.app.state.factory.begin() as session:
        stuck = repository.create_run(session, "deploy", "stuck", {"job": "deploy"}, status="running").id
    cancelled = api.post(f"/api/runs/{stuck}/cancel")
    assert cancelled.status_code == 202 and cancelled.json()["status"] == "cancelled", cancelled.text
    assert api.get(f"/api/runs/{stuck}").json()["status"] == "cancelled"
    assert api.delete(f"/api/runs/{stuck}").status_code in (200, 204)
