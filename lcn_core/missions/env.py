"""Missions as gymnasium environments (``LCNMission-v0``), one robot or many, so the DQN trainer
learns them as it learns the swimmer (docs/missions.md, "Learning a mission").

**Action** ``Discrete(3)``: the leg, as for the swimmer (0 left, 1 middle, 2 right).

**Observation** ``Box(16,)`` float32: the swimmer's seven, towards the current waypoint
(``[d, angle, x, y, a, xt, yt]``), then how far the robot can see free water along eight rays
from its middle (0, 45, ..., 315 degrees anticlockwise from its heading; up to
:data:`RAY_REACH` units: where a zone or the wall, less the body's clearance, begins), then the
fraction of the budget left. The rays are what it needs to know of the obstacles nearby; the
position and the waypoint say where on the course it is.

**Reward** (the ``potential`` preset's terms, :mod:`lcn_core.sim.rewards`): ``at_target`` on
reaching each waypoint, ``outside`` on a collision, and potential-based shaping on the distance
still to fly, round the zones (the shortest swim over the free water to the current waypoint,
then waypoint to waypoint to the end: :mod:`lcn_core.missions.geodesic`), which leaves the
optimal policy that of the bare objective.

**End**: terminated when the mission is done, the robot collides, or its budget is spent (the
budget is in the observation, so its end is the task's, not a time limit's).
``info["termination"]`` holds :data:`lcn_core.missions.batch.OUTCOMES`' codes.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from lcn_core.missions.batch import COLLIDED, DONE, FLYING, OUTCOMES, MissionBatch
from lcn_core.missions.geodesic import FreeWater
from lcn_core.missions.mission import Mission
from lcn_core.sim.motion import MotionModel, thesis_model
from lcn_core.sim.rewards import REWARD_PRESETS, RewardSpec

RAYS = 8
RAY_REACH = 100.0  # units a ray looks
RAY_STEP = 5.0  # units between a ray's samples
RASTER = 2.5  # units a cell of the obstacle raster the rays read


def observation_bounds(mission: Mission) -> tuple[list[float], list[float]]:
    """Low and high of each observation component (the network's input scaling)."""
    params = mission.params
    low, high = params.observation_bounds()
    return low + [0.0] * RAYS + [0.0], high + [RAY_REACH] * RAYS + [1.0]


class MissionVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` robots on one mission, reset on the step that ends theirs (same-step
    autoreset, as ``LCNSwimmer-v0``'s batch: ``info["final_obs"]`` holds every env's
    observation before any reset)."""

    metadata: ClassVar[dict[str, Any]] = {"autoreset_mode": AutoresetMode.SAME_STEP}
    success_code = DONE  # the trainer's records read an episode's end by these
    outcome_names: ClassVar[dict[int, str]] = {c: name for c, name in OUTCOMES.items() if c != FLYING}

    def __init__(
        self,
        mission: Mission | dict | str,
        model: MotionModel | None = None,
        num_envs: int = 1,
        reward: str | RewardSpec = "potential",
        seed: int = 0,
    ) -> None:
        self.mission = mission = as_mission(mission)
        self.model = model or thesis_model(4)
        self.num_envs = num_envs
        self.reward = REWARD_PRESETS[reward] if isinstance(reward, str) else reward
        self.batch = MissionBatch(mission, self.model, num_envs, seed=seed)
        low, high = observation_bounds(mission)
        self.single_observation_space = spaces.Box(np.array(low, np.float32), np.array(high, np.float32))
        self.single_action_space = spaces.Discrete(3)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._raster = _obstacle_raster(mission)
        self._angles = np.radians(np.arange(RAYS) * 360.0 / RAYS)
        self._reach = np.arange(RAY_STEP, RAY_REACH + RAY_STEP / 2, RAY_STEP)
        water = FreeWater(self._raster, RASTER)
        self._to_waypoint = [water.distances_to(w.x, w.y) for w in mission.waypoints]  # round the zones
        legs = [
            self._swim(field, a.x, a.y)
            for a, field in zip(mission.waypoints, self._to_waypoint[1:], strict=False)
        ]
        self._still_to_fly = np.append(np.cumsum(legs[::-1])[::-1], 0.0)  # from waypoint i to the end
        self._budget = mission.steps_per_waypoint or mission.steps_total

    @classmethod
    def for_config(cls, config, num_envs: int, max_episode_steps: int) -> MissionVectorEnv:
        """What the trainer makes for a stage of a mission's curriculum
        (:class:`lcn_core.missions.training.MissionTraining`); the mission's budget ends its
        episodes, so ``max_episode_steps`` is not used."""
        return cls(config.mission, config.model, num_envs, reward=config.reward)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self.batch.rng = np.random.default_rng(seed)
        self.batch.reset()
        self._to_fly = self._distance_to_fly()
        return self.observe(), {}

    def step(self, actions: Any):
        actions = np.asarray(actions, np.int64)
        if actions.shape != (self.num_envs,) or actions.min() < 0 or actions.max() > 2:
            raise ValueError(f"actions: {self.num_envs} legs, each 0, 1 or 2; got {actions!r}")
        batch, spec = self.batch, self.reward
        before_waypoint = batch.waypoint.copy()
        batch.step(actions)
        to_fly = self._distance_to_fly()
        status = batch.status.copy()
        rewards = spec.potential * (self._to_fly - spec.potential_gamma * to_fly)
        reached = batch.waypoint > before_waypoint
        rewards[reached] += spec.at_target
        done = status == DONE
        rewards[done] = spec.at_target + spec.potential * self._to_fly[done]
        rewards[status == COLLIDED] = spec.outside
        ended = status != FLYING
        final = self.observe()
        info = {
            "final_obs": final,
            "_final_obs": ended,
            "termination": np.where(ended, status, 0).astype(np.int8),
            "is_success": done,
            "steps": batch.steps.copy(),
        }
        rows = np.flatnonzero(ended)
        if len(rows):
            batch.restart(rows)
        self._to_fly = self._distance_to_fly()
        obs = self.observe() if len(rows) else final.copy()
        return obs, rewards, ended, np.zeros(self.num_envs, bool), info

    def _distance_to_fly(self) -> np.ndarray:
        """Each robot's swim still to do, round the zones: to its waypoint, then on to the end."""
        b = self.batch
        w = np.minimum(b.waypoint, len(self._still_to_fly) - 1)
        n = self._raster.shape[0]
        i, j = (np.clip(np.rint(v / RASTER), 0, n - 1).astype(np.int64) for v in (b.x, b.y))
        here = np.empty(b.n)
        for k in np.unique(w):
            rows = w == k
            here[rows] = self._to_waypoint[k][i[rows], j[rows]]
        return here + self._still_to_fly[w]

    def _swim(self, field: np.ndarray, x, y) -> float:
        n = field.shape[0]
        i, j = (int(np.clip(round(v / RASTER), 0, n - 1)) for v in (x, y))
        return float(field[i, j])

    def observe(self) -> np.ndarray:
        """Every robot's observation now (a controller flying the batch reads it too)."""
        b = self.batch
        d, angle = b.to_waypoint()
        w = np.minimum(b.waypoint, len(b.wx) - 1)
        heading = np.radians(b.a)
        directions = heading[:, None] + self._angles[None, :]  # (n, rays)
        px = b.x[:, None, None] - self._reach[None, None, :] * np.sin(directions)[:, :, None]
        py = b.y[:, None, None] + self._reach[None, None, :] * np.cos(directions)[:, :, None]
        hit = self._blocked(px, py)  # (n, rays, samples)
        seen = np.where(hit.any(axis=2), hit.argmax(axis=2) * RAY_STEP, RAY_REACH)  # the last free sample
        left = b.steps_left() / self._budget
        wrapped = b.a - 360.0 * np.floor((b.a + 180.0) / 360.0)  # as wrap_angle, element-wise
        columns = [d, angle, b.x, b.y, wrapped, b.wx[w], b.wy[w], *seen.T, left]
        return np.column_stack(columns).astype(np.float32)

    def _blocked(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        n = self._raster.shape[0]
        i, j = np.rint(x / RASTER).astype(np.int64), np.rint(y / RASTER).astype(np.int64)
        inside = (i >= 0) & (i < n) & (j >= 0) & (j < n)
        return ~inside | self._raster[np.clip(i, 0, n - 1), np.clip(j, 0, n - 1)]


def as_mission(mission: Mission | dict | str) -> Mission:
    """A mission, its JSON as a dict, or its file's path."""
    if isinstance(mission, Mission):
        return mission
    return Mission.load(mission) if isinstance(mission, str) else Mission.from_dict(mission)


def _obstacle_raster(mission: Mission) -> np.ndarray:
    """Where the robot's middle may not be: the batch's collision test on a raster."""
    axis = np.arange(0.0, mission.params.workspace + RASTER / 2, RASTER)
    gx, gy = np.meshgrid(axis, axis, indexing="ij")
    return ~mission.free(gx, gy, mission.params.body.half_height)


class MissionEnv(gym.Env):
    """``LCNMission-v0``: one robot on a mission (the vector env with one env, without the
    autoreset: reset() starts the next mission)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self, mission: Mission | dict | str, model: MotionModel | None = None, **kwargs: Any
    ) -> None:
        self.vector = MissionVectorEnv(as_mission(mission), model, num_envs=1, **kwargs)
        self.observation_space = self.vector.single_observation_space
        self.action_space = self.vector.single_action_space
        self._ended = True

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        obs, info = self.vector.reset(seed=seed)
        self._ended = False
        return obs[0], info

    def step(self, action: Any):
        if self._ended:
            raise RuntimeError("step() called on an ended mission; call reset() first")
        _, rewards, terminated, _, info = self.vector.step(np.array([int(action)]))
        self._ended = bool(terminated[0])
        code = int(info["termination"][0])
        return (
            info["final_obs"][0],
            float(rewards[0]),
            self._ended,
            False,
            {
                "is_success": bool(info["is_success"][0]),
                "termination": OUTCOMES[code] if code else None,
                "waypoint": int(self.vector.batch.waypoint[0]) if not self._ended else None,
            },
        )
