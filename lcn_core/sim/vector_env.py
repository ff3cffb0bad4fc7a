"""The native batch swimmer: N environments stepped by one compiled loop (:mod:`lcn_core.sim.batch`).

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

Random numbers come from one generator: each step draws a ``(draws, N)`` block (on two threads,
each its columns, the same numbers: :mod:`lcn_core.sim.uniform_block`), each reset its target,
its robot (an ensemble's) and pre-step uniforms for the envs being reset, in env order. With
``num_envs=1`` the stream is exactly the single environment's, which the tests use to hold the
two implementations to identical trajectories.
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
from lcn_core.sim import dynamics
from lcn_core.sim.config import SwimmerConfig, make_config
from lcn_core.sim.env import ACTION_ERROR, observation_space
from lcn_core.sim.targets import check_targets
from lcn_core.sim.uniform_block import UniformBlock


def _kernels():
    """The compiled step (:mod:`lcn_core.sim.batch`), imported when a batch env is made: numba
    takes 0.3 s to import and 0.2 s to load the cached kernels, which a process that never steps
    a batch (the dashboard's server, most of the CLI) should not pay."""
    from lcn_core.sim import batch

    return batch


PARALLEL_MIN_ENVS = 8192
"""From this many envs a step runs its two halves on two threads (the kernels release the GIL)."""


class SwimmerVectorEnv(gym.vector.VectorEnv):
    """``num_envs`` independent swimmers with same-step autoreset (see the module docstring)."""

    metadata: ClassVar[dict[str, Any]] = {
        "render_modes": ["rgb_array"],
        "render_fps": 5,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }
    success_code = dynamics.OUTCOME_TARGET  # the trainer's records read an episode's end by these
    outcome_names = dynamics.OUTCOME_NAMES

    @classmethod
    def for_config(cls, config: SwimmerConfig, num_envs: int, max_episode_steps: int) -> SwimmerVectorEnv:
        """What the trainer makes for one configuration (``Trainer(env_type=...)``)."""
        return cls(num_envs=num_envs, max_episode_steps=max_episode_steps, config=config)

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
        self.d, self.cos_angle, self.xt, self.yt = f64(), f64(), f64(), f64()
        self.steps = np.zeros(n, np.int64)
        self.episode = np.zeros(n, np.int64)
        self.variant = np.zeros(n, np.int64)  # each env's robot of an ensemble (drawn at its reset)
        self._obs = np.zeros((7, n), np.float32)
        if parallel is None:
            parallel = n >= PARALLEL_MIN_ENVS
        self._pool = ThreadPoolExecutor(1, "lcn-sim") if parallel and n >= 2 else None
        self._started = False
        start = self.config.params.start
        self._start_pose = np.array([start.x, start.y, start.a, *dynamics.heading(start.a)])
        self._plan = self.config.plan()
        self._batch = batch = _kernels()
        self._tables = batch.plan_arrays(self._plan)
        self._state = tuple(getattr(self, name) for name in batch.STATE)  # for the kernels
        self._sign, self._scratch = f64(), f64()
        self._constants = batch.step_constants(self.config)
        self._no_draws = np.zeros((0, n))

    # -- gymnasium API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        targets = None
        if options and options.get("targets") is not None:
            targets = self._check_targets(options["targets"])
        everyone = np.arange(self.num_envs)
        self.episode[:] = 0 if (seed is not None or not self._started) else self.episode + 1
        self._start(everyone, self._draw_starts(everyone, targets, first=True), self._obs)
        self._started = True
        return self._obs.T.copy(), {"targets": np.stack([self.xt, self.yt], axis=1)}

    def step(self, actions: Any):
        if not self._started:
            raise RuntimeError("step() called before reset()")
        actions = self._check_actions(actions)
        n = self.num_envs
        draws = self._plan.draws_per_step
        block = None
        if not draws:
            u = self._no_draws
        elif self._pool is not None and UniformBlock.supported(self._np_random):
            # each half draws its own columns (the same numbers)
            u, block = np.empty((draws, n)), UniformBlock(self._np_random, draws, n)
        else:
            u = self._np_random.random((draws, n))
        index = actions.astype(np.int64, copy=False)  # one compiled kernel for every int type
        if self._plan.variants > 1:
            index = 3 * self.variant + index
        obs = np.empty((7, n), np.float32)
        reward, codes, ends = np.empty(n), np.empty(n, np.int8), np.empty((2, n), np.bool_)
        sign, scratch = self._sign, self._scratch
        args = (index, u, self._tables, self._constants, self._state, self.steps, self.max_episode_steps)
        outputs = (obs, sign, reward, codes, ends)

        def step_envs(lo: int, hi: int) -> None:
            if block is not None:
                block.fill(u, lo, hi)
            self._batch.step_envs(lo, hi, *args, *outputs)
            self._batch.finish_angles(self.cos_angle[lo:hi], sign[lo:hi], obs[1, lo:hi], scratch[lo:hi])

        self._in_halves(step_envs, n)
        terminated, truncated = ends[0], ends[1]
        info: dict[str, Any] = {
            "is_success": codes == dynamics.OUTCOME_TARGET,
            "termination": codes,
            "steps": self.steps.copy(),
        }
        done = terminated | truncated
        info["_final_obs"] = done
        info["final_obs"] = obs.T
        rows = np.flatnonzero(done)
        if rows.size:  # the ended envs' final observations stay in info; a copy gets their first
            self.episode[rows] += 1
            starts = self._draw_starts(rows, None, first=False)
            final, obs = obs, np.empty_like(obs)
            self._start(rows, starts, obs, copy_from=final)
        self._obs = obs
        return obs.T, reward, terminated, truncated, info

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
        self._state = tuple(getattr(self, name) for name in self._batch.STATE)
        self._np_random.bit_generator.state = state["rng"]
        self._started = state["started"]

    # -- internals ---------------------------------------------------------------------------
    def _in_halves(self, work: Any, count: int) -> None:
        """``work(lo, hi)`` over ``0:count``, its two halves on two threads where this env runs
        in parallel (the kernels and numpy release the GIL; the halves touch disjoint envs)."""
        if self._pool is None or count < 2:
            work(0, count)
            return
        other = self._pool.submit(work, count // 2, count)
        work(0, count // 2)
        other.result()

    def _draw_starts(self, rows: np.ndarray, targets: np.ndarray | None, first: bool) -> tuple:
        """The random part of new episodes for ``rows``, in the stream's order: their targets,
        their robots (an ensemble's), the thesis pre-step's uniforms; for :meth:`_start`."""
        k = rows.size
        self._assign_targets(rows, targets, first)
        plan = self._plan
        if plan.variants > 1:
            self.variant[rows] = self._np_random.integers(plan.variants, size=k)
        u = np.zeros((max(plan.draws_per_step, 1), k))  # the middle leg's draws; the side legs' slots are 0
        if self.config.reset_mode == "thesis" and plan.middle_draws:
            middle = slice(plan.middle_offset, plan.middle_offset + plan.middle_draws)
            u[middle] = self._np_random.random((plan.middle_draws, k))
        return 3 * self.variant[rows] + 1, u

    def _start(
        self, rows: np.ndarray, starts: tuple, obs: np.ndarray, copy_from: np.ndarray | None = None
    ) -> None:
        """Start the episodes of ``rows`` (sorted; start pose, the thesis pre-step, measure) and
        write their first observations into their columns of ``obs`` (7, n); with ``copy_from``,
        ``obs`` is first that array's copy (each half copies the envs up to its rows' end)."""
        forward, u = starts
        pre_step = self.config.reset_mode == "thesis"
        args = (rows, forward, u, pre_step, self._tables, self._start_pose, self._state, self.steps, obs)
        k, n = rows.size, self.num_envs

        def start(lo: int, hi: int) -> None:
            if copy_from is not None:
                first = 0 if lo == 0 else int(rows[lo])
                last = n if hi == k else int(rows[hi])
                obs[:, first:last] = copy_from[:, first:last]
            self._batch.start_envs(lo, hi, *args)

        self._in_halves(start, k)

    def _assign_targets(self, rows: np.ndarray, targets: np.ndarray | None, first: bool) -> None:
        schedule = self.config.schedule
        if targets is not None:
            self.xt[rows], self.yt[rows] = targets[rows, 0], targets[rows, 1]
        else:
            current = (
                np.full((rows.size, 2), np.nan) if first else np.column_stack((self.xt[rows], self.yt[rows]))
            )
            chosen = schedule.next_targets(self.episode[rows], current, self._np_random, self.config.params)
            self.xt[rows], self.yt[rows] = chosen[:, 0], chosen[:, 1]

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
