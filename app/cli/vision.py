"""``lcn vision calibrate`` (the camera from the dot grid) and ``lcn vision link`` (lcn-lab's
tracker as the vision program of the thesis's own controller, over its TCP link:
docs/thesis.md, "The vision link")."""

from __future__ import annotations

import argparse
import sys
import time

from lcn_core.errors import ConfigError, require_int
from lcn_core.workspace import GRID_PITCH_MM


def add(commands: argparse._SubParsersAction) -> None:
    vision = commands.add_parser(
        "vision", help="camera calibration from the dot grid; the tracker as the thesis's vision program"
    )
    actions = vision.add_subparsers(dest="action", required=True, metavar="ACTION")
    calibrate = actions.add_parser("calibrate", help="calibrate the camera from the dot grid")
    calibrate.add_argument("--images", nargs="*", default=[], help="image files of the dot grid")
    calibrate.add_argument(
        "--camera", help="a camera to grab frames from instead (as LCN_CAMERA: an index, URL or genicam:...)"
    )
    calibrate.add_argument("--frames", type=int, default=5, help="frames to grab from --camera")
    calibrate.add_argument("--columns", type=int, default=6, help="dots per row of the grid")
    calibrate.add_argument("--rows", type=int, default=5, help="rows of dots")
    calibrate.add_argument("--pitch", type=float, default=GRID_PITCH_MM, help="dot spacing, mm")
    calibrate.add_argument(
        "--origin",
        type=float,
        nargs=2,
        default=(0.0, 0.0),
        metavar=("X", "Y"),
        help="workspace mm of the bottom-left dot",
    )
    calibrate.add_argument("--out", default="calibration.json", help="where to save the calibration (JSON)")
    calibrate.set_defaults(run=run_calibrate)

    link = actions.add_parser(
        "link",
        help="answer the thesis's controller: connect to it and send the tracked pose for every 'send'",
        description="Run lcn-lab's tracker as the vision program of the thesis's MATLAB controller: "
        "connect to the controller (which listens, on port 4000 in the thesis), answer every 'send' "
        "with the tracked pose as 8 big-endian doubles [xl yl x y xr yr angle 99], and reconnect as "
        "the controller closes each request. A frame where the robot is not found is not answered "
        "(the controller keeps its last pose).",
    )
    link.add_argument(
        "--connect", required=True, metavar="HOST:PORT", help="the controller (e.g. 127.0.0.1:4000)"
    )
    source = link.add_mutually_exclusive_group(required=True)
    source.add_argument("--camera", help="a camera, as LCN_CAMERA names one (with --calibration)")
    source.add_argument(
        "--synthetic", action="store_true", help="a dry run: a synthetic camera and a robot swimming a circle"
    )
    link.add_argument("--calibration", help="the camera's calibration file (lcn vision calibrate)")
    link.add_argument(
        "--answers", type=int, help="stop after this many answered requests (default: run until Ctrl-C)"
    )
    link.set_defaults(run=run_link)


def run_calibrate(args: argparse.Namespace) -> int:
    import cv2

    from lcn_core.vision.calibration import calibrate
    from lcn_core.vision.sources import grab

    if args.camera is not None:
        source = _camera(args.camera)
        try:
            images = grab(source, args.frames)
        finally:
            source.close()
    else:
        images = []
        for path in args.images:
            image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise ConfigError("images", f"{path} is not an image OpenCV can read")
            images.append(image)
    if not images:
        raise ConfigError("images", "give --images FILE ... or --camera INDEX")
    calibration = calibrate(images, (args.columns, args.rows), args.pitch, origin_mm=tuple(args.origin))
    calibration.save(args.out)
    print(
        f"calibrated from {len(images)} image(s): "
        f"reprojection error {calibration.reprojection_error_px:.3f} px, "
        f"worst dot {calibration.worst_grid_error_mm:.4f} mm off, "
        f"{calibration.px_per_mm():.3f} px/mm at the centre, radial k1 {calibration.distortion[0]:+.4f}"
    )
    for warning in calibration.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"saved to {args.out}")
    return 0


def _camera(spec: str):
    """The camera ``--camera`` names, a GenICam one set up by the ``LCN_CAMERA_*`` settings."""
    from app.config import Settings
    from lcn_core.vision.cameras import open_camera

    return open_camera(spec, Settings().genicam())


def controller_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (the port in 1..65535), or a ConfigError naming ``connect``."""
    host, colon, port = text.rpartition(":")
    if not colon or not host or not port.isdigit():
        raise ConfigError("connect", f"must be HOST:PORT (e.g. 127.0.0.1:4000); got {text!r}")
    return host.strip("[]"), require_int("connect port", int(port), low=1, high=65535)


def run_link(args: argparse.Namespace) -> int:
    from lcn_core.rig.vision_link import VisionLinkPeer
    from lcn_core.vision.tracking import Tracker, synthetic_tracker, tracked_pose_source

    host, port = controller_address(args.connect)
    if args.answers is not None:
        require_int("answers", args.answers, low=1)
    if args.synthetic:
        if args.calibration:
            raise ConfigError("calibration", "--synthetic calibrates its own camera; leave --calibration out")
        from lcn_core.vision.synthetic import SyntheticCamera, SyntheticSource, WanderingRobot

        camera, robot, started = SyntheticCamera(noise_sigma=4.0), WanderingRobot(), time.monotonic()
        source = SyntheticSource(camera, lambda: robot.pose(time.monotonic() - started))
        tracker, what = synthetic_tracker(camera), "a synthetic camera (dry run)"
    else:
        if not args.calibration:
            raise ConfigError("calibration", "--camera needs --calibration FILE (lcn vision calibrate)")
        from lcn_core.vision.calibration import Calibration

        tracker = Tracker(Calibration.load(args.calibration))
        source = _camera(args.camera)
        what = f"camera {args.camera}"
    peer = VisionLinkPeer(tracked_pose_source(source, tracker), host, port).start()
    print(f"answering the controller at {host}:{port} with poses from {what}; Ctrl-C stops", flush=True)
    reported = 0
    try:
        while args.answers is None or peer.answered < args.answers:
            time.sleep(0.05)
            if peer.answered >= reported + 100:
                reported = peer.answered
                print(f"{peer.answered} requests answered", flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        peer.close()
        close = getattr(source, "close", None)
        if close is not None:
            close()
    print(f"{peer.answered} requests answered over {peer.reconnects} connections")
    return 0
