"""A robot that changes: each part of each leg's motion (its mean or its sd) as a function of the
fires so far, for the truths a changing robot is tested against (docs/adaptation.md).

A :class:`MotionSchedule` is a base :class:`~lcn_core.sim.motion.MotionModel` and a list of
:class:`Change`\\ s, applied in order to the part's value at each fire count:

| kind | what the value does from fire ``start`` |
|---|---|
| ``linear`` | moves in a straight line to ``to``, reached at fire ``end`` (a drift; warming) |
| ``fatigue`` | decays towards the floor ``to``, by e every ``rate`` fires (a film that tires) |
| ``step`` | is ``to`` at once (a damaged leg) |
| ``recovery`` | moves in a straight line back to the base model's value, reached at fire ``end`` |

Its JSON is the motion model's with ``"changes"`` beside ``"legs"``, so a schedule is usable
wherever a motion model file is (``--truth``, ``LCN_RIG_TRUTH``, ``gymnasium.make(...,
model=...)``): :func:`load_truth` and :func:`as_schedule` tell them apart. The scalar
simulator (``SwimmerEnv``, and the twin and the lab in a box that move their robot by it) counts
its fires over episodes and moves by ``model_at(fires)``; the batch trainer takes fixed models
only.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from lcn_core.errors import ConfigError, require_choice, require_finite, require_int
from lcn_core.sim.motion import COMPONENTS, LEGS, Distribution, MotionModel, read_model_file

CHANGE_KINDS = ("linear", "fatigue", "step", "recovery")
STATS = ("mean", "sd")


def with_moments(distribution: Distribution, mean: float, sd: float) -> Distribution:
    """``distribution`` of the same kind moved to ``mean`` and spread to ``sd`` (a point that
    gains a spread becomes a normal)."""
    sd = max(0.0, sd)
    if distribution.kind == "uniform":
        half = sd * math.sqrt(3.0)
        low, high = (
            (mean - half, mean + half) if distribution.b >= distribution.a else (mean + half, mean - half)
        )
        return Distribution.uniform(low, high)
    if distribution.kind == "triangular":
        return Distribution.triangular(mean, sd * math.sqrt(6.0))
    return Distribution.normal(mean, sd)


@dataclass(frozen=True)
class Change:
    leg: str
    part: str
    stat: str  # "mean" or "sd"
    kind: str
    start: int
    to: float | None = None  # linear, fatigue, step: the value it goes to (recovery: the base's)
    end: int | None = None  # linear, recovery: the fire at which it gets there
    rate: float | None = None  # fatigue: fires per e-fold

    def __post_init__(self) -> None:
        where = f"changes[{self.leg}.{self.part}.{self.stat}]"
        require_choice(f"{where}.leg", self.leg, LEGS)
        require_choice(f"{where}.part", self.part, COMPONENTS)
        require_choice(f"{where}.stat", self.stat, STATS)
        require_choice(f"{where}.kind", self.kind, CHANGE_KINDS)
        require_int(f"{where}.start", self.start, 0)
        if self.kind != "recovery":
            require_finite(f"{where}.to", self.to)
        if self.kind in ("linear", "recovery") and (self.end is None or self.end <= self.start):
            raise ConfigError(
                f"{where}.end", f"a {self.kind} change needs an end after its start {self.start}"
            )
        if self.kind == "fatigue" and not (self.rate is not None and self.rate > 0):
            raise ConfigError(f"{where}.rate", "a fatigue needs a rate > 0 (fires per e-fold)")
        if self.stat == "sd" and self.to is not None and self.to < 0:
            raise ConfigError(f"{where}.to", f"an sd must be >= 0; got {self.to}")

    def value(self, current: float, base: float, fire: int) -> float:
        """The part's value at ``fire``, given its value before this change (``current``) and
        in the base model (``base``)."""
        if fire < self.start:
            return current
        if self.kind == "step":
            return float(self.to)
        if self.kind == "fatigue":
            return float(self.to) + (current - float(self.to)) * math.exp(-(fire - self.start) / self.rate)
        goal = base if self.kind == "recovery" else float(self.to)
        done = min(1.0, (fire - self.start) / (self.end - self.start))
        return current + (goal - current) * done

    def to_dict(self) -> dict[str, Any]:
        return {key: value for key, value in vars(self).items() if value is not None}

    @classmethod
    def from_dict(cls, data: Any, index: int) -> Change:
        if not isinstance(data, dict):
            raise ConfigError(f"changes[{index}]", f"must be an object; got {data!r}")
        known = {"leg", "part", "stat", "kind", "start", "to", "end", "rate"}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"changes[{index}]", f"unknown keys {unknown}; allowed: {sorted(known)}")
        return cls(**data)


@dataclass(frozen=True)
class MotionSchedule:
    base: MotionModel
    changes: tuple[Change, ...]

    @property
    def name(self) -> str:
        return f"{self.base.name}, changing ({len(self.changes)} changes)"

    def part_at(self, leg: str, part: str, fire: int) -> Distribution:
        """The distribution of ``leg``'s ``part`` at fire ``fire`` (counted from 0)."""
        base = self.base.leg(leg).component(part)
        mean, sd = base.mean, base.sd
        for change in self.changes:
            if change.leg == leg and change.part == part:
                if change.stat == "mean":
                    mean = change.value(mean, base.mean, fire)
                else:
                    sd = change.value(sd, base.sd, fire)
        return base if (mean, sd) == (base.mean, base.sd) else with_moments(base, mean, sd)

    def model_at(self, fire: int) -> MotionModel:
        """The robot as it is at fire ``fire``."""
        legs = {}
        for leg in LEGS:
            motion = self.base.leg(leg)
            changed = {part: self.part_at(leg, part, fire) for part in COMPONENTS}
            legs[leg] = replace(motion, **changed)
        return replace(self.base, **legs, name=f"{self.base.name} at fire {fire}")

    def to_dict(self) -> dict[str, Any]:
        return {**self.base.to_dict(), "changes": [change.to_dict() for change in self.changes]}

    @classmethod
    def from_dict(cls, data: Any) -> MotionSchedule:
        changes = data.get("changes") if isinstance(data, dict) else None
        if not isinstance(changes, list):
            raise ConfigError("changes", "a motion schedule has a list of changes beside its legs")
        return cls(MotionModel.from_dict(data), tuple(Change.from_dict(c, i) for i, c in enumerate(changes)))

    def save(self, path: str | Path) -> Path:
        out = Path(path)
        out.write_text(json.dumps(self.to_dict(), indent=2))
        return out


def load_truth(path: str | Path) -> MotionModel | MotionSchedule:
    """A robot to simulate from a file: a motion model, or a schedule (one with ``"changes"``)."""
    data = read_model_file(path)
    if isinstance(data, dict) and "changes" in data:
        return MotionSchedule.from_dict(data)
    return MotionModel.from_dict(data)


def as_schedule(model: Any) -> MotionSchedule | None:
    """``model`` as a schedule if it is one (or names one's file), else None."""
    if isinstance(model, MotionSchedule):
        return model
    if isinstance(model, str | Path) and Path(model).suffix == ".json":
        data = read_model_file(model)
        if isinstance(data, dict) and "changes" in data:
            return MotionSchedule.from_dict(data)
    return None
