"""One part of a leg's motion as a distribution: the kinds a motion model uses, how each turns
uniforms into values (the thesis listing's arithmetic, so its episodes stay bit for bit the
same), and the grids and quadratures the oracle plans with (docs/identification.md, "The motion
model")."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from lcn_core.errors import ConfigError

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
