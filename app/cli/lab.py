"""``lcn lab``: the lab in a box, a whole emulated rig in this process (docs/lab.md)."""

from __future__ import annotations

import argparse

from lcn_core.errors import require_int


def add(commands: argparse._SubParsersAction) -> None:
    lab = commands.add_parser(
        "lab",
        help="an emulated laboratory: two KDC101s, an SC10 shutter, a camera and the dish, as real devices",
        description=(
            "Serve the devices of a whole rig from one emulated world: two KDC101 + Z812 cubes and an SC10 "
            "shutter controller over TCP (their real bytes), a 25 fps camera as MJPEG over HTTP, and the "
            "operator's hands (the grid plate, the robot, the target marker) over HTTP. Point lcn serve "
            "at it with the settings --env prints (docs/lab.md)."
        ),
    )
    lab.add_argument(
        "--stage", type=int, default=4, help="the thesis's randomness stage the robot moves by (default 4)"
    )
    lab.add_argument(
        "--truth", help="a motion model file the robot moves by instead (lcn identify writes them)"
    )
    lab.add_argument(
        "--mirror",
        help="the true mirror: a steering file, or 'thesis' for the thesis's exact map "
        "(default: the thesis's map with a small error, for the mirror's calibration to find)",
    )
    lab.add_argument("--seed", type=int, default=0, help="the robot's random draws (default 0)")
    lab.add_argument("--host", default="127.0.0.1")
    lab.add_argument(
        "--port-base",
        type=int,
        default=4100,
        help="x cube on BASE+1, y cube BASE+2, SC10 BASE+3, camera and operator BASE+80 "
        "(default 4100; 0: free ports the system picks)",
    )
    lab.add_argument(
        "--env", action="store_true", help="also print the LCN_* settings for lcn serve, one per line"
    )
    lab.set_defaults(run=run_lab)


def run_lab(args: argparse.Namespace) -> int:
    import time

    from lcn_core.lab.lab import Lab
    from lcn_core.lab.mirror import load_mirror
    from lcn_core.sim.schedule import load_truth

    require_int("stage", args.stage, low=1, high=4)
    require_int("seed", args.seed, low=0, high=2**32 - 1)
    require_int("port_base", args.port_base, low=0, high=65535 - 80)
    truth = load_truth(args.truth) if args.truth else None
    lab = Lab(
        stage=args.stage,
        seed=args.seed,
        truth=truth,
        mirror=load_mirror(args.mirror),
        host=args.host,
        port_base=args.port_base,
    ).start()
    try:
        for line in lab.lines():
            print(line, flush=True)
        if args.env:
            for name, value in lab.settings().items():
                print(f"{name}={value}", flush=True)
        print("the lab is running; Ctrl-C stops it", flush=True)
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        lab.close()
    return 0
