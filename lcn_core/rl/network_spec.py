"""Which Q-network a configuration asks for: plain data, so the dashboard, the job specs and the
CLI read a preset without importing torch (lcn_core/rl/networks.py builds it)."""

from __future__ import annotations

from dataclasses import asdict
from typing import Annotated, ClassVar, Literal

from pydantic import Field

from lcn_core.errors import ConfigError
from lcn_core.settings import Limits, Whole, settings

NETWORK_KINDS = ("thesis", "mlp")
LayerSize = Annotated[Whole, Limits(1, 4096)]


@settings
class NetworkSpec:
    """Which Q-network, its hidden sizes (``"mlp"`` only), whether inputs are scaled, and the
    observation's bounds (``inputs``: (low, high) per component; None: the swimmer's seven; a
    mission's observation is wider, ``lcn_core.missions.env.observation_bounds``)."""

    setting_kind: ClassVar[str] = "a network setting"
    kind: Annotated[
        Literal[NETWORK_KINDS],  # type: ignore[valid-type]
        Field(description="The thesis's Q(s, a) critic, or a multilayer perceptron."),
    ] = "mlp"
    hidden: Annotated[
        tuple[LayerSize, ...], Field(max_length=8, description="Hidden layer sizes (an MLP's).")
    ] = (64, 64)
    normalize_obs: Annotated[bool, Field(description="Scale each observation to [-1, 1] first.")] = True
    inputs: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        if self.kind == "mlp" and len(self.hidden) == 0:
            raise ConfigError("hidden", "must list at least one layer size")

    def to_dict(self) -> dict:
        """Its JSON; ``inputs`` only when set (the swimmer's specs read as they always have)."""
        data = asdict(self)
        if data["inputs"] is None:
            del data["inputs"]
        return data

    @classmethod
    def from_dict(cls, data: dict) -> NetworkSpec:
        """A spec from its dict (a saved policy's, a configuration's JSON: lists for tuples)."""
        return cls(**data)
