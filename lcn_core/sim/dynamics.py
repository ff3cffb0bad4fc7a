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
from lcn_core.sim.motion_plan import MotionPlan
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


def advance(
    x: float,
    y: float,
    a: float,
    hx: float,
    hy: float,
    action: int,
    u: tuple[float, ...],
    plan: MotionPlan,
) -> tuple[float, float, float, float, float]:
    """Pose and heading after ``action`` (``position_control``), given the current heading:
    the leg's turn before, its advance along the heading then, its turn after (the thesis's
    stages: :func:`lcn_core.sim.motion.thesis_model`). For an ensemble's plan ``action`` is the
    index ``3 variant + action``."""
    if plan.pre.nonzero:
        a = a + plan.pre.value(action, u)
        if plan.heading_after_pre:
            hx, hy = heading(a)
    if plan.advance.nonzero:
        step = plan.advance.value(action, u)
        x, y = x + step * hx, y + step * hy
    if plan.post.nonzero:
        a = a + plan.post.value(action, u)
    if plan.heading_at_end:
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
