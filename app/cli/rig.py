"""``lcn rig calibrate-steering``: calibrate the mirror through the running dashboard (which owns
the rig): aims over what the camera sees, a short flash at each, the spot found, the map fitted,
saved and used (docs/safety.md, "Calibrating the mirror")."""

from __future__ import annotations

import argparse
import contextlib
import os

from app.cli.client import TOKEN_HELP
from app.rig_commands import SteeringCalibrationRequest
from lcn_core.errors import ConfigError


def add(commands: argparse._SubParsersAction) -> None:
    rig = commands.add_parser("rig", help="the rig through the running dashboard: calibrate-steering")
    actions = rig.add_subparsers(dest="action", required=True, metavar="ACTION")
    steering = actions.add_parser(
        "calibrate-steering",
        help="calibrate the mirror from the camera (the rig armed; laser at low power or filter out)",
        epilog=TOKEN_HELP,
    )
    fields = SteeringCalibrationRequest.model_fields
    steering.add_argument(
        "--columns", type=int, default=fields["columns"].default, help=fields["columns"].description
    )
    steering.add_argument("--rows", type=int, default=fields["rows"].default, help=fields["rows"].description)
    steering.add_argument(
        "--flash", type=float, default=fields["flash_s"].default, help=fields["flash_s"].description
    )
    steering.add_argument(
        "--model",
        choices=("affine", "homography"),
        default=fields["model"].default,
        help=fields["model"].description,
    )
    steering.add_argument("--url", help="the dashboard (default http://127.0.0.1:LCN_PORT)")
    steering.add_argument(
        "--holder", default=f"calibration@{os.uname().nodename}", help="name shown with the lease"
    )
    steering.set_defaults(run=run_calibrate_steering)


def run_calibrate_steering(args: argparse.Namespace) -> int:
    from pydantic import ValidationError

    from app.cli.client import dashboard_address
    from app.console import RigClient, ServerRefused

    body = {"columns": args.columns, "rows": args.rows, "flash_s": args.flash, "model": args.model}
    try:  # checked here first: a bad value never reaches the rig
        SteeringCalibrationRequest(**body)
    except ValidationError as error:
        first = error.errors()[0]
        raise ConfigError(str(first["loc"][0]), first["msg"]) from None
    client = RigClient(*dashboard_address(args.url))
    try:
        client.take_lease(args.holder)
        timeout = 60.0 + args.columns * args.rows * (args.flash + 10.0)
        result = client.call("POST", "/api/rig/steering/calibrate", body, timeout=timeout)
    except ServerRefused as error:
        raise ConfigError("rig", str(error)) from None
    finally:
        if client.lease is not None:  # handed back, whatever happened: the panel may go on at once
            with contextlib.suppress(ServerRefused):
                client.call("DELETE", "/api/rig/lease")
    steering = result["steering"]
    print(f"{'motor x':>9} {'motor y':>9} {'spot x':>8} {'spot y':>8} {'residual':>9}  (mm)")
    for point in result["points"]:
        spot = point["spot_mm"]
        if spot is None:
            print(f"{point['motor_mm'][0]:9.4f} {point['motor_mm'][1]:9.4f}   not seen")
            continue
        motor_x, motor_y = point["motor_mm"]
        print(f"{motor_x:9.4f} {motor_y:9.4f} {spot[0]:8.3f} {spot[1]:8.3f} {point['residual_mm']:9.4f}")
    print(
        f"{steering['model']} fit from {result['seen']} of {len(result['points'])} aims: residual RMS "
        f"{steering['rms_residual_mm']:.4f} mm, worst {steering['max_residual_mm']:.4f} mm"
    )
    where = steering["file"]
    print(f"saved to {where}; the rig aims by it now (LCN_STEERING_FILE={where} after a restart)")
    return 0
