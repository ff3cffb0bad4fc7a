"""One robot flying a mission on a rig (the twin, the lab, a real dish): the planner's
controller chooses each leg from the pose the camera sees, and the mission's rules
(:class:`~lcn_core.missions.batch.MissionBatch`, one robot) judge each landing, so a rig's
mission ends as the planner's bench says it would (docs/missions.md, "On the rig")."""

from __future__ import annotations

import numpy as np

from lcn_core.missions.batch import COLLIDED, FLYING, OUTCOMES, MissionBatch
from lcn_core.missions.planner import MissionPlan


class MissionFlight:
    """The mission's progress for one robot: the waypoint it heads for, the steps spent, and
    how it ended (``None`` while flying)."""

    def __init__(self, plan: MissionPlan) -> None:
        self.plan = plan
        self.mission = plan.mission
        self.batch = MissionBatch(plan.mission, plan.model, 1)

    def start(self, x: float, y: float, a: float) -> str | None:
        """A new flight from this pose (simulator units); a robot already in a keep-out zone or
        at the wall has collided before its first fire (none is fired)."""
        self.batch.restart(np.array([0]), x, y, a)
        if not bool(self.mission.free(x, y, self.batch.clearance)):
            self.batch.status[0] = COLLIDED
        return self.outcome

    @property
    def waypoint(self) -> int:
        return int(self.batch.waypoint[0])

    @property
    def steps(self) -> int:
        return int(self.batch.steps[0])

    @property
    def target(self) -> tuple[float, float]:
        """The waypoint it heads for (the last, once done), simulator units."""
        w = self.mission.waypoints[min(self.waypoint, len(self.mission.waypoints) - 1)]
        return w.x, w.y

    @property
    def outcome(self) -> str | None:
        status = int(self.batch.status[0])
        return None if status == FLYING else OUTCOMES[status]

    def choose(self, x: float, y: float, a: float) -> int:
        """The leg to fire from this pose (0 left, 1 middle, 2 right)."""
        steps_left = self.batch.steps_left()
        return int(self.plan.act(self.batch.waypoint, [x], [y], [a], steps_left)[0])

    def landed(self, x: float, y: float, a: float) -> str | None:
        """The pose after a fire: the mission's rules; returns how it ended, if it did."""
        b = self.batch
        b.x[0], b.y[0], b.a[0] = x, y, a
        b.land(np.array([0]))
        return self.outcome

    def ceiling(self, x: float, y: float, a: float) -> float:
        return self.plan.ceiling(x, y, a)
