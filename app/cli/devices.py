"""``lcn emulator`` (a device emulator as a TCP server) and ``lcn console`` (fire legs by hand
from the terminal)."""

from __future__ import annotations

import argparse
import os

from app.cli.client import TOKEN_HELP
from lcn_core.errors import require_int, require_range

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

    console = commands.add_parser(
        "console",
        help="fire legs by hand from the terminal (keys 1, 2, 3; space = e-stop)",
        epilog=TOKEN_HELP,
    )
    console.add_argument("--url", help="the dashboard (default http://127.0.0.1:LCN_PORT)")
    console.add_argument(
        "--holder", default=f"console@{os.uname().nodename}", help="name shown with the lease"
    )
    console.add_argument("--duration", type=float, default=1.0, help="laser on-time per fire, s (default 1)")
    console.add_argument("--jog", type=float, default=0.5, help="jog step, mm (default 0.5)")
    console.add_argument(
        "--hold-speed", type=float, default=1.0, help="speed of a held move (i j k l), mm/s (default 1)"
    )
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


def run_console(args: argparse.Namespace) -> int:
    from app.cli.client import dashboard_address
    from app.console import run_console as console

    url, token = dashboard_address(args.url)
    require_range("duration", args.duration, 0, 10, low_open=True)
    require_range("jog", args.jog, 0, 10, low_open=True)
    require_range("hold_speed", args.hold_speed, 0, 2, low_open=True)
    return console(url, token, args.holder, args.duration, args.jog, args.hold_speed)
