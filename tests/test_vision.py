"""Vision on synthetic frames with ground truth: calibration, tracking at any angle, with noise
and distortion, FAIL without a robot; the vision link over real TCP; the closed loop."""

from __future__ import annotations

import json
import math
import socket
import struct
import threading
import time

import numpy as np
import pytest

from lcn_core.errors import ConfigError
from lcn_core.rig.closed_loop import ClosedLoop, EdgeRule, observation
from lcn_core.rig.twin import SimulatedRig
from lcn_core.rig.vision_link import REPLY, VisionLinkController, VisionLinkPeer, encode_pose
from lcn_core.vision.calibration import Calibration, CalibrationError, calibrate
from lcn_core.vision.synthetic import SyntheticCamera
from lcn_core.vision.tracking import Tracker, overlay
from lcn_core.workspace import RobotPose, WorkspaceTransform


def calibrated(camera: SyntheticCamera, **grid) -> Calibration:
    image, dots = camera.render_grid(**grid)
    return calibrate([image], origin_mm=tuple(dots[-6]))  # the bottom-left dot at its true position


@pytest.mark.slow
@pytest.mark.parametrize(("k1", "bright"), [(0.0, False), (-0.08, False), (-0.08, True)])
def test_calibration_reprojects_within_half_a_pixel(k1, bright, tmp_path):
    camera = SyntheticCamera(k1=k1, noise_sigma=3.0)
    calibration = calibrated(camera, bright_on_dark=bright, dot_diameter_mm=4.0)  # large dots
    assert calibration.reprojection_error_px < 0.5
    probe = np.array([[20.0, 15.0], [45.0, 35.0], [72.0, 58.0]])  # corners and centre of the view
    assert np.abs(calibration.px_to_mm(camera.mm_to_px(probe)) - probe).max() < 0.05  # 1 px = 0.05 mm
    assert np.abs(calibration.mm_to_px(probe) - camera.mm_to_px(probe)).max() < 1.0
    path = calibration.save(tmp_path / "calibration.json")
    assert Calibration.load(path) == calibration
    (tmp_path / "other.json").write_text('{"format": "something else"}')
    with pytest.raises(CalibrationError, match="not an lcn-lab calibration file"):
        Calibration.load(tmp_path / "other.json")


@pytest.mark.parametrize("shape", [(256, 320), (7, 5)])
def test_the_sensor_noise_is_the_pre_drawn_field_rolled_by_a_random_shift(shape):
    """The in-place noise (four slice additions) adds what ``np.roll`` of the field would."""
    camera = SyntheticCamera(width=shape[1], height=shape[0], noise_sigma=3.0, seed=4)
    scene = np.full(shape, 100.0, np.float32)
    camera._add_noise(scene.copy())  # draws the bank
    state = camera.rng.bit_generator.state
    for _ in range(20):
        got = scene.copy()
        camera._add_noise(got)
        replay = np.random.Generator(type(camera.rng.bit_generator)())
        replay.bit_generator.state = state
        field = camera._noise_bank[int(replay.integers(8))]
        shift = (int(replay.integers(shape[0])), int(replay.integers(shape[1])))
        np.testing.assert_array_equal(got, scene + np.roll(field, shift, axis=(0, 1)))
        state = camera.rng.bit_generator.state


FRAME_PROBE = np.column_stack(
    [g.ravel() for g in np.meshgrid(np.linspace(16, 74, 12), np.linspace(12, 57, 10))]
)


@pytest.mark.slow
@pytest.mark.parametrize("tilt_deg", [0.0, 0.7, 1.5, 3.0])
@pytest.mark.parametrize("k1", [0.0, -0.08])
def test_a_tilted_camera_is_calibrated_as_a_tilt_not_as_lens_distortion(tilt_deg, k1):
    """Sharp synthetic grids (sub-pixel dots, optical blur, sensor noise) from a camera 100 mm above
    the plate, leaning by a known angle: the perspective goes into the homography, the lens's own
    distortion is recovered, and the pixel-to-mm map holds over the whole frame."""
    camera = SyntheticCamera(k1=k1, focal_px=2000.0, tilt_deg=tilt_deg, tilt_axis_deg=30.0, blur_px=1.0)
    calibration = calibrated(camera)
    assert calibration.reprojection_error_px < 0.12
    scale = calibration.camera_matrix[0][0]  # the calibration's distortion unit (the frame's width)
    assert calibration.distortion[0] == pytest.approx(k1 * (scale / camera.focal_px) ** 2, abs=0.002)
    frame_error = np.linalg.norm(calibration.px_to_mm(camera.mm_to_px(FRAME_PROBE)) - FRAME_PROBE, axis=1)
    assert frame_error.max() < 0.015  # 0.3 px anywhere in the frame, corners included
    assert calibration.worst_grid_error_mm < 0.01 and calibration.warnings == ()


