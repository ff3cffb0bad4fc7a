"""The viser scene and its controls, without a browser: the scene follows the rig, the viser
controls share the dashboard's lease, replay and launch work, and the websocket relay lets in
only an authenticated, same-origin client (real viser server, real sockets)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from app.db import repository
from app.rig_service import RigService
from app.viz.geometry import SceneFrame, ray_hits_floor
from app.viz.markdown import plain
from app.viz.panel import running_mean
from app.viz.scene import CAMERA_PX_PER_MM, top_down_view
from lcn_core.rig.twin import SimulatedRig
from lcn_core.rl.trainer import EpisodeRecord
from lcn_core.vision.synthetic import SyntheticCamera
from tests.serving import dashboard
from tests.waiting import HANG_S, eventually

TOKEN = "viz-token-0123456789abcdef"
PROTOCOL = "viser-v1.1.1"
SOCKET = "ws://127.0.0.1:8000/viser"  # the Host the server allows (TestClient would say "testserver")


@pytest.fixture
def api(tmp_path):
    with dashboard(tmp_path, TOKEN, run_jobs=False) as client:
        yield client


def browser_session(api) -> tuple[str, str]:
    """A logged-in browser's Cookie header and its CSRF value, as /?token=... makes them."""
    made = [value.decode().split(";")[0] for _, value in api.app.state.credentials.new_session()]
    csrf = made[1].split("=", 1)[1]
    return "; ".join(made), csrf


def dashboard_lease(api) -> dict[str, str]:
    lease = api.post("/api/rig/lease", json={"holder": "dashboard", "join": True}).json()
    return {"X-Rig-Lease": lease["lease_id"]}


def test_scene_frame_round_trips_and_clicks_land_on_the_floor():
    frame = SceneFrame()
    assert frame.centre_mm == (45.0, 35.0) and frame.radius_mm == 25.0
    assert frame.to_scene(45.0, 35.0) == (0.0, 0.0, 0.0)
    assert frame.to_mm(*frame.to_scene(51.5, 20.25)[:2]) == pytest.approx((51.5, 20.25))
    assert frame.sim_to_scene(250.0, 250.0) == pytest.approx((0.0, 0.0, 0.0))
    assert ray_hits_floor((0.5, -0.5, 4.0), (0.0, 0.0, -1.0)) == (0.5, -0.5)
    assert ray_hits_floor((0.0, 0.0, 4.0), (0.0, 0.0, 1.0)) is None  # looking up: no floor
    assert running_mean(np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]), 5).tolist() == pytest.approx(
        [1.0, 1.5, 2.0, 2.5, 3.0, 4.0]
    )


def test_the_camera_frame_lines_up_with_the_drawn_workspace():
    """The background plane is the camera frame warped through its calibration: the robot's leg
    pads in it sit where the scene draws the legs (rows run up in workspace y)."""
    rig = SimulatedRig(camera=SyntheticCamera(noise_sigma=0.0))
    try:
        rig.reset_robot(seed=3, target_mm=(40.0, 45.0))
        frame, calibration = rig.camera_view()
        view, half = top_down_view(frame, calibration, SceneFrame())
        pose = rig.true_pose()
    finally:
        rig.close()
    rows, columns = np.nonzero(view[..., 0] < 50)  # the three dark leg pads
    centre = SceneFrame().centre_mm
    seen = (
        centre[0] - half + columns.mean() / CAMERA_PX_PER_MM,
        centre[1] - half + rows.mean() / CAMERA_PX_PER_MM,
    )
    assert math.dist(seen, pose.middle) < 0.2  # mm; the middle pad is the pads' centre


