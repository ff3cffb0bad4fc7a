"""The maximum-likelihood fit of every leg's motion from fires, with 95 % profile-likelihood
intervals, a held-out comparison against the thesis's model, and warnings that name what the
data cannot determine (docs/identification.md).

Each part of a leg's motion (turn before, advance, turn after) is a normal distribution; its
maximum-likelihood mean and sd are the sample mean and the sample sd with divisor n. The 95 %
intervals are the profile-likelihood ones: every value whose likelihood-ratio statistic
against the fit stays below the chi-square(1) quantile 3.84 (for the mean, with the sd
maximised out; for the sd, with the mean at its fit).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lcn_core.confidence import LIKELIHOOD_RATIO_95
from lcn_core.identification.fires import Fire, decompose
from lcn_core.identification.likelihood import smoothed_logpdf
from lcn_core.sim.motion import (
    COMPONENTS,
    LEGS,
    Distribution,
    LegMotion,
    MotionModel,
    thesis_model,
)

MIN_FIRES = 10  # per leg: fewer and its parameters are reported as not determined
HELD_OUT_EVERY = 5  # every fifth fire is kept out of the fit and scores the models
RESOLUTION = {"pre_turn_deg": 1.0, "advance": 0.5, "post_turn_deg": 1.0}  # a measurement's error (sd)
# a decomposed part this close to 0 is arithmetic's rounding (a leg with no turn gives 1e-13s),
# nine orders below any measurement's resolution: it is 0
ROUNDING = 1e-9


@dataclass(frozen=True)
class ParameterFit:
    fires: int
    mean: float | None
    sd: float | None
    mean_ci95: tuple[float, float] | None
    sd_ci95: tuple[float, float] | None
    determined: bool
    trends: dict[str, dict[str, Any]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        out = {
            "mean": self.mean,
            "sd": self.sd,
            "mean_ci95": None if self.mean_ci95 is None else list(self.mean_ci95),
            "sd_ci95": None if self.sd_ci95 is None else list(self.sd_ci95),
            "determined": self.determined,
            "fires": self.fires,
        }
        out.update(self.trends)
        return out


@dataclass(frozen=True)
class Identification:
    legs: dict[str, dict[str, ParameterFit]]
    fires: int
    heldout_loglik: dict[str, Any]
    warnings: list[str]
    model: MotionModel
    measured: dict[str, dict[str, list[float]]] = field(default_factory=dict)  # per leg and part
    thesis: MotionModel | None = None

    def to_dict(self, with_measurements: bool = False) -> dict[str, Any]:
        """The fit as JSON; ``with_measurements``: also every measured value and the thesis model
        (what a histogram of the fit against the thesis needs)."""
        out = {
            "legs": {leg: {c: fit.to_dict() for c, fit in parts.items()} for leg, parts in self.legs.items()},
            "fires": self.fires,
            "heldout_loglik": self.heldout_loglik,
            "warnings": self.warnings,
        }
        if with_measurements:
            out["measured"] = self.measured
            out["thesis"] = None if self.thesis is None else self.thesis.to_dict()
        return out

    def model_dict(self) -> dict[str, Any]:
        """The fitted model's JSON carrying every part's interval (``intervals``), so a training
        can draw plausible models from the one file (``MotionModel.from_dict`` ignores them)."""
        keep = ("mean", "sd", "mean_ci95", "sd_ci95", "determined", "fires")
        intervals = {
            leg: {part: {key: fit.to_dict()[key] for key in keep} for part, fit in parts.items()}
            for leg, parts in self.legs.items()
        }
        return {**self.model.to_dict(), "intervals": intervals}

    def save_model(self, path: str | Path) -> Path:
        out = Path(path)
        out.write_text(json.dumps(self.model_dict(), indent=2))
        return out


def mean_interval(values: np.ndarray) -> tuple[float, float]:
    """All means whose profile likelihood ratio is below 3.84: x̄ ± σ̂ √(exp(3.84 / n) − 1)."""
    n, centre, spread = len(values), float(values.mean()), float(values.std())
    half = spread * math.sqrt(math.expm1(LIKELIHOOD_RATIO_95 / n))
    return centre - half, centre + half


def sd_interval(values: np.ndarray) -> tuple[float, float]:
    """All sds with n (r − 1 − ln r) <= 3.84, r = σ̂² / σ² (the mean at its fit)."""
    from scipy import optimize  # SciPy for the fit, not for the dashboard that imports this module

    n, fitted = len(values), float(values.std())
    if fitted == 0.0:
        return 0.0, 0.0

    def excess(sd: float) -> float:
        ratio = fitted**2 / sd**2
        return n * (ratio - 1.0 - math.log(ratio)) - LIKELIHOOD_RATIO_95

    low = optimize.brentq(excess, fitted * 1e-6, fitted)
    high_bracket = fitted * 2.0
    while excess(high_bracket) < 0:
        high_bracket *= 2.0
    return low, optimize.brentq(excess, fitted, high_bracket)


def _trend(values: np.ndarray, drive: np.ndarray, name: str) -> dict[str, dict[str, Any]]:
    """How the part grows with the on-time or the power, where they vary: slope with its 95 % interval."""
    from scipy import stats

    known = np.isfinite(drive) & np.isfinite(values)
    if len(np.unique(drive[known])) < 2 or known.sum() < 3:
        return {}
    fit = stats.linregress(drive[known], values[known])
    half = float(stats.t.ppf(0.975, known.sum() - 2) * fit.stderr)
    return {
        f"per_{name}": {
            "slope": float(fit.slope),
            "slope_ci95": [float(fit.slope) - half, float(fit.slope) + half],
            "intercept": float(fit.intercept),
        }
    }


def fit_part(values: np.ndarray, on_time: np.ndarray, power: np.ndarray) -> ParameterFit:
    measured = np.isfinite(values)
    v = values[measured]
    v = np.where(np.abs(v) <= ROUNDING, 0.0, v)
    if len(v) >= 2 and not v.any():  # the data shows the part is not there: a point at 0
        return ParameterFit(len(v), 0.0, 0.0, (0.0, 0.0), (0.0, 0.0), len(v) >= MIN_FIRES)
    trends = {**_trend(values, on_time, "on_time_s"), **_trend(values, power, "power_w")}
    if len(v) < 2:
        mean = float(v[0]) if len(v) else None
        return ParameterFit(len(v), mean, None, None, None, False, trends)
    return ParameterFit(
        len(v),
        float(v.mean()),
        float(v.std()),
        mean_interval(v),
        sd_interval(v),
        len(v) >= MIN_FIRES,
        trends,
    )


def _fit_legs(parts: dict[str, np.ndarray]) -> dict[str, dict[str, ParameterFit]]:
    out = {}
    for k, leg in enumerate(LEGS, start=1):
        mine = parts["leg"] == k
        out[leg] = {
            c: fit_part(parts[c][mine], parts["on_time_s"][mine], parts["power_w"][mine]) for c in COMPONENTS
        }
    return out


def _model(legs: dict[str, dict[str, ParameterFit]], name: str) -> MotionModel:
    """The fit as a model; a part never measured (a leg that does not advance has no separate
    turn after) is a point at 0."""

    def part(fit: ParameterFit) -> Distribution:
        if fit.mean is None:
            return Distribution.point(0.0)
        return Distribution.normal(fit.mean, fit.sd or 0.0)  # sd 0: a point

    motions = {leg: LegMotion(**{c: part(legs[leg][c]) for c in COMPONENTS}) for leg in LEGS}
    return MotionModel(**motions, name=name)


def loglik(model: MotionModel, parts: dict[str, np.ndarray]) -> float:
    """Mean log-likelihood per fire of the measured parts, each measured with RESOLUTION's error."""
    total = np.zeros(len(parts["leg"]))
    for k, leg in enumerate(LEGS, start=1):
        mine = parts["leg"] == k
        for c in COMPONENTS:
            values = parts[c][mine]
            measured = np.isfinite(values)
            logs = np.zeros(len(values))
            logs[measured] = smoothed_logpdf(model.leg(leg).component(c), values[measured], RESOLUTION[c])
            total[mine] += logs
    return float(total.mean()) if len(total) else math.nan


