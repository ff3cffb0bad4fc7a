"""How likely a measured part of a fire is under a distribution, measured with normal error:
finite for every model, so that a point mass or a bounded noise (the thesis's) can be compared
with a fit on real, noisy fires."""

from __future__ import annotations

import math

import numpy as np

from lcn_core.sim.motion import Distribution

SMOOTHING_GRID = 401  # quadrature points for a smoothed triangular density


def smoothed_logpdf(distribution: Distribution, x: np.ndarray, resolution: float) -> np.ndarray:
    """Log density of a measurement ``x`` of a value drawn from ``distribution`` and taken with
    normal error of sd ``resolution``."""
    from scipy import stats  # for the fit; the dashboard imports this module without it

    x = np.asarray(x, dtype=np.float64)
    kind, a, b = distribution.kind, distribution.a, distribution.b
    if kind in ("normal", "point"):
        return stats.norm.logpdf(x, distribution.mean, math.hypot(distribution.sd, resolution))
    if kind == "uniform":
        low, high = min(a, b), max(a, b)
        if high - low < 1e-12:
            return stats.norm.logpdf(x, low, resolution)
        mass = stats.norm.cdf((x - low) / resolution) - stats.norm.cdf((x - high) / resolution)
        return np.log(np.maximum(mass, 1e-300)) - math.log(high - low)
    if b == 0.0:
        return stats.norm.logpdf(x, a, resolution)
    grid = np.linspace(a - b, a + b, SMOOTHING_GRID)
    weights = b - np.abs(grid - a)
    weights = weights / weights.sum()
    density = (weights[None, :] * stats.norm.pdf(x[:, None], grid[None, :], resolution)).sum(axis=1)
    return np.log(np.maximum(density, 1e-300))