@pytest.mark.slow
def test_the_scene_follows_the_rig(api):
    scene = api.get("/api/viz/scene").json()
    start = api.get("/api/rig").json()
    assert scene["robot_mm"] == pytest.approx(start["pose"]["middle"])
    assert scene["target_mm"] == pytest.approx(start["pose"]["target"])
    headers = dashboard_lease(api)
    api.post("/api/rig/arm", headers=headers)
    fired = api.post("/api/rig/fire", json={"leg": 2, "duration_s": 0.05}, headers=headers).json()
    assert fired["fire"]["hit"] == "middle"
    after = fired["state"]["pose"]["middle"]
    moved = eventually(
        lambda: (s := api.get("/api/viz/scene").json())["robot_mm"] == pytest.approx(after) and s,
        what="the scene showing the new pose",
    )
    assert math.dist(moved["robot_mm"], start["pose"]["middle"]) == pytest.approx(2.0)
    assert moved["trail_points"] == 2 and moved["legs_mm"][1] == pytest.approx(after)
    assert moved["spot_mm"] == pytest.approx(fired["state"]["spot_mm"], abs=1e-6)
    assert "ARMED" in moved["status"] and "fires 1" in eventually(
        lambda: "fires 1" in (t := api.get("/api/viz/scene").json()["status"]) and t
    )


@pytest.mark.slow
def test_viser_controls_share_the_dashboard_lease_and_refuse_in_words(api):
    panel = api.app.state.viz.panel
    headers = dashboard_lease(api)  # the panel page holds the lease ...
    assert panel.command(None, "arm", RigService.arm)  # ... and the viser scene joins it
    assert panel.command(None, "fire", RigService.fire, leg=1, duration_s=0.05)
    assert panel.last_message == "fire ok: hit left"
    assert api.get("/api/rig").json()["lease_holder"] == "dashboard"
    assert api.post("/api/rig/fire", json={"leg": 2, "duration_s": 0.05}, headers=headers).status_code == 200

    api.delete("/api/rig/lease", headers=headers)
    api.post("/api/rig/lease", json={"holder": "alice"})  # somebody else takes control
    assert not panel.command(None, "fire", RigService.fire, leg=2, duration_s=0.05)
    assert panel.last_message.startswith("fire refused: 'alice' controls the rig")
    assert api.get("/api/rig").json()["fires"] == 2  # nothing fired
    assert panel.making_safe(None, "estop", RigService.estop)  # making the rig safe needs no lease
    assert api.get("/api/rig").json()["interlock"] == "estopped"


@pytest.mark.slow
def test_a_click_on_the_scene_aims_the_laser(api):
    panel = api.app.state.viz.panel
    click = SimpleNamespace(ray_origin=(0.3, -0.2, 5.0), ray_direction=(0.0, 0.0, -1.0), client=None)
    panel._on_scene_click(click)
    spot = api.get("/api/rig").json()["spot_mm"]
    assert spot == pytest.approx((48.0, 33.0), abs=0.01)  # 0.1 scene unit = 1 mm from the centre
    assert eventually(lambda: api.get("/api/viz/scene").json()["spot_mm"] == pytest.approx(spot, abs=1e-6))


@pytest.mark.slow
def test_replay_steps_the_ghost_through_a_recorded_episode(api):
    factory = api.app.state.factory
    rows = [
        {"step": i, "x": 250.0 + 10 * i, "y": 250.0, "a": -90.0, "action": 1, "reward": -1.0}
        for i in range(6)
    ]
    rows[0]["action"], rows[-1]["termination"] = None, "target"
    with factory.begin() as session:
        run_id = repository.create_run(session, "evaluate", "replay me", {}, status="succeeded").id
        repository.add_trajectory(session, rows, (320.0, 250.0), 1, 20, run_id=run_id)
    panel = api.app.state.viz.panel
    panel.refresh_lists(force=True)
    label = next(o for o in panel.replay_run.options if o.startswith(f"{run_id} "))
    panel.replay_run.value = label
    replay = api.get("/api/viz/scene").json()["replay"]
    assert replay["run_id"] == run_id and replay["step"] == 0 and replay["steps"] == 6
    panel.replay_step.value = 3
    replay = api.get("/api/viz/scene").json()["replay"]
    assert replay["step"] == 3 and replay["x"] == 280.0 and replay["action"] == 1
    assert "step 3 of 5" in panel.replay_info.content and "leg middle" in panel.replay_info.content
    panel.replay_play.value = True
    eventually(lambda: api.get("/api/viz/scene").json()["replay"]["step"] == 5, what="Play reaching the end")
    eventually(lambda: not panel.replay_play.value, what="Play stopping at the end")


