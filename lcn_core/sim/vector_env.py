"""The native batch swimmer: N environments stepped by one set of numpy calls.

Made by ``gymnasium.make_vec("LCNSwimmer-v0", num_envs=N, vectorization_mode="vector_entry_point",
...)`` with the same keyword arguments as the single environment, plus ``max_episode_steps``
(default 20; like gymnasium's ``TimeLimit``, ``truncated`` is set on the last allowed step even
when the episode also terminates there). Autoreset is **same-step** (``AutoresetMode.SAME_STEP``):
an env that ends in a step is reset within that step, the returned observation is its new
episode's first one, and

- observations are float32 ``(N, 7)`` arrays, Fortran-ordered (one contiguous row per
  observation component, which is what makes the batch fast to write); they are fresh arrays each
  step, safe to keep;
- ``info["final_obs"]`` is a float32 ``(N, 7)`` array holding, for *every* env, the observation
  reached by this step before any reset (for envs that did not end it equals ``obs``), so a
  learner can store ``(obs, action, reward, info["final_obs"], terminated)`` with no branching;
- ``info["_final_obs"]`` marks the envs that ended (``terminated | truncated``);
- ``info["termination"]`` holds int8 codes (0 running, 1 target, 2 boundary, 3 truncated; see
  :data:`lcn_core.sim.dynamics.OUTCOME_NAMES`; an end at the target or the boundary on the
  last allowed step counts as that end), ``info["is_success"]`` a bool per env and
  ``info["steps"]`` each env's episode length after this step (before any reset).

Random numbers come from one generator: each step draws a ``(draws, N)`` block, each reset
its target and pre-step uniforms for the envs being reset, in env order. With ``num_envs=1``
the stream is exactly the single environment's, which the tests use to hold the two
implementations to identical trajectories.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from lcn_core.errors import ConfigError, require_int
from lcn_core.sim import batch, dynamics
from lcn_core.sim.config import SwimmerConfig, make_config
from lcn_core.sim.env import ACTION_ERROR, observation_space
from lcn_core.sim.targets import FixedTarget, RandomTargets, TargetCycle, check_targets

PARALLEL_MIN_ENVS = 8192
"""From this many envs a step runs its two halves on two threads (numpy releases the GIL)."""


class SwimmerVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` independent swimmers with same-step autoreset (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 5,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }

    def __init__(
        self,
        num_envs: int = 1,
        stage: int = 1,
        reward: Any = "thesis-code",
        reset_mode: str = "thesis",
        target: Any = None,
        forward_noise: str = "after",
        params: Any = None,
        max_episode_steps: int = 20,
        render_mode: str | None = None,
        config: SwimmerConfig | None = None,
        model: Any = None,
        parallel: bool | None = None,
    ) -> None:
        """``parallel``: run the two halves of each step on two threads (default: from
        :data:`PARALLEL_MIN_ENVS` envs on); results are identical either way."""
        self.num_envs = n = require_int("num_envs", num_envs, low=1)
        self.max_episode_steps = require_int("max_episode_steps", max_episode_steps, low=1)
        self.config = config or make_config(stage, reward, reset_mode, target, forward_noise, params, model)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError("render_mode", f"must be None or 'rgb_array'; got {render_mode!r}")
        self.render_mode = render_mode
        self.single_observation_space = observation_space(self.config)
        self.single_action_space = spaces.Discrete(3)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, n)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, n)
        self._np_random, self._np_random_seed = seeding.np_random()
        f64 = lambda: np.zeros(n)  # noqa: E731
        self.x, self.y, self.a, self.hx, self.hy = f64(), f64(), f64(), f64(), f64()
        self.d, self.pre_d, self.cos_angle, self.xt, self.yt = f64(), f64(), f64(), f64(), f64()
        self._scratch = (f64(), f64(), f64())
        self._reward = f64()
        self.steps = np.zeros(n, np.int64)
        self.episode = np.zeros(n, np.int64)
        self.variant = np.zeros(n, np.int64)  # each env's robot of an ensemble (drawn at its reset)
        self._obs = np.zeros((7, n), np.float32)
        if parallel is None:
            parallel = n >= PARALLEL_MIN_ENVS
        self._pool = ThreadPoolExecutor(1, "lcn-sim") if parallel and n >= 2 else None
        self._started = False
        start = self.config.params.start
        self._start_heading = dynamics.heading(start.a)
        self._plan = self.config.plan()

    # -- gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        targets = None
        if options and options.get("targets") is not None:
            targets = self._check_targets(options["targets"])
        everyone = np.arange(self.num_envs)
        self.episode[:] = 0 if (seed is not None or not self._started) else self.episode + 1
        self._obs[:, everyone] = self._reset_rows(everyone, targets, first=True)
        self._started = True
        return self._obs.T.copy(), {"targets": np.stack([self.xt, self.yt], axis=1)}

    def step(self, actions: Any):
        if not self._started:
            raise RuntimeError("step() called before reset()")
        actions = self._check_actions(actions)
        n = self.num_envs
        draws = self._plan.draws_per_step
        u = self._np_random.random((draws, n)) if draws else None
        self.pre_d, self.d = self.d, self.pre_d
        obs = np.empty((7, n), np.float32)
        reward = np.empty(n)
        outside, at_target = np.empty(n, np.bool_), np.empty(n, np.bool_)
        out = (obs, reward, outside, at_target)
        if self._pool is not None:
            half = n // 2
            other = self._pool.submit(self._step_slice, slice(half, n), actions, u, out)
            self._step_slice(slice(0, half), actions, u, out)
            other.result()
        else:
            self._step_slice(slice(0, n), actions, u, out)
        terminated = outside | at_target
        self.steps += 1
        truncated = self.steps >= self.max_episode_steps  # as gymnasium's TimeLimit: also when terminated
        success = at_target & ~outside
        codes = success.view(np.int8) * np.int8(dynamics.OUTCOME_TARGET)
        codes += outside.view(np.int8) * np.int8(dynamics.OUTCOME_BOUNDARY)
        codes += (truncated & ~terminated).view(np.int8) * np.int8(dynamics.OUTCOME_TRUNCATED)
        info: dict[str, Any] = {"is_success": success, "termination": codes, "steps": self.steps.copy()}
        done = terminated | truncated
        rows = np.flatnonzero(done)
        info["_final_obs"] = done
        info["final_obs"] = obs.T
        if rows.size:
            # the copy for the new observations overlaps with the reset arithmetic
            copy = self._pool.submit(obs.copy) if self._pool is not None else None
            self.episode[rows] += 1
            fresh = self._reset_rows(rows, None, first=False)
            obs = copy.result() if copy is not None else obs.copy()
            obs[:, rows] = fresh
        self._obs = obs
        return obs.T, reward, terminated, truncated, info

    def _step_slice(self, s: slice, actions: np.ndarray, u: np.ndarray | None, out: tuple) -> None:
        """Advance, measure and reward the envs in ``s``; elementwise, so slices run in parallel."""
        obs, reward, outside, at_target = out
        cfg = self.config
        scratch = tuple(buf[s] for buf in self._scratch)
        x, y, a, hx, hy = self.x[s], self.y[s], self.a[s], self.hx[s], self.hy[s]
        d, xt, yt = self.d[s], self.xt[s], self.yt[s]
        us = None if u is None else u[:, s]
        indices = actions[s] if self._plan.variants == 1 else 3 * self.variant[s] + actions[s]
        batch.advance_into(x, y, a, hx, hy, indices, us, self._plan, scratch)
        batch.measure_into(x, y, hx, hy, xt, yt, d, self.cos_angle[s], obs[1, s], scratch)
        batch.reward_into(
            x, y, d, self.pre_d[s], self.cos_angle[s], cfg, reward[s], outside[s], at_target[s], scratch
        )
        np.copyto(obs[0, s], d, casting="same_kind")
        np.copyto(obs[2, s], x, casting="same_kind")
        np.copyto(obs[3, s], y, casting="same_kind")
        batch.wrap_into(a, obs[4, s], scratch[0])
        np.copyto(obs[5, s], xt, casting="same_kind")
        np.copyto(obs[6, s], yt, casting="same_kind")

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One Figure-25 frame per env (at most 16), showing the current pose and target."""
        if self.render_mode != "rgb_array":
            return None
        from lcn_core.sim.render import render_frame

        shown = range(min(self.num_envs, 16))
        return tuple(
            render_frame(self.config.params, [(self.x[i], self.y[i], self.a[i])], (self.xt[i], self.yt[i]))
            for i in shown
        )

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    _STATE_ARRAYS = (
        "x",
        "y",
        "a",
        "hx",
        "hy",
        "d",
        "pre_d",
        "cos_angle",
        "xt",
        "yt",
        "steps",
        "episode",
        "variant",
        "_obs",
    )

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue exactly where this env is (for training checkpoints)."""
        state = {name: getattr(self, name).copy() for name in self._STATE_ARRAYS}
        state["rng"] = self._np_random.bit_generator.state
        state["started"] = self._started
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["x"].shape != (self.num_envs,):
            raise ConfigError("state", f"is for {state['x'].shape[0]} envs, this env has {self.num_envs}")
        for name in self._STATE_ARRAYS:
            if name == "variant" and name not in state:  # a checkpoint from before ensembles
                self.variant = np.zeros(self.num_envs, np.int64)
                continue
            setattr(self, name, state[name].copy())
        self._np_random.bit_generator.state = state["rng"]
        self._started = state["started"]

    # -- internals ---------------------------------------------------------------------------
    def _reset_rows(self, rows: np.ndarray, targets: np.ndarray | None, first: bool) -> np.ndarray:
        """Start new episodes for ``rows`` (target, start pose, the thesis pre-step, measure);
        returns their first observations as a (7, len(rows)) array."""
        cfg = self.config
        k = rows.size
        self._assign_targets(rows, targets, first)
        plan = self._plan
        if plan.variants > 1:
            self.variant[rows] = self._np_random.integers(plan.variants, size=k)
        start = cfg.params.start
        x, y, a = np.full(k, start.x), np.full(k, start.y), np.full(k, start.a)
        hx, hy = np.full(k, self._start_heading[0]), np.full(k, self._start_heading[1])
        if cfg.reset_mode == "thesis":  # the middle leg's draws; the side legs' slots are 0
            u = np.zeros((max(plan.draws_per_step, 1), k))
            if plan.middle_draws:
                middle = slice(plan.middle_offset, plan.middle_offset + plan.middle_draws)
                u[middle] = self._np_random.random((plan.middle_draws, k))
            scratch = (np.empty(k), np.empty(k), np.empty(k))
            forward = 3 * self.variant[rows] + 1
            batch.advance_into(x, y, a, hx, hy, forward, u, plan, scratch)
        xt, yt = self.xt[rows], self.yt[rows]
        d, c, angle = np.empty(k), np.empty(k), np.empty(k)
        batch.measure_into(x, y, hx, hy, xt, yt, d, c, angle, (np.empty(k), np.empty(k), np.empty(k)))
        self.x[rows], self.y[rows], self.a[rows], self.hx[rows], self.hy[rows] = x, y, a, hx, hy
        self.d[rows], self.cos_angle[rows] = d, c
        self.steps[rows] = 0
        wrapped = np.empty(k)
        batch.wrap_into(a, wrapped, np.empty(k))
        return np.stack((d, angle, x, y, wrapped, xt, yt))

    def _assign_targets(self, rows: np.ndarray, targets: np.ndarray | None, first: bool) -> None:
        schedule = self.config.schedule
        if targets is not None:
            self.xt[rows], self.yt[rows] = targets[rows, 0], targets[rows, 1]
        elif isinstance(schedule, FixedTarget):
            self.xt[rows], self.yt[rows] = schedule.target
        elif isinstance(schedule, TargetCycle):
            table = np.asarray(schedule.targets, dtype=np.float64)
            pick = (self.episode[rows] // schedule.every) % len(table)
            self.xt[rows], self.yt[rows] = table[pick, 0], table[pick, 1]
        else:
            assert isinstance(schedule, RandomTargets)
            fresh = rows if first else rows[self.episode[rows] % schedule.every == 0]
            if fresh.size:
                sampled = schedule.sample(self._np_random, fresh.size, self.config.params)
                self.xt[fresh], self.yt[fresh] = sampled[:, 0], sampled[:, 1]

    def _check_actions(self, actions: Any) -> np.ndarray:
        arr = np.asarray(actions)
        if arr.shape != (self.num_envs,):
            raise ConfigError("actions", f"must have shape ({self.num_envs},); got {arr.shape}")
        if arr.dtype.kind not in "iu":
            if arr.dtype.kind == "f" and np.all(np.isfinite(arr)) and np.all(arr == np.round(arr)):
                arr = arr.astype(np.int64)
            else:
                raise ConfigError("actions", f"{ACTION_ERROR}; got dtype {arr.dtype}")
        if arr.size and (arr.min() < 0 or arr.max() > 2):
            bad = arr[(arr < 0) | (arr > 2)][0]
            raise ConfigError("actions", f"{ACTION_ERROR}; got {bad!r}")
        return arr

    def _check_targets(self, targets: Any) -> np.ndarray:
        arr = np.asarray(targets, dtype=np.float64)
        if arr.shape == (2,):
            arr = np.broadcast_to(arr, (self.num_envs, 2))
        if arr.shape != (self.num_envs, 2):
            raise ConfigError(
                "options['targets']", f"must have shape ({self.num_envs}, 2) or (2,); got {arr.shape}"
            )
        return check_targets(arr, self.config.params, "options['targets']")
