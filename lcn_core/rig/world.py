"""The dish the robot swims in: the one place a beam on the dish becomes a leg firing.

Both the digital twin (:class:`lcn_core.rig.twin.SimulatedRig`, in-process) and the lab in a box
(:mod:`lcn_core.lab`, the devices of a whole rig in their own process) move their robot through
this class, so there is one copy of the physics: the swimmer simulator (a stage's thesis noise,
or a motion model as the truth), the robot's shape (where its legs are, in mm) and the
workspace transform between mm and the simulator's units (docs/architecture.md, "The lab in a
box").

A beam within ``hit_radius_mm`` of a leg, for a whole fire, fires that leg (one simulator step);
a beam anywhere else does nothing. The twin puts its robot back for every episode; a real robot
stays where it swam, so :meth:`place` and :meth:`set_target` are the lab operator's hands.
"""

from __future__ import annotations

import math
import threading
import time

from lcn_core.errors import ConfigError
from lcn_core.sim.motion import MotionModel
from lcn_core.sim.params import LEG_NAMES, from_thesis_k
from lcn_core.sim.schedule import MotionSchedule
from lcn_core.vision.synthetic import RobotShape
from lcn_core.workspace import RobotPose, WorkspaceTransform

LEGS_K = (1, 2, 3)  # the thesis's k: left, middle, right


class World:
    """One robot in one dish, thread-safe (the rig's command thread and a camera both read it)."""

    def __init__(
        self,
        stage: int = 4,
        seed: int = 0,
        target: object = None,
        truth: MotionModel | MotionSchedule | None = None,
        workspace: WorkspaceTransform | None = None,
        shape: RobotShape | None = None,
        hit_radius_mm: float = 0.5,
    ) -> None:
        from lcn_core.sim.env import SwimmerEnv

        self.workspace = workspace or WorkspaceTransform()
        self.shape = shape or RobotShape()
        self.hit_radius_mm = hit_radius_mm
        self.seed = seed
        self.env = SwimmerEnv(stage=stage, target=target, model=truth)
        self.env.reset(seed=seed)
        self.outcome: str | None = None  # how the current episode ended (None: it goes on)
        self.keeps_swimming = False  # a mission's robot: its target does not stop it (the loop judges)
        self.fires = 0  # legs fired since the start (a beam that hit)
        self._lock = threading.Lock()

    @property
    def stage(self) -> int:
        return self.env.config.stage

    def dish_mm(self) -> tuple[tuple[float, float], float]:
        """The dish (the workspace circle): its centre and radius in mm."""
        circle = self.env.config.params.circle
        return self.workspace.to_mm(circle.cx, circle.cy), circle.radius * self.workspace.mm_per_unit

    def check_in_dish(self, x_mm: float, y_mm: float, field: str = "x_mm") -> None:
        """A ConfigError naming ``field`` unless (x, y) mm lies in the dish."""
        (cx, cy), radius = self.dish_mm()
        if not (math.isfinite(x_mm) and math.isfinite(y_mm)) or math.dist((x_mm, y_mm), (cx, cy)) > radius:
            raise ConfigError(
                field,
                f"must lie in the dish, within {radius:g} mm of ({cx:g}, {cy:g}) mm; got ({x_mm}, {y_mm})",
            )

    def pose(self) -> RobotPose:
        """The robot as it really is, in workspace mm."""
        with self._lock:
            x, y, a = self.env.pose
            target = self.env.target
        left, middle, right = self.shape.legs(*self.workspace.to_mm(x, y), a)
        return RobotPose(
            left=tuple(map(float, left)),
            middle=tuple(map(float, middle)),
            right=tuple(map(float, right)),
            angle_deg=a,
            target=None if target is None else self.workspace.to_mm(*target),
            timestamp=time.time(),
        )

    def leg_under(self, spot_mm: tuple[float, float]) -> int | None:
        """The thesis's k of the leg within the hit radius of ``spot_mm`` (None: none is)."""
        pose = self.pose()
        distances = {k: math.dist(spot_mm, pose.leg(k)) for k in LEGS_K}
        k = min(distances, key=distances.get)
        return k if distances[k] <= self.hit_radius_mm else None

    def light(self, spot_mm: tuple[float, float]) -> str | None:
        """A whole fire's beam at ``spot_mm``: the name of the leg it hit, or None (it missed). The
        robot moves unless its episode has ended (the twin has not put it back yet)."""
        k = self.leg_under(spot_mm)
        if k is None:
            return None
        with self._lock:
            if self.outcome is None:
                _, _, terminated, _, info = self.env.step(int(from_thesis_k(k)))
                self.fires += 1
                if terminated and self.keeps_swimming and info["termination"] == "target":
                    self.env.place(*self.env.pose)  # a mission's waypoints are its closed loop's to judge
                elif terminated:
                    self.outcome = info["termination"]
        return LEG_NAMES[from_thesis_k(k)]

    def reset(self, seed: int | None = None, target_mm: tuple[float, float] | None = None) -> RobotPose:
        """Put the robot back at the stage's start pose (a new episode of the twin)."""
        options = None if target_mm is None else {"target": self.workspace.to_sim(*target_mm)}
        with self._lock:
            self.env.reset(seed=self.seed if seed is None else seed, options=options)
            self.outcome = None
            self.keeps_swimming = False
        return self.pose()

    def begin_mission(
        self, x_mm: float, y_mm: float, angle_deg: float, target_mm: tuple[float, float]
    ) -> RobotPose:
        """Put the robot down at a mission's start: it swims on past its targets until the
        mission's closed loop ends it (leaving the dish still ends it here)."""
        self.set_target(target_mm)
        pose = self.place(x_mm, y_mm, angle_deg)
        self.keeps_swimming = True
        return pose

    def place(self, x_mm: float, y_mm: float, angle_deg: float) -> RobotPose:
        """The operator puts the robot down at (x, y) mm, heading ``angle_deg``: a new episode
        from there, towards the current target."""
        self.check_in_dish(x_mm, y_mm)
        x, y = self.workspace.to_sim(x_mm, y_mm)
        with self._lock:
            self.env.place(x, y, angle_deg)
            self.outcome = None
        return self.pose()

    def set_target(self, target_mm: tuple[float, float]) -> RobotPose:
        """The operator moves the target marker; the robot stays where it is."""
        self.check_in_dish(*target_mm, field="target")
        with self._lock:
            x, y, a = self.env.pose
            self.env.reset(options={"target": self.workspace.to_sim(*target_mm)})
            self.env.place(x, y, a)
            self.outcome = None
        return self.pose()