def test_launch_a_curriculum_from_the_viser_panel(api):
    panel = api.app.state.viz.panel
    panel.episodes.value = 30
    panel.seed.value = 5
    panel._on_launch(None)
    assert panel.launch_result.content.startswith("Queued run")
    run = api.get("/api/runs?kind=train").json()["items"][0]
    detail = api.get(f"/api/runs/{run['id']}").json()
    assert detail["status"] == "queued" and "viser" in detail["tags"]
    assert detail["config"]["stage_overrides"] == {"0": {"episodes": 30}} and detail["config"]["seed"] == 5
    assert panel.curves_run.value.startswith(f"{run['id']} ")

    panel.overrides.value = '{"0": {"episodes": 0}}'
    panel._on_launch(None)
    assert "Not launched" in panel.launch_result.content and "episodes" in panel.launch_result.content
    panel.overrides.value = "{not json"
    panel._on_launch(None)
    assert "stage overrides: must be JSON" in panel.launch_result.content
    assert api.get("/api/runs?kind=train").json()["total"] == 1  # the refused launches queued nothing


def test_the_curves_show_reward_its_average_and_q0(api):
    factory = api.app.state.factory
    episodes = [
        EpisodeRecord(i, 1, float(i), 5, False, "truncated", float(i), 0.5 * i, 0.1, 5 * (i + 1), 0.1 * i)
        for i in range(12)
    ]
    with factory.begin() as session:
        run_id = repository.create_run(session, "train", "curves", {}, status="succeeded").id
        repository.add_episodes(session, run_id, episodes)
    panel = api.app.state.viz.panel
    panel.refresh_lists(force=True)
    panel.curves_run.value = next(o for o in panel.curves_run.options if o.startswith(f"{run_id} "))
    index, reward, average, q0 = panel.curves.data
    assert index.tolist() == list(range(12)) and reward[-1] == 11.0 and q0[-1] == 5.5
    assert average[-1] == pytest.approx(np.mean([7, 8, 9, 10, 11]))


@pytest.mark.slow
def test_the_viser_socket_needs_the_token_and_this_origin(api):
    bearer = {"Authorization": f"Bearer {TOKEN}"}
    with api.websocket_connect(SOCKET, subprotocols=[PROTOCOL], headers=bearer) as socket:
        assert socket.accepted_subprotocol == PROTOCOL
        assert len(socket.receive_bytes()) > 0  # the scene's first messages, through the relay

    anonymous = TestClient(api.app, base_url="http://127.0.0.1:8000")
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        anonymous.websocket_connect(SOCKET, subprotocols=[PROTOCOL]),
    ):
        pass
    assert refused.value.code == 1008

    cookies, csrf = browser_session(api)

    def refused_with(path: str, origin: str) -> bool:
        headers = {"Cookie": cookies, "Origin": origin}
        try:
            with anonymous.websocket_connect(f"ws://127.0.0.1:8000{path}", [PROTOCOL], headers=headers):
                return False
        except WebSocketDisconnect as closed:
            return closed.code == 1008

    assert refused_with("/viser", "http://evil.example")
    # the session cookie alone no longer opens it (before: accepted, and any local page has cookies)
    assert refused_with("/viser", "http://127.0.0.1:8000")
    ticket = anonymous.post("/api/viz/ticket", headers={"Cookie": cookies, "X-CSRF-Token": csrf})
    assert ticket.status_code == 200, ticket.text
    url = ticket.json()["url"]
    assert url.startswith("/viser/t/") and ticket.json()["expires_in_s"] == 60
    headers = {"Cookie": cookies, "Origin": "http://127.0.0.1:8000"}
    with anonymous.websocket_connect(
        f"ws://127.0.0.1:8000{url.rstrip('/')}", [PROTOCOL], headers=headers
    ) as s:
        assert s.accepted_subprotocol == PROTOCOL and len(s.receive_bytes()) > 0
    assert refused_with(url.rstrip("/"), "http://127.0.0.1:8000")  # one time only
    no_csrf = anonymous.post("/api/viz/ticket", headers={"Cookie": cookies})
    assert no_csrf.status_code == 403  # only a page of this origin can read the CSRF value
    assert anonymous.get("/viser/").status_code == 401
    page = api.get("/viser/")
    assert page.status_code == 200 and "/api/viz/ticket" not in page.text and "viser_launch.js" in page.text
    assert "<html" in api.get(url).text.lower()  # the viser client itself


