"""A preallocated replay buffer with uniform sampling."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from lcn_core.errors import require_int


class ReplayBuffer:
    """Fixed-capacity ring of ``(obs, action, reward, next_obs, terminated)`` transitions.

    Arrays are allocated once; adding a vector step writes ``N`` rows (wrapping around), and a
    sample is one fancy-index per array. Its own generator makes sampling reproducible and part
    of a checkpoint.
    """

    def __init__(self, capacity: int, seed: int | None = None, width: int = 7) -> None:
        """``width``: the observation's components (the swimmer's 7; a mission's more)."""
        self.capacity = require_int("buffer_size", capacity, low=1)
        self.obs = np.zeros((capacity, width), np.float32)
        self.next_obs = np.zeros((capacity, width), np.float32)
        self.actions = np.zeros(capacity, np.int64)
        self.rewards = np.zeros(capacity, np.float32)
        self.terminated = np.zeros(capacity, np.float32)
        self.position = 0
        self.size = 0
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return self.size

    def add(
        self,
        obs: np.ndarray,
        actions: np.ndarray,
        rewards: np.ndarray,
        next_obs: np.ndarray,
        terminated: np.ndarray,
    ) -> None:
        n = len(actions)
        rows = (self.position + np.arange(n)) % self.capacity
        self.obs[rows] = obs
        self.next_obs[rows] = next_obs
        self.actions[rows] = actions
        self.rewards[rows] = rewards
        self.terminated[rows] = terminated
        self.position = int((self.position + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int) -> tuple[torch.Tensor, ...]:
        idx = self.rng.integers(0, self.size, batch_size)
        return (
            torch.from_numpy(self.obs[idx]),
            torch.from_numpy(self.actions[idx]),
            torch.from_numpy(self.rewards[idx]),
            torch.from_numpy(self.next_obs[idx]),
            torch.from_numpy(self.terminated[idx]),
        )

    def state_dict(self) -> dict[str, Any]:
        n = self.size
        return {
            "capacity": self.capacity,
            "position": self.position,
            "size": n,
            "obs": self.obs[:n].copy(),
            "next_obs": self.next_obs[:n].copy(),
            "actions": self.actions[:n].copy(),
            "rewards": self.rewards[:n].copy(),
            "terminated": self.terminated[:n].copy(),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state["capacity"] != self.capacity:
            self.__init__(state["capacity"])
        n = state["size"]
        for name in ("obs", "next_obs", "actions", "rewards", "terminated"):
            getattr(self, name)[:n] = state[name]
        self.position, self.size = state["position"], n
        self.rng.bit_generator.state = state["rng"]