def test_views_that_cannot_separate_distortion_from_perspective_are_named(tmp_path):
    camera = SyntheticCamera(k1=-0.08, focal_px=2000.0, px_per_mm=6.0, blur_px=1.0)  # the grid fills a third
    calibration = calibrated(camera)
    assert len(calibration.warnings) == 1
    assert calibration.warnings[0].startswith("the views cannot separate lens distortion from perspective")
    path = calibration.save(tmp_path / "calibration.json")
    assert Calibration.load(path) == calibration  # the warning and the worst error are kept
    old = json.loads(path.read_text())
    for key in ("worst_grid_error_mm", "warnings"):
        del old[key]  # a calibration saved before they were recorded still loads
    (tmp_path / "old.json").write_text(json.dumps(old))
    assert Calibration.load(tmp_path / "old.json").warnings == ()


def test_calibration_without_a_grid_is_a_clear_error():
    blank = SyntheticCamera().render(None)
    with pytest.raises(ConfigError, match="no 6 x 5 dot grid found"):
        calibrate([blank])


@pytest.mark.parametrize(
    ("k1", "noise", "position_mm", "angle_deg"),
    [(0.0, 2.0, 0.1, 2.0), (-0.08, 10.0, 0.3, 5.0)],
    ids=["clean", "noisy"],
)
@pytest.mark.slow
def test_pose_error_at_any_angle(k1, noise, position_mm, angle_deg):
    camera = SyntheticCamera(k1=k1, noise_sigma=noise, seed=3)
    tracker = Tracker(calibrated(camera), shape=camera.shape)
    rng = np.random.default_rng(1)
    worst_position = worst_angle = 0.0
    for angle in np.linspace(-180, 180, 37)[:-1]:
        x, y = rng.uniform(20, 70), rng.uniform(12, 58)
        tracker.last = None
        result = tracker.track(camera.render((x, y, angle), target_mm=(35.0, 50.0)))
        assert result.verdict == "PASS", (x, y, angle, result.reason)
        pose = result.pose
        truth = camera.shape.legs(x, y, angle)
        found = np.array([pose.left, pose.middle, pose.right])
        worst_position = max(worst_position, float(np.linalg.norm(found - truth, axis=1).max()))
        worst_angle = max(worst_angle, abs((pose.angle_deg - angle + 180) % 360 - 180))
        assert math.dist(pose.target, (35.0, 50.0)) < position_mm
    assert worst_position <= position_mm and worst_angle <= angle_deg


@pytest.mark.slow
def test_the_heading_is_never_read_backwards():
    """The lab's soak found fires on the opposite leg. Tracking mode, after the robot jumped (a
    placement by hand), read a body cut by the search region's edge, and the nose's side was read
    along the blob's principal axis, for this nearly square body often the lateral one: 6 of these
    300 poses came out 180 degrees off."""
    camera = SyntheticCamera(noise_sigma=4.0, seed=0)
    tracker = Tracker(calibrated(camera), shape=camera.shape)
    rng = np.random.default_rng(0)
    backwards = []
    for _ in range(300):
        x, y, angle = rng.uniform(25, 65), rng.uniform(15, 55), rng.uniform(-180, 180)
        pose = tracker.track(camera.render((x, y, angle))).pose  # tracking mode from the last one
        assert pose is not None
        if abs((pose.angle_deg - angle + 180) % 360 - 180) > 90:
            backwards.append(round(angle, 1))
    assert backwards == []


