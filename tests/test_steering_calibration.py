"""Calibrating the mirror from the camera, end to end on the twin: the synthetic camera shows the
laser's spot where the twin's true mirror puts it, the rig aims over what the camera sees,
flashes, finds the spot and fits a steering that differs from the thesis's constants."""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.config import Settings
from app.main import create_app
from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigError, RigRefused
from lcn_core.rig.rig import SPOT_LATE_S
from lcn_core.rig.steering import FittedSteering, LinearSteering
from lcn_core.rig.steering_calibration import find_spot
from lcn_core.rig.twin import SimulatedRig
from lcn_core.vision.synthetic import SyntheticCamera
from lcn_core.vision.tracking import synthetic_tracker
from tests.serving import lcn_serve, run_lcn

REPO = Path(__file__).resolve().parent.parent
TOKEN = "steering-token-0123456789abcdef"
INSIDE = [
    (x, y) for x in np.linspace(22.0, 68.0, 5) for y in np.linspace(18.0, 52.0, 4)
]  # in the camera's view


def another_mirror() -> FittedSteering:
    """A mirror unlike the thesis's: turned by 2 degrees, 3 % more spread, shifted (0.8, -0.5) mm."""
    thesis = LinearSteering()
    aims = np.array([(x, y) for x in np.linspace(5, 88, 6) for y in np.linspace(5, 70, 5)])
    motors = [thesis.to_motor(*aim) for aim in aims]
    c, s = math.cos(math.radians(2.0)), math.sin(math.radians(2.0))
    centre = aims.mean(axis=0)
    spots = (aims - centre) @ np.array([[c, -s], [s, c]]).T * 1.03 + centre + np.array([0.8, -0.5])
    return FittedSteering.fit(motors, spots.tolist(), model="affine", area=thesis.area)


def worst_aim_error_mm(steering, truth) -> float:
    """How far the spot lands from where the steering meant it, over the camera's view."""
    return max(math.dist(truth.to_workspace(*steering.to_motor(*aim)), aim) for aim in INSIDE)


def test_the_spot_is_found_from_a_frame_with_the_beam_and_one_without():
    camera = SyntheticCamera(noise_sigma=4.0)
    calibration = synthetic_tracker(camera).calibration
    pose, target = (45.0, 35.0, 30.0), (60.0, 50.0)  # a robot and the (bright) target marker in view
    dark = camera.render(pose, target)
    for spot in [(30.0, 20.0), (44.5, 35.2), (70.0, 55.0)]:  # the middle one lands on the robot
        found = find_spot(dark, camera.render(pose, target, spot_mm=spot), calibration)
        assert math.dist(found, spot) < 0.03
    assert find_spot(dark, camera.render(pose, target), calibration) is None  # nothing lit: nothing found


@pytest.fixture
def twin():
    truth = another_mirror()
    rig = SimulatedRig(stage=1, camera=SyntheticCamera(noise_sigma=3.0), true_steering=truth, time_scale=20.0)
    yield rig, truth
    rig.close()


@pytest.mark.slow
def test_a_calibration_on_the_twin_finds_its_true_mirror(twin):
    rig, truth = twin
    before = worst_aim_error_mm(rig.steering, truth)
    assert before > 2.0  # the thesis's constants miss this mirror's spot by millimetres
    with pytest.raises(RigRefused, match="disarmed"):
        rig.calibrate_steering()  # the laser flashes: only an armed rig
    rig.arm().wait()
    pulses = len(rig.interlock.laser.pulses)
    result = rig.calibrate_steering(columns=5, rows=4, flash_s=0.05).wait(120)
    assert sum(s is not None for s in result.spot_mm) == 20  # seen at every aim
    assert len(rig.interlock.laser.pulses) - pulses == 20 and rig.interlock.state == "armed"
    assert result.steering.rms_residual_mm < 0.03 and result.steering.max_residual_mm < 0.08
    assert worst_aim_error_mm(result.steering, truth) < 0.05  # a hundredth of the thesis's error
    assert result.steering.area == rig.steering.area  # the allowed area is the operator's, kept
    rig.steering = result.steering
    fired = rig.fire(2, 0.05).wait(30)
    assert fired.hit == "middle" and math.dist(fired.spot_mm, fired.pose_before.middle) < 0.05


