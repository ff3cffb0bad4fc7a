"""The three courses of issue 29's bench, as missions (docs/missions.md, "The courses"): a tour
of five waypoints, a gate between two keep-out walls, and a target behind a wall. Each is plain
mission JSON, so the panel, the CLI and the tests read them as an operator's file."""

from __future__ import annotations

from typing import Any

from lcn_core.missions.mission import Mission
from lcn_core.sim.params import DEFAULT_PARAMS, SwimmerParams

COURSES: dict[str, dict[str, Any]] = {
    "tour": {
        "name": "tour",
        "waypoints": [[250, 330], [370, 260], [330, 130], [180, 110], [110, 280]],
        "zones": [{"circle": [250, 220, 30]}],
        "wall_margin": 10,
        "steps_per_waypoint": 30,
        "steps_total": None,
        "start": [150, 200],
    },
    "gate": {
        "name": "gate",
        "waypoints": [[250, 400]],
        "zones": [
            {"polygon": [[0, 240], [210, 240], [210, 260], [0, 260]]},
            {"polygon": [[290, 240], [500, 240], [500, 260], [290, 260]]},
        ],
        "wall_margin": 10,
        "steps_per_waypoint": 40,
        "steps_total": None,
        "start": [250, 100],
    },
    "behind a wall": {
        "name": "behind a wall",
        "waypoints": [[250, 390]],
        "zones": [{"polygon": [[140, 250], [360, 250], [360, 275], [140, 275]]}],
        "wall_margin": 10,
        "steps_per_waypoint": 45,
        "steps_total": None,
        "start": [250, 130],
    },
}


def course(name: str, params: SwimmerParams = DEFAULT_PARAMS) -> Mission:
    return Mission.from_dict(COURSES[name], params)