def test_tracking_mode_follows_and_a_frame_without_a_robot_fails():
    camera = SyntheticCamera(noise_sigma=4.0)
    tracker = Tracker(calibrated(camera), shape=camera.shape)
    first = tracker.track(camera.render((40.0, 30.0, 0.0)))
    assert first.verdict == "PASS" and first.mode == "full"
    for step in range(1, 15):
        result = tracker.track(camera.render((40.0 + 0.3 * step, 30.0, 11.0 * step)))
        assert result.verdict == "PASS" and result.mode == "track"
        assert result.search_px[2] < 400  # a region around the last pose, not the frame
    jumped = tracker.track(camera.render((65.0, 55.0, 90.0)))  # lost from the region: full search
    assert jumped.verdict == "PASS" and jumped.mode == "full"
    empty = tracker.track(camera.render(None))
    assert empty.verdict == "FAIL" and empty.pose is None and tracker.last is None
    view = overlay(camera.render((40.0, 30.0, 0.0)), first)
    assert view.shape == (1024, 1280, 3)


# -- the vision link ----------------------------------------------------------------------------------
POSE = RobotPose((10.5, 20.0), (11.0, 20.5), (11.5, 21.0), 42.0, None, 0.0)


def test_our_two_peers_talk():
    controller = VisionLinkController(port=0, timeout_s=5)
    peer = VisionLinkPeer(lambda: POSE, port=controller.port).start()
    try:
        for _ in range(3):
            pose = controller.request()
            assert pose.left == POSE.left and pose.right == POSE.right and pose.angle_deg == 42.0
        assert controller.stats.accepted == 3 and peer.answered == 3
    finally:
        peer.close()
        controller.close()


def fake_vision(port: int, replies: list[bytes | None]) -> threading.Thread:
    """A vision program that answers each ``send`` with the next canned reply (None: silence)."""

    def run() -> None:
        for reply in replies:
            with socket.create_connection(("127.0.0.1", port)) as connection:
                assert connection.recv(4) == b"send"
                if reply is not None:
                    connection.sendall(reply)
                    time.sleep(0.05)
                else:
                    time.sleep(0.6)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread


@pytest.mark.slow
def test_the_controller_rejects_bad_replies_and_keeps_the_last_pose():
    controller = VisionLinkController(port=0, timeout_s=0.4)
    good = encode_pose(POSE)
    wrong_check = REPLY.pack(*POSE.left, *POSE.middle, *POSE.right, 42.0, 98.0)
    garbage = struct.pack(">8d", *[float("nan")] * 8)
    fake_vision(controller.port, [good, good[:20], wrong_check, garbage, None, good])
    try:
        assert controller.request().middle == POSE.middle
        for kind in ("short", "wrong_check", "corrupt", "timeouts"):
            assert controller.request() is None
            assert getattr(controller.stats, kind) == 1, (kind, controller.stats)
        assert controller.last_pose.middle == POSE.middle  # kept through the bad ones
        assert controller.request().middle == POSE.middle  # and the link recovers
        assert controller.request(0.2) is None and controller.stats.timeouts == 2  # nobody connects
    finally:
        controller.close()


def test_our_peer_against_a_controller_that_misbehaves():
    with socket.create_server(("127.0.0.1", 0)) as server:
        port = server.getsockname()[1]
        peer = VisionLinkPeer(lambda: POSE, port=port).start()
        try:
            connection, _ = server.accept()
            connection.sendall(b"garbage")  # not a request: no answer
            connection.settimeout(0.3)
            with pytest.raises(TimeoutError):
                connection.recv(64)
            connection.sendall(b"send")
            data = b""
            while len(data) < 64:
                data += connection.recv(64)
            assert REPLY.unpack(data)[7] == 99.0
            connection.close()  # as the MATLAB controller does after each pose
            again, _ = server.accept()  # the peer reconnects
            again.sendall(b"send")
            again.settimeout(2)
            assert len(again.recv(64)) > 0
            again.close()
        finally:
            peer.close()


# -- the closed loop ----------------------------------------------------------------------------------
def test_observation_matches_the_simulator():
    from lcn_core.sim.env import SwimmerEnv

    rig = SimulatedRig(stage=1)
    try:
        env = SwimmerEnv(stage=1)
        expected, _ = env.reset(seed=0)
        pose = rig.true_pose()
        assert np.allclose(observation(pose, pose.target, WorkspaceTransform()), expected, atol=1e-3)
    finally:
        rig.close()


def test_the_edge_rule_pushes_the_robot_towards_the_target():
    rig = SimulatedRig(stage=1, time_scale=20.0)
    try:
        rig.arm().wait()
        loop = ClosedLoop(rig, EdgeRule(), fire_duration_s=0.001, frame_period_s=1.0)
        start = rig.true_pose()
        outcome = loop.run_episode(start.target, max_steps=6)
        assert len(outcome.records) >= 2 and not rig.interlock.laser.on
    finally:
        rig.close()


