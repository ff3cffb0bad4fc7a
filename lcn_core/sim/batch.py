"""The swimmer math on arrays: :mod:`lcn_core.sim.dynamics`'s expressions in one compiled loop.

Why a compiled loop (numba) and not numpy calls: as numpy calls, a step's math was some sixty
passes over every env's arrays; one loop takes an env from its pose to its reward with the
values in registers. The loop is the scalar path written out per env: the same expressions in
the same order, ``math``'s functions (numba calls the same libm as Python for sin, cos, acos and
log1p) and no fused multiply-adds (numba leaves them off unless ``fastmath`` is asked for), so
both paths round alike and the tests hold them to the same bits. The one exception is a step's
observed angle, which :func:`finish_angles` takes from numpy's SIMD arccos (docs/simulator.md,
"The batch path", with the measured effect of each choice).

The motion plan's per-part tables (:class:`lcn_core.sim.motion_plan.PartPlan`) travel as arrays
(:func:`plan_arrays`); the reward and the circle as one float array (:func:`step_constants`).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
from numba import njit

from lcn_core.sim.config import SwimmerConfig
from lcn_core.sim.dynamics import OUTCOME_BOUNDARY, OUTCOME_NONE, OUTCOME_TARGET, OUTCOME_TRUNCATED
from lcn_core.sim.motion_plan import MotionPlan, PartPlan

STATE = ("x", "y", "a", "hx", "hy", "d", "cos_angle", "xt", "yt")
"""The per-env float arrays a step reads and updates, in :func:`step_envs`'s order."""
JIT = {"cache": True, "nogil": True}  # compiled once per machine (cached beside the module); no GIL
INLINE = {**JIT, "inline": "always"}  # the per-env helpers, inlined into each loop


class PlanArrays(NamedTuple):
    """A plan's three parts (turn before, advance, turn after) as arrays indexed by part."""

    flags: np.ndarray  # int64: part 0/1/2 nonzero, heading after the turn before, heading at the end
    base: np.ndarray  # (3, size)
    linear_count: np.ndarray  # (3,) terms per part
    linear_slot: np.ndarray  # (3, L) the uniform each term multiplies
    linear_coef: np.ndarray  # (3, L, size)
    normal_count: np.ndarray  # (3,)
    normal_slot: np.ndarray  # (3, M) the first of each normal term's two uniforms
    normal_sd: np.ndarray  # (3, M, size)


@lru_cache(maxsize=64)
def plan_arrays(plan: MotionPlan) -> PlanArrays:
    parts: tuple[PartPlan, PartPlan, PartPlan] = (plan.pre, plan.advance, plan.post)
    size = parts[0].size
    n_linear = max(len(p.linear) for p in parts)
    n_normal = max(len(p.normal) for p in parts)
    base = np.zeros((3, size))
    linear_count, normal_count = np.zeros(3, np.int64), np.zeros(3, np.int64)
    linear_slot, normal_slot = np.zeros((3, n_linear), np.int64), np.zeros((3, n_normal), np.int64)
    linear_coef, normal_sd = np.zeros((3, n_linear, size)), np.zeros((3, n_normal, size))
    for p, part in enumerate(parts):
        if part.base is not None:
            base[p] = part.base
        linear_count[p], normal_count[p] = len(part.linear), len(part.normal)
        for t, (slot, coef) in enumerate(part.linear):
            linear_slot[p, t], linear_coef[p, t] = slot, coef
        for t, (slot, sd) in enumerate(part.normal):
            normal_slot[p, t], normal_sd[p, t] = slot, sd
    flags = np.array(
        [*(int(p.nonzero) for p in parts), int(plan.heading_after_pre), int(plan.heading_at_end)], np.int64
    )
    return PlanArrays(
        flags, base, linear_count, linear_slot, linear_coef, normal_count, normal_slot, normal_sd
    )


def step_constants(config: SwimmerConfig) -> np.ndarray:
    """The reward's terms, the circle and the proximity, in the order :func:`_reward` reads them."""
    spec, params = config.reward, config.params
    c = params.circle
    return np.array(
        [
            spec.closer,
            spec.farther,
            spec.unchanged,
            spec.angle_good,
            spec.angle_bad,
            spec.cos_threshold,
            spec.per_step,
            spec.at_target,
            spec.outside,
            spec.potential,
            spec.potential_gamma,
            c.cx,
            c.cy,
            c.radius * c.radius,
            params.proximity,
        ]
    )


