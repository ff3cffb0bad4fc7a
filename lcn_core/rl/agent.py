"""The DQN agent: online and target Q-networks, Adam, epsilon-greedy, one-step TD updates."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from lcn_core.rl.config import DQNConfig
from lcn_core.rl.networks import build_q_network, observation_bounds
from lcn_core.rl.replay import ReplayBuffer


class DQNAgent:
    """Acts epsilon-greedily and learns from uniform replay (CleanRL's loop, split in methods).

    ``act`` returns actions and the greedy action values, so the trainer gets Q0 (the max
    action value at an episode's first observation, Figure 27) without a second forward pass.
    """

    def __init__(self, config: DQNConfig, seed: int = 0) -> None:
        self.config = config
        torch.manual_seed(seed)
        self.q = build_q_network(config.network)
        self.target = build_q_network(config.network)
        self.target.load_state_dict(self.q.state_dict())
        self.target.requires_grad_(False)
        self._params = list(self.q.parameters())
        self._target_params = list(self.target.parameters())
        self.optimizer = torch.optim.Adam(self._params, lr=config.lr, fused=True)
        self.replay = ReplayBuffer(config.buffer_size, seed=seed + 1, width=self.observation_width)
        self.rng = np.random.default_rng(seed + 2)
        self.epsilon = config.epsilon_start
        self.env_steps = 0
        self.gradient_steps = 0
        self.last_loss = float("nan")

    @property
    def observation_width(self) -> int:
        return len(observation_bounds(self.config.network)[0])

    # -- acting ------------------------------------------------------------------------------
    @torch.no_grad()
    def greedy(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Greedy actions and their values for a batch of observations."""
        q = self.q(torch.as_tensor(np.ascontiguousarray(obs), dtype=torch.float32))
        best, actions = q.max(dim=1)
        return actions.numpy(), best.numpy()

    def act(self, obs: np.ndarray, explore: bool = True) -> tuple[np.ndarray, np.ndarray]:
        actions, values = self.greedy(obs)
        if explore:
            n = len(actions)
            random = self.rng.random(n) < self.epsilon
            actions = np.where(random, self.rng.integers(0, 3, n), actions)
        return actions, values

    def advance_schedules(self, env_steps: int) -> None:
        """Account for ``env_steps`` more env steps in the exploration and learning-rate schedules."""
        cfg = self.config
        self.env_steps += env_steps
        if cfg.lr_end is not None:
            fraction = min(self.env_steps / cfg.lr_decay_steps, 1.0)
            for group in self.optimizer.param_groups:
                group["lr"] = cfg.lr + fraction * (cfg.lr_end - cfg.lr)
        if cfg.epsilon_schedule == "multiplicative":
            self.epsilon = max(self.epsilon * (1.0 - cfg.epsilon_decay) ** env_steps, cfg.epsilon_min)
        else:
            fraction = min(self.env_steps / cfg.epsilon_steps, 1.0)
            self.epsilon = cfg.epsilon_start + fraction * (cfg.epsilon_min - cfg.epsilon_start)

    # -- learning ----------------------------------------------------------------------------
    def update(self) -> float:
        """One gradient step on a uniform mini-batch; returns the loss."""
        cfg = self.config
        obs, actions, rewards, next_obs, terminated = self.replay.sample(cfg.batch_size)
        with torch.no_grad():
            next_target = self.target(next_obs)
        if cfg.double_dqn:
            # one forward pass over both halves; the next-state half only picks actions
            both = self.q(torch.cat((obs, next_obs)))
            q_obs, q_next = both[: len(obs)], both[len(obs) :].detach()
            next_value = next_target.gather(1, q_next.argmax(dim=1, keepdim=True)).squeeze(1)
        else:
            q_obs = self.q(obs)
            next_value = next_target.max(dim=1).values
        target = rewards + cfg.gamma * (1.0 - terminated) * next_value
        predicted = q_obs.gather(1, actions.unsqueeze(1)).squeeze(1)
        if cfg.loss == "huber":
            loss = nn.functional.smooth_l1_loss(predicted, target)
        else:
            loss = nn.functional.mse_loss(predicted, target)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.grad_clip is not None:
            if cfg.grad_clip_mode == "global":
                nn.utils.clip_grad_norm_(self._params, cfg.grad_clip, foreach=True)
            else:
                # each tensor's gradient scaled to an L2 norm of at most grad_clip, in three calls
                grads = [p.grad for p in self._params]
                norms = torch._foreach_norm(grads)
                scales = [torch.clamp(cfg.grad_clip / (norm + 1e-6), max=1.0) for norm in norms]
                torch._foreach_mul_(grads, scales)
        self.optimizer.step()
        self.gradient_steps += 1
        self._update_target()
        self.last_loss = loss.item()
        return self.last_loss

    @torch.no_grad()
    def _update_target(self) -> None:
        cfg = self.config
        if self.gradient_steps % cfg.target_every:
            return
        if cfg.target_update == "periodic":
            torch._foreach_copy_(self._target_params, self._params)
        else:
            torch._foreach_lerp_(self._target_params, self._params, cfg.tau)

    # -- persistence -------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "q": self.q.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "replay": self.replay.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "epsilon": self.epsilon,
            "env_steps": self.env_steps,
            "gradient_steps": self.gradient_steps,
        }

    def load_state_dict(self, state: dict[str, Any], replay: bool = True) -> None:
        self.q.load_state_dict(state["q"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        if replay:
            self.replay.load_state_dict(state["replay"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.epsilon = state["epsilon"]
        self.env_steps = state["env_steps"]
        self.gradient_steps = state["gradient_steps"]