@pytest.mark.slow
def test_a_page_on_another_local_port_cannot_use_the_operators_session(api):
    """Cookies are not separated by port: a page served by any other local port (a notebook, a dev
    server) has the operator's cookies, the CSRF one included. Before: its websocket armed the rig
    and fired a leg as "dashboard"; its POSTs passed the host-only Origin check."""
    anonymous = TestClient(api.app, base_url="http://127.0.0.1:8000")
    cookies, csrf = browser_session(api)
    other_port = {"Cookie": cookies, "X-CSRF-Token": csrf, "Origin": "http://127.0.0.1:9999"}
    assert anonymous.post("/api/viz/ticket", headers=other_port).status_code == 403
    assert anonymous.post("/api/rig/lease", json={"holder": "x"}, headers=other_port).status_code == 403
    https = {**other_port, "Origin": "https://127.0.0.1:8000"}  # another scheme is another origin
    assert anonymous.post("/api/rig/lease", json={"holder": "x"}, headers=https).status_code == 403
    ticket = anonymous.post("/api/viz/ticket", headers={"Cookie": cookies, "X-CSRF-Token": csrf}).json()
    with (
        pytest.raises(WebSocketDisconnect) as refused,
        anonymous.websocket_connect(
            f"ws://127.0.0.1:8000{ticket['url'].rstrip('/')}",
            [PROTOCOL],
            headers={"Cookie": cookies, "Origin": "http://127.0.0.1:9999"},
        ),
    ):
        pass
    assert refused.value.code == 1008
    same = {"Cookie": cookies, "X-CSRF-Token": csrf, "Origin": "http://127.0.0.1:8000"}
    assert anonymous.post("/api/rig/lease", json={"holder": "x"}, headers=same).status_code == 200


@pytest.mark.slow
def test_what_a_user_typed_reaches_the_viser_panel_as_text(api):
    """Before: the lease holder's name (any token holder picks it) went into the panel's status
    markdown raw, and viser renders markdown as HTML on the dashboard's origin."""
    evil = '<img src=x onerror="alert(1)"> **bold** [link](http://x)'
    assert api.post("/api/rig/lease", json={"holder": evil}).status_code == 200
    panel = api.app.state.viz.panel
    status = eventually(lambda: "lease:" in panel.status.content and panel.status.content, what="the status")
    assert "<img" not in status and "&lt;img" in status
    assert "**bold**" not in status and "[link](" not in status  # markdown's own characters escaped too
    assert plain("a_b*c") == "a\\_b\\*c"


