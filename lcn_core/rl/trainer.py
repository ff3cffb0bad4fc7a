"""The training loop: experience from the native vector env, DQN updates, callbacks, checkpoints.

Per vector step: act epsilon-greedily for all ``num_envs`` envs, step them, store the
transitions (with the true final observation of envs that ended, from ``info["final_obs"]``,
and ``terminated`` only for real ends, so time-limit truncations bootstrap), then learn. Each
finished episode becomes an :class:`EpisodeRecord` (Figure 27's columns and more) and is shown
to the callbacks and the stop criteria. With ``num_envs=1`` this is the classic one-env loop of
the thesis.

A checkpoint holds the agent (weights, target weights, optimiser, replay buffer, generators),
the environment's full state and the loop's own counters, so training N steps, saving, loading
and training M more gives the same weights as N + M at once (same seed, CPU).
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcn_core.errors import ConfigError, require_int
from lcn_core.rl.agent import DQNAgent
from lcn_core.rl.config import DQNConfig
from lcn_core.rl.networks import build_q_network
from lcn_core.rl.policies import QPolicy, save_policy
from lcn_core.rl.safe_load import load_trusted_structure
from lcn_core.rl.stop_criteria import StopCriteria
from lcn_core.sim.config import SwimmerConfig
from lcn_core.sim.vector_env import SwimmerVectorEnv

CHECKPOINT_FORMAT = "lcn-checkpoint"
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class EpisodeRecord:
    """One finished training episode."""

    index: int
    stage: int
    episode_return: float
    length: int
    success: bool
    termination: str
    average_return: float
    q0: float
    epsilon: float
    env_steps: int
    wall_time: float
    saved: bool = False
    loss: float | None = None  # the last gradient step's, None before learning starts

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)  # flat fields: a plain copy, much cheaper than asdict()


class Callback:
    """Hooks of the loop (SB3's idea); return True from a hook to stop training."""

    def on_start(self, trainer: Trainer) -> None:
        pass

    def on_step(self, trainer: Trainer) -> bool | None:
        return None

    def on_episode(self, trainer: Trainer, record: EpisodeRecord) -> bool | None:
        return None

    def on_end(self, trainer: Trainer, reason: str) -> None:
        pass


@dataclass
class TrainResult:
    reason: str
    episodes: int
    env_steps: int
    wall_time: float
    history: list[EpisodeRecord] = field(default_factory=list)


class Trainer:
    """Trains one :class:`DQNAgent` on one env configuration at a time (see the module doc)."""

    def __init__(
        self,
        config: DQNConfig,
        env_config: SwimmerConfig,
        seed: int = 0,
        max_episode_steps: int = 20,
        out_dir: str | Path | None = None,
        callbacks: list[Callback] | None = None,
        env_type: type = SwimmerVectorEnv,
    ) -> None:
        """``env_type``: the batch environment made for each configuration, by its
        ``for_config`` (the swimmer's; a mission's, ``lcn_core.missions.env``)."""
        self.env_type = env_type
        self.config = config
        self.seed = require_int("seed", seed, low=0, high=2**31 - 1)
        torch.set_num_threads(config.torch_threads)
        self.agent = DQNAgent(config, seed=seed)
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.callbacks = list(callbacks or [])
        self.history: list[EpisodeRecord] = []
        self.stage_index = 0
        self.wall_time = 0.0
        self._recent: deque[float] = deque(maxlen=5)
        self.saved_state: dict[str, torch.Tensor] | None = None
        self.saved_episode: int | None = None
        self.set_env(env_config, max_episode_steps, keep_replay=True)

    # -- environment -------------------------------------------------------------------------
    def set_env(
        self, env_config: SwimmerConfig, max_episode_steps: int = 20, keep_replay: bool = True
    ) -> None:
        """Continue with another env configuration (the next curriculum stage); the agent is
        kept, the replay buffer too unless ``keep_replay`` is False."""
        n = self.config.num_envs
        self.env_config = env_config
        self.max_episode_steps = max_episode_steps
        self.env = self.env_type.for_config(env_config, n, max_episode_steps)
        self.obs, _ = self.env.reset(seed=self.seed * 1000 + self.stage_index)
        self.episode_returns = np.zeros(n)
        self.episode_lengths = np.zeros(n, np.int64)
        self.episode_q0 = np.zeros(n)
        self.stage_env_steps = 0
        self.stage_episodes = 0
        if not keep_replay:
            self.agent.replay = type(self.agent.replay)(
                self.config.buffer_size, seed=self.seed + self.stage_index, width=self.agent.observation_width
            )

    # -- the loop ----------------------------------------------------------------------------
    def train(self, criteria: StopCriteria) -> TrainResult:
        """Run until a criterion fires; returns why, with this stage's episode records."""
        first_record = len(self.history)
        self._recent = deque(
            (r.episode_return for r in self.history[-criteria.average_window :]), criteria.average_window
        )
        for callback in self.callbacks:
            callback.on_start(self)
        started = time.perf_counter() - self.wall_time
        reason = ""
        while not reason:
            reason = self._budget_spent(criteria)
            if reason:
                break
            reason = self._vector_step(criteria)
            self.wall_time = time.perf_counter() - started
            if not reason and any(callback.on_step(self) for callback in self.callbacks):
                reason = "callback"
        for callback in self.callbacks:
            callback.on_end(self, reason)
        self.write_saved_policy()
        return TrainResult(
            reason, self.stage_episodes, self.stage_env_steps, self.wall_time, self.history[first_record:]
        )

    def _budget_spent(self, criteria: StopCriteria) -> str:
        if criteria.max_env_steps is not None and self.stage_env_steps >= criteria.max_env_steps:
            return "max_env_steps"
        if criteria.max_episodes is not None and self.stage_episodes >= criteria.max_episodes:
            return "max_episodes"
        if criteria.max_wall_time is not None and self.wall_time >= criteria.max_wall_time:
            return "max_wall_time"
        return ""

    def _vector_step(self, criteria: StopCriteria) -> str:
        agent, cfg, n = self.agent, self.config, self.config.num_envs
        actions, values = agent.act(self.obs, explore=True)
        starting = self.episode_lengths == 0
        self.episode_q0[starting] = values[starting]
        epsilon = agent.epsilon
        next_obs, rewards, terminated, truncated, info = self.env.step(actions)
        agent.replay.add(self.obs, actions, rewards, info["final_obs"], terminated)
        agent.advance_schedules(n)
        self.stage_env_steps += n
        self.episode_returns += rewards
        self.episode_lengths += 1
        vector_steps = self.stage_env_steps // n
        if (
            len(agent.replay) >= max(cfg.learning_starts, cfg.batch_size)
            and vector_steps % cfg.train_every == 0
        ):
            for _ in range(cfg.gradient_steps):
                agent.update()
        self.obs = next_obs
        reason = ""
        for i in np.flatnonzero(terminated | truncated):
            record = self._finish_episode(int(i), info, epsilon, criteria)
            goal = criteria.stop_average_return
            window_full = len(self._recent) == criteria.average_window
            if goal is not None and window_full and record.average_return >= goal:
                reason = reason or "average_return"
            if any(callback.on_episode(self, record) for callback in self.callbacks):
                reason = reason or "callback"
        return reason

    def _finish_episode(self, i: int, info: dict, epsilon: float, criteria: StopCriteria) -> EpisodeRecord:
        episode_return = float(self.episode_returns[i])
        self._recent.append(episode_return)
        threshold = criteria.save_return_threshold
        saved = threshold is not None and episode_return >= threshold
        if saved:
            # kept in memory (an episode can qualify every few steps); written at the end of
            # train() and with every checkpoint
            self.saved_state = {k: v.clone() for k, v in self.agent.q.state_dict().items()}
            self.saved_episode = len(self.history)
        code = int(info["termination"][i])
        record = EpisodeRecord(
            index=len(self.history),
            stage=self.env_config.stage,
            episode_return=episode_return,
            length=int(self.episode_lengths[i]),
            success=code == self.env.success_code,
            termination=self.env.outcome_names.get(code, "truncated"),
            average_return=float(np.mean(self._recent)),
            q0=float(self.episode_q0[i]),
            epsilon=epsilon,
            env_steps=self.agent.env_steps,
            wall_time=self.wall_time,
            saved=saved,
            loss=self.agent.last_loss if math.isfinite(self.agent.last_loss) else None,
        )
        self.history.append(record)
        self.stage_episodes += 1
        self.episode_returns[i] = 0.0
        self.episode_lengths[i] = 0
        return record

    # -- outputs -----------------------------------------------------------------------------
    def policy(self) -> QPolicy:
        """The current greedy policy (a copy, unaffected by further training)."""
        from copy import deepcopy

        return QPolicy(deepcopy(self.agent.q), self.config.network)

    def save_policy(self, path: str | Path, meta: dict[str, Any] | None = None) -> Path:
        info = {
            "env_steps": self.agent.env_steps,
            "episodes": len(self.history),
            "stage": self.env_config.stage,
            "seed": self.seed,
            **(meta or {}),
        }
        return save_policy(QPolicy(self.agent.q, self.config.network), path, info)

    def write_saved_policy(self) -> Path | None:
        """Write the latest snapshot that met the save criterion to ``policy_saved.pt``."""
        if self.out_dir is None or self.saved_state is None:
            return None
        network = build_q_network(self.config.network)
        network.load_state_dict(self.saved_state)
        meta = {"saved_at_episode": self.saved_episode, "seed": self.seed}
        return save_policy(QPolicy(network, self.config.network), self.out_dir / "policy_saved.pt", meta)

    def save_checkpoint(self, path: str | Path) -> Path:
        self.write_saved_policy()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        state = {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "config": self.config.to_dict(),
            "env_config": self.env_config,
            "max_episode_steps": self.max_episode_steps,
            "seed": self.seed,
            "agent": self.agent.state_dict(),
            "env": self.env.state_dict(),
            "loop": {
                "obs": self.obs.copy(),
                "episode_returns": self.episode_returns.copy(),
                "episode_lengths": self.episode_lengths.copy(),
                "episode_q0": self.episode_q0.copy(),
                "stage_env_steps": self.stage_env_steps,
                "stage_episodes": self.stage_episodes,
                "stage_index": self.stage_index,
                "wall_time": self.wall_time,
                "history": [r.to_dict() for r in self.history],
            },
        }
        tmp = path.with_suffix(path.suffix + ".tmp")
        torch.save(state, tmp)
        tmp.replace(path)
        return path

    @classmethod
    def from_checkpoint(
        cls, path: str | Path, out_dir: str | Path | None = None, callbacks: list[Callback] | None = None
    ) -> Trainer:
        state = load_checkpoint(path)
        trainer = cls(
            DQNConfig.from_dict(state["config"]),
            state["env_config"],
            seed=state["seed"],
            max_episode_steps=state["max_episode_steps"],
            out_dir=out_dir,
            callbacks=callbacks,
        )
        trainer.agent.load_state_dict(state["agent"])
        trainer.env.load_state_dict(state["env"])
        loop = state["loop"]
        trainer.obs = loop["obs"].copy()
        trainer.episode_returns = loop["episode_returns"].copy()
        trainer.episode_lengths = loop["episode_lengths"].copy()
        trainer.episode_q0 = loop["episode_q0"].copy()
        trainer.stage_env_steps = loop["stage_env_steps"]
        trainer.stage_episodes = loop["stage_episodes"]
        trainer.stage_index = loop["stage_index"]
        trainer.wall_time = loop["wall_time"]
        trainer.history = [EpisodeRecord(**r) for r in loop["history"]]
        return trainer


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a training checkpoint; anything else raises a ConfigError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError("checkpoint", f"no such file: {path}")
    try:
        state = load_trusted_structure(path)
    except Exception as error:  # any unreadable file is the same user error
        raise ConfigError("checkpoint", f"{path} is not a checkpoint ({type(error).__name__})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise ConfigError("checkpoint", f"{path} is not an lcn-lab training checkpoint")
    return state
