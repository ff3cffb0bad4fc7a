"""What a histogram of a fit beside the thesis's model draws (the panel's Identify page): each
leg and part's range, and the fitted and the thesis's densities over it. Computed here, so the
browser draws and never re-derives a density."""

from __future__ import annotations

from typing import Any

import numpy as np

from lcn_core.sim.motion import COMPONENTS, LEGS, MotionModel

POINTS = 121  # samples of each curve across the range


def density_curves(
    measured: dict[str, dict[str, list[float]]], fitted: MotionModel, thesis: MotionModel | None
) -> dict[str, dict[str, dict[str, Any]]]:
    """Per leg and part: ``low``, ``high`` (the measured values and any point value, padded by a
    tenth), ``x`` and the ``fitted`` and ``thesis`` densities at it (a point's is zero: it is
    drawn as a line at its value)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for leg in LEGS:
        out[leg] = {}
        for part in COMPONENTS:
            models = [fitted.leg(leg).component(part)]
            if thesis is not None:
                models.append(thesis.leg(leg).component(part))
            points = [d.a for d in models if d.kind == "point"]
            values = [*measured.get(leg, {}).get(part, []), *points]
            if not values:
                out[leg][part] = {"low": None, "high": None, "x": [], "fitted": [], "thesis": []}
                continue
            low, high = min(values), max(values)
            if high - low < 1:
                low, high = low - 1, high + 1
            pad = (high - low) * 0.1
            x = np.linspace(low - pad, high + pad, POINTS)
            out[leg][part] = {
                "low": float(x[0]),
                "high": float(x[-1]),
                "x": x.tolist(),
                "fitted": models[0].density(x).tolist(),
                "thesis": models[1].density(x).tolist() if thesis is not None else [],
            }
    return out
