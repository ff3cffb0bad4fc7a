"""Many robots flying one mission at once, on arrays: the mission's rules in one place, which
the mission environment, the bench and the rig's simulated runs all step (docs/missions.md,
"Flying a mission").

A step fires one leg of every robot still flying; the robot moves by the motion model (or a
changing robot's model at its fire count); then, in this order: a robot whose middle is nearer a
zone or the wall (less its margin) than half the body's narrowest width has **collided** (the
planner's blocked cells, the validation's free space: one test); one within the current
waypoint's tolerance has **reached** it and heads for the next (the last: the mission is
**done**); one whose budget is spent has **run out**. Only the landing pose is tested, as the
planner's grid does: a fire moves at most one step (20 units at the thesis's body), less than
any zone a mission should hold.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lcn_core.missions.mission import Mission
from lcn_core.sim.batch import measure_envs
from lcn_core.sim.motion import LEGS, MotionModel
from lcn_core.sim.schedule import MotionSchedule, as_schedule

FLYING, DONE, COLLIDED, OUT_OF_STEPS = 0, 1, 2, 3
OUTCOMES = {FLYING: "flying", DONE: "done", COLLIDED: "collided", OUT_OF_STEPS: "out of steps"}


def body_length(mission: Mission) -> float:
    """The robot's length nose to tail (the simulator's body: the unit of cross-track error)."""
    body = mission.params.body
    return (1.0 + body.nose) * body.half_height


@dataclass
class MissionBatch:
    """``n`` robots on ``mission``, moved by ``model`` (a robot that changes: a
    :class:`~lcn_core.sim.schedule.MotionSchedule`, read at the fires so far)."""

    mission: Mission
    model: MotionModel | MotionSchedule
    n: int
    seed: int = 0
    fires: int = 0  # a changing robot's fires so far (every robot's fire counts once)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.schedule = as_schedule(self.model)
        w = self.mission.waypoints
        self.wx = np.array([p.x for p in w])
        self.wy = np.array([p.y for p in w])
        self.tol = np.array([p.tolerance for p in w])
        self.clearance = self.mission.params.body.half_height
        self.reset()

    def reset(self, x=None, y=None, a=None) -> None:
        """Every robot at the mission's start (else the simulator's), or at the poses given."""
        n = self.n
        self.x, self.y, self.a = np.zeros(n), np.zeros(n), np.zeros(n)
        self.waypoint = np.zeros(n, np.int64)
        self.steps = np.zeros(n, np.int64)
        self.steps_here = np.zeros(n, np.int64)  # steps since the last waypoint
        self.status = np.full(n, FLYING, np.int64)
        self.leg_from_x, self.leg_from_y = np.zeros(n), np.zeros(n)  # where this leg of the tour began
        self.cross_track: list[list[float]] = [[] for _ in range(n)]  # each landing's distance off its leg
        self.restart(np.arange(n), x, y, a)

    def restart(self, rows: np.ndarray, x=None, y=None, a=None) -> None:
        """A new mission for the robots ``rows``: at the start (or the poses given), waypoint 0."""
        start = self.mission.params.start
        sx, sy = self.mission.start or (start.x, start.y)
        self.x[rows] = sx if x is None else x
        self.y[rows] = sy if y is None else y
        self.a[rows] = start.a if a is None else a
        self.waypoint[rows] = 0
        self.steps[rows] = 0
        self.steps_here[rows] = 0
        self.status[rows] = FLYING
        self.leg_from_x[rows], self.leg_from_y[rows] = self.x[rows], self.y[rows]
        for i in np.atleast_1d(rows).tolist():
            self.cross_track[i] = []

    @property
    def flying(self) -> np.ndarray:
        return self.status == FLYING

    def to_waypoint(self) -> tuple[np.ndarray, np.ndarray]:
        """Each robot's distance and signed angle (degrees, positive clockwise) to its current
        waypoint, as the swimmer observes its target (:func:`lcn_core.sim.dynamics.measure`)."""
        w = np.minimum(self.waypoint, len(self.wx) - 1)
        r = np.radians(self.a)
        d, cos_angle, angle = (np.empty(self.n) for _ in range(3))
        measure_envs(self.x, self.y, -np.sin(r), np.cos(r), self.wx[w], self.wy[w], d, cos_angle, angle)
        return d, angle

    def step(self, actions: np.ndarray) -> np.ndarray:
        """Fire ``actions`` (0 left, 1 middle, 2 right) of the robots still flying; returns the
        indices of the robots whose mission ended at this step."""
        actions = np.asarray(actions, np.int64)
        moving = np.flatnonzero(self.flying)
        model = self.model if self.schedule is None else self.schedule.model_at(self.fires)
        self.fires += len(moving)
        for k, leg in enumerate(LEGS):
            idx = moving[actions[moving] == k]
            if len(idx):
                self.x[idx], self.y[idx], self.a[idx] = model.move(
                    leg, self.x[idx], self.y[idx], self.a[idx], self.rng
                )
        return self.land(moving)

    def land(self, moving: np.ndarray) -> np.ndarray:
        """The rules for the robots ``moving``, which have just fired one leg each and are where
        ``x``, ``y``, ``a`` say (moved by the model, or seen by a rig's camera); returns those
        whose mission ended."""
        self.steps[moving] += 1
        self.steps_here[moving] += 1
        x, y = self.x[moving], self.y[moving]
        self._track(moving)
        collided = ~self.mission.free(x, y, self.clearance)
        w = self.waypoint[moving]
        reached = ~collided & (np.hypot(x - self.wx[w], y - self.wy[w]) < self.tol[w])
        self.status[moving[collided]] = COLLIDED
        arrived = moving[reached]
        self.waypoint[arrived] += 1
        self.steps_here[arrived] = 0
        self.leg_from_x[arrived], self.leg_from_y[arrived] = self.x[arrived], self.y[arrived]
        self.status[arrived[self.waypoint[arrived] >= len(self.wx)]] = DONE
        self.status[self.flying & self._budget_spent()] = OUT_OF_STEPS
        return moving[self.status[moving] != FLYING]

    def steps_left(self) -> np.ndarray:
        """Each robot's steps left of its budget (the tighter of the two, when both are set)."""
        m = self.mission
        left = np.full(self.n, 10**9, np.int64)
        if m.steps_per_waypoint is not None:
            left = np.minimum(left, m.steps_per_waypoint - self.steps_here)
        if m.steps_total is not None:
            left = np.minimum(left, m.steps_total - self.steps)
        return left

    def _budget_spent(self) -> np.ndarray:
        return self.steps_left() <= 0

    def _track(self, moving: np.ndarray) -> None:
        """Each landing's distance from the straight line of its leg (the last stop to the
        current waypoint): the cross-track error."""
        w = self.waypoint[moving]
        ax, ay = self.leg_from_x[moving], self.leg_from_y[moving]
        bx, by = self.wx[w], self.wy[w]
        px, py = self.x[moving], self.y[moving]
        dx, dy = bx - ax, by - ay
        t = np.clip(((px - ax) * dx + (py - ay) * dy) / np.maximum(dx * dx + dy * dy, 1e-12), 0.0, 1.0)
        off = np.hypot(px - (ax + t * dx), py - (ay + t * dy))
        for i, e in zip(moving.tolist(), off.tolist(), strict=True):
            self.cross_track[i].append(e)

    def run(self, controller, max_steps: int | None = None) -> None:
        """Fly every robot to its end with ``controller(batch) -> actions`` (one per robot)."""
        limit = max_steps or self.step_limit()
        for _ in range(limit):
            if not self.flying.any():
                break
            self.step(controller(self))

    def step_limit(self) -> int:
        """The most steps a mission can take (its budgets' bound)."""
        m = self.mission
        limits = [m.steps_total or 10**9]
        if m.steps_per_waypoint is not None:
            limits.append(m.steps_per_waypoint * len(m.waypoints))
        return min(limits)