@njit(**INLINE)
def _advance(x, y, a, hx, hy, i, u, e, plan):
    """:func:`dynamics.advance` for one env (index ``i``, the uniforms ``u[:, e]``).

    Each part's value (:meth:`PartPlan.value`, written out here: numba made a nested helper
    three times slower) depends on the uniforms alone, so the three come first.
    """
    pre = step = post = 0.0
    for p in range(3):
        if not plan.flags[p]:
            continue
        total = 0.0
        have = False
        for t in range(plan.linear_count[p]):
            coef = plan.linear_coef[p, t, i]
            if coef != 0.0:
                term = coef * u[plan.linear_slot[p, t], e]
                total = total + term if have else term
                have = True
        for t in range(plan.normal_count[p]):
            sd = plan.normal_sd[p, t, i]
            if sd != 0.0:
                slot = plan.normal_slot[p, t]
                z = math.sqrt(-2.0 * math.log1p(-u[slot, e])) * math.cos(2.0 * math.pi * u[slot + 1, e])
                term = sd * z
                total = total + term if have else term
                have = True
        base = plan.base[p, i]
        value = base if not have else (total if base == 0.0 else base + total)
        if p == 0:
            pre = value
        elif p == 1:
            step = value
        else:
            post = value
    if plan.flags[0]:
        a = a + pre
        if plan.flags[3]:
            r = math.radians(a)
            hx, hy = -math.sin(r), math.cos(r)
    if plan.flags[1]:
        x, y = x + step * hx, y + step * hy
    if plan.flags[2]:
        a = a + post
    if plan.flags[4]:
        r = math.radians(a)
        hx, hy = -math.sin(r), math.cos(r)
    return x, y, a, hx, hy


@njit(**INLINE)
def _distance_and_cos(
    x: float, y: float, hx: float, hy: float, xt: float, yt: float
) -> tuple[float, float, float]:
    """:func:`dynamics.measure` up to the angle: the distance, the clipped cosine and the sign
    the angle takes (-1.0 when the target is anticlockwise of the heading)."""
    dx, dy = xt - x, yt - y
    d = math.sqrt(dx * dx + dy * dy)
    if d > 0.0:
        c = max(min((hx * dx + hy * dy) / d, 1.0), -1.0)
        return d, c, -1.0 if hx * dy - hy * dx > 0.0 else 1.0
    return d, 1.0, 1.0


@njit(**INLINE)
def _measure(x: float, y: float, hx: float, hy: float, xt: float, yt: float) -> tuple[float, float, float]:
    """:func:`dynamics.measure` for one env: distance, signed angle (degrees), cosine."""
    d, c, sign = _distance_and_cos(x, y, hx, hy, xt, yt)
    return d, sign * math.degrees(math.acos(c)), c


@njit(**INLINE)
def _wrap(a: float) -> float:
    return a - 360.0 * math.floor((a + 180.0) / 360.0)


@njit(**INLINE)
def _reward(x: float, y: float, d: float, pre_d: float, c: float, k: np.ndarray) -> tuple[float, int]:
    """:func:`dynamics.outcome` and :func:`dynamics.step_reward` for one env (``k``: the
    constants of :func:`step_constants`)."""
    ox, oy = x - k[11], y - k[12]
    if ox * ox + oy * oy > k[13]:
        return k[8], OUTCOME_BOUNDARY
    if d < k[14]:
        return k[7] + k[9] * pre_d, OUTCOME_TARGET
    if d < pre_d:
        r1 = k[0]
    elif d > pre_d:
        r1 = k[1]
    else:
        r1 = k[2]
    r2 = k[3] if c > k[5] else k[4]
    return r1 + r2 + k[6] + k[9] * (pre_d - k[10] * d), OUTCOME_NONE


