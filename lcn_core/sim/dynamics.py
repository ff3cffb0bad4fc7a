"""The scalar swimmer math (thesis Program 2 ``position_control``, ``measurment``, ``reward``).

Plain floats and :mod:`math`, one environment at a time. :mod:`lcn_core.sim.batch` computes the
same expressions in the same order on arrays; the tests hold the two to identical trajectories.

Conventions (thesis 6.1, SPEC section 3):

- the body angle ``a`` is in degrees and is never wrapped in the dynamics; the heading is
  ``(-sin a, cos a)`` (the nose vertex direction), so ``a`` grows anticlockwise;
- the signed angle to the target is ``acos(h . v / |v|)`` in degrees, positive when
  ``det([h; v]) <= 0`` (target clockwise of the heading), negative otherwise, and 0 when the
  robot sits exactly on the target;
- the listing builds the heading from the rotated nose vertex minus the position; we use the
  unit vector ``(-sin a, cos a)`` directly, which is the same direction without the
  cancellation error of subtracting the position back out.
"""

from __future__ import annotations

import math

from lcn_core.sim.config import SwimmerConfig
from lcn_core.sim.rewards import RewardSpec

OUTCOME_NONE, OUTCOME_TARGET, OUTCOME_BOUNDARY, OUTCOME_TRUNCATED = 0, 1, 2, 3
OUTCOME_NAMES = {OUTCOME_TARGET: "target", OUTCOME_BOUNDARY: "boundary", OUTCOME_TRUNCATED: "truncated"}


def heading(a_deg: float) -> tuple[float, float]:
    """Unit heading ``(-sin a, cos a)`` of body angle ``a`` (degrees)."""
    r = math.radians(a_deg)
    return -math.sin(r), math.cos(r)


def wrap_angle(a_deg: float) -> float:
    """``a`` wrapped to [-180, 180), as reported in observations.

    ``a - 360 k`` is exact for the integer ``k``; only the rounding of ``(a + 180) / 360`` can
    land a value a rounding unit outside the interval, which the float32 observation absorbs.
    """
    return a_deg - 360.0 * math.floor((a_deg + 180.0) / 360.0)


def angle_increment(action: int, u: tuple[float, ...], config: SwimmerConfig) -> float:
    """Change of the body angle caused by ``action`` with this step's uniforms ``u``.

    Written as ``sign * rotation + forward * forward_rotation`` so that the batch code, which
    cannot branch per element, evaluates exactly the same floating-point expression.
    """
    noise = config.noise
    sign = float(action - 1)
    rotation = noise.random_rotation_max_deg * u[0] if noise.random_rotation else config.params.rotation_deg
    forward = 1.0 if action == 1 else 0.0
    if noise.forward_noise:
        f = noise.forward_rotation_max_deg
        extra = -f * u[1] + f * u[2]
    else:
        extra = 0.0
    return sign * rotation + forward * extra


def advance(
    x: float,
    y: float,
    a: float,
    hx: float,
    hy: float,
    action: int,
    u: tuple[float, ...],
    config: SwimmerConfig,
) -> tuple[float, float, float, float, float]:
    """Pose and heading after ``action`` (``position_control``), given the current heading."""
    da = angle_increment(action, u, config)
    step = config.params.step_length
    if config.noise.forward_noise_order == "before":
        a = a + da
        hx, hy = heading(a)
        if action == 1:
            x, y = x + step * hx, y + step * hy
        return x, y, a, hx, hy
    if action == 1:
        x, y = x + step * hx, y + step * hy
    a = a + da
    hx, hy = heading(a)
    return x, y, a, hx, hy


def measure(x: float, y: float, hx: float, hy: float, xt: float, yt: float) -> tuple[float, float, float]:
    """Distance to the target, signed angle (degrees) and its cosine (``measurment``)."""
    dx, dy = xt - x, yt - y
    d = math.sqrt(dx * dx + dy * dy)
    if d > 0.0:
        c = max(min((hx * dx + hy * dy) / d, 1.0), -1.0)
        angle = math.degrees(math.acos(c))
        if hx * dy - hy * dx > 0.0:
            angle = -angle
        return d, angle, c
    return d, 0.0, 1.0


def shaping_reward(d: float, pre_d: float, cos_angle: float, spec: RewardSpec) -> float:
    """r1 + r2 + r3 of a non-terminal step (``reward``) plus the potential term (0 for the
    thesis presets, and adding +-0.0 to their whole-number sums changes nothing)."""
    if d < pre_d:
        r1 = spec.closer
    elif d > pre_d:
        r1 = spec.farther
    else:
        r1 = spec.unchanged
    r2 = spec.angle_good if cos_angle > spec.cos_threshold else spec.angle_bad
    return r1 + r2 + spec.per_step + spec.potential * (pre_d - spec.potential_gamma * d)


def outcome(x: float, y: float, d: float, config: SwimmerConfig) -> int:
    """OUTCOME_BOUNDARY if outside the circle (checked first, as ``getReward`` does), else
    OUTCOME_TARGET within the proximity, else OUTCOME_NONE."""
    c = config.params.circle
    ox, oy = x - c.cx, y - c.cy
    if ox * ox + oy * oy > c.radius * c.radius:
        return OUTCOME_BOUNDARY
    if d < config.params.proximity:
        return OUTCOME_TARGET
    return OUTCOME_NONE


def step_reward(outcome_code: int, d: float, pre_d: float, cos_angle: float, spec: RewardSpec) -> float:
    """The reward of a step: the terminal value replaces the shaping terms."""
    if outcome_code == OUTCOME_BOUNDARY:
        return spec.outside
    if outcome_code == OUTCOME_TARGET:
        return spec.at_target + spec.potential * pre_d
    return shaping_reward(d, pre_d, cos_angle, spec)
