"""Estimating while the robot swims: every fire updates its leg's parts (turn before, advance,
turn after) with exponential forgetting, and a CUSUM per part against the model in use raises
an alarm naming the leg, the part, when the change began and by how much (docs/adaptation.md).

**The estimate.** Each part keeps an exponentially weighted mean and variance: a fire's weight
halves every ``half_life`` fires of that leg, so the estimate follows a drifting robot and its
interval (mean ± 1.96 sd / √n_eff, n_eff the weights' sum, at most ``half_life / ln 2`` fires'
worth) says how sure it is now. ``bench_adapt.py`` measures the half-lives against each other.

**The detector.** Each part's two-sided CUSUM of its standardised residual against the model in
use, z = (x − μ) / σ: S⁺ = max(0, S⁺ + z − k), S⁻ = max(0, S⁻ − z − k), with an alarm once either
passes h. k = 0.5 looks for shifts of one sd; h sets the false alarms (``bench_adapt.py``
measures them on a robot that does not change, goal ≤ 1 per 1,000 fires, and the delay after a
step). A part the model says is constant gets the sd floor ``MIN_SD`` (the tracker's own spread)
so a measurement's noise is no alarm. The alarm's ``began`` is the fire after which the sum that
raised it last stood at 0: the change point's estimate (the fires count from the first one the
estimator saw); the part's estimate then starts again from the fires since it, so what the alarm
reports (and a re-plan would use) is the changed robot's alone. After an alarm the part's CUSUM
starts again from 0, against whatever model the caller puts in use (:meth:`OnlineEstimator.use`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from lcn_core.confidence import Z_95
from lcn_core.identification.fires import Fire, decompose
from lcn_core.sim.motion import COMPONENTS, LEGS, MotionModel

CUSUM_K = 0.5  # the shift looked for, in sds
CUSUM_H = 8.0  # the alarm threshold (bench_adapt.py: false alarms per 1,000 fires and delays by h)
MIN_WEIGHT = 5.0  # fires' weight a part's estimate needs before a re-plan uses it
RECENT_VALUES = 400  # per part: what an estimate restarts from after a change
HALF_LIFE_FIRES = 50.0  # a leg's fire weighs half after this many more fires of that leg
MIN_SD = {"pre_turn_deg": 1.0, "advance": 0.2, "post_turn_deg": 1.0}  # a constant part's floor


@dataclass
class PartEstimate:
    """An exponentially weighted mean and variance (West's update with forgetting), and the
    recent values, so that after a change it can start again from the change point."""

    weight: float = 0.0
    mean: float = 0.0
    m2: float = 0.0
    recent: deque[tuple[int, float]] = field(default_factory=lambda: deque(maxlen=RECENT_VALUES))

    def update(self, value: float, keep: float, fire: int = 0) -> None:
        self.recent.append((fire, value))
        self._add(value, keep)

    def _add(self, value: float, keep: float) -> None:
        self.weight = keep * self.weight + 1.0
        delta = value - self.mean
        self.mean += delta / self.weight
        self.m2 = keep * self.m2 + delta * (value - self.mean)

    def restart(self, since: int, keep: float) -> None:
        """Forget every value before fire ``since`` (a change began there): the estimate is the
        changed robot's alone."""
        kept = [(fire, value) for fire, value in self.recent if fire >= since]
        self.weight = self.mean = self.m2 = 0.0
        self.recent.clear()
        for fire, value in kept:
            self.update(value, keep, fire)

    @property
    def sd(self) -> float:
        return math.sqrt(max(self.m2, 0.0) / self.weight) if self.weight > 0 else math.nan

    def interval(self) -> tuple[float, float] | None:
        if self.weight < 2:
            return None
        half = Z_95 * self.sd / math.sqrt(self.weight)
        return self.mean - half, self.mean + half


@dataclass
class Cusum:
    high: float = 0.0
    low: float = 0.0
    high_zero_at: int = -1  # the fire at which each sum last stood at 0 (-1: from the start)
    low_zero_at: int = -1

    def update(self, z: float, fire: int, k: float) -> None:
        self.high = max(0.0, self.high + z - k)
        self.low = max(0.0, self.low - z - k)
        if self.high == 0.0:
            self.high_zero_at = fire
        if self.low == 0.0:
            self.low_zero_at = fire

    @classmethod
    def fresh(cls, fire: int) -> Cusum:
        return cls(high_zero_at=fire, low_zero_at=fire)


@dataclass(frozen=True)
class Alarm:
    leg: str
    part: str
    fire: int  # the fire (counted from 0) at which it was raised
    began: int  # the estimated change point: the fire after which the CUSUM last stood at 0
    direction: str  # "up" or "down"
    was: float  # the model in use's mean
    now: float  # the estimate's mean when raised
    evidence: float  # the CUSUM's value, against the threshold
    threshold: float

    def to_dict(self) -> dict[str, Any]:
        return dict(vars(self))

    def __str__(self) -> str:
        return (
            f"{self.leg} {self.part} changed ({self.direction}) from about fire {self.began}: "
            f"{self.was:.2f} -> {self.now:.2f} "
            f"(CUSUM {self.evidence:.1f} > {self.threshold:g}, at fire {self.fire})"
        )


@dataclass
class OnlineEstimator:
    """Per leg and part: the estimate and the CUSUM against ``model`` (the model in use)."""

    model: MotionModel
    half_life: float = HALF_LIFE_FIRES
    k: float = CUSUM_K
    h: float = CUSUM_H
    fires: int = 0
    estimates: dict[tuple[str, str], PartEstimate] = field(default_factory=dict)
    sums: dict[tuple[str, str], Cusum] = field(default_factory=dict)
    alarms: list[Alarm] = field(default_factory=list)
    changed: set[tuple[str, str]] = field(default_factory=set)  # alarmed since the model in use

    def __post_init__(self) -> None:
        for leg in LEGS:
            for part in COMPONENTS:
                self.estimates[leg, part] = PartEstimate()
                self.sums[leg, part] = Cusum()

    @property
    def keep(self) -> float:
        return 0.5 ** (1.0 / self.half_life)

    def use(self, model: MotionModel) -> None:
        """Compare with ``model`` from now on (a re-plan put it in use): every CUSUM from 0."""
        self.model = model
        self.changed.clear()
        for leg, part in self.sums:
            self.sums[leg, part] = Cusum.fresh(self.fires)

    def observe(self, fire: Fire) -> list[Alarm]:
        """One fire: its leg's parts updated, and the alarms it raised (often none)."""
        parts = decompose([fire])
        leg = LEGS[int(parts["leg"][0]) - 1]
        raised = []
        for part in COMPONENTS:
            value = float(parts[part][0])
            if not math.isfinite(value):
                continue  # not measured on this fire (a leg that hardly advanced has no turn after)
            self.estimates[leg, part].update(value, self.keep, self.fires)
            reference = self.model.leg(leg).component(part)
            z = (value - reference.mean) / max(reference.sd, MIN_SD[part])
            cusum = self.sums[leg, part]
            cusum.update(z, self.fires, self.k)
            if max(cusum.high, cusum.low) > self.h:
                up = cusum.high > cusum.low
                began = (cusum.high_zero_at if up else cusum.low_zero_at) + 1
                self.estimates[leg, part].restart(began, self.keep)
                alarm = Alarm(
                    leg,
                    part,
                    self.fires,
                    began,
                    "up" if up else "down",
                    reference.mean,
                    self.estimates[leg, part].mean,
                    max(cusum.high, cusum.low),
                    self.h,
                )
                raised.append(alarm)
                self.changed.add((leg, part))
                self.sums[leg, part] = Cusum.fresh(self.fires)
        self.alarms += raised
        self.fires += 1
        return raised

    def current_model(self, min_weight: float = MIN_WEIGHT) -> MotionModel:
        """The robot as the estimate has it now (what a re-plan plans for): each part a normal of
        its estimated mean and sd, where its fires weigh at least ``min_weight``; a part alarmed
        since the model in use, whose estimate restarted at the change with fewer fires than
        that, the estimated mean with the model in use's sd (a quick alarm must not re-plan for
        the robot as it was); the model in use's part elsewhere."""
        from dataclasses import replace

        from lcn_core.sim.motion import Distribution

        legs = {}
        for leg in LEGS:
            parts = {}
            for part in COMPONENTS:
                estimate = self.estimates[leg, part]
                in_use = self.model.leg(leg).component(part)
                if estimate.weight >= min_weight:
                    parts[part] = Distribution.normal(estimate.mean, estimate.sd)
                elif (leg, part) in self.changed and estimate.weight > 0:
                    parts[part] = Distribution.normal(estimate.mean, in_use.sd)
                else:
                    parts[part] = in_use
            legs[leg] = replace(self.model.leg(leg), **parts)
        return replace(self.model, **legs, name=f"estimate at fire {self.fires}")

    def snapshot(self) -> dict[str, Any]:
        """The estimate now, per leg and part: mean, sd, its interval and the fires' weight,
        beside the model in use's mean and sd (what the registry keeps, docs/adaptation.md)."""
        out: dict[str, Any] = {"fires": self.fires, "legs": {}}
        for (leg, part), estimate in self.estimates.items():
            interval = estimate.interval()
            in_use = self.model.leg(leg).component(part)
            out["legs"].setdefault(leg, {})[part] = {
                "mean": estimate.mean if estimate.weight else None,
                "sd": estimate.sd if estimate.weight >= 2 else None,
                "mean_ci95": None if interval is None else list(interval),
                "weight": estimate.weight,
                "in_use": {"mean": in_use.mean, "sd": in_use.sd},
            }
        return out


def model_from_snapshot(snapshot: dict[str, Any], name: str = "estimate") -> MotionModel:
    """The robot a kept snapshot describes (:meth:`OnlineEstimator.snapshot`'s shape, or the
    registry's latest, docs/adaptation.md): each part a normal of its estimated mean and sd
    where its fires weigh at least :data:`MIN_WEIGHT`, else the model in use's part as its mean
    and sd keep it (a normal, or no motion where its sd is 0). What the Identify page starts
    from instead of from scratch."""
    from lcn_core.sim.motion import Distribution, LegMotion

    legs = {}
    for leg in LEGS:
        parts = {}
        for part in COMPONENTS:
            kept = snapshot["legs"][leg][part]
            if kept["weight"] >= MIN_WEIGHT and kept["mean"] is not None and kept["sd"] is not None:
                parts[part] = Distribution.normal(kept["mean"], kept["sd"])
            else:  # a normal of sd 0 is no motion (a point)
                parts[part] = Distribution.normal(kept["in_use"]["mean"], kept["in_use"]["sd"])
        legs[leg] = LegMotion(**parts)
    return MotionModel(**legs, name=name)
