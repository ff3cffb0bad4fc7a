"""The explore controller: fires legs to collect identification data quickly and safely. Inside
a safe disc around the workspace's centre it fires a leg at random (each leg as often, from
whatever heading the robot has, so turns and advances are sampled everywhere); outside it steers
back towards the centre (turn towards it, advance when it is ahead), so the robot stays well
inside the workspace whatever its real motion is."""

from __future__ import annotations

import numpy as np

from lcn_core.sim import dynamics
from lcn_core.sim.params import DEFAULT_PARAMS, SwimmerParams

SAFE_SHARE = 0.55  # of the circle's radius: beyond it the robot is brought back
AHEAD_DEG = 30.0  # the centre within this of the heading: advance towards it


class ExploreRule:
    kind = "explore"

    def __init__(self, seed: int = 0, params: SwimmerParams = DEFAULT_PARAMS) -> None:
        self.rng = np.random.default_rng(seed)
        self.params = params

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for observations ``[d, angle, x, y, a, xt, yt]`` (simulator units, degrees)."""
        obs = np.asarray(obs, dtype=np.float64)
        actions = self.rng.integers(0, 3, size=len(obs))
        circle = self.params.circle
        for i, (x, y, a) in enumerate(obs[:, 2:5]):
            if np.hypot(x - circle.cx, y - circle.cy) <= SAFE_SHARE * circle.radius:
                continue
            hx, hy = dynamics.heading(float(a))
            _, angle, _ = dynamics.measure(float(x), float(y), hx, hy, circle.cx, circle.cy)
            if abs(angle) <= AHEAD_DEG:
                actions[i] = 1
            else:  # positive: the centre is clockwise of the heading, and the left leg turns clockwise
                actions[i] = 0 if angle > 0 else 2
        return actions