def test_a_fire_a_stop_cut_short_is_the_step_of_the_closed_loop_it_opened_in():
    """Found by the soak: a step's action was set before its fire, so a fire a stop cancelled
    before the beam came on was in the registry's fire log, one more than the shutter opened;
    a step's fire is logged once its beam has come on, also when a stop cuts it short."""
    rig = SimulatedRig(stage=1, time_scale=20.0)
    try:
        rig.arm().wait()
        loop = ClosedLoop(rig, EdgeRule(), fire_duration_s=5.0, frame_period_s=60.0)
        ended = []
        running = threading.Thread(target=lambda: ended.append(loop.run_episode(rig.true_pose().target, 4)))
        running.start()
        deadline = time.monotonic() + 300
        while rig.interlock.state != "firing":
            assert time.monotonic() < deadline, "the loop never fired"
            time.sleep(0.01)
        rig.stop()
        running.join(timeout=300)
        (outcome,) = ended  # the beam came on before the stop: the shutter's log has it, so the step does
        assert outcome.outcome == "stopped" and rig.interlock.fires == 1
        assert [r.action is not None for r in outcome.records] == [True]
    finally:
        rig.close()


@pytest.mark.slow
def test_closed_loop_with_camera_and_tracker_matches_pure_simulation():
    from lcn_core.rl.oracle import Oracle, OracleSpec
    from lcn_core.sim.config import make_config
    from lcn_core.sim.env import SwimmerEnv

    # a controller that succeeds often and decides from the observation alone: the oracle's
    # stationary policy (a table; a trained network would cost the suite a minute to learn one)
    policy = Oracle(OracleSpec(stage=4, horizon=20), ceiling=False).policy()
    camera = SyntheticCamera(noise_sigma=4.0, k1=-0.05, seed=2)
    rig = SimulatedRig(stage=4, target="random", camera=camera, time_scale=50.0)
    episodes = 200
    try:
        rig.arm().wait()
        loop = ClosedLoop(rig, policy, config=make_config(stage=4), fire_duration_s=0.001, frame_period_s=1.0)
        on_rig = []
        for episode in range(episodes):
            rig.reset_robot(seed=1000 + episode)
            on_rig.append(loop.run_episode(rig.true_pose().target, max_steps=20).success)
    finally:
        rig.close()
    env = SwimmerEnv(stage=4, target="random")
    in_sim = []
    for episode in range(episodes):
        obs, _ = env.reset(seed=1000 + episode)
        info = {"is_success": False}
        for _ in range(20):
            obs, _, terminated, _, info = env.step(int(policy.act(obs[None])[0]))
            if terminated:
                break
        in_sim.append(bool(info["is_success"]))
    rig_rate, sim_rate = np.mean(on_rig), np.mean(in_sim)
    gained = sum(r and not s for r, s in zip(on_rig, in_sim, strict=True))
    lost = sum(s and not r for r, s in zip(on_rig, in_sim, strict=True))
    se = math.sqrt(gained + lost - (gained - lost) ** 2 / episodes) / episodes  # paired difference
    assert sim_rate > 0.6  # a policy that has learnt something
    assert abs(rig_rate - sim_rate) + 1.96 * se <= 0.03, (rig_rate, sim_rate, gained, lost)


# -- frame sources and the calibrate command ---------------------------------------------------------------
def test_video_and_folder_sources_deliver_the_latest_frames(tmp_path):
    import cv2

    from lcn_core.vision.sources import ImageFolderSource, OpenCVSource

    camera = SyntheticCamera(width=320, height=256, px_per_mm=5.0, noise_sigma=0.0)
    frames = [camera.render((30.0 + i, 30.0, 10.0 * i)) for i in range(20)]
    video = tmp_path / "robot.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 100.0, (320, 256), isColor=False)
    for frame in frames:
        writer.write(frame)
    writer.release()
    source = OpenCVSource(str(video))  # played at its 100 frames/s
    try:
        first = source.latest()
        time.sleep(0.1)  # a slow consumer ...
        later = source.latest()
        assert later.index > first.index + 1 and source.dropped >= 1  # ... skips the stale frames
        assert later.timestamp > first.timestamp and later.image.shape == (256, 320)
        with pytest.raises(EOFError):
            while True:
                source.latest(timeout=2)
    finally:
        source.close()
    for i, frame in enumerate(frames[:3]):
        cv2.imwrite(str(tmp_path / f"frame{i:02d}.png"), frame)
    folder = ImageFolderSource(tmp_path)
    assert [folder.latest().index for _ in range(3)] == [1, 2, 3]
    assert np.array_equal(cv2.imread(str(tmp_path / "frame00.png"), cv2.IMREAD_GRAYSCALE), frames[0])
    with pytest.raises(EOFError):
        folder.latest()
    with pytest.raises(ConfigError, match="OpenCV cannot open"):
        OpenCVSource(str(tmp_path / "missing.avi"))


