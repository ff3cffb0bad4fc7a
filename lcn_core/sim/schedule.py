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
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Annotated, Any, ClassVar, Literal

from lcn_core.errors import ConfigError
from lcn_core.settings import Limits, Whole, parse, settings
from lcn_core.sim.motion import COMPONENTS, LEGS, Distribution, MotionModel, read_model_file
from lcn_core.sim.motion_file import MotionModelFile

CHANGE_KINDS = ("linear", "fatigue", "step", "recovery")
STATS = ("mean", "sd")
Leg = Literal[LEGS]  # type: ignore[valid-type]
Part = Literal[COMPONENTS]  # type: ignore[valid-type]
Stat = Literal[STATS]  # type: ignore[valid-type]
ChangeKind = Literal[CHANGE_KINDS]  # type: ignore[valid-type]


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


@settings
class Change:
    """One part's mean or sd changing from fire ``start`` (the kinds: the module's table)."""

    setting_kind: ClassVar[str] = "a key of a change"
    leg: Leg
    part: Part
    stat: Stat
    kind: ChangeKind
    start: Annotated[Whole, Limits(0)]
    to: Annotated[float | None, Limits()] = (
        None  # linear, fatigue, step: where it goes (recovery: the base's)
    )
    end: Annotated[Whole | None, Limits(0)] = None  # linear, recovery: the fire at which it gets there
    rate: Annotated[float | None, Limits(0.0, low_open=True)] = None  # fatigue: fires per e-fold

    def __post_init__(self) -> None:
        if self.kind != "recovery" and self.to is None:
            raise ConfigError("to", f"a {self.kind} change needs the value it goes to")
        if self.kind in ("linear", "recovery") and (self.end is None or self.end <= self.start):
            raise ConfigError("end", f"a {self.kind} change needs an end after its start {self.start}")
        if self.kind == "fatigue" and self.rate is None:
            raise ConfigError("rate", "a fatigue needs a rate > 0 (fires per e-fold)")
        if self.stat == "sd" and self.to is not None and self.to < 0:
            raise ConfigError("to", f"an sd must be >= 0; got {self.to}")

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
        return {key: value for key, value in asdict(self).items() if value is not None}


class MotionScheduleFile(MotionModelFile):
    """A schedule's JSON: a motion model's with its changes beside the legs."""

    changes: list[Change]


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
        record = parse(MotionScheduleFile, data, "model.", whole="model")
        return cls(MotionModel.from_record(record), tuple(record.changes))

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
