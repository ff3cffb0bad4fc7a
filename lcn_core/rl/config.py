"""The DQN hyper-parameters as one typed, validated object, and the named presets.

=================  ==========================================  ================================
preset             what it is                                  source
=================  ==========================================  ================================
``"thesis"``       Table 9 and Program 3 exactly: the Q(s, a)  lr 0.01, gradient threshold 1,
                   critic on raw observations, one env         gamma 0.9, buffer 10,000, batch
                                                               32, target copy every 4 steps,
                                                               epsilon x(1 - 0.005) to 0.01
``"fast"``         our tuned default (the dashboard's first    see :data:`PRESETS`; tuned on
                   choice): an MLP on scaled observations,     stage 4 with random targets
                   32 parallel envs, Double DQN, Huber loss
``"thorough"``     ``"fast"`` with four gradient steps per     measured on identified robots
                   vector step instead of two: for a robot     (docs/identification.md)
                   identified from its fires
=================  ==========================================  ================================

Why each preset is what it is, with the measurements that chose it: docs/training.md.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from lcn_core.errors import ConfigError, require_choice, require_int, require_range
from lcn_core.rl.network_spec import NetworkSpec

EPSILON_SCHEDULES = ("multiplicative", "linear")
TARGET_UPDATES = ("periodic", "soft")
LOSSES = ("mse", "huber")
GRAD_CLIP_MODES = ("per-parameter", "global")


@dataclass(frozen=True)
class DQNConfig:
    """Everything the DQN agent and its experience collection need.

    Step counts are environment steps (a vector step of ``num_envs`` envs counts ``num_envs``),
    except ``target_every`` which counts gradient steps (with one gradient step per env step, as
    in the thesis, the two agree).

    ``epsilon_schedule="multiplicative"`` is the thesis's rule, applied once per env step:
    ``epsilon <- max(epsilon * (1 - epsilon_decay), epsilon_min)``; ``"linear"`` goes from
    ``epsilon_start`` to ``epsilon_min`` over ``epsilon_steps`` env steps.
    With ``lr_end`` set, the learning rate falls linearly from ``lr`` to ``lr_end`` over
    ``lr_decay_steps`` env steps (a converging network makes the final greedy policy precise).
    ``grad_clip_mode="per-parameter"`` clips each parameter tensor's gradient L2 norm (MATLAB's
    ``GradientThresholdMethod="l2norm"``); ``"global"`` clips the norm over all of them.
    """

    network: NetworkSpec = field(default_factory=NetworkSpec)
    lr: float = 1e-3
    lr_end: float | None = None
    lr_decay_steps: int = 100_000
    gamma: float = 0.99
    buffer_size: int = 100_000
    batch_size: int = 256
    learning_starts: int = 1_000
    num_envs: int = 32
    train_every: int = 1
    gradient_steps: int = 1
    target_update: str = "soft"
    target_every: int = 1
    tau: float = 0.01
    epsilon_schedule: str = "linear"
    epsilon_start: float = 1.0
    epsilon_min: float = 0.02
    epsilon_decay: float = 0.005
    epsilon_steps: int = 50_000
    loss: str = "huber"
    grad_clip: float | None = 10.0
    grad_clip_mode: str = "global"
    double_dqn: bool = True
    torch_threads: int = 1

    def __post_init__(self) -> None:
        require_range("lr", self.lr, 0.0, 1.0, low_open=True)
        if self.lr_end is not None:
            require_range("lr_end", self.lr_end, 0.0, self.lr)
        require_int("lr_decay_steps", self.lr_decay_steps, low=1)
        require_range("gamma", self.gamma, 0.0, 1.0)
        require_int("buffer_size", self.buffer_size, low=1)
        require_int("batch_size", self.batch_size, low=1)
        require_int("learning_starts", self.learning_starts, low=0)
        require_int("num_envs", self.num_envs, low=1, high=1_000_000)
        require_int("train_every", self.train_every, low=1)
        require_int("gradient_steps", self.gradient_steps, low=1)
        require_choice("target_update", self.target_update, TARGET_UPDATES)
        require_int("target_every", self.target_every, low=1)
        require_range("tau", self.tau, 0.0, 1.0, low_open=True)
        require_choice("epsilon_schedule", self.epsilon_schedule, EPSILON_SCHEDULES)
        require_range("epsilon_start", self.epsilon_start, 0.0, 1.0)
        require_range("epsilon_min", self.epsilon_min, 0.0, 1.0)
        require_range("epsilon_decay", self.epsilon_decay, 0.0, 1.0, high_open=True)
        require_int("epsilon_steps", self.epsilon_steps, low=1)
        require_choice("loss", self.loss, LOSSES)
        if self.grad_clip is not None:
            require_range("grad_clip", self.grad_clip, 0.0, None, low_open=True)
        require_choice("grad_clip_mode", self.grad_clip_mode, GRAD_CLIP_MODES)
        require_int("torch_threads", self.torch_threads, low=1, high=256)
        if not isinstance(self.network, NetworkSpec):
            raise ConfigError("network", f"must be a NetworkSpec; got {self.network!r}")

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "network": self.network.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DQNConfig:
        data = dict(data)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(unknown[0], f"is not a DQN setting; known: {', '.join(sorted(known))}")
        network = data.pop("network", {})
        if isinstance(network, dict):
            network = NetworkSpec.from_dict(network)
        return cls(network=network, **data)


PRESETS: dict[str, DQNConfig] = {
    "thesis": DQNConfig(
        network=NetworkSpec(kind="thesis", hidden=(12,), normalize_obs=False),
        lr=0.01,
        gamma=0.9,
        buffer_size=10_000,
        batch_size=32,
        learning_starts=32,
        num_envs=1,
        train_every=1,
        gradient_steps=1,
        target_update="periodic",
        target_every=4,
        epsilon_schedule="multiplicative",
        epsilon_start=1.0,
        epsilon_min=0.01,
        epsilon_decay=0.005,
        loss="mse",
        grad_clip=1.0,
        grad_clip_mode="per-parameter",
        double_dqn=False,
    ),
    "fast": DQNConfig(
        network=NetworkSpec(kind="mlp", hidden=(64, 64), normalize_obs=True),
        lr=1e-3,
        lr_end=0.0,
        lr_decay_steps=200_000,
        gamma=0.95,  # the "potential" reward's potential_gamma
        buffer_size=200_000,
        batch_size=256,
        learning_starts=1_000,
        num_envs=32,
        train_every=1,
        gradient_steps=2,
        target_update="periodic",
        target_every=100,
        epsilon_schedule="linear",
        epsilon_start=1.0,
        epsilon_min=0.05,
        epsilon_steps=40_000,
        loss="huber",
        grad_clip=None,
        double_dqn=True,
    ),
}

PRESETS["thorough"] = replace(PRESETS["fast"], gradient_steps=4)

DEFAULT_PRESET = "fast"

PRESET_REWARDS: dict[str, str] = {"thesis": "thesis-code", "fast": "potential", "thorough": "potential"}
"""The reward each preset was made for: what a single-stage run of it learns from by default."""


def resolve_preset(name: str) -> DQNConfig:
    return PRESETS[require_choice("preset", name, PRESETS)]


def preset_reward(name: str) -> str:
    """The reward preset that goes with DQN preset ``name``."""
    return PRESET_REWARDS[require_choice("preset", name, PRESETS)]
