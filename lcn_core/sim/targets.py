"""Target schedules: which target each episode of an environment uses.

A schedule is a frozen spec that a curriculum can name; the environment asks it for the
target of episode ``e`` (counted per environment from the last seeded reset).

- :class:`FixedTarget`: one target for every episode (stages 1 and 2; default (150, 400)).
- :class:`TargetCycle`: a list visited in order, changing every ``every`` episodes (stage 3:
  the six :data:`SIX_TARGETS`, every 99 episodes). The thesis does not list its six targets;
  ours lie 170 to 180 units from the centre, 60 degrees apart, the first being the stage-1
  target, so every direction of travel from the start is exercised.
- :class:`RandomTargets`: a fresh target every ``every`` episodes (stage 4: every 50), uniform
  over the disc of radius ``radius - margin`` (margin 30, the proximity, so the whole arrival
  zone is inside the circle) and at least ``min_start_distance`` (60) from the start position,
  by rejection sampling.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from lcn_core.errors import ConfigError, require_finite, require_int
from lcn_core.sim.params import SwimmerParams

SIX_TARGETS: tuple[tuple[float, float], ...] = (
    (150.0, 400.0),
    (350.0, 400.0),
    (420.0, 250.0),
    (350.0, 100.0),
    (150.0, 100.0),
    (80.0, 250.0),
)


def check_target(field: str, target: Any, params: SwimmerParams) -> tuple[float, float]:
    """A target as a float pair, inside the circle and not reachable by the reset alone.

    A target closer to the start than ``proximity + step_length`` could be reached by the
    thesis reset's forward pre-step, before the agent acts.
    """
    try:
        xt, yt = target
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be a pair (x, y); got {target!r}") from None
    xt, yt = require_finite(f"{field}[0]", xt), require_finite(f"{field}[1]", yt)
    c = params.circle
    if (xt - c.cx) ** 2 + (yt - c.cy) ** 2 >= c.radius**2:
        raise ConfigError(
            field,
            f"must lie inside the boundary circle (centre ({c.cx:g}, {c.cy:g}), radius "
            f"{c.radius:g}); got ({xt:g}, {yt:g})",
        )
    too_close = params.proximity + params.step_length
    if math.hypot(xt - params.start.x, yt - params.start.y) <= too_close:
        raise ConfigError(
            field,
            f"must be more than {too_close:g} from the start ({params.start.x:g}, "
            f"{params.start.y:g}); got ({xt:g}, {yt:g})",
        )
    return xt, yt


def check_targets(targets: np.ndarray, params: SwimmerParams, field: str) -> np.ndarray:
    """:func:`check_target` for every row of an (n, 2) array at once; names the first bad row."""
    arr = np.array(targets, dtype=np.float64)
    bad = ~np.isfinite(arr).all(axis=1)
    c, start = params.circle, params.start
    with np.errstate(invalid="ignore"):
        bad |= (arr[:, 0] - c.cx) ** 2 + (arr[:, 1] - c.cy) ** 2 >= c.radius**2
        bad |= np.hypot(arr[:, 0] - start.x, arr[:, 1] - start.y) <= params.proximity + params.step_length
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        check_target(f"{field}[{i}]", arr[i].tolist(), params)
    return arr


@dataclass(frozen=True)
class FixedTarget:
    """The same target in every episode."""

    target: tuple[float, float] = (150.0, 400.0)
    kind: str = "fixed"

    def validate(self, params: SwimmerParams) -> None:
        check_target("target", self.target, params)

    def next_targets(
        self, episodes: np.ndarray, current: np.ndarray, rng: np.random.Generator, params: SwimmerParams
    ) -> np.ndarray:
        """The targets of ``episodes`` (per environment), as an (n, 2) array: see :func:`next_targets`."""
        return np.broadcast_to(np.asarray(self.target, np.float64), (len(episodes), 2))


@dataclass(frozen=True)
class TargetCycle:
    """``targets`` in order, each for ``every`` consecutive episodes, then around again."""

    targets: tuple[tuple[float, float], ...] = SIX_TARGETS
    every: int = 99
    kind: str = "cycle"

    def validate(self, params: SwimmerParams) -> None:
        if len(self.targets) == 0:
            raise ConfigError("target.targets", "must list at least one target")
        for i, target in enumerate(self.targets):
            check_target(f"target.targets[{i}]", target, params)
        require_int("target.every", self.every, low=1)

    def next_targets(
        self, episodes: np.ndarray, current: np.ndarray, rng: np.random.Generator, params: SwimmerParams
    ) -> np.ndarray:
        table = np.asarray(self.targets, dtype=np.float64)
        return table[(np.asarray(episodes) // self.every) % len(table)]


@dataclass(frozen=True)
class RandomTargets:
    """A new uniform target every ``every`` episodes (see the module docstring)."""

    every: int = 50
    margin: float = 30.0
    min_start_distance: float = 60.0
    kind: str = "random"

    def validate(self, params: SwimmerParams) -> None:
        require_int("target.every", self.every, low=1)
        radius = params.circle.radius
        margin = require_finite("target.margin", self.margin)
        if not 0.0 <= margin < radius:
            raise ConfigError("target.margin", f"must be in [0, {radius:g}); got {margin!r}")
        low = params.proximity + params.step_length
        dist = require_finite("target.min_start_distance", self.min_start_distance)
        if not low < dist < radius:
            raise ConfigError("target.min_start_distance", f"must be in ({low:g}, {radius:g}); got {dist!r}")

    def next_targets(
        self, episodes: np.ndarray, current: np.ndarray, rng: np.random.Generator, params: SwimmerParams
    ) -> np.ndarray:
        """A fresh draw where an environment has no target yet (a NaN row) or its episode
        starts a new period; the others keep theirs."""
        targets = np.array(current, dtype=np.float64)
        fresh = np.flatnonzero(np.isnan(targets[:, 0]) | (np.asarray(episodes) % self.every == 0))
        if fresh.size:
            targets[fresh] = self.sample(rng, fresh.size, params)
        return targets

    def sample(self, rng: np.random.Generator, count: int, params: SwimmerParams) -> np.ndarray:
        """``count`` targets as a (count, 2) array.

        Each candidate takes two uniforms (radius, angle) as one row of ``rng.random((k, 2))``;
        rejected rows are drawn again together. With ``count == 1`` this is the same stream
        the scalar environment consumes.
        """
        c, start = params.circle, params.start
        usable = c.radius - self.margin
        out = np.empty((count, 2))
        pending = np.arange(count)
        while pending.size:
            u = rng.random((pending.size, 2))
            r = usable * np.sqrt(u[:, 0])
            theta = (2.0 * math.pi) * u[:, 1]
            xt = c.cx + r * np.cos(theta)
            yt = c.cy + r * np.sin(theta)
            ok = np.hypot(xt - start.x, yt - start.y) >= self.min_start_distance
            out[pending[ok], 0] = xt[ok]
            out[pending[ok], 1] = yt[ok]
            pending = pending[~ok]
        return out


TargetSchedule = FixedTarget | TargetCycle | RandomTargets

THESIS_SCHEDULES = {1: "fixed", 2: "fixed", 3: "six", 4: "random"}  # each stage's, by name

SCHEDULE_NAMES = ("fixed", "six", "random")


def resolve_schedule(target: Any, stage: int, params: SwimmerParams) -> TargetSchedule:
    """``None`` (the stage's thesis schedule), a name, an (x, y) pair or a schedule spec."""
    if target is None:
        target = THESIS_SCHEDULES[stage]
    if isinstance(target, FixedTarget | TargetCycle | RandomTargets):
        schedule = target
    elif isinstance(target, str):
        if target not in SCHEDULE_NAMES:
            raise ConfigError(
                "target",
                f"must be an (x, y) pair, a schedule spec, or one of "
                f"{', '.join(repr(n) for n in SCHEDULE_NAMES)}; got {target!r}",
            )
        schedule = {
            "fixed": FixedTarget(tuple(params.default_target)),
            "six": TargetCycle(),
            "random": RandomTargets(),
        }[target]
    elif isinstance(target, Sequence | np.ndarray):
        schedule = FixedTarget(check_target("target", target, params))
    else:
        raise ConfigError(
            "target", f"must be an (x, y) pair, a schedule spec or a schedule name; got {target!r}"
        )
    schedule.validate(params)
    return schedule
