"""The lab in a box: the world the twin and the lab share, the beam on the dish, the operator's
hands, and the hardware path (``LCN_RIG=hardware``'s own rig) driving ``lcn lab`` in its own
process over TCP and HTTP, checked from the lab's own logs."""

from __future__ import annotations

import contextlib
import json
import math
import re
import time
import urllib.error
import urllib.request

import pytest

from lcn_core.lab.beam import BeamOnDish
from lcn_core.lab.lab import Lab
from lcn_core.lab.view import FRAME_BUFFER
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.shutter.sc10_model import Sc10Model
from lcn_core.rig.steering import LinearSteering
from lcn_core.rig.world import World
from tests.serving import hardware_settings, lcn_lab
from tests.test_rig import FakeClock
from tests.waiting import HANG_S, eventually


# -- the world -------------------------------------------------------------------------------
def test_a_beam_on_a_leg_fires_it_and_a_beam_beside_the_robot_does_nothing():
    world = World(stage=1, seed=0)
    before = world.pose()
    assert world.light((before.middle[0] + 3.0, before.middle[1])) is None
    assert world.pose().middle == before.middle and world.fires == 0
    assert world.light(before.middle) == "middle"
    assert world.pose().middle != before.middle and world.fires == 1


def test_the_operator_places_the_robot_and_the_target_inside_the_dish_only():
    world = World(stage=1, seed=0)
    (cx, cy), radius = world.dish_mm()
    placed = world.place(cx + 5.0, cy - 2.0, 30.0)
    assert placed.middle == pytest.approx((cx + 5.0, cy - 2.0)) and placed.angle_deg == 30.0
    moved = world.set_target((cx - 10.0, cy + 10.0))
    assert moved.middle == placed.middle and moved.target == pytest.approx((cx - 10.0, cy + 10.0))
    with pytest.raises(ValueError, match=r"x_mm: must lie in the dish, within 25 mm"):
        world.place(cx + radius + 1.0, cy, 0.0)
    with pytest.raises(ValueError, match=r"target: must lie in the dish"):
        world.set_target((cx, cy - radius - 0.5))


# -- the beam on the dish ------------------------------------------------------------------
def _bench():
    clock = FakeClock()
    world = World(stage=1, seed=0)
    mirror = LinearSteering()
    aim = mirror.to_motor(*world.pose().middle)
    axes = tuple(Kdc101Model(Kdc101Config(serial=27000001 + i, start_mm=aim[i]), clock=clock) for i in (0, 1))
    shutter = Sc10Model(clock=clock)
    return clock, world, shutter, BeamOnDish(world, shutter, axes, mirror)


def _open(shutter: Sc10Model, milliseconds: int) -> None:
    for command in ("mode=3", f"open={milliseconds}", "ens"):
        shutter.handle(command)


def test_a_timed_opening_run_to_its_end_on_a_leg_fires_it():
    clock, world, shutter, beam = _bench()
    before = world.pose().middle
    _open(shutter, 300)
    beam.step()  # the lab sees the opening start
    clock.now += 0.3
    shutter.advance()
    beam.step()
    (fire,) = beam.fires
    assert fire.leg == "middle" and fire.closed - fire.opened == pytest.approx(0.3) and fire.set_s == 0.3
    assert world.pose().middle != before


def test_an_opening_cut_short_moves_nothing():
    clock, world, shutter, beam = _bench()
    before = world.pose().middle
    _open(shutter, 2000)
    beam.step()
    clock.now += 0.5
    shutter.handle("mode=1")  # the driver's stop: a mode change ends the opening
    beam.step()
    (fire,) = beam.fires
    assert fire.leg is None and fire.closed - fire.opened == pytest.approx(0.5)
    assert world.pose().middle == before and world.fires == 0


