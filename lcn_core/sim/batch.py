"""The swimmer math on numpy arrays: the same expressions as :mod:`lcn_core.sim.dynamics`.

Each function works in place on caller-owned float64 arrays and takes scratch buffers, so the
vector environment's step allocates almost nothing. A move's parts are the motion plan's values
per action, taken for each env by its action and evaluated with the scalar's expressions in the
scalar's order, so both paths round identically.
"""

from __future__ import annotations

import numpy as np

from lcn_core.sim.config import SwimmerConfig
from lcn_core.sim.motion_plan import MotionPlan


def heading_into(a: np.ndarray, hx: np.ndarray, hy: np.ndarray, scratch: np.ndarray) -> None:
    """``hx, hy = -sin(a), cos(a)`` with ``a`` in degrees."""
    np.radians(a, out=scratch)
    np.sin(scratch, out=hx)
    np.negative(hx, out=hx)
    np.cos(scratch, out=hy)


def advance_into(
    x: np.ndarray,
    y: np.ndarray,
    a: np.ndarray,
    hx: np.ndarray,
    hy: np.ndarray,
    actions: np.ndarray,
    u: np.ndarray | None,
    plan: MotionPlan,
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """Apply ``actions`` (int array) to the poses in place; ``u`` is (draws, n) uniforms. The
    scalar :func:`lcn_core.sim.dynamics.advance`'s steps, element-wise."""
    part, move, tmp = scratch
    if plan.pre.nonzero:
        plan.pre.values_into(actions, u, part, tmp)
        np.add(a, part, out=a)
        if plan.heading_after_pre:
            heading_into(a, hx, hy, tmp)
    if plan.advance.nonzero:
        plan.advance.values_into(actions, u, part, tmp)
        np.multiply(part, hx, out=move)
        np.add(x, move, out=x)
        np.multiply(part, hy, out=move)
        np.add(y, move, out=y)
    if plan.post.nonzero:
        plan.post.values_into(actions, u, part, tmp)
        np.add(a, part, out=a)
    if plan.heading_at_end:
        heading_into(a, hx, hy, tmp)


def measure_into(
    x: np.ndarray,
    y: np.ndarray,
    hx: np.ndarray,
    hy: np.ndarray,
    xt: np.ndarray,
    yt: np.ndarray,
    d: np.ndarray,
    cos_angle: np.ndarray,
    angle: np.ndarray,
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """Distance, cosine of the angle and the signed angle in degrees (``measurment``).

    ``angle`` may be a float32 view (an observation column). The one expression that differs
    from the scalar path is ``arccos`` (numpy's SIMD kernel, not libm): it can change the
    angle's last float64 bit, never a reward or an episode end, which use the cosine.
    """
    dx, dy, t = scratch
    np.subtract(xt, x, out=dx)
    np.subtract(yt, y, out=dy)
    np.multiply(dx, dx, out=d)
    np.multiply(dy, dy, out=t)
    np.add(d, t, out=d)
    np.sqrt(d, out=d)
    np.multiply(hx, dx, out=cos_angle)
    np.multiply(hy, dy, out=t)
    np.add(cos_angle, t, out=cos_angle)  # dot = hx*dx + hy*dy
    np.multiply(hy, dx, out=t)
    np.multiply(hx, dy, out=dy)
    np.subtract(dy, t, out=dy)  # det = hx*dy - hy*dx
    with np.errstate(invalid="ignore", divide="ignore"):
        np.divide(cos_angle, d, out=cos_angle)
    np.fmin(cos_angle, 1.0, out=cos_angle)  # NaN (robot exactly on the target) -> 1 -> angle 0
    np.maximum(cos_angle, -1.0, out=cos_angle)
    np.arccos(cos_angle, out=dx)
    np.degrees(dx, out=dx)
    np.negative(dx, out=dx, where=dy > 0.0)
    np.copyto(angle, dx, casting="same_kind")


def reward_into(
    x: np.ndarray,
    y: np.ndarray,
    d: np.ndarray,
    pre_d: np.ndarray,
    cos_angle: np.ndarray,
    config: SwimmerConfig,
    reward: np.ndarray,
    outside: np.ndarray,
    at_target: np.ndarray,
    scratch: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> None:
    """The step reward and the two episode ends (``getReward`` and ``reward``).

    Terminal values replace the shaping terms; outside the circle is applied last so it wins,
    as ``getReward`` checks it first.
    """
    spec, params = config.reward, config.params
    t1, t2, mask = scratch[0], scratch[1], scratch[2].view(np.bool_)[: x.shape[0]]
    np.copyto(reward, spec.unchanged)
    np.less(d, pre_d, out=mask)
    np.copyto(reward, spec.closer, where=mask)
    np.greater(d, pre_d, out=mask)
    np.copyto(reward, spec.farther, where=mask)
    np.copyto(t1, spec.angle_bad)
    np.greater(cos_angle, spec.cos_threshold, out=mask)
    np.copyto(t1, spec.angle_good, where=mask)
    np.add(reward, t1, out=reward)
    np.add(reward, spec.per_step, out=reward)
    if spec.potential:  # skipped for the thesis presets: the term is 0 there (four array passes saved)
        np.multiply(d, spec.potential_gamma, out=t1)
        np.subtract(pre_d, t1, out=t1)
        np.multiply(t1, spec.potential, out=t1)
        np.add(reward, t1, out=reward)
    c = params.circle
    np.subtract(x, c.cx, out=t1)
    np.multiply(t1, t1, out=t1)
    np.subtract(y, c.cy, out=t2)
    np.multiply(t2, t2, out=t2)
    np.add(t1, t2, out=t1)
    np.greater(t1, c.radius * c.radius, out=outside)
    np.less(d, params.proximity, out=at_target)
    if spec.potential:
        np.multiply(pre_d, spec.potential, out=t1)
        np.add(t1, spec.at_target, out=t1)
        np.copyto(reward, t1, where=at_target)
    else:
        np.copyto(reward, spec.at_target, where=at_target)
    np.copyto(reward, spec.outside, where=outside)


def wrap_into(a: np.ndarray, out: np.ndarray, scratch: np.ndarray) -> None:
    """``a - 360 * floor((a + 180) / 360)``, as :func:`dynamics.wrap_angle`."""
    np.add(a, 180.0, out=scratch)
    np.divide(scratch, 360.0, out=scratch)
    np.floor(scratch, out=scratch)
    np.multiply(scratch, 360.0, out=scratch)
    np.subtract(a, scratch, out=out, casting="same_kind")