@njit(**JIT)
def step_envs(lo, hi, index, u, plan, k, state, steps, max_steps, obs, sign, reward, codes, ends):
    """One step of envs ``lo:hi``: ``index[e]`` (``3 variant + action``) moves env ``e`` by the
    uniforms ``u[:, e]``. Updates ``state`` (the arrays of :data:`STATE`) and ``steps``; writes
    the observation column of ``obs`` (7, n) but the angle, whose sign goes to ``sign``
    (:func:`finish_angles` makes the angle), the ``reward``, the
    termination code (target, boundary, step limit; :data:`dynamics.OUTCOME_NAMES`) and
    ``ends`` (row 0: terminated; row 1: truncated, as gymnasium's ``TimeLimit``: also on the
    last allowed step when it terminates)."""
    x, y, a, hx, hy, d, cos_angle, xt, yt = state
    for e in range(lo, hi):
        xe, ye, ae, hxe, hye = _advance(x[e], y[e], a[e], hx[e], hy[e], index[e], u, e, plan)
        before = d[e]
        de, c, sign[e] = _distance_and_cos(xe, ye, hxe, hye, xt[e], yt[e])
        reward[e], code = _reward(xe, ye, de, before, c, k)
        x[e], y[e], a[e], hx[e], hy[e] = xe, ye, ae, hxe, hye
        d[e], cos_angle[e] = de, c
        steps[e] += 1
        truncated = steps[e] >= max_steps
        ends[0, e], ends[1, e] = code != OUTCOME_NONE, truncated
        codes[e] = OUTCOME_TRUNCATED if truncated and code == OUTCOME_NONE else code
        obs[0, e], obs[2, e], obs[3, e] = de, xe, ye
        obs[4, e], obs[5, e], obs[6, e] = _wrap(ae), xt[e], yt[e]


def finish_angles(cos_angle: np.ndarray, sign: np.ndarray, angle: np.ndarray, scratch: np.ndarray) -> None:
    """The signed angles of :func:`step_envs`, ``sign * degrees(arccos(cos))``, into ``angle``.

    Why outside the loop: numpy's SIMD arccos takes 1.4 ns an element where libm's takes 15 to
    30, a third of the whole step. It can differ from libm in the last float64 bit, which the
    float32 observation almost always absorbs; rewards and episode ends use the cosine, so they
    and the trajectories stay the scalar path's bit for bit.
    """
    np.arccos(cos_angle, out=scratch)
    np.degrees(scratch, out=scratch)
    np.multiply(scratch, sign, out=scratch)
    np.copyto(angle, scratch, casting="same_kind")


@njit(**JIT)
def start_envs(lo, hi, rows, index, u, pre_step, plan, start, state, steps, obs):
    """New episodes for ``rows[lo:hi]``: the start pose ``start`` (x, y, a, hx, hy), the
    thesis's forward pre-step (``pre_step``; ``index[j]`` and ``u[:, j]`` for ``rows[j]``) and
    the first measurement; writes their ``state`` (:data:`STATE`), ``steps`` and their columns
    of ``obs`` (7, n)."""
    x, y, a, hx, hy, d, cos_angle, xt, yt = state
    for j in range(lo, hi):
        e = rows[j]
        xe, ye, ae, hxe, hye = start[0], start[1], start[2], start[3], start[4]
        if pre_step:
            xe, ye, ae, hxe, hye = _advance(xe, ye, ae, hxe, hye, index[j], u, j, plan)
        de, angle, c = _measure(xe, ye, hxe, hye, xt[e], yt[e])
        x[e], y[e], a[e], hx[e], hy[e] = xe, ye, ae, hxe, hye
        d[e], cos_angle[e], steps[e] = de, c, 0
        obs[0, e], obs[1, e], obs[2, e], obs[3, e] = de, angle, xe, ye
        obs[4, e], obs[5, e], obs[6, e] = _wrap(ae), xt[e], yt[e]


@njit(**JIT)
def headings(a: np.ndarray, hx: np.ndarray, hy: np.ndarray) -> None:
    """``hx, hy = -sin(a), cos(a)`` (``a`` in degrees), element-wise."""
    for e in range(a.shape[0]):
        r = math.radians(a[e])
        hx[e], hy[e] = -math.sin(r), math.cos(r)


@njit(**JIT)
def advance_envs(x, y, a, hx, hy, index, u, plan) -> None:
    """:func:`dynamics.advance` element-wise, in place (the tests compare it with the scalar's)."""
    for e in range(x.shape[0]):
        x[e], y[e], a[e], hx[e], hy[e] = _advance(x[e], y[e], a[e], hx[e], hy[e], index[e], u, e, plan)


@njit(**JIT)
def measure_envs(x, y, hx, hy, xt, yt, d, cos_angle, angle) -> None:
    """:func:`dynamics.measure` element-wise, libm's acos included: how a mission's robots see
    their waypoints (``lcn_core.missions.batch``); the tests hold it to the scalar's."""
    for e in range(x.shape[0]):
        d[e], angle[e], cos_angle[e] = _measure(x[e], y[e], hx[e], hy[e], xt[e], yt[e])