def test_lcn_vision_calibrate_from_image_files(tmp_path, capsys):
    import cv2

    from app.cli import main

    camera = SyntheticCamera(k1=-0.05)
    image, dots = camera.render_grid()
    cv2.imwrite(str(tmp_path / "grid.png"), image)
    out = tmp_path / "calibration.json"
    origin = [f"{dots[-6][0]:.4f}", f"{dots[-6][1]:.4f}"]
    assert (
        main(
            [
                "vision",
                "calibrate",
                "--images",
                str(tmp_path / "grid.png"),
                "--origin",
                *origin,
                "--out",
                str(out),
            ]
        )
        == 0
    )
    assert "reprojection error" in capsys.readouterr().out
    calibration = Calibration.load(out)
    assert np.abs(calibration.px_to_mm(camera.mm_to_px(dots)) - dots).max() < 0.02
    with pytest.raises(SystemExit) as refused:
        main(["vision", "calibrate", "--out", str(out)])
    assert refused.value.code == 2


def test_the_loop_stops_on_a_stale_frame_or_a_lost_robot_with_the_laser_off():
    rig = SimulatedRig(stage=1, time_scale=20.0)
    try:
        rig.arm().wait()
        fresh = rig.true_pose()
        old = RobotPose(
            fresh.left, fresh.middle, fresh.right, fresh.angle_deg, fresh.target, time.time() - 1.0
        )

        def doubtful() -> RobotPose:  # a fresh frame each look, in which the tracker is unsure
            return RobotPose(
                fresh.left, fresh.middle, fresh.right, fresh.angle_deg, fresh.target, time.time(), 0.2
            )

        for look, outcome in [(lambda: old, "stale frame"), (doubtful, "lost"), (lambda: None, "lost")]:
            loop = ClosedLoop(rig, EdgeRule(), observe=look, frame_period_s=0.04)
            assert loop.run_episode(fresh.target).outcome == outcome
            assert not rig.interlock.laser.on and rig.interlock.fires == 0
    finally:
        rig.close()


def test_one_frame_without_the_robot_is_looked_past_not_called_lost():
    """Found in the lab on a busy machine: a mission ended "lost" at one frame in which the
    tracker could not find the robot (a frame still lit by the spot, delivered late). The loop
    now looks again, frame by frame, for up to a second before it calls the robot lost."""
    rig = SimulatedRig(stage=1, time_scale=20.0)
    try:
        rig.arm().wait()
        target = rig.true_pose().target
        looks = iter([None, None])  # two frames that do not show it, then the camera's own
        loop = ClosedLoop(rig, EdgeRule(), observe=lambda: next(looks, rig.true_pose()), frame_period_s=1.0)
        episode = loop.run_episode(target, max_steps=3)
        assert episode.outcome != "lost" and rig.interlock.fires >= 1, episode
    finally:
        rig.close()


def test_a_tracked_pose_source_stamps_the_frame_time(tmp_path):
    import cv2

    from lcn_core.vision.sources import ImageFolderSource
    from lcn_core.vision.tracking import tracked_pose_source

    camera = SyntheticCamera(noise_sigma=2.0)
    cv2.imwrite(str(tmp_path / "a.png"), camera.render((40.0, 30.0, 25.0)))
    cv2.imwrite(str(tmp_path / "b.png"), camera.render(None))
    source = tracked_pose_source(ImageFolderSource(tmp_path), Tracker(calibrated(camera), shape=camera.shape))
    pose = source()
    assert math.dist(pose.middle, (40.0, 30.0)) < 0.1 and abs(time.time() - pose.timestamp) < 1.0
    assert source() is None  # the frame without a robot: FAIL, no pose

    from lcn_core.vision.sources import SyntheticSource

    synthetic = SyntheticSource(camera, pose_of=lambda: (50.0, 40.0, -30.0))
    frames = [synthetic.latest() for _ in range(2)]
    assert [f.index for f in frames] == [1, 2] and frames[1].timestamp >= frames[0].timestamp
    live = tracked_pose_source(synthetic, Tracker(calibrated(camera), shape=camera.shape))()
    assert math.dist(live.middle, (50.0, 40.0)) < 0.1 and abs(live.angle_deg + 30.0) < 2.0


