"""One policy interface for evaluation, the dashboard and the rig's closed loop.

A policy maps a batch of observations ``(N, 7)`` to actions ``(N,)`` in 0..2. Policies are
saved as one file format (a torch file with ``format = "lcn-policy"``) whatever their kind, and
:func:`load_policy` reads any of them back.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from lcn_core.errors import ConfigError, require_range
from lcn_core.rl.acting import Policy
from lcn_core.rl.network_spec import NetworkSpec
from lcn_core.rl.networks import build_q_network
from lcn_core.rl.safe_load import load_trusted_structure
from lcn_core.sim.motion import MotionModel

POLICY_FORMAT = "lcn-policy"
POLICY_VERSION = 1


class PolicyFileError(ConfigError):
    """A file that is not an lcn-lab policy (a checkpoint, another format, damaged)."""


class QPolicy:
    """Greedy actions of a Q-network."""

    kind = "q-network"

    def __init__(
        self, network: torch.nn.Module, spec: NetworkSpec, meta: dict[str, Any] | None = None
    ) -> None:
        self.network = network.eval()
        self.spec = spec
        self.meta = dict(meta or {})

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        q = self.network(torch.as_tensor(np.ascontiguousarray(obs), dtype=torch.float32))
        return q.argmax(dim=1).numpy()

    def to_file_payload(self) -> dict[str, Any]:
        return {"network": self.spec.to_dict(), "state_dict": self.network.state_dict()}

    @classmethod
    def from_file_payload(cls, payload: dict[str, Any], meta: dict[str, Any]) -> QPolicy:
        spec = NetworkSpec.from_dict(payload["network"])
        network = build_q_network(spec)
        network.load_state_dict(payload["state_dict"])
        return cls(network, spec, meta)


class GreedyTurnPolicy:
    """Rotate toward the target while ``|angle| > threshold`` degrees, else go forward.

    The default 45 degrees is the best threshold of a sweep under stage 4 (``bench_train.py``
    reports its success beside every agent); the reward's 25 degrees scores far lower.
    A positive angle means the target is clockwise of the heading, so it turns clockwise (0).
    """

    kind = "greedy"

    def __init__(self, threshold: float = 45.0) -> None:
        self.threshold = require_range("threshold", threshold, 0.0, 180.0)
        self.meta: dict[str, Any] = {}

    def act(self, obs: np.ndarray) -> np.ndarray:
        angle = np.asarray(obs)[:, 1]
        actions = np.ones(len(angle), np.int64)
        actions[angle > self.threshold] = 0
        actions[angle < -self.threshold] = 2
        return actions

    def to_file_payload(self) -> dict[str, Any]:
        return {"threshold": self.threshold}

    @classmethod
    def from_file_payload(cls, payload: dict[str, Any], meta: dict[str, Any]) -> GreedyTurnPolicy:
        return cls(payload["threshold"])


class RandomPolicy:
    """Uniformly random actions: the floor every controller must beat."""

    kind = "random"

    def __init__(self, seed: int | None = 0) -> None:
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.meta: dict[str, Any] = {}

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.rng.integers(0, 3, len(obs))

    def to_file_payload(self) -> dict[str, Any]:
        return {"seed": self.seed}

    @classmethod
    def from_file_payload(cls, payload: dict[str, Any], meta: dict[str, Any]) -> RandomPolicy:
        return cls(payload["seed"])


def _policy_classes() -> dict[str, type]:
    from lcn_core.rl.oracle import OraclePolicy

    return {cls.kind: cls for cls in (QPolicy, GreedyTurnPolicy, RandomPolicy, OraclePolicy)}


def save_policy(policy: Any, path: str | Path, meta: dict[str, Any] | None = None) -> Path:
    """Write ``policy`` to ``path`` (parents created) in the one policy file format."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "format": POLICY_FORMAT,
        "version": POLICY_VERSION,
        "kind": policy.kind,
        "meta": {**getattr(policy, "meta", {}), **(meta or {})},
        "payload": policy.to_file_payload(),
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load_policy(path: str | Path) -> Policy:
    """Load any saved policy file; a file of another kind raises :class:`PolicyFileError`."""
    path = Path(path)
    field = "policy"
    if not path.is_file():
        raise PolicyFileError(field, f"no such file: {path}")
    try:
        data = load_trusted_structure(path)
    except Exception as error:  # any unreadable file is the same user error
        raise PolicyFileError(
            field, f"{path} is not a policy file ({type(error).__name__}: {str(error)[:300]})"
        ) from None
    if not isinstance(data, dict) or data.get("format") != POLICY_FORMAT:
        hint = " (it is a training checkpoint; use its policy_final.pt or policy_best.pt)"
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise PolicyFileError(
            field,
            f"{path} is not an lcn-lab policy file (format {found!r})"
            + (hint if found == "lcn-checkpoint" else ""),
        )
    if data.get("version") != POLICY_VERSION:
        raise PolicyFileError(field, f"{path} has policy format version {data.get('version')!r}; expected 1")
    classes = _policy_classes()
    kind = data.get("kind")
    if kind not in classes:
        raise PolicyFileError(
            field, f"{path} holds an unknown policy kind {kind!r}; known: {sorted(classes)}"
        )
    return classes[kind].from_file_payload(data["payload"], data.get("meta", {}))


def resolve_policy(
    name: str,
    stage: int = 4,
    max_steps: int = 20,
    forward_noise: str = "after",
    model: MotionModel | None = None,
) -> Policy:
    """A policy file's path or a baseline name (``random``, ``greedy``, ``greedy:DEGREES``,
    ``oracle``, solved for this stage and step limit, or for the motion ``model``) as a policy."""
    from lcn_core.rl.oracle import Oracle, OracleSpec

    if name == "random":
        return RandomPolicy(0)
    if name == "greedy" or name.startswith("greedy:"):
        threshold = name.partition(":")[2] or "45"
        try:
            return GreedyTurnPolicy(float(threshold))
        except ValueError:
            raise ConfigError(
                "policy", f"greedy:THRESHOLD needs a number of degrees; got {threshold!r}"
            ) from None
    if name == "oracle":
        return Oracle(
            OracleSpec(stage=stage, horizon=max_steps, forward_noise=forward_noise), model=model
        ).policy()
    return load_policy(name)