class LateStreamRig(SimulatedRig):
    """A twin whose camera's frames reach the rig ``LAG_S`` after they were exposed, at 25 fps,
    as a stream behind its camera does on a busy machine (the lab's, in a full test suite); the
    rig allows for late frames as a hardware rig does (the twin's own are never late)."""

    LAG_S = 0.2
    frames_late_s = SPOT_LATE_S

    def __init__(self, **options) -> None:
        super().__init__(**options)
        self.exposed: list[tuple[float, object]] = []

    def camera_view(self):
        time.sleep(0.04)
        frame = super().camera_view()
        now = time.monotonic()
        self.exposed = [(at, f) for at, f in self.exposed if at > now - 2.0] + [(now, frame)]
        arrived = [f for at, f in self.exposed if at <= now - self.LAG_S]
        return arrived[-1] if arrived else self.exposed[0][1]


@pytest.mark.slow
def test_a_stream_behind_the_camera_still_shows_each_flash():
    """Found: the calibration looked for each flash's spot in the one frame that arrived halfway
    through the pulse; a stream 0.2 s behind gave a frame exposed before the beam, and the lab on a
    busy machine saw the spot at 10 of 16 aims. Every frame up to half a second after the pulse
    is now looked at, and an aim with no spot is flashed again."""
    truth = another_mirror()
    rig = LateStreamRig(
        stage=1, camera=SyntheticCamera(noise_sigma=3.0), true_steering=truth, time_scale=20.0
    )
    try:
        rig.arm().wait()
        result = rig.calibrate_steering(columns=3, rows=3, flash_s=0.1).wait(120)
        assert sum(s is not None for s in result.spot_mm) == 9  # seen at every aim
        assert worst_aim_error_mm(result.steering, truth) < 0.1
        assert 9 <= len(rig.interlock.laser.pulses) <= 3 * 9  # a flash an aim, three at most
        assert not rig.interlock.laser.on and rig.interlock.state == "armed"
    finally:
        rig.close()


def test_bad_settings_are_refused_before_anything_moves(twin):
    rig, _ = twin
    rig.arm().wait()
    where = rig.state().motor_mm
    for kwargs, message in [
        ({"columns": 1}, r"^grid: columns and rows must be in \[2, 20\]"),
        ({"flash_s": 3.0}, r"^flash_s: must be in \(0, 1\] s"),
        ({"model": "spline"}, r"^model: must be 'affine' or 'homography'"),
    ]:
        with pytest.raises(ConfigError, match=message):
            rig.calibrate_steering(**kwargs)
    assert rig.state().motor_mm == where and not rig.interlock.laser.pulses
    blind = SimulatedRig(stage=1, time_scale=20.0)  # no camera: nothing can see the spot
    try:
        blind.arm().wait()
        with pytest.raises(RigRefused, match="no camera"):
            blind.calibrate_steering()
    finally:
        blind.close()


@pytest.mark.slow
def test_an_estop_ends_a_calibration_with_the_laser_off(twin):
    rig, _ = twin
    rig.arm().wait()
    running = rig.calibrate_steering(columns=8, rows=8, flash_s=0.2)
    operator = threading.Timer(0.5, rig.estop, args=("operator",))
    operator.start()
    with pytest.raises(RigError):
        running.wait(60)  # cancelled the moment the e-stop cancels the rig's commands
    assert not rig.interlock.laser.on  # off already: a cancelled flash turns it off on its way out
    operator.join(10)
    assert rig.interlock.state == "estopped" and not rig.interlock.laser.on
    pulses = rig.interlock.laser.pulses
    assert len(pulses) < 64 and all(off - on <= 0.2 + 0.05 for on, off in pulses)