@pytest.mark.slow
def test_a_hardware_rig_can_see_through_the_vision_link():
    from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
    from lcn_core.rig.apt.emulator_transports import Kdc101TcpServer
    from lcn_core.rig.hardware import HardwareRig
    from lcn_core.rig.laser import SimulatedLaser

    servers = [
        Kdc101TcpServer(Kdc101Model(Kdc101Config(serial=s, start_mm=6.0))).start()
        for s in (27000001, 27000002)
    ]
    controller = VisionLinkController(port=0, timeout_s=2.0)
    external = VisionLinkPeer(lambda: POSE, port=controller.port).start()  # "NI Vision Builder"
    rig = HardwareRig(servers[0].url, servers[1].url, SimulatedLaser(), pose_source=controller.pose_source())
    try:
        rig.arm().wait()
        fired = rig.fire(1, 0.01).wait()
        assert math.dist(fired.spot_mm, POSE.left) < 0.01 and controller.stats.accepted >= 1
        assert rig.state().pose.left == POSE.left  # the last pose the link gave
    finally:
        rig.close()
        external.close()
        controller.close()
        for server in servers:
            server.close()


def _thesis_controller(listener: socket.socket, requests: int) -> list[tuple[float, ...]]:
    """The MATLAB controller's side, as the thesis's listing does it: for each pose, wait for the
    vision program's connection, write ``send``, read 8 doubles, close the connection."""
    replies = []
    for _ in range(requests):
        connection, _ = listener.accept()
        with connection:
            connection.settimeout(20)
            connection.sendall(b"send")
            data = b""
            while len(data) < REPLY.size:
                chunk = connection.recv(REPLY.size - len(data))
                assert chunk, "the vision program closed before its reply"
                data += chunk
            replies.append(REPLY.unpack(data))
    return replies


@pytest.mark.slow
def test_lcn_vision_link_answers_a_thesis_style_controller_over_a_real_socket(capsys):
    import subprocess
    import sys
    from pathlib import Path

    from lcn_core.vision.synthetic import WanderingRobot

    listener = socket.create_server(("127.0.0.1", 0))
    listener.settimeout(60)
    port = listener.getsockname()[1]
    command = [sys.executable, "-m", "app.cli", "vision", "link", "--connect", f"127.0.0.1:{port}"]
    repo = Path(__file__).resolve().parent.parent
    link = subprocess.Popen(
        [*command, "--synthetic", "--answers", "3"], cwd=repo, stdout=subprocess.PIPE, text=True
    )
    try:
        replies = _thesis_controller(listener, 3)  # three requests, three connections
        assert link.wait(timeout=30) == 0
    finally:
        link.kill()
        listener.close()
    out = link.stdout.read()
    assert f"answering the controller at 127.0.0.1:{port}" in out and "3 requests answered" in out
    robot, robot_shape = WanderingRobot(), SyntheticCamera().shape
    for xl, yl, x, y, xr, yr, angle, check in replies:
        assert check == 99.0
        assert math.dist((x, y), robot.centre_mm) == pytest.approx(robot.radius_mm, abs=0.2)  # on its circle
        left, _, right = robot_shape.legs(x, y, angle)  # the side legs where the body puts them
        assert math.dist((xl, yl), left) < 0.2 and math.dist((xr, yr), right) < 0.2
    from app.cli import main

    for bad, message in [
        (["--connect", "4000", "--synthetic"], "connect: must be HOST:PORT"),
        (["--connect", "127.0.0.1:70000", "--synthetic"], "connect port: must be"),
        (["--connect", "127.0.0.1:4000", "--camera", "0"], "calibration: --camera needs --calibration"),
    ]:
        with pytest.raises(SystemExit) as refused:  # in this process: nothing to connect to
            main(["vision", "link", *bad])
        assert refused.value.code == 2 and message in capsys.readouterr().err
