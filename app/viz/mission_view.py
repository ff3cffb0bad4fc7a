"""The viser panel's Mission tab (docs/missions.md, "In the scene"): the operator draws a mission
on the workspace (a click places a waypoint or a keep-out circle, a drag moves one), sees the
planner's success map on the floor before launching, and flies it on the rig: a deploy run whose
controller is the pose planner. The mission is plain mission JSON throughout, checked as
``lcn mission check`` checks it; the tab shows it, to copy into a file."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import viser

from app.viz.geometry import SCENE_PER_MM, SceneFrame, closed_polyline
from app.viz.markdown import plain
from lcn_core.errors import ConfigError
from lcn_core.missions.courses import COURSES
from lcn_core.missions.mission import Mission
from lcn_core.missions.planner import MissionPlan, plan_mission
from lcn_core.sim.motion import MotionModel

CLICK_MODES = ("nothing", "a waypoint", "a keep-out circle", "the start")
EMPTY = "(empty)"
WAYPOINT_COLOUR = (20, 170, 60)
ZONE_COLOUR = (200, 40, 40)
START_COLOUR = (240, 150, 30)
MAP_HEIGHT = -0.005  # the success map lies on the floor, under everything else
CIRCLE_SEGMENTS = 48


def blank_mission() -> dict[str, Any]:
    return {
        "name": "drawn in the scene",
        "waypoints": [],
        "zones": [],
        "wall_margin": 10,
        "steps_per_waypoint": 40,
        "steps_total": None,
        "start": None,
    }


def success_image(plan: MissionPlan) -> np.ndarray:
    """The success map as an RGB image (rows up in y, as the scene draws an image): red where
    the mission cannot be finished, green where it surely can, grey where the robot may not be."""
    chance = plan.success_map().T  # (y, x)
    red = (220 * (1 - chance) + 20 * chance).astype(np.uint8)
    green = (40 * (1 - chance) + 190 * chance).astype(np.uint8)
    image = np.stack([red, green, np.full_like(red, 50)], axis=-1)
    image[plan.blocked.T] = (150, 150, 150)
    return image


class MissionView:
    """The tab's controls, the mission's scene nodes and the success map."""

    def __init__(
        self,
        gui: Any,
        server: viser.ViserServer,
        frame: SceneFrame,
        model: Callable[[], MotionModel],
        fly: Callable[[dict[str, Any]], str],
    ) -> None:
        """``model``: the robot to plan for (the rig's); ``fly``: launches the mission on the
        rig and says what happened."""
        self.server, self.frame, self.model, self.fly = server, frame, model, fly
        self.mission = blank_mission()
        self.plan: MissionPlan | None = None
        self.planning: threading.Thread | None = None
        self._nodes: list[Any] = []
        self._map: Any = None
        self._lock = threading.Lock()
        self.course = gui.add_dropdown("Start from", (EMPTY, *COURSES))
        self.course.on_update(lambda _: self.load(self.course.value))
        self.click_places = gui.add_dropdown("A click places", CLICK_MODES)
        self.radius = gui.add_number(
            "Circle radius (units)", initial_value=30.0, min=5.0, max=200.0, step=5.0
        )
        self.budget = gui.add_number("Steps per waypoint", initial_value=40, min=1, max=500, step=1)
        self.budget.on_update(lambda _: self._set("steps_per_waypoint", int(self.budget.value)))
        gui.add_button("Remove the last waypoint").on_click(lambda _: self.remove_last())
        gui.add_button("Clear").on_click(lambda _: self.load(EMPTY))
        gui.add_button("Plan", color="blue", icon=viser.Icon.MAP).on_click(lambda _: self.start_planning())
        gui.add_button("Fly it once", color="green", icon=viser.Icon.ROCKET).on_click(lambda _: self.on_fly())
        self.summary = gui.add_markdown("Click on the workspace to place waypoints, then Plan.")
        self.json = gui.add_markdown("")
        self.redraw()

    # -- editing ------------------------------------------------------------------------------
    @property
    def wants_clicks(self) -> bool:
        return self.click_places.value != "nothing"

    def click(self, scene_x: float, scene_y: float) -> None:
        """A click on the floor at scene (x, y): what ``A click places`` says."""
        x, y = (round(v, 1) for v in self.to_sim(scene_x, scene_y))
        mode = self.click_places.value
        if mode == "a waypoint":
            self.mission["waypoints"].append([x, y])
        elif mode == "a keep-out circle":
            self.mission["zones"].append({"circle": [x, y, float(self.radius.value)]})
        elif mode == "the start":
            self.mission["start"] = [x, y]
        self._changed()

    def remove_last(self) -> None:
        if self.mission["waypoints"]:
            self.mission["waypoints"].pop()
            self._changed()

    def load(self, name: str) -> None:
        self.mission = json.loads(json.dumps(COURSES[name])) if name in COURSES else blank_mission()
        self.budget.value = self.mission.get("steps_per_waypoint") or 40
        self._changed()

    def _set(self, key: str, value: Any) -> None:
        if self.mission.get(key) != value:
            self.mission[key] = value
            self._changed()

    def _changed(self) -> None:
        self.plan = None  # the map is for the mission as it was
        if self._map is not None:
            self._map.visible = False
        self.redraw()

    def to_sim(self, scene_x: float, scene_y: float) -> tuple[float, float]:
        return self.frame.transform.to_sim(*self.frame.to_mm(scene_x, scene_y))

    def checked(self) -> Mission:
        """The mission as drawn, read as a file is (a ConfigError names the mistake)."""
        return Mission.from_dict(self.mission)

    # -- drawing ------------------------------------------------------------------------------
    def redraw(self) -> None:
        """The mission's nodes again: a draggable handle per waypoint and per circle, the
        polygons as outlines, the start."""
        with self._lock:
            for node in self._nodes:
                node.remove()
            self._nodes = []
            scene = self.server.scene
            for i, (x, y, *_) in enumerate(_points(self.mission["waypoints"])):
                handle = self._handle(
                    f"/mission/waypoint_{i}", x, y, lambda at, i=i: self._moved_waypoint(i, at)
                )
                scene.add_icosphere(f"/mission/waypoint_{i}/dot", radius=0.05, color=WAYPOINT_COLOUR)
                scene.add_label(f"/mission/waypoint_{i}/label", str(i + 1), position=(0.0, 0.1, 0.0))
                self._nodes.append(handle)
            for i, zone in enumerate(self.mission["zones"]):
                self._nodes.extend(self._zone_nodes(i, zone))
            if self.mission.get("start") is not None:
                self._nodes.append(
                    scene.add_icosphere(
                        "/mission/start",
                        radius=0.05,
                        color=START_COLOUR,
                        position=self.frame.sim_to_scene(*self.mission["start"]),
                    )
                )
        self.json.content = f"```json\n{json.dumps(self.mission)}\n```"

    def _handle(self, name: str, x: float, y: float, moved: Callable[[tuple[float, ...]], None]) -> Any:
        """A handle the operator drags across the floor (no rotation, no height); ``moved`` is
        told where it ends up, in scene units."""
        handle = self.server.scene.add_transform_controls(
            name,
            scale=0.25,
            active_axes=(True, True, False),
            disable_rotations=True,
            position=self.frame.sim_to_scene(x, y),
        )
        handle.on_update(lambda h: moved(h.target.position))
        return handle

    def _zone_nodes(self, i: int, zone: dict[str, Any]) -> list[Any]:
        scene = self.server.scene
        if "circle" in zone:
            x, y, radius = zone["circle"]
            r = radius * self.frame.transform.mm_per_unit * SCENE_PER_MM
            angles = np.linspace(0, 2 * np.pi, CIRCLE_SEGMENTS, endpoint=False)
            handle = self._handle(f"/mission/zone_{i}", x, y, lambda at, i=i: self._moved_zone(i, at))
            scene.add_line_segments(
                f"/mission/zone_{i}/outline",
                closed_polyline(list(zip(r * np.cos(angles), r * np.sin(angles), strict=True))),
                colors=ZONE_COLOUR,
                thickness=3.0,
                thickness_units="screen",
            )
            return [handle]
        corners = [self.frame.sim_to_scene(x, y)[:2] for x, y in zone["polygon"]]
        return [
            scene.add_line_segments(
                f"/mission/zone_{i}",
                closed_polyline(corners),
                colors=ZONE_COLOUR,
                thickness=3.0,
                thickness_units="screen",
            )
        ]

    def _moved_waypoint(self, i: int, position: tuple[float, ...]) -> None:
        x, y = (round(v, 1) for v in self.to_sim(position[0], position[1]))
        point = self.mission["waypoints"][i]
        if isinstance(point, dict):
            point.update(x=x, y=y)
        else:
            point[0], point[1] = x, y
        self._moved()

    def _moved_zone(self, i: int, position: tuple[float, ...]) -> None:
        x, y = (round(v, 1) for v in self.to_sim(position[0], position[1]))
        self.mission["zones"][i]["circle"][:2] = [x, y]
        self._moved()

    def _moved(self) -> None:
        """A drag moves a node the browser has already moved: only the JSON and the map change."""
        self.plan = None
        if self._map is not None:
            self._map.visible = False
        self.json.content = f"```json\n{json.dumps(self.mission)}\n```"

    # -- planning and flying ---------------------------------------------------------------------
    def start_planning(self) -> threading.Thread | None:
        """Check the mission and solve it in the background (seconds); the map and the ceiling
        follow. A mistake is said at once, naming it."""
        try:
            mission = self.checked()
        except ConfigError as error:
            self.summary.content = f"**Not planned:** {plain(error)}"
            return None
        self.summary.content = "Planning…"
        self.planning = threading.Thread(target=self._plan, args=(mission,), name="mission-plan", daemon=True)
        self.planning.start()
        return self.planning

    def _plan(self, mission: Mission) -> None:
        started = time.perf_counter()
        plan = plan_mission(mission, self.model())
        seconds = time.perf_counter() - started
        self.plan = plan
        workspace = mission.params.workspace
        side = workspace * self.frame.transform.mm_per_unit * SCENE_PER_MM
        centre = self.frame.sim_to_scene(workspace / 2, workspace / 2)
        self._map = self.server.scene.add_image(
            "/mission/success_map",
            success_image(plan),
            side,
            side,
            position=(centre[0], centre[1], MAP_HEIGHT),
            format="png",
        )
        start = mission.params.start
        x, y = mission.start or (start.x, start.y)
        self.summary.content = (
            f"The best achievable from the start: **{100 * plan.ceiling(x, y, start.a):.1f} %** "
            f"({plan.model.name}; solved in {seconds:.1f} s). Green: the mission can be finished from "
            "there at the best heading; red: it cannot; grey: the robot may not be there."
        )

    def on_fly(self) -> None:
        try:
            self.checked()
        except ConfigError as error:
            self.summary.content = f"**Not flown:** {plain(error)}"
            return
        self.summary.content = plain(self.fly(self.mission))

    def state(self) -> dict[str, Any]:
        """What the scene's state reports of the mission (``GET /api/viz/scene``)."""
        plan = self.plan
        return {
            "mission": self.mission,
            "planned": plan is not None,
            "success_map_mean": None if plan is None else round(float(plan.success_map().mean()), 4),
        }


def _points(waypoints: list[Any]) -> list[tuple[float, ...]]:
    return [(w["x"], w["y"]) if isinstance(w, dict) else tuple(w) for w in waypoints]