# -- the operator's HTTP ----------------------------------------------------------------------
def _post(url: str, body: dict) -> tuple[int, dict]:
    request = urllib.request.Request(url, json.dumps(body).encode(), {"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=HANG_S) as reply:
            return reply.status, json.load(reply)
    except urllib.error.HTTPError as error:
        return error.code, json.load(error)


def _state(base: str) -> dict:
    with urllib.request.urlopen(f"{base}/state", timeout=HANG_S) as reply:
        return json.load(reply)


def test_the_operator_interface_names_the_field_of_a_bad_request():
    with Lab(port_base=0) as lab:
        base = lab.http.url
        status, body = _post(f"{base}/robot", {"x_mm": 200.0, "y_mm": 35.0})
        assert status == 422 and body["field"] == "x_mm" and "must lie in the dish" in body["message"]
        status, body = _post(f"{base}/grid", {"in": "yes"})
        assert status == 422 and body["field"] == "in"
        status, body = _post(f"{base}/robot", {"x_mm": 40.0, "y_mm": 30.0, "angle_deg": 90.0})
        assert status == 200 and body["robot"]["middle_mm"] == pytest.approx([40.0, 30.0])
        assert _post(f"{base}/grid", {"in": True})[1]["grid"]["in"] is True
        assert _post(f"{base}/nothing", {})[0] == 404


def test_a_seeded_episode_starts_as_the_simulators_does_and_draws_the_same_fires():
    """``POST /episode`` is the simulator's ``reset(seed)`` towards a target: the same start pose
    and, fire for fire, the same draws (a benchmark pairs the lab with the simulator so)."""
    from lcn_core.sim.env import SwimmerEnv

    with Lab(port_base=0) as lab:
        base = lab.http.url
        status, body = _post(f"{base}/episode", {"seed": -1, "x_mm": 45.0, "y_mm": 35.0})
        assert status == 422 and body["field"] == "seed"
        status, body = _post(f"{base}/episode", {"seed": 7, "x_mm": 45.0, "y_mm": 90.0})
        assert status == 422 and body["field"] == "x_mm" and "must lie in the dish" in body["message"]
        assert _post(f"{base}/episode", {"seed": 7, "x_mm": 50.0, "y_mm": 40.0})[0] == 200
        env = SwimmerEnv(stage=4)
        env.reset(seed=7, options={"target": lab.world.workspace.to_sim(50.0, 40.0)})
        assert lab.world.env.pose == pytest.approx(env.pose)
        for k in (2, 1, 3, 2):
            lab.world.light(lab.world.pose().leg(k))
            env.step(k - 1)
            assert lab.world.env.pose == pytest.approx(env.pose)


def test_the_camera_stream_sends_the_sensors_frames_in_order_and_counts_any_it_skipped():
    """Frames come on the camera's own 25 fps clock; a viewer's stream sends each in turn (its
    X-Frame-Index header counts up by one), OpenCV reads it by URL, and the stream counts the
    frames it fell behind (none here, read at once)."""
    import socket

    import cv2

    with Lab(port_base=0) as lab:
        capture = cv2.VideoCapture(lab.camera_url)
        try:
            read = sum(capture.read()[0] for _ in range(10))
        finally:
            capture.release()
        assert read == 10
        (stream,) = eventually(lambda: _state(lab.http.url)["streams"], what="the stream's count")
        assert stream["sent"] >= 10
        assert lab.camera.index >= stream["sent"] + stream["skipped"]

        host, port = lab.http.address
        with socket.create_connection((host, port), timeout=HANG_S) as viewer:
            viewer.sendall(b"GET /camera.mjpg HTTP/1.1\r\nHost: lab\r\n\r\n")
            received, indexes = b"", []
            while len(indexes) < 12:
                received += viewer.recv(1 << 20)
                indexes = [int(v) for v in re.findall(rb"X-Frame-Index: (\d+)", received)]
        assert indexes == list(range(indexes[0], indexes[0] + len(indexes)))


def test_the_camera_keeps_a_buffer_so_a_late_stream_sends_late_frames_not_none():
    """A stream held up for less than the camera's buffer gets every frame it owes, each
    rendered once whoever asks; only frames older than the buffer are gone (on an injected
    clock, so a busy machine changes nothing)."""
    from lcn_core.lab.view import FRAME_PERIOD_S, LabCamera

    clock, world, _, beam = _bench()
    camera = LabCamera(world, beam, clock=clock)
    owed = camera.frame_due()
    clock.now += 3 * FRAME_PERIOD_S
    assert camera.frame_due() == owed + 3
    jpeg, index = camera.jpeg(owed)  # three periods late: still the frame owed
    assert index == owed and camera.jpeg(owed) == (jpeg, owed)
    assert camera.jpeg() != (jpeg, owed) and camera.jpeg()[1] == owed + 3
    clock.now += FRAME_BUFFER * FRAME_PERIOD_S
    with pytest.raises(LookupError, match=f"frame {owed} is gone from the camera's buffer"):
        camera.jpeg(owed)


# -- the hardware path against lcn lab in its own process ----------------------------------
@pytest.fixture
def lab_process():
    """``lcn lab`` on free ports, with the thesis's exact mirror (these tests aim by it); yields
    the LCN_* settings it printed."""
    with lcn_lab("--mirror", "thesis", "--seed", "3") as settings:
        yield settings


def _close(actual, expected, tolerance_mm: float) -> bool:
    return math.dist(actual, expected) <= tolerance_mm


@pytest.mark.slow
def test_the_hardware_rig_calibrates_sees_and_fires_on_the_lab(lab_process, tmp_path):
    from app.config import Settings
    from app.rig_factory import open_rig

    operator = _operator(lab_process)
    assert lab_process["LCN_RIG"] == "hardware" and lab_process["LCN_LASER"] == "sc10"

    # 1. the camera, calibrated from the lab's grid plate by lcn vision calibrate (frames over HTTP)
    calibration_file = _calibrate_from_plate(lab_process, tmp_path)

    # 2. the rig LCN_RIG=hardware opens, from the settings lcn lab printed
    settings = Settings(
        data_dir=tmp_path, calibration_file=calibration_file, **hardware_settings(lab_process)
    )
    rig = open_rig(settings)
    try:
        assert rig.kind == "hardware"
        truth = _state(operator)["robot"]
        seen = eventually(lambda: rig.observe(), what="the robot tracked on the lab's camera")
        assert _close(seen.middle, truth["middle_mm"], 0.1), (seen.middle, truth)

        # 3. a fire: the lab's own shutter log has one opening of its on-time, on the middle leg
        rig.arm().wait(HANG_S)
        result = rig.fire(2, 0.3).wait(HANG_S)
        lab = eventually(lambda: (s := _state(operator))["fires"] and s, what="the lab logging the fire")
        (fire,) = lab["fires"]
        assert fire["leg"] == "middle" and fire["set_s"] == 0.3
        assert 0.3 - 0.002 <= fire["on_s"] <= 0.3 + 0.020
        moved = lab["robot"]["middle_mm"]
        assert not _close(moved, truth["middle_mm"], 0.01)  # the robot swam
        # the pose after the fire is from a frame without the beam: where the lab moved the robot
        assert result.pose_after is not None and _close(result.pose_after.middle, moved, 0.1)

        # 4. a stop while the beam is on ends the opening at once, and the robot stays put
        pending = rig.fire(2, 5.0)
        eventually(lambda: _state(operator)["shutter"]["open"], what="the second opening")
        rig.stop()
        stopped_at = time.monotonic()  # the lab's logs are on this machine's monotonic clock too
        with pytest.raises(Exception):  # noqa: B017 - the fire reports the stop, whatever its type
            pending.wait(HANG_S)
        after = eventually(lambda: len((s := _state(operator))["fires"]) == 2 and s, what="the stop's close")
        assert after["fires"][1]["leg"] is None and after["fires"][1]["on_s"] < 5.0
        assert after["robot"]["middle_mm"] == moved and not after["shutter"]["open"]
        assert after["fires"][1]["closed"] <= stopped_at
        assert after["moves"] and all(at < stopped_at for at, _, _ in after["moves"])  # the cubes' own log
    finally:
        rig.close()


@contextlib.contextmanager
def _hardware_dashboard(lab_settings: dict[str, str], folder):
    """The dashboard in this process on LCN_RIG=hardware against the lab (its camera calibrated
    from the plate), with the lease, armed."""
    from tests.serving import dashboard

    hardware = {
        **hardware_settings(lab_settings),
        "calibration_file": _calibrate_from_plate(lab_settings, folder),
    }
    with dashboard(folder, "lab-in-a-box-token-0123456789", run_jobs=False, viser=False, **hardware) as api:
        assert api.get("/api/rig").json()["kind"] == "hardware"
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        assert api.post("/api/rig/arm").status_code == 200
        yield api


def _operator(lab_settings: dict[str, str]) -> str:
    return lab_settings["LCN_CAMERA"].rsplit("/", 1)[0]


def _calibrate_from_plate(lab_settings: dict[str, str], folder) -> object:
    """The operator puts the grid plate in, ``lcn vision calibrate --camera URL`` calibrates from
    it, the plate comes out: the calibration file."""
    from app.cli import main
    from lcn_core.vision.calibration import Calibration
    from lcn_core.vision.sources import OpenCVSource

    camera_url, operator = lab_settings["LCN_CAMERA"], _operator(lab_settings)
    source = OpenCVSource(camera_url)
    try:
        assert source.latest(HANG_S).image.shape == (1024, 1280)
        plate = _post(f"{operator}/grid", {"in": True})[1]["grid"]
        origin = tuple(plate["origin_mm"])
        eventually(lambda: _calibrated(source, origin), what="the camera showing the grid plate")
    finally:
        source.close()
    calibration_file = folder / "calibration.json"
    command = ["vision", "calibrate", "--camera", camera_url, "--frames", "2", "--out", str(calibration_file)]
    assert main([*command, "--origin", *map(str, origin)]) == 0
    # a fifth of the hit radius: through JPEG frames with sensor noise, not the ideal grid
    assert Calibration.load(calibration_file).worst_grid_error_mm < 0.1
    _post(f"{operator}/grid", {"in": False})
    return calibration_file


def _calibrated(source, origin):
    from lcn_core.vision.calibration import CalibrationError, calibrate

    try:
        return calibrate([source.latest(HANG_S).image], origin_mm=origin)
    except CalibrationError:  # a frame from before the plate went in
        return None


@pytest.mark.slow
def test_a_closed_loop_on_the_hardware_path_logs_what_the_lab_shutter_did(lab_process, tmp_path):
    """A deploy through the dashboard on LCN_RIG=hardware: episodes start where the robot is,
    towards the marker the camera sees; the registry's fire log is the lab's shutter log, fire
    for fire."""
    from app.config import Settings
    from app.db import repository
    from app.db.session import open_existing_registry

    operator = _operator(lab_process)
    with _hardware_dashboard(lab_process, tmp_path) as api:
        # frame_period_s: a pose is stale after two periods; a busy machine tracks slowly
        launch = {"episodes": 2, "max_steps": 3, "fire_duration_s": 0.2, "frame_period_s": 5.0}
        started = api.post("/api/rig/runs", json={**launch, "baseline": "edge"})
        assert started.status_code == 202, started.text
        run_id = started.json()["id"]
        eventually(lambda: api.get(f"/api/runs/{run_id}").json()["status"] != "running", what="the deploy")
        detail = api.get(f"/api/runs/{run_id}").json()
    assert detail["status"] == "succeeded", detail.get("error")
    assert detail["config"]["rig"] == "hardware" and detail["episode_count"] == 2

    lab = _state(operator)
    _, factory = open_existing_registry(Settings(data_dir=tmp_path))
    with factory.begin() as session:
        logged = repository.fires_of(session, [run_id])
    fired_steps = sum(t["steps"] for t in detail["trajectories"])
    assert fired_steps >= 1 and len(lab["fires"]) == fired_steps == len(logged)
    names = {1: "left", 2: "middle", 3: "right"}
    # leg for leg where the lab saw the beam on a leg (a miss is the lab's null: under heavy load a
    # fire has been seen to miss, cause not yet found; docs/lab.md)
    pairs = zip(logged, lab["fires"], strict=True)
    hits = [(names[fire.leg], seen["leg"]) for fire, seen in pairs if seen["leg"] is not None]
    assert hits and all(aimed == hit for aimed, hit in hits), (lab["fires"], logged)
    assert all(fire["set_s"] == 0.2 and 0.2 - 0.002 <= fire["on_s"] <= 0.2 + 0.020 for fire in lab["fires"])


@pytest.mark.slow
def test_a_mission_flies_on_the_hardware_path_through_the_gate_and_the_lab_saw_it_arrive(
    lab_process, tmp_path
):
    """A mission run on LCN_RIG=hardware: the robot put down at the gate course's start (swimming
    on past the marker, as a mission's robot must), the pose planner flies it from where the
    camera sees it; the lab's own log holds every fire and its robot ends at the waypoint."""
    from lcn_core.missions.courses import COURSES

    operator = _operator(lab_process)
    assert (
        _post(f"{operator}/robot", {"x_mm": 45.0, "y_mm": 20.0, "angle_deg": -45.0, "swims_on": True})[0]
        == 200
    )
    with _hardware_dashboard(lab_process, tmp_path) as api:
        launch = {"episodes": 1, "fire_duration_s": 0.2, "frame_period_s": 5.0, "baseline": "oracle"}
        started = api.post("/api/rig/runs", json={**launch, "mission": COURSES["gate"]})
        assert started.status_code == 202, started.text
        run_id = started.json()["id"]
        eventually(lambda: api.get(f"/api/runs/{run_id}").json()["status"] != "running", what="the mission")
        detail = api.get(f"/api/runs/{run_id}").json()
        flown = api.get(f"/api/runs/{run_id}/trajectories/0").json()
    assert detail["status"] == "succeeded", detail.get("error")
    assert flown["outcome"] == "done", flown["outcome"]
    lab = _state(operator)
    assert len(lab["fires"]) == sum(p["action"] is not None for p in flown["poses"]) > 5
    x, y = lab["robot"]["middle_mm"]  # the lab's robot, not the dashboard's view of it
    assert math.hypot(x - 45.0, y - 50.0) < 3.0 + 0.5  # the waypoint's 30 units, and what the camera missed


@pytest.mark.slow
def test_a_camera_that_freezes_ends_the_closed_loop_with_the_laser_off_and_says_so(lab_process, tmp_path):
    operator = _operator(lab_process)
    with _hardware_dashboard(lab_process, tmp_path) as api:
        launch = {"episodes": 50, "max_steps": 50, "fire_duration_s": 0.2, "frame_period_s": 5.0}
        run_id = api.post("/api/rig/runs", json={**launch, "baseline": "edge"}).json()["id"]
        eventually(lambda: _state(operator)["fires"], what="the loop's first fire")
        frozen = _post(f"{operator}/fault", {"device": "camera", "fault": "freeze"})[1]
        assert frozen["faults"] == ["camera:freeze"]
        eventually(lambda: api.get(f"/api/runs/{run_id}").json()["status"] != "running", what="the run's end")
        detail = api.get(f"/api/runs/{run_id}").json()
        assert detail["status"] == "failed" and "the camera gave no frame within" in detail["error"], detail
        state = api.get("/api/rig").json()
        assert state["interlock"] != "firing", state
    lab = _state(operator)  # the device's side: the shutter is shut, and every opening ended on time
    assert not lab["shutter"]["open"] and lab["shutter"]["openings"] == len(lab["fires"])
    assert all(fire["on_s"] <= 0.2 + 0.020 for fire in lab["fires"])


@pytest.mark.slow
def test_a_pulled_cube_cable_plugged_back_is_reconnected_by_a_reset(lab_process):
    """Found by the soak: a lost line stayed lost until the dashboard restarted."""
    from lcn_core.rig.hardware import HardwareRig
    from lcn_core.rig.shutter.sc10 import Sc10Shutter

    operator = _operator(lab_process)
    laser = Sc10Shutter(lab_process["LCN_LASER_PORT"])
    rig = HardwareRig(lab_process["LCN_RIG_X_PORT"], lab_process["LCN_RIG_Y_PORT"], laser, lambda: None)
    try:
        rig.goto(40.0, 30.0).wait(HANG_S)
        _post(f"{operator}/fault", {"device": "x", "fault": "disconnect"})
        with pytest.raises(Exception, match="disconnected"):
            rig.goto(42.0, 30.0).wait(HANG_S)
        with pytest.raises(Exception, match=r"disconnected|serial port failed"):  # the cable still out
            rig.reset().wait(HANG_S)
        assert rig.state().interlock == "fault"  # still latched
        _post(f"{operator}/fault", {"device": "x", "fault": "disconnect", "on": False})
        rig.reset().wait(HANG_S)
        moves_before = len(_state(operator)["moves"])
        rig.goto(42.0, 30.0).wait(HANG_S)
        assert rig.state().interlock == "disarmed"
        assert (
            len(_state(operator)["moves"]) == moves_before + 2
        )  # both cubes told to move, from the lab's log
        assert rig.axes[0].status().position_mm == pytest.approx(
            rig.steering.to_motor(42.0, 30.0)[0], abs=1e-3
        )
    finally:
        rig.close()


@pytest.mark.slow
def test_a_new_hardware_rig_opens_uncalibrated_and_the_api_calibrates_its_camera(lab_process, tmp_path):
    """The newcomer's first step: the rig opens with a camera and no calibration (it sees no
    robot), the plate goes in, POST /api/rig/camera/calibrate, the plate comes out: the robot is
    tracked where the lab has it, and the calibration is kept for the next start."""
    from tests.serving import dashboard

    operator = _operator(lab_process)
    hardware = hardware_settings(lab_process)
    with dashboard(tmp_path, "lab-in-a-box-token-0123456789", run_jobs=False, viser=False, **hardware) as api:
        assert api.get("/api/rig").json()["pose"] is None  # a camera, not calibrated: no robot seen
        schema = api.get("/api/rig/camera/schema").json()
        assert {"origin_x_mm", "origin_y_mm"} <= set(schema["required"]) and schema["properties"]["columns"][
            "default"
        ] == 6
        lease = {"X-Rig-Lease": api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]}
        plate = _post(f"{operator}/grid", {"in": True})[1]["grid"]
        body = {"origin_x_mm": plate["origin_mm"][0], "origin_y_mm": plate["origin_mm"][1], "frames": 2}
        bad = api.post("/api/rig/camera/calibrate", json={**body, "frames": 0}, headers=lease)
        assert bad.status_code == 422 and bad.json()["fields"][0]["field"] == "frames"
        assert api.post("/api/rig/camera/calibrate", json=body).status_code == 409  # no lease
        done = eventually(
            lambda: (
                (reply := api.post("/api/rig/camera/calibrate", json=body, headers=lease)).status_code == 200
                and reply.json()
            ),
            what="a calibration from frames that show the plate",
        )
        assert done["worst_grid_error_mm"] < 0.1 and done["file"] == str(tmp_path / "calibration.json")
        _post(f"{operator}/grid", {"in": False})
        truth = _state(operator)["robot"]["middle_mm"]
        assert api.post("/api/rig/arm", headers=lease).status_code == 200
        fired = eventually(  # refused (nothing fires) while frames from before the plate came out arrive
            lambda: (
                (
                    reply := api.post("/api/rig/fire", json={"leg": 2, "duration_s": 0.2}, headers=lease)
                ).status_code
                == 200
                and reply
            ),
            what="a fire aimed by the robot the calibrated camera sees",
        )
        seen = fired.json()["fire"]["pose_before"]["middle"]
        assert _close(seen, truth, 0.1), (seen, truth)
        assert _state(operator)["fires"][0]["leg"] == "middle"
    assert (tmp_path / "calibration.json").is_file()


@pytest.mark.slow
def test_a_camera_unplugged_refuses_fires_and_is_seen_again_once_plugged_back(lab_process, tmp_path):
    """Found by the soak: a fire whose pose the camera could not give answered 500, and a live
    stream that broke off stayed dead until the dashboard restarted."""
    operator = _operator(lab_process)
    with _hardware_dashboard(lab_process, tmp_path) as api:
        fire = {"leg": 2, "duration_s": 0.1}
        _post(f"{operator}/fault", {"device": "camera", "fault": "disconnect"})

        def refused_fire():  # fires may still go out by frames already on their way
            openings = _state(operator)["shutter"]["openings"]
            reply = api.post("/api/rig/fire", json=fire)
            return reply.status_code != 200 and (reply, openings)

        refused, openings = eventually(refused_fire, what="a fire refused for want of frames")
        assert refused.status_code == 409 and "cannot see the robot" in refused.json()["message"], (
            refused.text
        )
        assert _state(operator)["shutter"]["openings"] == openings  # nothing fired for it
        _post(f"{operator}/fault", {"device": "camera", "fault": "disconnect", "on": False})
        eventually(
            lambda: api.post("/api/rig/fire", json=fire).status_code == 200, what="a fire once it sees again"
        )
        assert _state(operator)["shutter"]["openings"] == openings + 1  # that fire, and only it


@pytest.mark.slow
def test_the_whole_workflow_on_the_hardware_path_from_a_new_rig_to_a_fitted_controller(tmp_path):
    """Through LCN_RIG=hardware against lcn lab (its hidden mirror off the thesis's map), as a lab
    does it, each step from the API: the camera from the plate, the mirror from the camera,
    explore, identify the robot from the fires, train on the identified model, a closed loop with
    the trained policy, its report; the registry's fires are the lab's openings on legs."""
    from tests.budgets import QUICK
    from tests.serving import dashboard

    with (
        lcn_lab("--seed", "5") as lab,
        dashboard(tmp_path, "lab-in-a-box-token-0123456789", viser=False, **hardware_settings(lab)) as api,
    ):
        operator = _operator(lab)
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]

        def finished(run_id: int) -> dict:
            done = eventually(
                lambda: (
                    (d := api.get(f"/api/runs/{run_id}").json())["status"] not in ("queued", "running") and d
                ),
                what=f"run {run_id}",
            )
            assert done["status"] == "succeeded", done.get("error")
            return done

        # 1. the camera, from the lab's grid plate
        plate = _post(f"{operator}/grid", {"in": True})[1]["grid"]
        body = {"origin_x_mm": plate["origin_mm"][0], "origin_y_mm": plate["origin_mm"][1], "frames": 2}
        eventually(
            lambda: api.post("/api/rig/camera/calibrate", json=body).status_code == 200,
            what="a calibration from frames that show the plate",
        )
        _post(f"{operator}/grid", {"in": False})
        assert api.post("/api/rig/arm").status_code == 200

        # 2. the mirror, from the camera: flashes over what it sees
        mirror = api.post(
            "/api/rig/steering/calibrate",
            json={"columns": 4, "rows": 4, "flash_s": 0.2, "model": "homography"},
        )
        assert mirror.status_code == 200, mirror.text
        fitted = mirror.json()
        # each flash's spot is looked for in one frame halfway through its 0.2 s: on a host busy
        # with the whole suite the lab's frame can arrive late and miss it (seen 15 and 14 of 16
        # there); the calibration fits the aims it saw and says which it did not
        assert 12 <= fitted["seen"] <= 16 and fitted["applied"]
        assert fitted["steering"]["max_residual_mm"] < 0.05
        openings_before = len(_state(operator)["fires"])  # the flashes: openings, no fires of a leg

        # 3. explore (the fires the identification needs), identify, train on the identified robot;
        # the mirror's calibration (16 aims, each waiting out the last flash's late frames) may
        # outlast the lease's 30 s on a busy host: take it again, as before step 4
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        loop = {"fire_duration_s": 0.05, "frame_period_s": 5.0}
        explore = api.post(
            "/api/rig/runs", json={**loop, "baseline": "explore", "episodes": 1, "max_steps": 25}
        )
        assert explore.status_code == 202, explore.text
        explored = finished(explore.json()["id"])
        fires = sum(t["steps"] for t in explored["trajectories"])
        identify = api.post(
            "/api/identifications", json={"runs": [explored["id"]], "name": "the lab's robot"}
        )
        assert identify.status_code == 202, identify.text
        finished(identify.json()["id"])
        report = api.get(f"/api/identifications/{identify.json()['id']}").json()["report"]
        assert report["fires"] == fires >= 10
        train = api.post("/api/runs", json={**QUICK, "stage": 4, "model_run": identify.json()["id"]})
        assert train.status_code == 202, train.text
        finished(train.json()["id"])
        policy = next(p for p in api.get("/api/policies", params={"run_id": train.json()["id"]}).json())

        # 4. the trained policy in the closed loop, from where the robot is; 5. its report. The
        # lease lapses after 30 s unused, and identifying and training on a busy host may take
        # longer: take it again (a live one is renewed), as an operator's client does
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        deploy = api.post(
            "/api/rig/runs", json={**loop, "policy_id": policy["id"], "episodes": 1, "max_steps": 3}
        )
        assert deploy.status_code == 202, deploy.text
        deployed = finished(deploy.json()["id"])
        assert deployed["config"]["rig"] == "hardware"
        page = api.get(f"/api/runs/{deployed['id']}/report").text
        assert "<td>Rig</td><td>hardware</td>" in page

        state = _state(operator)
        fired = state["fires"][openings_before:]
        deployed_fires = sum(t["steps"] for t in deployed["trajectories"])
        assert len(fired) == fires + deployed_fires  # every fire the registry has, the shutter opened
        assert all(fire["leg"] is not None for fire in fired), fired  # aimed by the calibrated mirror
