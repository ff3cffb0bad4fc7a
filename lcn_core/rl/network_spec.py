"""Which Q-network a configuration asks for: plain data, so the dashboard, the job specs and the
CLI read a preset without importing torch (lcn_core/rl/networks.py builds it)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from lcn_core.errors import ConfigError, require_choice, require_int

NETWORK_KINDS = ("thesis", "mlp")


@dataclass(frozen=True)
class NetworkSpec:
    """Which Q-network, its hidden sizes (``"mlp"`` only) and whether inputs are scaled."""

    kind: str = "mlp"
    hidden: tuple[int, ...] = (64, 64)
    normalize_obs: bool = True

    def __post_init__(self) -> None:
        require_choice("network", self.kind, NETWORK_KINDS)
        if self.kind == "mlp" and len(self.hidden) == 0:
            raise ConfigError("hidden", "must list at least one layer size")
        for i, size in enumerate(self.hidden):
            require_int(f"hidden[{i}]", size, low=1, high=4096)

    def to_dict(self) -> dict:
        return asdict(self)
