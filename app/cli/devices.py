"""``lcn emulator`` (a device emulator as a TCP server), ``lcn vision calibrate`` (the camera
from the dot grid) and ``lcn console`` (fire legs by hand from the terminal)."""

from __future__ import annotations

import argparse
import os

from lcn_core.errors import ConfigError, require_int, require_range
from lcn_core.workspace import GRID_PITCH_MM

EMULATED_DEVICES = ("kdc101", "sc10", "line")


def add(commands: argparse._SubParsersAction) -> None:
    emulator = commands.add_parser(
        "emulator", help="run a device emulator as a TCP server (kdc101, sc10 shutter, line-protocol laser)"
    )
    emulator.add_argument("device", choices=EMULATED_DEVICES)
    emulator.add_argument("--serial", type=int, default=27000001, help="the serial number it reports")
    emulator.add_argument("--host", default="127.0.0.1")
    emulator.add_argument(
        "--port", type=int, default=4101, help="TCP port; the driver opens socket://HOST:PORT"
    )
    emulator.set_defaults(run=run_emulator)

    vision = commands.add_parser(
        "vision", help="camera calibration from the dot grid (images or a live camera)"
    )
    vision.add_argument("action", choices=("calibrate",))
    vision.add_argument("--images", nargs="*", default=[], help="image files of the dot grid")
    vision.add_argument("--camera", help="a camera index or device to grab frames from instead")
    vision.add_argument("--frames", type=int, default=5, help="frames to grab from --camera")
    vision.add_argument("--columns", type=int, default=6, help="dots per row of the grid")
    vision.add_argument("--rows", type=int, default=5, help="rows of dots")
    vision.add_argument("--pitch", type=float, default=GRID_PITCH_MM, help="dot spacing, mm")
    vision.add_argument(
        "--origin",
        type=float,
        nargs=2,
        default=(0.0, 0.0),
        metavar=("X", "Y"),
        help="workspace mm of the bottom-left dot",
    )
    vision.add_argument("--out", default="calibration.json", help="where to save the calibration (JSON)")
    vision.set_defaults(run=run_vision)

    console = commands.add_parser(
        "console", help="fire legs by hand from the terminal (keys 1, 2, 3; space = e-stop)"
    )
    console.add_argument("--url", help="the dashboard (default http://127.0.0.1:LCN_PORT)")
    console.add_argument("--token", help="access token (default LCN_TOKEN or DATA_DIR/token)")
    console.add_argument(
        "--holder", default=f"console@{os.uname().nodename}", help="name shown with the lease"
    )
    console.add_argument("--duration", type=float, default=1.0, help="laser on-time per fire, s (default 1)")
    console.add_argument("--jog", type=float, default=0.5, help="jog step, mm (default 0.5)")
    console.set_defaults(run=run_console)


def run_emulator(args: argparse.Namespace) -> int:
    import time

    require_int("port", args.port, low=0, high=65535)
    if args.device == "kdc101":
        from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
        from lcn_core.rig.apt.emulator_transports import Kdc101TcpServer

        require_int("serial", args.serial, low=27_000_000, high=27_999_999)
        server = Kdc101TcpServer(Kdc101Model(Kdc101Config(serial=args.serial)), args.host, args.port).start()
        what = f"KDC101 emulator (serial {args.serial})"
    else:
        from lcn_core.rig.shutter.emulator import LineTcpServer
        from lcn_core.rig.shutter.line_model import LineLaserModel
        from lcn_core.rig.shutter.sc10_model import Sc10Model

        model = Sc10Model() if args.device == "sc10" else LineLaserModel()
        server = LineTcpServer(model, args.host, args.port).start()
        what = "SC10 shutter controller emulator" if args.device == "sc10" else "line-protocol laser emulator"
    print(f"{what} at {server.url}; Ctrl-C stops it", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


def run_vision(args: argparse.Namespace) -> int:
    import cv2

    from lcn_core.vision.calibration import calibrate
    from lcn_core.vision.sources import OpenCVSource, grab

    if args.camera is not None:
        source = OpenCVSource(int(args.camera) if args.camera.isdigit() else args.camera)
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
        f"{calibration.px_per_mm():.3f} px/mm at the centre, radial k1 {calibration.distortion[0]:+.4f}"
    )
    print(f"saved to {args.out}")
    return 0


def run_console(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.console import run_console as console

    settings = Settings()
    token = args.token or (settings.token.get_secret_value() if settings.token else None)
    if token is None:
        path = settings.data_dir / "token"
        if not path.is_file():
            raise ConfigError(
                "token", f"give --token, set LCN_TOKEN, or start the server once so {path} exists"
            )
        token = path.read_text().strip()
    require_range("duration", args.duration, 0, 10, low_open=True)
    require_range("jog", args.jog, 0, 10, low_open=True)
    url = args.url or f"http://127.0.0.1:{settings.port}"
    return console(url, token, args.holder, args.duration, args.jog)
