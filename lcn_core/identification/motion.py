"""How one fire of each leg moves the robot: a turn before the move, an advance along the new
heading, and a turn after it, each a distribution (docs/identification.md).

Units and conventions are the simulator's: positions in simulator units, angles in degrees, a
forward move of ``s`` from heading ``a`` goes to ``(x - s sin a, y + s cos a)``, and the body
angle grows anticlockwise.

The thesis's four randomness stages are instances of this model (:func:`thesis_model`), built
from the simulator's own owners (:func:`lcn_core.sim.noise.noise_for_stage`,
:class:`lcn_core.sim.params.SwimmerParams`), so there is one description of the thesis's noise.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from scipy import stats

from lcn_core.errors import ConfigError, require_choice, require_finite
from lcn_core.sim.noise import DEFAULT_FORWARD_NOISE_ORDER, noise_for_stage
from lcn_core.sim.params import DEFAULT_PARAMS, LEGS_BY_K

LEGS = tuple(LEGS_BY_K.values())  # "left", "middle", "right": the thesis's k = 1, 2, 3
COMPONENTS = ("pre_turn_deg", "advance", "post_turn_deg")
DistributionKind = Literal["normal", "uniform", "triangular", "point"]
SMOOTHING_GRID = 401  # quadrature points for a smoothed triangular density


@dataclass(frozen=True)
class Distribution:
    """``normal`` (mean, sd), ``uniform`` (low, high), ``triangular`` (low, mode, high) or
    ``point`` (value): enough for a fit (normal) and for the thesis's noises (the rest)."""

    kind: DistributionKind
    a: float
    b: float = 0.0
    c: float = 0.0

    @classmethod
    def normal(cls, mean: float, sd: float) -> Distribution:
        if sd < 0:
            raise ConfigError("sd", f"must be >= 0; got {sd}")
        return cls("normal", float(mean), float(sd))

    @classmethod
    def point(cls, value: float) -> Distribution:
        return cls("point", float(value))

    @classmethod
    def uniform(cls, low: float, high: float) -> Distribution:
        if high < low:
            raise ConfigError("uniform", f"needs low <= high; got [{low}, {high}]")
        return cls("uniform", float(low), float(high))

    @classmethod
    def triangular(cls, low: float, mode: float, high: float) -> Distribution:
        if not low <= mode <= high:
            raise ConfigError("triangular", f"needs low <= mode <= high; got ({low}, {mode}, {high})")
        return cls("triangular", float(low), float(mode), float(high))

    @property
    def mean(self) -> float:
        if self.kind in ("normal", "point"):
            return self.a
        if self.kind == "uniform":
            return (self.a + self.b) / 2
        return (self.a + self.b + self.c) / 3

    @property
    def sd(self) -> float:
        if self.kind == "normal":
            return self.b
        if self.kind == "point":
            return 0.0
        if self.kind == "uniform":
            return (self.b - self.a) / math.sqrt(12)
        low, mode, high = self.a, self.b, self.c
        return math.sqrt((low**2 + mode**2 + high**2 - low * mode - low * high - mode * high) / 18)

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        if self.kind == "normal":
            return rng.normal(self.a, self.b, size)
        if self.kind == "point":
            return np.full(size, self.a)
        if self.kind == "uniform":
            return rng.uniform(self.a, self.b, size)
        if self.a == self.c:
            return np.full(size, self.a)
        return rng.triangular(self.a, self.b, self.c, size)

    def smoothed_logpdf(self, x: np.ndarray, resolution: float) -> np.ndarray:
        """Log density of a measurement of ``x`` taken with normal error of sd ``resolution``:
        finite for every model, so that a point mass or a bounded noise can be compared with a
        fit on real, noisy fires."""
        x = np.asarray(x, dtype=np.float64)
        if self.kind in ("normal", "point"):
            sd = math.hypot(self.sd, resolution)
            return stats.norm.logpdf(x, self.a, sd)
        if self.kind == "uniform":
            if self.b - self.a < 1e-12:
                return stats.norm.logpdf(x, self.a, resolution)
            mass = stats.norm.cdf((x - self.a) / resolution) - stats.norm.cdf((x - self.b) / resolution)
            return np.log(np.maximum(mass, 1e-300)) - math.log(self.b - self.a)
        grid = np.linspace(self.a, self.c, SMOOTHING_GRID)
        weights = stats.triang.pdf(
            grid, (self.b - self.a) / max(self.c - self.a, 1e-12), self.a, self.c - self.a
        )
        weights = weights / max(weights.sum(), 1e-300)
        density = (weights[None, :] * stats.norm.pdf(x[:, None], grid[None, :], resolution)).sum(axis=1)
        return np.log(np.maximum(density, 1e-300))

    def to_dict(self) -> dict[str, Any]:
        names = {
            "normal": ("mean", "sd"),
            "point": ("value",),
            "uniform": ("low", "high"),
            "triangular": ("low", "mode", "high"),
        }[self.kind]
        return {"kind": self.kind, **dict(zip(names, (self.a, self.b, self.c), strict=False))}

    @classmethod
    def from_dict(cls, data: Any, where: str) -> Distribution:
        if not isinstance(data, dict):
            raise ConfigError(where, f"must be an object with a kind; got {data!r}")
        kind = require_choice(f"{where}.kind", data.get("kind"), ("normal", "uniform", "triangular", "point"))
        names = {
            "normal": ("mean", "sd"),
            "point": ("value",),
            "uniform": ("low", "high"),
            "triangular": ("low", "mode", "high"),
        }[kind]
        values = [require_finite(f"{where}.{name}", data.get(name)) for name in names]
        return getattr(cls, kind)(*values)


