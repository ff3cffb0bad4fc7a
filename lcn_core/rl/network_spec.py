"""Which Q-network a configuration asks for: plain data, so the dashboard, the job specs and the
CLI read a preset without importing torch (lcn_core/rl/networks.py builds it)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from lcn_core.errors import ConfigError, require_choice, require_int

NETWORK_KINDS = ("thesis", "mlp")


@dataclass(frozen=True)
class NetworkSpec:
    """Which Q-network, its hidden sizes (``"mlp"`` only), whether inputs are scaled, and the
    observation's bounds (``inputs``: (low, high) per component; None: the swimmer's seven; a
    mission's observation is wider, ``lcn_core.missions.env.observation_bounds``)."""

    kind: str = "mlp"
    hidden: tuple[int, ...] = (64, 64)
    normalize_obs: bool = True
    inputs: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        require_choice("network", self.kind, NETWORK_KINDS)
        if self.kind == "mlp" and len(self.hidden) == 0:
            raise ConfigError("hidden", "must list at least one layer size")
        for i, size in enumerate(self.hidden):
            require_int(f"hidden[{i}]", size, low=1, high=4096)

    def to_dict(self) -> dict:
        """Its JSON; ``inputs`` only when set (the swimmer's specs read as they always have)."""
        data = asdict(self)
        if data["inputs"] is None:
            del data["inputs"]
        return data

    @classmethod
    def from_dict(cls, data: dict) -> NetworkSpec:
        """A spec from its dict (a saved policy's, a configuration's JSON: lists for tuples)."""
        inputs = data.get("inputs")
        return cls(
            **{
                **data,
                "hidden": tuple(data.get("hidden", (64, 64))),
                "inputs": None if inputs is None else tuple((float(lo), float(hi)) for lo, hi in inputs),
            }
        )
