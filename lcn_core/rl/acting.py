"""What a policy is to the code that runs it (the simulator's rollouts, evaluations, the rig's
closed loop), without torch: ``act(obs)``, and ``act_at(obs, step)`` for a policy that needs the
step index too."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


class Policy(Protocol):
    """``act(obs)`` for observations of shape (N, 7) returns int actions of shape (N,)."""

    def act(self, obs: np.ndarray) -> np.ndarray: ...


@runtime_checkable
class TimedPolicy(Protocol):
    """A policy whose action depends on the step index too (the oracle's, solved per step)."""

    def act_at(self, obs: np.ndarray, step: int) -> np.ndarray: ...


def choose(policy: Policy, obs: np.ndarray, step: int) -> np.ndarray:
    """The actions for ``obs`` at ``step``: the one place that knows some policies need the step."""
    return policy.act_at(obs, step) if isinstance(policy, TimedPolicy) else policy.act(obs)
