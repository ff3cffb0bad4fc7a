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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lcn_core.errors import ConfigError, require_choice
from lcn_core.settings import parse
from lcn_core.sim.distribution import Distribution
from lcn_core.sim.motion_file import LegFile, MotionEnsembleFile, MotionModelFile
from lcn_core.sim.noise import DEFAULT_FORWARD_NOISE_ORDER, noise_for_stage
from lcn_core.sim.params import DEFAULT_PARAMS, LEGS_BY_K, SwimmerParams

LEGS = tuple(LEGS_BY_K.values())  # "left", "middle", "right": the thesis's k = 1, 2, 3 (action k - 1)
COMPONENTS = ("pre_turn_deg", "advance", "post_turn_deg")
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

    @classmethod
    def from_record(cls, record: LegFile) -> LegMotion:
        return cls(
            record.pre_turn_deg.distribution(),
            record.advance.distribution(),
            record.post_turn_deg.distribution(),
        )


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
    def from_record(cls, record: MotionModelFile) -> MotionModel:
        legs = {leg: LegMotion.from_record(getattr(record.legs, leg)) for leg in LEGS}
        return cls(**legs, name=record.name)

    @classmethod
    def from_dict(cls, data: Any) -> MotionModel:
        """A model from its JSON (a model file's, a spec's ``model``), or a ConfigError naming
        the bad key under ``model.``."""
        return cls.from_record(parse(MotionModelFile, data, "model.", whole="model"))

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
        record = parse(MotionEnsembleFile, data, "model.", whole="model")
        return cls(
            MotionModel.from_record(record), tuple(MotionModel.from_record(v) for v in record.variants)
        )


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
