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

from dataclasses import asdict, field, replace
from typing import Annotated, Any, ClassVar, Literal

from pydantic import Field

from lcn_core.errors import ConfigError, require_choice
from lcn_core.rl.network_spec import NetworkSpec
from lcn_core.settings import Limits, Whole, settings

EPSILON_SCHEDULES = ("multiplicative", "linear")
TARGET_UPDATES = ("periodic", "soft")
LOSSES = ("mse", "huber")
GRAD_CLIP_MODES = ("per-parameter", "global")

Probability = Annotated[float, Limits(0.0, 1.0)]
Count = Annotated[Whole, Limits(1)]  # unbounded above, as a buffer too big for memory fails in the worker


@settings
class DQNConfig:
    """Everything the DQN agent and its experience collection need; each field's limits and help
    are the schema's, the panel's and the CLI's (lcn_core/settings.py).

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

    setting_kind: ClassVar[str] = "a DQN setting"
    network: Annotated[NetworkSpec, Field(description="The Q-network.")] = field(default_factory=NetworkSpec)
    lr: Annotated[float, Limits(0.0, 1.0, low_open=True), Field(description="Learning rate.")] = 1e-3
    lr_end: Annotated[
        float | None,
        Limits(0.0, 1.0),
        Field(description="Falls linearly to this learning rate (at most lr); none: constant."),
    ] = None
    lr_decay_steps: Annotated[Count, Field(description="Env steps over which lr falls to lr_end.")] = 100_000
    gamma: Annotated[Probability, Field(description="Discount factor.")] = 0.99
    buffer_size: Annotated[Count, Field(description="Replay buffer capacity (transitions).")] = 100_000
    batch_size: Annotated[Count, Field(description="Transitions per gradient step.")] = 256
    learning_starts: Annotated[
        Whole, Limits(0), Field(description="Env steps of experience before learning.")
    ] = 1_000
    num_envs: Annotated[Whole, Limits(1, 1_000_000), Field(description="Environments stepped together.")] = 32
    train_every: Annotated[Count, Field(description="Vector steps between learning updates.")] = 1
    gradient_steps: Annotated[Count, Field(description="Gradient steps per learning update.")] = 1
    target_update: Annotated[
        Literal[TARGET_UPDATES],  # type: ignore[valid-type]
        Field(description="The target network: copied every target_every, or averaged by tau."),
    ] = "soft"
    target_every: Annotated[Count, Field(description="Gradient steps between target copies.")] = 1
    tau: Annotated[
        float, Limits(0.0, 1.0, low_open=True), Field(description="Soft target update's weight.")
    ] = 0.01
    epsilon_schedule: Annotated[
        Literal[EPSILON_SCHEDULES],  # type: ignore[valid-type]
        Field(description="Exploration: the thesis's multiplicative decay, or linear."),
    ] = "linear"
    epsilon_start: Annotated[Probability, Field(description="Exploration's first epsilon.")] = 1.0
    epsilon_min: Annotated[Probability, Field(description="Exploration's last epsilon.")] = 0.02
    epsilon_decay: Annotated[
        float,
        Limits(0.0, 1.0, high_open=True),
        Field(description="Multiplicative schedule: epsilon *= 1 - this, each env step."),
    ] = 0.005
    epsilon_steps: Annotated[Count, Field(description="Linear schedule: env steps to epsilon_min.")] = 50_000
    loss: Annotated[Literal[LOSSES], Field(description="TD loss.")] = "huber"  # type: ignore[valid-type]
    grad_clip: Annotated[
        float | None,
        Limits(0.0, None, low_open=True),
        Field(description="Gradient norm threshold; none: no clipping."),
    ] = 10.0
    grad_clip_mode: Annotated[
        Literal[GRAD_CLIP_MODES],  # type: ignore[valid-type]
        Field(description="Clip each parameter's gradient norm, or the global norm."),
    ] = "global"
    double_dqn: Annotated[bool, Field(description="Double DQN's target (the online net picks).")] = True
    torch_threads: Annotated[Whole, Limits(1, 256), Field(description="Torch's CPU threads.")] = 1

    def __post_init__(self) -> None:
        if self.lr_end is not None and self.lr_end > self.lr:
            raise ConfigError("lr_end", f"must be in [0, {self.lr:g}] (at most lr); got {self.lr_end!r}")

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "network": self.network.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> DQNConfig:
        """A config from its JSON (a checkpoint's, a registry row's)."""
        return cls(**data)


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
