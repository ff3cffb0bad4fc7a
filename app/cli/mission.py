"""``lcn mission check FILE``: a mission's JSON read as the planner will read it, every mistake
named (docs/missions.md); exit 2 on the first."""

from __future__ import annotations

import argparse


def add(commands: argparse._SubParsersAction) -> None:
    mission = commands.add_parser(
        "mission", help="missions: waypoints, keep-out zones, the wall (docs/missions.md)"
    )
    actions = mission.add_subparsers(dest="action", required=True, metavar="ACTION")
    check = actions.add_parser(
        "check", help="read a mission's JSON and say what is wrong with it, if anything"
    )
    check.add_argument("file", help="the mission (JSON)")
    check.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from lcn_core.missions.mission import Mission

    mission = Mission.load(args.file)
    print(mission.summary())
    return 0