def test_the_viser_panel_draws_an_adaptive_runs_estimate_against_the_model_in_use(api):
    """Issue #28, in the scene's panel: an adaptive deploy run's snapshots of a leg's part, the
    estimate with its band and the model in use, over the fires."""
    from benchmarks.bench_adapt import BASE, fires_of
    from lcn_core.identification.online import OnlineEstimator
    from lcn_core.sim.schedule import Change, MotionSchedule

    torn = MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", 40, 10.0),))
    watcher, snapshots = OnlineEstimator(BASE), []
    for fire in fires_of(torn, 200, np.random.default_rng(3)):
        if watcher.observe(fire) or watcher.fires % 25 == 0:
            snapshots.append((0, watcher.snapshot()))
    factory = api.app.state.factory
    with factory.begin() as session:
        repository.create_run(session, "deploy", "not adaptive", {"baseline": "oracle"}, status="succeeded")
        run_id = repository.create_run(
            session, "deploy", "ageing", {"baseline": "oracle", "adaptive": True}, status="succeeded"
        ).id
        repository.add_estimates(session, run_id, snapshots)
    view = api.app.state.viz.panel.estimates
    view.refresh_runs()
    assert view.run.options == ("(none)", f"{run_id} ageing")  # adaptive runs only
    view.run.value = f"{run_id} ageing"
    view.part.value = "left pre_turn_deg"
    view.refresh()
    fires, mean, low, high, in_use = view.plot.data
    assert list(fires) == [s["fires"] for _, s in snapshots]
    assert mean[-1] > 0 > mean[0] and np.all(in_use == -30.0)  # the leg changed; the plan did not
    assert np.nanmax(high - low) > 0 and f"Run {run_id}, left pre_turn_deg" in view.summary.content


@pytest.mark.slow
def test_the_mission_tab_draws_plans_and_flies_a_mission_on_the_twin(api):
    """Click places a waypoint where the ray meets the floor, a drag moves it, Plan shows the
    success map and the ceiling, a mistake is named and nothing flies, Fly launches a deploy run
    with the mission and the pose planner that the registry keeps."""
    panel = api.app.state.viz.panel
    view = panel.missions
    view.load("gate")
    view.mission["waypoints"] = []
    view.click_places.value = "a waypoint"
    panel._on_scene_click(
        SimpleNamespace(ray_origin=(0.0, 1.0, 5.0), ray_direction=(0.0, 0.0, -1.0), client=None)
    )
    # scene (0, 1) is 10 mm above the dish's centre (45, 35) mm: (250, 350) simulator units
    assert view.mission["waypoints"] == [[250.0, 350.0]]
    assert api.get("/api/rig").json()["spot_mm"] != pytest.approx((45.0, 45.0))  # the click did not aim
    view._moved_waypoint(0, (0.0, 1.5, 0.0))  # dragged 5 mm further: (250, 400)
    assert view.mission["waypoints"] == [[250.0, 400.0]]
    view.start_planning().join(HANG_S)
    scene = api.get("/api/viz/scene").json()["mission"]
    assert scene["planned"] and scene["mission"]["waypoints"] == [[250.0, 400.0]]
    assert 0.0 < scene["success_map_mean"] < 1.0  # the walls and beyond the dish are 0
    assert "The best achievable from the start" in view.summary.content
    view.click_places.value = "a waypoint"
    panel._on_scene_click(
        SimpleNamespace(ray_origin=(-1.5, 0.0, 5.0), ray_direction=(0.0, 0.0, -1.0), client=None)
    )
    assert view.start_planning() is None  # (100, 250): inside the gate's left wall
    assert (
        "Not planned" in view.summary.content and "waypoints\\[1\\]" in view.summary.content
    )  # markdown-escaped
    view.on_fly()
    assert "Not flown" in view.summary.content and api.get("/api/rig").json()["fires"] == 0
    view.remove_last()
    assert panel.command(None, "arm", RigService.arm)
    panel.on_time.value = 0.05
    view.on_fly()
    assert view.summary.content.startswith("Flying: deploy run"), view.summary.content
    run_id = int(view.summary.content.split("deploy run ")[1].split()[0])
    eventually(lambda: api.get(f"/api/runs/{run_id}").json()["status"] != "running", what="the mission")
    run = api.get(f"/api/runs/{run_id}").json()
    assert run["status"] == "succeeded" and run["config"]["mission"]["waypoints"][0]["y"] == 400.0, run
    assert api.get(f"/api/runs/{run_id}/trajectories/0").json()["outcome"] in ("done", "out of steps")
