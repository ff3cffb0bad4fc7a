"""The swimmer as a gymnasium environment (thesis Appendix C, Program 2)."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lcn_core.errors import ConfigError
from lcn_core.sim import dynamics
from lcn_core.sim.config import SwimmerConfig, make_config
from lcn_core.sim.params import Action
from lcn_core.sim.targets import check_target

ACTION_ERROR = "must be one of 0 (clockwise, left leg), 1 (forward, middle leg), 2 (anticlockwise, right leg)"


def check_action(action: Any) -> int:
    """An action as an int in 0..2, or a ConfigError naming the allowed values."""
    try:
        value = int(action)
    except (TypeError, ValueError):
        raise ConfigError("action", f"{ACTION_ERROR}; got {action!r}") from None
    if value != action or not 0 <= value <= 2 or isinstance(action, bool):
        raise ConfigError("action", f"{ACTION_ERROR}; got {action!r}")
    return value


def observation_space(config: SwimmerConfig) -> spaces.Box:
    low, high = config.params.observation_bounds()
    return spaces.Box(np.array(low, np.float32), np.array(high, np.float32), dtype=np.float32)


class SwimmerEnv(gym.Env):
    """A light-driven three-leg swimmer that must reach a target inside a circle.

    **Action space** ``Discrete(3)`` (see :class:`lcn_core.sim.params.Action`): 0 = left leg,
    clockwise rotation; 1 = middle leg, forward move of 20; 2 = right leg, anticlockwise rotation.

    **Observation** ``Box(7,)`` float32 ``[d, angle, x, y, a, xt, yt]``: distance to the target,
    signed angle from the heading to the target (degrees, positive = target clockwise), position,
    body angle wrapped to [-180, 180) (the dynamics keep it unwrapped), target.

    **Rewards** (:mod:`lcn_core.sim.rewards`): -100 on leaving the circle, +100 on coming within
    30 of the target, otherwise r1 + r2 + r3 (closer/farther, low angle, per step).

    **Start**: (150, 200) at -45 deg; in ``reset_mode="thesis"`` one forward action (with the
    stage's forward noise) is performed before the first observation. The target comes from the
    schedule, or from ``reset(options={"target": (x, y)})`` for one episode.

    **Episode end**: terminated at the target or outside the circle; truncated by the
    ``TimeLimit`` that ``gymnasium.make`` adds (``max_episode_steps``, default 20; the thesis
    evaluated with 50). ``info["termination"]`` is ``"target"``, ``"boundary"`` or ``None``
    (``None`` with ``truncated=True`` is the step limit); ``info["is_success"]`` is True only at
    the target; ``info["steps"]`` counts the agent's steps in the episode.

    **Noise** (:mod:`lcn_core.sim.noise`): ``stage`` 1 to 4; ``forward_noise`` ``"after"``
    (default) or ``"before"`` orders stage 4's extra forward rotation around the move.

    **Motion** (:mod:`lcn_core.sim.motion`): ``model``, a :class:`MotionModel` or the path of
    its JSON file (``lcn identify`` writes one), moves the robot instead of the stage's noise; a
    :class:`~lcn_core.sim.schedule.MotionSchedule` (or its file) is a robot that changes with
    its fires, counted in ``fires`` over episodes.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 5}

    def __init__(
        self,
        stage: int = 1,
        reward: Any = "thesis-code",
        reset_mode: str = "thesis",
        target: Any = None,
        forward_noise: str = "after",
        params: Any = None,
        render_mode: str | None = None,
        config: SwimmerConfig | None = None,
        model: Any = None,
    ) -> None:
        from lcn_core.sim.schedule import as_schedule

        # a robot that changes: moved by schedule.model_at(fires), its fires counted over episodes
        self.schedule = None if config is not None else as_schedule(model)
        self.fires = 0
        if self.schedule is not None:
            model = self.schedule.model_at(0)
        self.config = config or make_config(stage, reward, reset_mode, target, forward_noise, params, model)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError("render_mode", f"must be None or 'rgb_array'; got {render_mode!r}")
        self.render_mode = render_mode
        self.action_space = spaces.Discrete(3)
        self.observation_space = observation_space(self.config)
        self._plan = self.config.plan()
        self._draws = self._plan.draws_per_step
        self._variant = 0  # an ensemble's robot for this episode (drawn at each reset)
        self._episode = -1
        self._target: tuple[float, float] | None = None
        self._scheduled: tuple[float, float] | None = None  # the schedule's last target (kept between draws)
        self._x = self._y = self._a = self._hx = self._hy = self._d = 0.0
        self._angle = 0.0
        self._steps = 0
        self._done = True
        self.trajectory: list[tuple[float, float, float]] = []

    # -- gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._episode = 0 if seed is not None or self._episode < 0 else self._episode + 1
        self._target = self._next_target(options)
        cfg = self.config
        start = cfg.params.start
        self._x, self._y, self._a = start.x, start.y, start.a
        self._hx, self._hy = dynamics.heading(self._a)
        if self._plan.variants > 1:
            self._variant = int(self.np_random.integers(self._plan.variants))
        if cfg.reset_mode == "thesis":
            plan = self._plan  # the middle leg's draws; the side legs' slots are 0
            u = (0.0,) * plan.middle_offset + tuple(self.np_random.random(plan.middle_draws).tolist())
            self._x, self._y, self._a, self._hx, self._hy = dynamics.advance(
                self._x, self._y, self._a, self._hx, self._hy, 3 * self._variant + Action.FORWARD, u, plan
            )
        xt, yt = self._target
        self._d, self._angle, _ = dynamics.measure(self._x, self._y, self._hx, self._hy, xt, yt)
        self._steps = 0
        self._done = False
        self.trajectory = [(self._x, self._y, self._a)]
        return self._observation(), {"target": self._target, "episode": self._episode}

    def step(self, action: Any):
        action = check_action(action)
        if self._done:
            raise RuntimeError("step() called on an ended episode; call reset() first")
        cfg = self.config
        if self.schedule is not None:  # the robot as it is at this fire
            from lcn_core.sim.motion_plan import compile_plan

            self._plan = compile_plan(self.schedule.model_at(self.fires))
            self._draws = self._plan.draws_per_step
        self.fires += 1
        u = self.np_random.random(self._draws).tolist() if self._draws else ()
        pre_d = self._d
        self._x, self._y, self._a, self._hx, self._hy = dynamics.advance(
            self._x, self._y, self._a, self._hx, self._hy, 3 * self._variant + action, u, self._plan
        )
        xt, yt = self._target
        self._d, self._angle, cos_angle = dynamics.measure(self._x, self._y, self._hx, self._hy, xt, yt)
        code = dynamics.outcome(self._x, self._y, self._d, cfg)
        reward = dynamics.step_reward(code, self._d, pre_d, cos_angle, cfg.reward)
        self._steps += 1
        self.trajectory.append((self._x, self._y, self._a))
        terminated = code != dynamics.OUTCOME_NONE
        self._done = terminated
        info = {
            "is_success": code == dynamics.OUTCOME_TARGET,
            "termination": dynamics.OUTCOME_NAMES.get(code),
            "steps": self._steps,
        }
        return self._observation(), reward, terminated, False, info

    def place(self, x: float, y: float, a_deg: float) -> np.ndarray:
        """Put the robot at (x, y), heading ``a_deg`` (simulator units), towards the current
        target: an episode that starts where a real robot is (the lab's operator, a dish whose
        robot is never put back); returns the observation."""
        if self._target is None:
            raise RuntimeError("place() before reset(): there is no target yet")
        self._x, self._y, self._a = float(x), float(y), float(a_deg)
        self._hx, self._hy = dynamics.heading(self._a)
        xt, yt = self._target
        self._d, self._angle, _ = dynamics.measure(self._x, self._y, self._hx, self._hy, xt, yt)
        self._steps = 0
        self._done = False
        self.trajectory = [(self._x, self._y, self._a)]
        return self._observation()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from lcn_core.sim.render import render_frame

        target = self._target or self.config.params.default_target
        return render_frame(self.config.params, self.trajectory or [self._pose()], target)

    # -- helpers -------------------------------------------------------------------------------
    @property
    def pose(self) -> tuple[float, float, float]:
        """Current (x, y, a) with the unwrapped body angle."""
        return self._pose()

    @property
    def target(self) -> tuple[float, float] | None:
        return self._target

    def _pose(self) -> tuple[float, float, float]:
        return self._x, self._y, self._a

    def _observation(self) -> np.ndarray:
        xt, yt = self._target
        return np.array(
            [self._d, self._angle, self._x, self._y, dynamics.wrap_angle(self._a), xt, yt],
            dtype=np.float32,
        )

    def _next_target(self, options: dict[str, Any] | None) -> tuple[float, float]:
        if options and options.get("target") is not None:
            return check_target("options['target']", options["target"], self.config.params)
        current = np.array([self._scheduled or (np.nan, np.nan)], dtype=np.float64)
        episode = np.array([self._episode])
        xt, yt = self.config.schedule.next_targets(episode, current, self.np_random, self.config.params)[0]
        self._scheduled = (float(xt), float(yt))
        return self._scheduled
