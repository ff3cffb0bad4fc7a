"""How one fire of each leg moves the robot: a turn before the move, an advance along the new
heading, and a turn after it, each a distribution. The simulator's dynamics read this and
nothing else (docs/identification.md, "The motion model").

Units and conventions are the simulator's: positions in simulator units, angles in degrees, a
forward move of ``s`` from heading ``a`` goes to ``(x - s sin a, y + s cos a)``, and the body
angle grows anticlockwise.

The thesis's four randomness stages are instances (:func:`thesis_model`), built from the
stage's :class:`~lcn_core.sim.noise.NoiseSpec` and :class:`~lcn_core.sim.params.SwimmerParams`;
the way each distribution turns uniforms into values (:meth:`Distribution.from_uniforms`)
reproduces the thesis listing's arithmetic exactly, so its episodes stay bit for bit the same.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from lcn_core.errors import ConfigError, require_choice, require_finite
from lcn_core.sim.noise import DEFAULT_FORWARD_NOISE_ORDER, noise_for_stage
from lcn_core.sim.params import DEFAULT_PARAMS, LEGS_BY_K, SwimmerParams

LEGS = tuple(LEGS_BY_K.values())  # "left", "middle", "right": the thesis's k = 1, 2, 3 (action k - 1)
COMPONENTS = ("pre_turn_deg", "advance", "post_turn_deg")
DistributionKind = Literal["point", "uniform", "triangular", "normal"]
PARAMETER_NAMES: dict[str, tuple[str, ...]] = {
    "point": ("value",),
    "uniform": ("from", "to"),
    "triangular": ("centre", "half_width"),
    "normal": ("mean", "sd"),
}
UNIFORMS_USED = {"point": 0, "uniform": 1, "triangular": 2, "normal": 2}


@dataclass(frozen=True)
class Distribution:
    """``point`` (value); ``uniform`` from ``a`` to ``b`` (``a + (b - a) U``); ``triangular``
    around ``a`` with half-width ``b`` (``a + (-b U1 + b U2)``, the thesis's forward noise);
    ``normal`` (mean ``a``, sd ``b``, from two uniforms by Box-Muller)."""

    kind: DistributionKind
    a: float
    b: float = 0.0

    @classmethod
    def point(cls, value: float) -> Distribution:
        return cls("point", float(value))

    @classmethod
    def uniform(cls, start: float, end: float) -> Distribution:
        return cls("uniform", float(start), float(end))

    @classmethod
    def triangular(cls, centre: float, half_width: float) -> Distribution:
        if half_width < 0:
            raise ConfigError("half_width", f"must be >= 0; got {half_width}")
        return cls("triangular", float(centre), float(half_width))

    @classmethod
    def normal(cls, mean: float, sd: float) -> Distribution:
        if sd < 0:
            raise ConfigError("sd", f"must be >= 0; got {sd}")
        return cls("normal", float(mean), float(sd)) if sd > 0 else cls.point(mean)  # no draws for a constant

    @property
    def uniforms(self) -> int:
        """How many uniforms one value takes."""
        return UNIFORMS_USED[self.kind]

    @property
    def mean(self) -> float:
        return (self.a + self.b) / 2 if self.kind == "uniform" else self.a

    def density(self, x: np.ndarray) -> np.ndarray:
        """The probability density at ``x`` (a point has none to draw: zeros)."""
        x = np.asarray(x, dtype=np.float64)
        if self.kind == "normal":
            return np.exp(-0.5 * ((x - self.a) / self.b) ** 2) / (self.b * math.sqrt(2 * math.pi))
        if self.kind == "uniform":
            low, high = sorted((self.a, self.b))
            return np.where((x >= low) & (x <= high), 1.0 / (high - low), 0.0) if high > low else 0.0 * x
        if self.kind == "triangular":
            return np.maximum(0.0, self.b - np.abs(x - self.a)) / self.b**2 if self.b > 0 else 0.0 * x
        return np.zeros_like(x)

    @property
    def sd(self) -> float:
        if self.kind == "point":
            return 0.0
        if self.kind == "uniform":
            return abs(self.b - self.a) / math.sqrt(12)
        if self.kind == "triangular":
            return self.b / math.sqrt(6)
        return self.b

    def from_uniforms(self, u: np.ndarray) -> np.ndarray:
        """Values from ``uniforms`` rows of uniforms in [0, 1) (shape (uniforms, n))."""
        if self.kind == "point":
            return np.full(u.shape[1] if u.ndim == 2 else 1, self.a)
        if self.kind == "uniform":
            return self.a + (self.b - self.a) * u[0]
        if self.kind == "triangular":
            return self.a + (-self.b * u[0] + self.b * u[1])
        return self.a + self.b * np.sqrt(-2.0 * np.log1p(-u[0])) * np.cos(2.0 * math.pi * u[1])

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        return self.from_uniforms(rng.random((max(self.uniforms, 1), size)))

    def discretised(self, points: int = 2001) -> tuple[np.ndarray, np.ndarray]:
        """Values and their probabilities on a grid (the oracle's transition kernels)."""
        if self.kind == "point" or self.sd == 0.0:
            return np.array([self.mean]), np.array([1.0])
        if self.kind == "uniform":
            return np.linspace(self.a, self.b, points), np.full(points, 1.0 / points)
        if self.kind == "triangular":
            s = np.linspace(-self.b, self.b, points)
            p = self.b - np.abs(s)
            return self.a + s, p / p.sum()
        s = np.linspace(-4.0, 4.0, points)
        p = np.exp(-0.5 * s * s)
        return self.a + self.b * s, p / p.sum()

    def quadrature(self, points: int = 9) -> tuple[np.ndarray, np.ndarray]:
        """A few values and probabilities that stand for the distribution (an advance in the
        oracle, where each value costs a move operator): Gauss-Hermite for a normal, equal-mass
        midpoints otherwise."""
        if self.kind == "point" or self.sd == 0.0:
            return np.array([self.mean]), np.array([1.0])
        if self.kind == "normal":
            nodes, weights = np.polynomial.hermite_e.hermegauss(points)
            return self.a + self.b * nodes, weights / weights.sum()
        values, probs = self.discretised()
        cumulative = np.cumsum(probs)
        quantiles = (np.arange(points) + 0.5) / points
        return values[np.searchsorted(cumulative, quantiles).clip(0, len(values) - 1)], np.full(
            points, 1 / points
        )

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, **dict(zip(PARAMETER_NAMES[self.kind], (self.a, self.b), strict=False))}

    @classmethod
    def from_dict(cls, data: Any, where: str) -> Distribution:
        if not isinstance(data, dict):
            raise ConfigError(where, f"must be an object with a kind; got {data!r}")
        kind = require_choice(f"{where}.kind", data.get("kind"), tuple(PARAMETER_NAMES))
        values = [require_finite(f"{where}.{name}", data.get(name)) for name in PARAMETER_NAMES[kind]]
        return getattr(cls, kind)(*values)


NO_MOTION = Distribution.point(0.0)


@dataclass(frozen=True)
class LegMotion:
    pre_turn_deg: Distribution = NO_MOTION
    advance: Distribution = NO_MOTION
    post_turn_deg: Distribution = NO_MOTION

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

    def by_action(self) -> tuple[LegMotion, LegMotion, LegMotion]:
        """The legs in the simulator's action order (0 left, 1 middle, 2 right)."""
        return self.left, self.middle, self.right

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
        return cls.from_dict(read_model_file(path))


def read_model_file(path: str | Path) -> Any:
    """A model file's JSON, or a ConfigError naming the ``model`` setting."""
    try:
        return json.loads(Path(path).read_text())
    except OSError as error:
        raise ConfigError("model", f"cannot read {path}: {error.strerror or error}") from None
    except ValueError as error:
        raise ConfigError("model", f"{path} is not JSON: {error}") from None


@dataclass(frozen=True)
class MotionEnsemble:
    """Plausible robots, one per episode: each episode moves by a variant drawn at its reset, so
    a policy trained on it is robust to what the fires have not pinned down
    (:func:`lcn_core.identification.uncertainty.plausible_models` draws them from a fit's
    intervals). ``nominal`` (the fit itself) is what the oracle and the reports plan for."""

    nominal: MotionModel
    variants: tuple[MotionModel, ...]

    def __post_init__(self) -> None:
        if not self.variants:
            raise ConfigError("variants", "must hold at least one model")

    @property
    def name(self) -> str:
        return f"{self.nominal.name} ({len(self.variants)} plausible variants)"

    def to_dict(self) -> dict[str, Any]:
        return {**self.nominal.to_dict(), "variants": [m.to_dict() for m in self.variants]}

    @classmethod
    def from_dict(cls, data: Any) -> MotionEnsemble:
        variants = data.get("variants") if isinstance(data, dict) else None
        if not isinstance(variants, list) or not variants:
            raise ConfigError("model.variants", "must be a non-empty list of models")
        return cls(MotionModel.from_dict(data), tuple(MotionModel.from_dict(v) for v in variants))


def motion_from_dict(data: Any) -> MotionModel | MotionEnsemble:
    """A model's JSON, or an ensemble's (a model with ``variants``)."""
    if isinstance(data, dict) and "variants" in data:
        return MotionEnsemble.from_dict(data)
    return MotionModel.from_dict(data)


def load_motion(path: str | Path) -> MotionModel | MotionEnsemble:
    return motion_from_dict(read_model_file(path))


def thesis_model(
    stage: int = 4, forward_noise: str = DEFAULT_FORWARD_NOISE_ORDER, params: SwimmerParams = DEFAULT_PARAMS
) -> MotionModel:
    """The thesis's stage as a motion model: a side leg only turns (by 25 degrees, from stage 2
    by up to 90), the middle leg advances a step, turned from stage 4 by -45 U1 + 45 U2 after
    the move (or before it, ``forward_noise="before"``)."""
    noise = noise_for_stage(stage, forward_noise)
    if noise.random_rotation:
        turn = noise.random_rotation_max_deg
        left, right = Distribution.uniform(0.0, -turn), Distribution.uniform(0.0, turn)
    else:
        left, right = Distribution.point(-params.rotation_deg), Distribution.point(params.rotation_deg)
    drift = Distribution.triangular(0.0, noise.forward_rotation_max_deg) if noise.forward_noise else NO_MOTION
    step = Distribution.point(params.step_length)
    before = noise.forward_noise_order == "before"
    middle = LegMotion(drift, step, NO_MOTION) if before else LegMotion(NO_MOTION, step, drift)
    return MotionModel(
        left=LegMotion(pre_turn_deg=left),
        middle=middle,
        right=LegMotion(pre_turn_deg=right),
        name=f"thesis stage {stage} (forward noise {forward_noise})",
    )


def normal_model(values: dict[str, dict[str, tuple[float, float]]], name: str = "model") -> MotionModel:
    """A model of normals: ``{leg: {component: (mean, sd)}}`` (a fit's, or a hidden truth's)."""
    legs = {leg: LegMotion(**{c: Distribution.normal(*values[leg][c]) for c in COMPONENTS}) for leg in LEGS}
    return MotionModel(**legs, name=name)
