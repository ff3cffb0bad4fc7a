"""Plausible robots from a fit's intervals: the models a policy should be robust to while the
fires have not pinned the robot down (docs/identification.md, "Training on what the data allows").

Each mean and sd is drawn, independently, from a split normal whose halves put the fit's 95 %
profile-likelihood interval at +-1.96 of their scale around the fitted value: an approximate
posterior that follows an interval's asymmetry (an sd's interval is skewed upwards). A normal's
mean and sd are asymptotically uncorrelated, so drawing them independently is the large-sample
picture; an sd is kept at 0 or above. A part without an interval (fewer than two fires of its
leg) keeps its fitted value, which the fit's warnings already name.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from lcn_core.confidence import Z_95
from lcn_core.errors import ConfigError
from lcn_core.sim.motion import COMPONENTS, LEGS, Distribution, LegMotion, MotionEnsemble, MotionModel

MAX_MODEL_SAMPLES = 256  # an ensemble's plan holds 3 values per variant and part


def intervals_of(fit: dict[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    """``{leg: {part: {"mean", "sd", "mean_ci95", "sd_ci95"}}}`` from an identified model's JSON
    (:meth:`~lcn_core.identification.fit.Identification.model_dict`), or a ConfigError saying
    what is missing."""
    legs = fit.get("intervals") if isinstance(fit, dict) else None
    if not isinstance(legs, dict) or not all(
        isinstance(legs.get(leg), dict) and "mean_ci95" in next(iter(legs[leg].values()), {}) for leg in LEGS
    ):
        raise ConfigError(
            "model_samples",
            "needs a model with the fit's intervals (an identification's model.json, or model_run)",
        )
    return legs


def _split_normal(rng: np.random.Generator, centre: float, interval: list[float] | None) -> float:
    if interval is None:
        return centre
    z = float(rng.standard_normal())
    low, high = interval
    scale = (high - centre) if z > 0 else (centre - low)
    return centre + z * max(scale, 0.0) / Z_95


def plausible_models(fit: dict[str, Any], count: int, seed: int = 0) -> MotionEnsemble:
    """``count`` models drawn from an identified model's intervals (see the module docstring),
    with the fitted model itself as the ensemble's nominal one."""
    if not 1 <= count <= MAX_MODEL_SAMPLES:
        raise ConfigError("model_samples", f"must be in [1, {MAX_MODEL_SAMPLES}]; got {count}")
    legs = intervals_of(fit)
    rng = np.random.default_rng(seed)

    def draw() -> MotionModel:
        motions = {}
        for leg in LEGS:
            parts = {}
            for part in COMPONENTS:
                p = legs[leg][part]
                if p.get("mean") is None:
                    parts[part] = Distribution.point(0.0)
                    continue
                mean = _split_normal(rng, p["mean"], p.get("mean_ci95"))
                sd = max(_split_normal(rng, p.get("sd") or 0.0, p.get("sd_ci95")), 0.0)
                parts[part] = Distribution.normal(mean, sd)
            motions[leg] = LegMotion(**parts)
        return MotionModel(**motions, name="plausible")

    return MotionEnsemble(MotionModel.from_dict(fit), tuple(draw() for _ in range(count)))