ENOUGH_PER_LEG = 100  # fires a leg: where bench_identify's intervals held the truth 93 % of the time


def widths(fires: Sequence[Fire]) -> dict[str, Any]:
    """How far the fires so far pin each part down: per leg and part, the fires, the mean and
    the half-width of its 95 % interval (None: not measured yet), without the held-out scoring
    :func:`identify` adds (cheap enough to show live while an explore run collects fires)."""
    legs = _fit_legs(decompose(fires))
    out = {
        leg: {
            part: {
                "fires": fit.fires,
                "mean": fit.mean,
                "half_width": None if fit.mean_ci95 is None else (fit.mean_ci95[1] - fit.mean_ci95[0]) / 2,
                "determined": fit.determined,
            }
            for part, fit in parts.items()
        }
        for leg, parts in legs.items()
    }
    fewest = min(parts["advance"].fires for parts in legs.values())
    return {
        "fires": len(fires),
        "legs": out,
        "enough_per_leg": ENOUGH_PER_LEG,
        "ready": fewest >= ENOUGH_PER_LEG,
    }


def identify(
    fires: Sequence[Fire], thesis: MotionModel | None = None, name: str = "identified"
) -> Identification:
    """Fit every leg's motion from ``fires``; score it against ``thesis`` (stage 4's by
    default) on every fifth fire, held out of a second fit made for that purpose."""
    thesis = thesis or thesis_model(4)
    parts = decompose(fires)
    legs = _fit_legs(parts)
    warnings = []
    for leg in LEGS:
        count = legs[leg]["advance"].fires
        if count < MIN_FIRES:
            warnings.append(
                f"{leg}: {count} fire(s); pre_turn_deg, advance and post_turn_deg of {leg} are not "
                f"determined (at least {MIN_FIRES} are needed)"
            )
        elif legs[leg]["post_turn_deg"].fires < MIN_FIRES:
            warnings.append(
                f"{leg}.post_turn_deg: not determined: the {leg} leg hardly advances, so its whole turn "
                "is counted as pre_turn_deg"
            )
    held_out = np.arange(len(parts["leg"])) % HELD_OUT_EVERY == HELD_OUT_EVERY - 1
    scores: dict[str, Any] = {"model": None, "thesis": None, "fires": int(held_out.sum())}
    if held_out.any() and (~held_out).sum() >= 2:
        train = {key: value[~held_out] for key, value in parts.items()}
        test = {key: value[held_out] for key, value in parts.items()}
        scores["model"] = loglik(_model(_fit_legs(train), name), test)
        scores["thesis"] = loglik(thesis, test)
        scores["thesis_model"] = thesis.name
    measured = {
        leg: {
            c: [round(float(v), 4) for v in parts[c][parts["leg"] == k] if np.isfinite(v)] for c in COMPONENTS
        }
        for k, leg in enumerate(LEGS, start=1)
    }
    return Identification(legs, len(parts["leg"]), scores, warnings, _model(legs, name), measured, thesis)
