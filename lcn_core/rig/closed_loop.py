"""The closed loop on a rig: observe -> observation -> action -> fire that leg -> settle -> observe.

The policy sees exactly the simulator's 7-value observation ``[d, angle, x, y, a, xt, yt]``:
the rig's pose in mm is mapped to the simulator's workspace by :class:`WorkspaceTransform`
(``unit = (mm - origin_mm) / mm_per_unit``, same axes; the simulated rig places its robot with the
same transform) and the distance and signed angle are computed as the simulator computes them.
An episode ends at the target, at the boundary, at the step limit, on a stale frame (older than
two frame periods), on a lost robot or a tracking score below threshold, or on a rig fault:
always with the laser off. A robot is lost when no frame shows it for :data:`LOST_AFTER_S`: one
frame in which the tracker cannot find it (a late frame still lit by the spot, a bubble over a
leg) is looked past.

:class:`EdgeRule` is the film swimmer's Algorithm 1 as a controller: irradiate the edge farther
from the destination (the lit edge heats and the film moves away from the spot).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from lcn_core.errors import CameraFault
from lcn_core.rig.errors import RigCancelled, RigError
from lcn_core.rig.rig import Rig
from lcn_core.rig.state import FireResult
from lcn_core.rl.acting import Policy, choose
from lcn_core.sim import dynamics
from lcn_core.sim.config import SwimmerConfig, make_config
from lcn_core.sim.params import thesis_k
from lcn_core.workspace import RobotPose, WorkspaceTransform

if TYPE_CHECKING:
    from lcn_core.missions.flight import MissionFlight

LOST_AFTER_S = 1.0  # no frame has shown the robot for this long: it is lost
LOOK_AGAIN_S = 0.04  # between looks for a robot a frame did not show (a 25 fps camera's period)


def observation(pose: RobotPose, target_mm: tuple[float, float], transform: WorkspaceTransform) -> np.ndarray:
    """The simulator's observation for a rig pose."""
    x, y = transform.to_sim(*pose.middle)
    xt, yt = transform.to_sim(*target_mm)
    a = pose.angle_deg
    hx, hy = dynamics.heading(a)
    d, angle, _ = dynamics.measure(x, y, hx, hy, xt, yt)
    return np.array([d, angle, x, y, dynamics.wrap_angle(a), xt, yt], dtype=np.float32)


@dataclass
class StepRecord:
    step: int
    x: float
    y: float
    a: float
    action: int | None
    reward: float
    laser_x: float | None
    laser_y: float | None
    frame_to_command_ms: float | None
    plan: int | None = None  # an adaptive controller's plan that chose the step (its version)
    waypoint: int | None = None  # a mission's: the waypoint it headed for from here


@dataclass
class LoopOutcome:
    outcome: str  # target | boundary | step limit | stale frame | lost | fault | stopped; a mission's:
    # done | collided | out of steps
    steps: int
    target_mm: tuple[float, float]
    records: list[StepRecord] = field(default_factory=list)
    detail: str = ""

    @property
    def success(self) -> bool:
        return self.outcome in ("target", "done")

    def rows(self) -> list[dict[str, Any]]:
        """For the registry's trajectory table (``repository.add_trajectory``)."""
        rows = [r.__dict__.copy() for r in self.records]
        if rows:
            rows[-1]["termination"] = self.outcome
        return rows


class EdgeRule:
    """Algorithm 1 of the film swimmer, acting through the three aim points: fire the leg (edge)
    farthest from the destination, so the robot is pushed towards it."""

    def act_on_pose(self, pose: RobotPose, target_mm: tuple[float, float]) -> int:
        distances = [math.dist(pose.leg(k), target_mm) for k in (1, 2, 3)]
        return int(np.argmax(distances))  # 0-based action, as the policies


