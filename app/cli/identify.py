"""``lcn identify``: the robot's motion fitted from its own fires (the registry's fire log, a
lab's CSV, or both), printed as JSON with every parameter's 95 % interval, and saved as a motion
model (docs/identification.md)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from app.cli.client import TOKEN_HELP
from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES

if TYPE_CHECKING:
    from app.jobs.specs import IdentifySettings
    from lcn_core.sim.motion import MotionModel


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
    identify.add_argument(
        "--server",
        nargs="?",
        const="",
        metavar="URL",
        help="fit in the running dashboard (its registry; default http://127.0.0.1:LCN_PORT) instead "
        "of opening the registry file here. " + TOKEN_HELP,
    )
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
    if args.server is not None:
        return run_on_server(args.server or None, settings, args.out)
    if settings.runs or settings.by_hand:  # the fire log is read from the registry
        from app.config import Settings
        from app.db.session import open_existing_registry

        _, factory = open_existing_registry(Settings())
        with factory.begin() as session:
            fires = identify.gather(settings, session)
    else:
        fires = identify.gather(settings, None)
    found = identify.fit(settings, fires)
    found.save_model(args.out)
    report = found.to_dict()
    print(json.dumps(report, indent=2))
    print(differences(report["legs"], found.thesis), file=sys.stderr)
    print(f"the fitted model is in {args.out} (lcn train --model {args.out} trains for it)", file=sys.stderr)
    return 0


def run_on_server(url: str | None, settings: IdentifySettings, out: str) -> int:
    """The identification as a job of the running dashboard, on its registry: launched, waited
    for, printed and saved as the local fit is (a refusal is a ConfigError: exit 2)."""
    from app.cli.client import dashboard_address
    from app.console import RigClient, ServerRefused
    from lcn_core.errors import ConfigError
    from lcn_core.sim.motion import MotionModel

    client = RigClient(*dashboard_address(url))
    try:
        launched = client.call("POST", "/api/identifications", settings.model_dump(mode="json"))
        print(f"identification run {launched['id']} in the dashboard at {client.url}", file=sys.stderr)
        run = client.wait_run(launched["id"])
        if run["status"] != "succeeded":
            raise ConfigError(
                "runs", f"the identification run {run['id']} {run['status']}: {run.get('error')}"
            )
        result = client.call("GET", f"/api/identifications/{launched['id']}")
    except ServerRefused as error:
        raise ConfigError("server", str(error)) from None
    report = {key: value for key, value in result["report"].items() if key not in ("measured", "thesis")}
    Path(out).write_text(json.dumps(result["model"], indent=2))
    print(json.dumps(report, indent=2))
    thesis = result["report"].get("thesis")
    print(
        differences(report["legs"], None if thesis is None else MotionModel.from_dict(thesis)),
        file=sys.stderr,
    )
    print(f"the fitted model is in {out} (lcn train --model {out} trains for it)", file=sys.stderr)
    return 0


def differences(legs: dict[str, dict[str, dict]], thesis: MotionModel | None) -> str:
    """How this robot differs from the thesis's model: each part's fit (``Identification.to_dict``'s
    ``legs``) beside the thesis's value, and whether the 95 % interval of the mean leaves the
    thesis's value out."""
    head = f"{'leg':<7} {'part':<14} {'fitted mean':>11} {'95 % interval':>19} {'sd':>6} {'thesis':>13}  "
    lines = [
        "this robot against the thesis's model (mean and sd; * = the interval leaves the thesis out)",
        head,
    ]
    for leg, parts in legs.items():
        for part, fit in parts.items():
            told_part = thesis.leg(leg).component(part) if thesis is not None else None
            told = "" if told_part is None else f"{told_part.mean:7.2f} ± {told_part.sd:4.2f}"
            if fit["mean"] is None:
                lines.append(f"{leg:<7} {part:<14} {'not measured':>11} {'':>19} {'':>6} {told:>13}")
                continue
            low, high = fit["mean_ci95"] or (math.nan, math.nan)
            differs = told_part is not None and not low <= told_part.mean <= high
            lines.append(
                f"{leg:<7} {part:<14} {fit['mean']:11.2f} {f'[{low:.2f}, {high:.2f}]':>19} "
                f"{fit['sd'] or 0.0:6.2f} {told:>13}  {'*' if differs else ''}"
            )
    return "\n".join(lines)
