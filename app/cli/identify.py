"""``lcn identify``: the robot's motion fitted from its own fires (the registry's fire log, a
lab's CSV, or both), printed as JSON with every parameter's 95 % interval, and saved as a motion
model (docs/identification.md)."""

from __future__ import annotations

import argparse
import json
import sys

from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES


def add(commands: argparse._SubParsersAction) -> None:
    identify = commands.add_parser(
        "identify",
        help="fit the robot's motion from its fires (registry runs and/or a CSV) with 95 %% intervals",
    )
    identify.add_argument(
        "--runs", type=int, nargs="+", default=[], metavar="ID", help="runs whose fires to use"
    )
    identify.add_argument(
        "--by-hand", action="store_true", help="also the fires fired by hand (panel, console, API)"
    )
    identify.add_argument(
        "--fires",
        nargs="+",
        default=[],
        metavar="CSV",
        help="a lab's recordings: leg,x0,y0,a0,x1,y1,a1[,on_time_s,power_w]",
    )
    identify.add_argument("--out", default="model.json", help="where to save the fitted motion model (JSON)")
    identify.add_argument(
        "--thesis-stage", type=int, default=4, choices=STAGES, help="the thesis model to compare with"
    )
    identify.add_argument("--forward-noise", default="after", choices=FORWARD_NOISE_ORDERS)
    identify.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from app.jobs import identify
    from app.jobs.specs import IdentifySettings, parse
    from lcn_core.identification.fires import read_fires_csv

    given = [vars(fire) for path in args.fires for fire in read_fires_csv(path)]
    settings = parse(
        IdentifySettings,
        {
            "runs": args.runs,
            "by_hand": args.by_hand,
            "fires": given,
            "thesis_stage": args.thesis_stage,
            "forward_noise": args.forward_noise,
        },
    )
    if settings.runs or settings.by_hand:  # the fire log is read from the registry
        from app.config import Settings
        from app.db.session import open_registry

        _, factory = open_registry(Settings())
        with factory.begin() as session:
            fires = identify.gather(settings, session)
    else:
        fires = identify.gather(settings, None)
    found = identify.fit(settings, fires)
    found.save_model(args.out)
    print(json.dumps(found.to_dict(), indent=2))
    print(f"the fitted model is in {args.out} (lcn train --model {args.out} trains for it)", file=sys.stderr)
    return 0