class ClosedLoop:
    def __init__(
        self,
        rig: Rig,
        policy: Policy | EdgeRule | None,
        observe: Callable[[], RobotPose | None] | None = None,
        transform: WorkspaceTransform | None = None,
        config: SwimmerConfig | None = None,
        fire_duration_s: float = 0.5,
        frame_period_s: float = 0.04,
        min_score: float = 0.6,
        clock: Callable[[], float] = time.time,
        should_stop: Callable[[], bool] = lambda: False,
        on_fire: Callable[[FireResult], None] | None = None,
    ) -> None:
        """``policy``: what chooses an episode's legs (None for a loop that only flies missions:
        a flight chooses its own). ``on_fire``: told of every fire (the fire log keeps them as
        measurements)."""
        self.rig, self.policy = rig, policy
        self.on_fire = on_fire
        self.observe = observe or rig.observe
        self.transform = transform or WorkspaceTransform()
        self.config = config or make_config(stage=1)
        self.fire_duration_s = fire_duration_s
        self.frame_period_s = frame_period_s
        self.min_score = min_score
        self.clock = clock
        self.should_stop = should_stop

    def _sighting(self) -> RobotPose | None:
        """The robot now: a pose the tracker is sure of, or, after :data:`LOST_AFTER_S` of
        frames that did not show it, the last look (None or a doubtful pose: lost)."""
        looked_until = time.monotonic() + LOST_AFTER_S
        while True:
            pose = self.observe()
            if pose is not None and pose.score >= self.min_score:
                return pose
            if time.monotonic() >= looked_until or self.should_stop():
                return pose
            time.sleep(LOOK_AGAIN_S)

    def _check(self, pose: RobotPose | None) -> str | None:
        if pose is None:
            return "lost"
        if self.clock() - pose.timestamp > 2 * self.frame_period_s:
            return "stale frame"
        if pose.score < self.min_score:
            return "lost"
        return None

    def in_workspace(self, pose: RobotPose | None, target_mm: tuple[float, float] | None) -> bool:
        """Whether ``pose`` is a fresh, confident sighting of a robot inside the workspace circle
        and not already at the target (``None``: the marker the camera sees): where an episode
        may start."""
        if self._check(pose) is not None:
            return False
        target_mm = target_mm or pose.target
        if target_mm is None:
            return False
        obs = observation(pose, target_mm, self.transform)
        code = dynamics.outcome(float(obs[2]), float(obs[3]), float(obs[0]), self.config)
        return code == dynamics.OUTCOME_NONE

    def wait_in_workspace(
        self, target_mm: tuple[float, float] | None, say: Callable[[str], None] = lambda _: None
    ) -> RobotPose | None:
        """A real robot is not put back: wait, frame by frame, until it is seen inside the
        workspace (``say`` is told once that the loop is waiting); None if stopped meanwhile."""
        said = False
        while not self.should_stop():
            pose = self.observe()
            if self.in_workspace(pose, target_mm):
                if said:
                    say("closed loop: the robot is inside the workspace again; the episode starts")
                return pose
            if not said:
                say("closed loop: waiting for the robot to be seen inside the workspace (not at the target)")
                said = True
            time.sleep(self.frame_period_s)
        return None

    def run_episode(self, target_mm: tuple[float, float], max_steps: int = 20) -> LoopOutcome:
        result = LoopOutcome("step limit", 0, target_mm)
        previous_d = None
        with self._ends_safely(result):
            for step in range(max_steps + 1):
                pose = self._sighting()
                problem = self._check(pose)
                if problem:
                    result.outcome, result.detail = problem, f"at step {step}"
                    return result
                obs = observation(pose, target_mm, self.transform)
                d, x, y = float(obs[0]), float(obs[2]), float(obs[3])
                reward = 0.0 if previous_d is None else float(previous_d - d)
                record = StepRecord(step, x, y, pose.angle_deg, None, reward, None, None, None)
                result.records.append(record)
                code = dynamics.outcome(x, y, d, self.config)
                if code != dynamics.OUTCOME_NONE:
                    result.outcome, result.steps = dynamics.OUTCOME_NAMES[code], step
                    return result
                if step == max_steps or self.should_stop():
                    result.outcome = "step limit" if step == max_steps else "stopped"
                    result.steps = step
                    return result
                if isinstance(self.policy, EdgeRule):
                    action = self.policy.act_on_pose(pose, target_mm)
                else:
                    action = int(choose(self.policy, obs[None, :], step)[0])
                    record.plan = getattr(self.policy, "version", None)
                self._fire(action, pose, record)
                previous_d = d
        return result

    @contextmanager
    def _ends_safely(self, result: LoopOutcome) -> Iterator[None]:
        """Whatever ends an episode or a flight, the laser is off after it: a stop, e-stop or
        disarm ends it "stopped", a rig or camera fault "fault" (said in ``result``)."""
        try:
            yield
        except RigCancelled as error:
            result.outcome, result.detail = "stopped", str(error)
        except (RigError, CameraFault) as error:
            result.outcome, result.detail = "fault", str(error)
        finally:
            self.rig.stop()

    def _fire(self, action: int, pose: RobotPose, record: StepRecord) -> None:
        """Fire the step's leg at the pose it was chosen from, and record it."""
        record.frame_to_command_ms = (self.clock() - pose.timestamp) * 1000
        opened = self.rig.interlock.fires
        try:
            fired = self.rig.fire(
                thesis_k(action), self.fire_duration_s, pose=pose, unless=self.should_stop
            ).wait(60)
        finally:  # the step's action is a fire whose beam came on, even if a stop cut it short
            if self.rig.interlock.fires > opened:
                record.action = action
        record.laser_x, record.laser_y = self.transform.to_sim(*fired.spot_mm)
        if self.on_fire is not None:
            self.on_fire(fired)

    def run_mission(self, flight: MissionFlight) -> LoopOutcome:
        """Fly ``flight``'s mission from where the robot is: each landing judged by the mission's
        rules (done, collided, out of steps; docs/missions.md), each leg chosen by its planner.
        Ends, like an episode, on a stale frame, a lost robot, a fault or a stop, always with
        the laser off. The outcome's target is the waypoint it headed for last."""
        result = LoopOutcome("out of steps", 0, self.transform.to_mm(*flight.target))
        previous_d = None
        with self._ends_safely(result):
            for step in range(flight.batch.step_limit() + 1):
                pose = self._sighting()
                problem = self._check(pose)
                if problem:
                    result.outcome, result.detail = problem, f"at step {step}"
                    return result
                x, y = self.transform.to_sim(*pose.middle)
                a = pose.angle_deg
                ended = flight.start(x, y, a) if step == 0 else flight.landed(x, y, a)
                d = math.dist((x, y), flight.target)
                reward = 0.0 if previous_d is None or ended else float(previous_d - d)
                record = StepRecord(step, x, y, a, None, reward, None, None, None, waypoint=flight.waypoint)
                result.records.append(record)
                result.target_mm = self.transform.to_mm(*flight.target)
                if ended or self.should_stop():
                    result.outcome, result.steps = ended or "stopped", step
                    return result
                self.rig.aim_mission(result.target_mm)
                self._fire(flight.choose(x, y, a), pose, record)
                previous_d = d
        return result
