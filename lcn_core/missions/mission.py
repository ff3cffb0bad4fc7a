"""A mission: an ordered list of waypoints (each with its tolerance), keep-out zones (circles and
polygons), the dish's wall as an obstacle with a margin, and a step budget, in simulator units
(docs/missions.md). Read from JSON with every mistake named: a field out of range, a waypoint
inside a zone or outside the dish, zones that close the only way between two waypoints.

Designed for several robots later: each waypoint names the robot it is for (``"robot"``, the one
robot today); a mission that names another is refused, saying so, until one beam serves several.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lcn_core.errors import ConfigError, require_finite, require_int, require_range
from lcn_core.missions.free_space import check_reachable, free
from lcn_core.missions.shapes import CircleZone, PolygonZone, Zone, inside_zone
from lcn_core.sim.params import DEFAULT_PARAMS, SwimmerParams

ONE_ROBOT = "robot"  # the name of the one robot a mission drives today
MAX_WAYPOINTS = 100
MAX_ZONES = 100
MAX_POLYGON_POINTS = 64
MAX_STEPS = 10_000


@dataclass(frozen=True)
class Waypoint:
    x: float
    y: float
    tolerance: float = DEFAULT_PARAMS.proximity  # reached: the robot's middle this close
    robot: str = ONE_ROBOT


@dataclass(frozen=True)
class Mission:
    waypoints: tuple[Waypoint, ...]
    zones: tuple[Zone, ...] = ()
    wall_margin: float = 0.0  # the wall counts as this much nearer the centre
    steps_per_waypoint: int | None = None  # a budget per leg of the tour, or
    steps_total: int | None = 200  # one for the whole mission (None: no budget of that kind)
    start: tuple[float, float] | None = None  # where the robot starts, when the mission says
    name: str = "mission"
    params: SwimmerParams = field(default=DEFAULT_PARAMS, compare=False, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "waypoints": [
                {"x": w.x, "y": w.y, "tolerance": w.tolerance, "robot": w.robot} for w in self.waypoints
            ],
            "zones": [
                {"circle": [z.x, z.y, z.radius]}
                if isinstance(z, CircleZone)
                else {"polygon": [list(p) for p in z.points]}
                for z in self.zones
            ],
            "wall_margin": self.wall_margin,
            "steps_per_waypoint": self.steps_per_waypoint,
            "steps_total": self.steps_total,
            "start": None if self.start is None else list(self.start),
        }

    def summary(self) -> str:
        """One line: what the mission asks (``lcn mission check`` and the API say it)."""
        budget = (
            f"{self.steps_per_waypoint} steps a waypoint"
            if self.steps_per_waypoint is not None
            else f"{self.steps_total} steps in all"
        )
        return (
            f"{self.name}: {len(self.waypoints)} waypoints, {len(self.zones)} keep-out zones, "
            f"the wall's margin {self.wall_margin:g}, {budget}; a way is left between every two"
        )

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.write_text(json.dumps(self.to_dict(), indent=2))
        return path

    @classmethod
    def load(cls, path: str | Path, params: SwimmerParams = DEFAULT_PARAMS) -> Mission:
        try:
            data = json.loads(Path(path).read_text())
        except ValueError as error:
            raise ConfigError("mission", f"{path}: not JSON ({error})") from None
        return cls.from_dict(data, params)

    @classmethod
    def from_dict(cls, data: Any, params: SwimmerParams = DEFAULT_PARAMS) -> Mission:
        """The mission ``data`` describes, or a :class:`ConfigError` naming the first mistake."""
        if not isinstance(data, dict):
            raise ConfigError("mission", f"must be a JSON object with waypoints; got {type(data).__name__}")
        known = {"name", "waypoints", "zones", "wall_margin", "steps_per_waypoint", "steps_total", "start"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(
                unknown[0], f"is not a mission setting; the settings are {', '.join(sorted(known))}"
            )
        circle = params.circle
        margin = require_range("wall_margin", data.get("wall_margin", 0.0), 0.0, circle.radius / 2)
        zones = tuple(
            _zone(f"zones[{i}]", z) for i, z in enumerate(_list("zones", data.get("zones", []), MAX_ZONES))
        )
        raw_waypoints = _list("waypoints", data.get("waypoints"), MAX_WAYPOINTS)
        if not raw_waypoints:
            raise ConfigError("waypoints", "must list at least one waypoint")
        waypoints = tuple(_waypoint(f"waypoints[{i}]", w, params) for i, w in enumerate(raw_waypoints))
        start = data.get("start")
        if start is not None:
            start = _point("start", start)
        per_waypoint, total = data.get("steps_per_waypoint"), data.get("steps_total", 200)
        if per_waypoint is None and total is None:
            raise ConfigError(
                "steps_total", "a mission needs a step budget: steps_total or steps_per_waypoint"
            )
        mission = cls(
            waypoints=waypoints,
            zones=zones,
            wall_margin=margin,
            steps_per_waypoint=None
            if per_waypoint is None
            else require_int("steps_per_waypoint", per_waypoint, 1, MAX_STEPS),
            steps_total=None if total is None else require_int("steps_total", total, 1, MAX_STEPS),
            start=start,
            name=str(data.get("name", "mission"))[:200],
            params=params,
        )
        if start is not None:
            mission.check_free("start", *start)
        for i, w in enumerate(waypoints):
            mission.check_free(f"waypoints[{i}]", w.x, w.y)
        check_reachable(mission.stops(), params.circle, margin, zones, params.body.half_height)
        return mission

    def stops(self) -> list[tuple[float, float, float, str]]:
        """Where the robot must be in turn: (x, y, within, name), the start first when given."""
        stops = [(w.x, w.y, w.tolerance, f"waypoint {i}") for i, w in enumerate(self.waypoints)]
        if self.start is not None:
            stops.insert(0, (*self.start, 0.0, "the start"))
        return stops

    def free(self, x: np.ndarray | float, y: np.ndarray | float, clearance: float = 0.0) -> np.ndarray:
        """Whether each point is free of the wall (less its margin) and the zones, by ``clearance``."""
        return free(self.params.circle, self.wall_margin, self.zones, x, y, clearance)

    def check_free(self, where: str, x: float, y: float) -> None:
        """Refuse a point beyond the wall (less its margin) or inside a zone, naming which."""
        c = self.params.circle
        reach = c.radius - self.wall_margin
        distance = math.hypot(x - c.cx, y - c.cy)
        if distance >= reach:
            raise ConfigError(
                where,
                f"({x:g}, {y:g}) is outside the dish: {distance:.1f} from its centre ({c.cx:g}, {c.cy:g}), "
                f"the wall at {c.radius:g} less the margin {self.wall_margin:g}",
            )
        for i, zone in enumerate(self.zones):
            if inside_zone(zone, x, y):
                raise ConfigError(where, f"({x:g}, {y:g}) is inside keep-out zone {i}, {zone.describe()}")


def _list(where: str, value: Any, most: int) -> list:
    if value is None:
        return []
    if not isinstance(value, list):
        raise ConfigError(where, f"must be a list; got {type(value).__name__}")
    if len(value) > most:
        raise ConfigError(where, f"at most {most}; got {len(value)}")
    return value


def _point(where: str, value: Any) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ConfigError(where, f"must be [x, y]; got {value!r}")
    return require_finite(f"{where}[0]", value[0]), require_finite(f"{where}[1]", value[1])


def _waypoint(where: str, value: Any, params: SwimmerParams) -> Waypoint:
    if isinstance(value, (list, tuple)):
        value = dict(zip(("x", "y", "tolerance"), value, strict=False))
    if not isinstance(value, dict):
        raise ConfigError(where, f"must be {{x, y, tolerance}} or [x, y]; got {value!r}")
    robot = value.get("robot", ONE_ROBOT)
    if robot != ONE_ROBOT:
        raise ConfigError(f"{where}.robot", f"one robot a mission today ({ONE_ROBOT!r}); got {robot!r}")
    tolerance = require_range(
        f"{where}.tolerance",
        value.get("tolerance", params.proximity),
        params.step_length / 4,
        params.circle.radius,
    )
    return Waypoint(
        require_finite(f"{where}.x", value.get("x")), require_finite(f"{where}.y", value.get("y")), tolerance
    )


def _zone(where: str, value: Any) -> Zone:
    if not isinstance(value, dict) or len(value) != 1 or next(iter(value)) not in ("circle", "polygon"):
        raise ConfigError(
            where, f'must be {{"circle": [x, y, radius]}} or {{"polygon": [[x, y], ...]}}; got {value!r}'
        )
    kind, shape = next(iter(value.items()))
    if kind == "circle":
        if not isinstance(shape, (list, tuple)) or len(shape) != 3:
            raise ConfigError(f"{where}.circle", f"must be [x, y, radius]; got {shape!r}")
        x, y = (require_finite(f"{where}.circle[{i}]", shape[i]) for i in (0, 1))
        return CircleZone(x, y, require_range(f"{where}.circle[2]", shape[2], 0.0, 1000.0, low_open=True))
    points = _list(f"{where}.polygon", shape, MAX_POLYGON_POINTS)
    if len(points) < 3:
        raise ConfigError(f"{where}.polygon", f"needs at least 3 points; got {len(points)}")
    return PolygonZone(tuple(_point(f"{where}.polygon[{i}]", p) for i, p in enumerate(points)))
