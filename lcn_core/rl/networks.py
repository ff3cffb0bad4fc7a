"""Q-networks: the thesis's Q(s, a) critic (Table 8) and a one-output-per-action MLP.

Both map a batch of observations ``(B, 7)`` (the swimmer's; a spec's ``inputs`` name a wider
one, a mission's) to action values ``(B, 3)``, so the agent, the
policies and the evaluation treat them alike. An optional fixed input scaling built from the
observation's known bounds maps every component to about [-1, 1]; it is a buffer of
the module, so a saved policy carries it.
"""

from __future__ import annotations

import torch
from torch import nn

from lcn_core.rl.network_spec import NetworkSpec
from lcn_core.sim.params import DEFAULT_PARAMS


def observation_bounds(spec: NetworkSpec) -> tuple[list[float], list[float]]:
    """The spec's observation bounds: its ``inputs``, else the swimmer's seven."""
    if spec.inputs is None:
        return DEFAULT_PARAMS.observation_bounds()
    return [lo for lo, _ in spec.inputs], [hi for _, hi in spec.inputs]


class ObservationScaling(nn.Module):
    """``(obs - centre) / half_range`` from the observation's bounds (or identity)."""

    def __init__(self, enabled: bool, bounds: tuple[list[float], list[float]]) -> None:
        super().__init__()
        low_t, high_t = torch.tensor(bounds[0]), torch.tensor(bounds[1])
        width = len(low_t)
        centre = (high_t + low_t) / 2 if enabled else torch.zeros(width)
        half = (high_t - low_t) / 2 if enabled else torch.ones(width)
        self.register_buffer("centre", centre)
        self.register_buffer("inv_half", 1.0 / half)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.centre) * self.inv_half


class ThesisCritic(nn.Module):
    """Table 8: observation path 7 -> FC12 -> ReLU -> FC12; the scalar action k (1, 2 or 3, the
    thesis's numbering) -> FC12; the two added -> ReLU -> FC1.

    It scores one (state, action) pair at a time, so :meth:`forward` evaluates the three actions
    and stacks them. Weights start Glorot-uniform with zero biases, MATLAB's defaults.
    """

    def __init__(
        self, normalize_obs: bool = False, bounds: tuple[list[float], list[float]] | None = None
    ) -> None:
        super().__init__()
        bounds = bounds or DEFAULT_PARAMS.observation_bounds()
        self.scaling = ObservationScaling(normalize_obs, bounds)
        self.state_fc1 = nn.Linear(len(bounds[0]), 12)
        self.state_fc2 = nn.Linear(12, 12)
        self.action_fc1 = nn.Linear(1, 12)
        self.output = nn.Linear(12, 1)
        self.register_buffer("action_inputs", torch.tensor([[1.0], [2.0], [3.0]]))
        for layer in (self.state_fc1, self.state_fc2, self.action_fc1, self.output):
            nn.init.xavier_uniform_(layer.weight)
            nn.init.zeros_(layer.bias)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        state = self.state_fc2(torch.relu(self.state_fc1(self.scaling(obs))))  # (B, 12)
        action = self.action_fc1(self.action_inputs)  # (3, 12)
        joint = torch.relu(state.unsqueeze(1) + action.unsqueeze(0))  # (B, 3, 12)
        return self.output(joint).squeeze(-1)  # (B, 3)


class MLPQNetwork(nn.Module):
    """Observation -> hidden ReLU layers -> one value per action."""

    def __init__(
        self,
        hidden: tuple[int, ...] = (64, 64),
        normalize_obs: bool = True,
        bounds: tuple[list[float], list[float]] | None = None,
    ) -> None:
        super().__init__()
        bounds = bounds or DEFAULT_PARAMS.observation_bounds()
        self.scaling = ObservationScaling(normalize_obs, bounds)
        layers: list[nn.Module] = []
        width = len(bounds[0])
        for size in hidden:
            layers += [nn.Linear(width, size), nn.ReLU()]
            width = size
        layers.append(nn.Linear(width, 3))
        self.body = nn.Sequential(*layers)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.body(self.scaling(obs))


def build_q_network(spec: NetworkSpec) -> nn.Module:
    bounds = observation_bounds(spec)
    if spec.kind == "thesis":
        return ThesisCritic(spec.normalize_obs, bounds)
    return MLPQNetwork(tuple(spec.hidden), spec.normalize_obs, bounds)