@pytest.mark.slow
def test_calibrate_through_the_api_save_and_aim_by_it_after_a_restart(tmp_path):
    mirror = tmp_path / "true-mirror.json"
    truth = another_mirror()
    truth.save(mirror)
    settings = Settings(
        data_dir=tmp_path / "data",
        token=TOKEN,
        run_jobs=False,
        rig_camera=True,
        rig_true_steering=mirror,
        rig_time_scale=20.0,
    )
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as api:
        api.headers["Authorization"] = f"Bearer {TOKEN}"
        assert api.get("/api/rig/steering").json()["kind"] == "thesis"
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        bad = api.post("/api/rig/steering/calibrate", json={"columns": 1})
        assert bad.status_code == 422 and bad.json()["fields"][0]["field"] == "columns"
        refused = api.post("/api/rig/steering/calibrate", json={})
        assert refused.status_code == 409 and "disarmed" in refused.json()["message"]
        api.post("/api/rig/arm")
        done = api.post("/api/rig/steering/calibrate", json={"columns": 4, "rows": 3, "flash_s": 0.05})
        assert done.status_code == 200, done.text
        body = done.json()
        assert body["seen"] == 12 and body["applied"] and body["steering"]["rms_residual_mm"] < 0.03
        assert all(p["residual_mm"] < 0.08 for p in body["points"])
        saved = Path(body["steering"]["file"])
        assert saved == tmp_path / "data" / "steering.json" and saved.is_file()
        now = api.get("/api/rig/steering").json()
        assert now["kind"] == "fitted" and now["matrix"] == body["steering"]["matrix"]
        commands = [row["command"] for row in api.get("/api/rig/audit").json()]
        assert "calibrate-steering" in commands and "steering-applied" in commands
    restarted = settings.model_copy(update={"steering_file": saved})
    with TestClient(create_app(restarted), base_url="http://127.0.0.1:8000") as api:
        api.headers["Authorization"] = f"Bearer {TOKEN}"
        loaded = api.get("/api/rig/steering").json()
        assert loaded["kind"] == "fitted" and loaded["matrix"] == body["steering"]["matrix"]
        assert worst_aim_error_mm(FittedSteering.load(saved), truth) < 0.05


@pytest.mark.slow
def test_lcn_rig_calibrate_steering_against_a_running_dashboard(tmp_path):
    mirror = tmp_path / "true-mirror.json"
    another_mirror().save(mirror)
    settings = {
        "token": TOKEN,
        "rig_camera": "true",
        "rig_true_steering": str(mirror),
        "rig_time_scale": "20",
    }
    with lcn_serve(tmp_path / "data", **settings) as base:
        command = ["rig", "calibrate-steering", "--url", base]
        with_token = {**os.environ, "LCN_TOKEN": TOKEN}  # never on the command line (ps shows it)
        from app.cli import main

        with pytest.raises(SystemExit) as bad:  # refused before the dashboard is asked
            main(["rig", "calibrate-steering", "--url", base, "--rows", "1"])
        assert bad.value.code == 2
        disarmed = run_lcn(*command, env=with_token)
        assert disarmed.returncode == 2 and "disarmed" in disarmed.stderr
        from app.console import RigClient

        panel = RigClient(base, TOKEN)  # the operator arms the rig, then hands the lease over
        panel.take_lease("lab")
        panel.call("POST", "/api/rig/arm", {})
        panel.call("DELETE", "/api/rig/lease")
        done = run_lcn(*command, "--columns", "3", "--rows", "3", "--flash", "0.05", env=with_token)
        assert done.returncode == 0, done.stderr
        assert "homography fit from 9 of 9 aims" in done.stdout and "saved to" in done.stdout