@dataclass(frozen=True)
class LegMotion:
    pre_turn_deg: Distribution
    advance: Distribution
    post_turn_deg: Distribution

    def component(self, name: str) -> Distribution:
        return {
            "pre_turn_deg": self.pre_turn_deg,
            "advance": self.advance,
            "post_turn_deg": self.post_turn_deg,
        }[name]


@dataclass(frozen=True)
class MotionModel:
    """One :class:`LegMotion` per leg; ``name`` says where it came from (a thesis stage, a fit)."""

    left: LegMotion
    middle: LegMotion
    right: LegMotion
    name: str = "model"

    def leg(self, name: str) -> LegMotion:
        return {"left": self.left, "middle": self.middle, "right": self.right}[
            require_choice("leg", name, LEGS)
        ]

    def move(
        self, leg: str, x: np.ndarray, y: np.ndarray, a: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Poses after one fire of ``leg`` from each pose (x, y, a): turn, advance, turn."""
        motion, n = self.leg(leg), len(x)
        a1 = a + motion.pre_turn_deg.sample(rng, n)
        step = motion.advance.sample(rng, n)
        radians = np.radians(a1)
        x1, y1 = x - step * np.sin(radians), y + step * np.cos(radians)
        return x1, y1, a1 + motion.post_turn_deg.sample(rng, n)

    def to_dict(self) -> dict[str, Any]:
        legs = {leg: {c: self.leg(leg).component(c).to_dict() for c in COMPONENTS} for leg in LEGS}
        return {"name": self.name, "legs": legs}

    @classmethod
    def from_dict(cls, data: Any) -> MotionModel:
        if not isinstance(data, dict) or not isinstance(data.get("legs"), dict):
            raise ConfigError("model", "must be an object with legs: left, middle, right")
        legs = {}
        for leg in LEGS:
            spec = data["legs"].get(leg)
            if not isinstance(spec, dict):
                raise ConfigError(f"model.legs.{leg}", "is missing")
            parts = {c: Distribution.from_dict(spec.get(c), f"model.legs.{leg}.{c}") for c in COMPONENTS}
            legs[leg] = LegMotion(**parts)
        return cls(**legs, name=str(data.get("name") or "model"))

    def save(self, path: str | Path) -> Path:
        out = Path(path)
        out.write_text(json.dumps(self.to_dict(), indent=2))
        return out

    @classmethod
    def load(cls, path: str | Path) -> MotionModel:
        try:
            return cls.from_dict(json.loads(Path(path).read_text()))
        except (OSError, ValueError) as error:
            raise ConfigError("model", f"{path}: {error}") from None


def thesis_model(stage: int = 4, forward_noise: str = DEFAULT_FORWARD_NOISE_ORDER) -> MotionModel:
    """The thesis's stage as a motion model: a side leg only turns (by 25 degrees, or by up to 90
    from stage 2), the middle leg advances a step, turned from stage 4 by -45 U1 + 45 U2 (a
    triangle on [-45, 45]) after the move (or before it, ``forward_noise="before"``)."""
    noise, params = noise_for_stage(stage, forward_noise), DEFAULT_PARAMS
    none = Distribution.point(0.0)
    if noise.random_rotation:
        turn = noise.random_rotation_max_deg
        left, right = Distribution.uniform(-turn, 0.0), Distribution.uniform(0.0, turn)
    else:
        left, right = Distribution.point(-params.rotation_deg), Distribution.point(params.rotation_deg)
    drift = none
    if noise.forward_noise:
        f = noise.forward_rotation_max_deg
        drift = Distribution.triangular(-f, 0.0, f)
    step = Distribution.point(params.step_length)
    middle = (
        LegMotion(drift, step, none)
        if noise.forward_noise_order == "before"
        else LegMotion(none, step, drift)
    )
    return MotionModel(
        left=LegMotion(left, none, none),
        middle=middle,
        right=LegMotion(right, none, none),
        name=f"thesis stage {stage} (forward noise {forward_noise})",
    )


def normal_model(values: dict[str, dict[str, tuple[float, float]]], name: str = "model") -> MotionModel:
    """A model of normals: ``{leg: {component: (mean, sd)}}`` (a fit's, or a hidden truth's)."""
    legs = {leg: LegMotion(**{c: Distribution.normal(*values[leg][c]) for c in COMPONENTS}) for leg in LEGS}
    return MotionModel(**legs, name=name)
