"""GenICam cameras through harvesters, against the simulated camera the genicam wheel ships
(its GenTL producer ``viky.cti``: three cameras, 400 x 400, 20 fps), so no hardware is needed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lcn_core.errors import CameraFault, ConfigError
from lcn_core.vision.genicam import GenICamSettings, parse_camera, to_grey
from tests.waiting import HANG_S, eventually

genicam = pytest.importorskip("genicam", reason="the genicam wheel (pip install 'lcn-lab[genicam]')")
PRODUCER = Path(genicam.__file__).with_name("viky.cti")
CAMERA = f"genicam:{PRODUCER}"


def test_a_camera_is_named_by_its_producer_and_device():
    assert parse_camera(f"{CAMERA}#VikyTL_DEV_green") == (PRODUCER, "VikyTL_DEV_green")
    assert parse_camera(CAMERA) == (PRODUCER, None)
    with pytest.raises(ConfigError, match=r"camera: genicam: needs the GenTL producer's \.cti file"):
        parse_camera("genicam:/nowhere/producer.cti")


def test_wider_and_colour_pixels_become_the_trackers_grey():
    mono12 = np.full(6, 4095, np.uint16)
    assert to_grey(mono12, 2, 3, "Mono12").tolist() == [[255] * 3] * 2
    rgba = np.tile(np.array([30, 60, 90, 255], np.uint8), 6)
    assert to_grey(rgba, 2, 3, "RGBa8").tolist() == [[60] * 3] * 2


@pytest.mark.slow
def test_the_simulated_genicam_camera_streams_grey_frames_and_a_stall_is_a_camera_fault():
    from lcn_core.vision.cameras import open_camera
    from lcn_core.vision.synthetic import SyntheticCamera
    from lcn_core.vision.tracking import synthetic_tracker, tracked_pose_source

    source = open_camera(f"{CAMERA}#VikyTL_DEV_green", GenICamSettings(pixel_format="Mono8"))
    try:
        assert source.acquirer.remote_device.node_map.PixelFormat.value == "Mono8"
        first = source.latest(HANG_S)
        assert first.image.shape == (400, 400) and first.image.dtype == np.uint8
        later = source.latest(HANG_S)
        assert later.index > first.index and later.timestamp >= first.timestamp
        eventually(lambda: source.received >= 5, what="five frames from the simulated camera")

        source.acquirer.stop()  # the camera stops delivering (a stalled stream, a cable)
        pose = tracked_pose_source(source, synthetic_tracker(SyntheticCamera()), timeout_s=1.0)
        with pytest.raises(CameraFault, match="the camera gave no frame within 1 s"):
            for _ in range(3):  # a frame already on its way may still come
                pose()
    finally:
        source.close()


@pytest.mark.slow
def test_what_the_camera_cannot_do_is_a_clear_error_naming_the_setting():
    from lcn_core.vision.genicam import GenICamSource

    with pytest.raises(
        ConfigError, match=r"camera: no camera 'nope' on this producer; it lists VikyTL_DEV_red"
    ):
        GenICamSource(f"{CAMERA}#nope")
    with pytest.raises(ConfigError, match=r"camera_exposure_us: this camera has no ExposureTime feature"):
        GenICamSource(CAMERA, GenICamSettings(exposure_us=5000.0))
    with pytest.raises(ConfigError, match=r"camera_pixel_format: the camera refused PixelFormat = 'Mono16'"):
        GenICamSource(CAMERA, GenICamSettings(pixel_format="Mono16"))


@pytest.mark.slow
def test_the_calibration_command_opens_a_genicam_camera_and_says_it_shows_no_grid(capsys):
    from app.cli import main

    with pytest.raises(SystemExit) as refused:
        main(["vision", "calibrate", "--camera", CAMERA, "--frames", "1", "--origin", "0", "0"])
    assert refused.value.code == 2
    assert "no 6 x 5 dot grid found" in capsys.readouterr().err
