"""The mission planner: value iteration over the pose itself, (x, y, heading), for any motion
model, where landing in a keep-out zone or beyond the wall fails (docs/missions.md, "The
planner").

The point oracle (:mod:`lcn_core.rl.oracle`) plans on the distance and angle to one target,
which is exact only in open water: obstacles tie the value to where the robot is. Here the
value table is ``V[h, x, y]`` on a grid of ``cell`` units and ``angle_step`` degrees over the
workspace square, and one fire of a leg is three linear maps of it, each cheap:

- the turn after the move and the turn before it act on the heading alone, the same at every
  cell: a circulant along ``h``, applied to all cells at once as one matrix product (72 x 72
  against 72 x 10,201 at the default grid: BLAS, a few milliseconds);
- the advance moves every cell of one heading by the same displacement (the quadrature of the
  advance's distribution, read bilinearly between cells): a few shifted slices a heading.

A step lands in one of three kinds of cell: blocked (its middle nearer a zone or the wall than
half the body's narrowest width: the value 0, a failure), the current waypoint's tolerance
(the value of the rest of the mission from there: 1 after the last), or free (the value with a
step fewer left). Waypoints are solved last first, each for its own budget
(``steps_per_waypoint``) or, with one budget for the whole mission, all together step by step.

Two tables are swept side by side, as the point oracle does: the undiscounted one is the exact
chance of finishing the mission from each pose within the budget (the ceiling, the success
map), and the discounted one breaks the ties of the first toward arriving sooner. The
controller looks one fire ahead from the robot's actual pose: for each leg, the expected
discounted value of where that fire lands (the leg's distributions by quadrature, the table read
trilinearly), with the whole budget ahead (one table per waypoint: what counting the steps left
buys is small, as for the point oracle). Reading a per-cell policy at the nearest cell instead
loses 3 pp at this grid (robots that dither between two cells' choices until their budget is
spent); docs/missions.md gives the figures.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Annotated, ClassVar

import numpy as np
from pydantic import Field

from lcn_core.errors import ConfigError
from lcn_core.missions.mission import Mission
from lcn_core.rl.oracle import circulant
from lcn_core.settings import Limits, Whole, settings
from lcn_core.sim.motion import MotionModel

DTYPE = np.float32
STEPS_KEPT = 40  # steps-left tables kept per waypoint (beyond: the discounted table alone)
QUANTUM = 65535  # a kept table's probabilities in 16 bits
TIE_BREAK = 1e-2  # the discounted value's weight in the controller's score: it decides near-ties
LOOKAHEAD_POINTS = 5  # quadrature values per part in the controller's look one fire ahead


@settings
class PlannerSpec:
    """The pose planner's grid and the controller's discount."""

    setting_kind: ClassVar[str] = "a planner setting"
    cell: Annotated[float, Limits(1.0, 50.0), Field(description="Units between grid points.")] = 5.0
    angle_step: Annotated[
        float, Limits(1.0, 30.0), Field(description="Degrees between headings (divides 360).")
    ] = 5.0
    discount: Annotated[
        float,
        Limits(0.0, 1.0, low_open=True),
        Field(description="The controller's table: success a step later is worth this much less."),
    ] = 0.99
    advance_points: Annotated[
        Whole, Limits(1, 21), Field(description="Quadrature values of a random advance.")
    ] = 5

    def __post_init__(self) -> None:
        if not float(360.0 / self.angle_step).is_integer():
            raise ConfigError("angle_step", f"must divide 360 (1, 2, 5, 10, ...); got {self.angle_step!r}")


@dataclass
class SolveTimes:
    """Where a solve's time went, in seconds (the issue asks; the bench prints it)."""

    build: float = 0.0  # the masks and the legs' operators
    turns: float = 0.0  # the circulant products
    advances: float = 0.0  # the shifted slices
    masks: float = 0.0  # landing: blocked, arrived or on
    sweeps: int = 0

    @property
    def total(self) -> float:
        return self.build + self.turns + self.advances + self.masks


@dataclass
class _Leg:
    """One leg's fire as operators on ``V[h, x*y]``: turn after, advance, turn before."""

    post: np.ndarray | None  # (h, h) applied as ``post @ V``
    shifts: list[list[tuple[int, int, float]]] | None  # per heading: (dx cells, dy cells, weight)
    pre: np.ndarray | None
    moves: np.ndarray | None = None  # (h, quadrature, 3): each advance's (dx, dy) in cells and chance


@dataclass
class MissionPlan:
    """The solved mission: the ceiling tables and the controller per waypoint."""

    mission: Mission
    spec: PlannerSpec
    xs: np.ndarray  # grid positions along x and y (units)
    headings: np.ndarray  # grid headings (degrees, -180 first)
    blocked: np.ndarray  # (x, y) bool: a landing there fails
    success: np.ndarray  # (waypoint, h, x, y): the chance of finishing from there, its budget ahead
    landing: np.ndarray  # (waypoint, h, x, y): the discounted value of landing there, budget ahead
    by_step: np.ndarray  # (waypoint, t - 1, h, x, y) uint16: landing's chance of finishing, t steps left
    model: MotionModel
    times: SolveTimes = field(default_factory=SolveTimes)

    def read(self, table: np.ndarray, x, y, a) -> np.ndarray:
        """``table`` (h, x, y) at poses, trilinearly (0 off the grid: beyond the dish)."""
        x, y, a = (np.asarray(v, np.float64) for v in (x, y, a))
        fx, fy = x / self.spec.cell, y / self.spec.cell
        fh = (a + 180.0) / self.spec.angle_step
        i0, j0, h0 = (
            np.floor(fx).astype(np.int64),
            np.floor(fy).astype(np.int64),
            np.floor(fh).astype(np.int64),
        )
        n, nh = len(self.xs), len(self.headings)
        total = np.zeros(np.broadcast(x, y, a).shape)
        for di in (0, 1):
            wi = np.abs(1 - di - (fx - i0))
            for dj in (0, 1):
                wj = np.abs(1 - dj - (fy - j0))
                i, j = i0 + di, j0 + dj
                inside = (i >= 0) & (i < n) & (j >= 0) & (j < n)
                ic, jc = np.clip(i, 0, n - 1), np.clip(j, 0, n - 1)
                for dh in (0, 1):
                    wh = np.abs(1 - dh - (fh - h0))
                    total += np.where(inside, wi * wj * wh * table[(h0 + dh) % nh, ic, jc], 0.0)
        return total

    def act(self, waypoint, x, y, a, steps_left=None) -> np.ndarray:
        """The controller's leg (0 left, 1 middle, 2 right) for each pose heading for its
        ``waypoint`` with ``steps_left`` (an index and a count each, or one for all; None: the
        whole budget): the leg whose fire lands best, by the chance of finishing with the steps
        then left, near-ties to the sooner arrival."""
        x, y, a = (np.atleast_1d(np.asarray(v, np.float64)) for v in (x, y, a))
        w = np.broadcast_to(np.clip(np.asarray(waypoint, np.int64), 0, len(self.landing) - 1), x.shape)
        kept = self.by_step.shape[1]
        t = np.broadcast_to(np.asarray(kept + 1 if steps_left is None else steps_left, np.int64), x.shape)
        groups = np.stack([w, np.clip(t, 1, kept + 1)], axis=1)
        q = np.zeros((3, len(x)))
        for action, outcomes in enumerate(self._outcomes):
            for pre, advance, post, p in outcomes:
                a1 = a + pre
                r = np.radians(a1)
                x1, y1, a2 = x - advance * np.sin(r), y + advance * np.cos(r), a1 + post
                for wp, tp in np.unique(groups, axis=0):
                    rows = (w == wp) & (np.clip(t, 1, kept + 1) == tp)
                    score = TIE_BREAK * self.read(self.landing[wp], x1[rows], y1[rows], a2[rows])
                    if tp <= kept:
                        score += self.read(self.by_step[wp, tp - 1], x1[rows], y1[rows], a2[rows]) / QUANTUM
                    q[action, rows] += p * score
        return q.argmax(axis=0)

    @property
    def _outcomes(self) -> list[list[tuple[float, float, float, float]]]:
        """Per leg: (turn before, advance, turn after, probability), the quadrature of each part."""
        if not hasattr(self, "_cached_outcomes"):
            legs = []
            for leg in self.model.by_action():
                parts = [
                    part.quadrature(LOOKAHEAD_POINTS)
                    for part in (leg.pre_turn_deg, leg.advance, leg.post_turn_deg)
                ]
                legs.append(
                    [
                        (pre, adv, post, p1 * p2 * p3)
                        for pre, p1 in zip(*parts[0], strict=True)
                        for adv, p2 in zip(*parts[1], strict=True)
                        for post, p3 in zip(*parts[2], strict=True)
                    ]
                )
            self._cached_outcomes = legs
        return self._cached_outcomes

    def ceiling(self, x: float, y: float, a: float, waypoint: int = 0) -> float:
        """The best achievable chance of finishing the mission from this pose."""
        return float(self.read(self.success[waypoint], x, y, a))

    def success_map(self, waypoint: int = 0) -> np.ndarray:
        """(x, y): the chance of finishing from each cell at its best heading (the operator's map)."""
        return self.success[waypoint].max(axis=0)


def _leg_operators(model: MotionModel, spec: PlannerSpec, n_h: int) -> list[_Leg]:
    """Per action, the leg's turns as circulants (``C @ V`` is ``E[V(h + turn)]``) and its
    advance as per-heading bilinear shifts."""
    headings = np.radians(-180.0 + spec.angle_step * np.arange(n_h))
    legs = []
    for leg in model.by_action():
        pre, post = (
            None if _still(part) else circulant(*part.discretised(), n_h, spec.angle_step).T.astype(DTYPE)
            for part in (leg.pre_turn_deg, leg.post_turn_deg)
        )
        if _still(leg.advance):
            both = pre if post is None else (post if pre is None else pre @ post)
            legs.append(_Leg(None, None, both))
            continue
        values, probs = leg.advance.quadrature(spec.advance_points)
        shifts = []
        moves = np.stack(
            [
                -values[None, :] * np.sin(headings)[:, None] / spec.cell,
                values[None, :] * np.cos(headings)[:, None] / spec.cell,
                np.broadcast_to(probs, (n_h, len(values))),
            ],
            axis=-1,
        )
        for theta in headings:
            weights: dict[tuple[int, int], float] = {}
            for s, p in zip(values, probs, strict=True):
                ux, uy = -s * math.sin(theta) / spec.cell, s * math.cos(theta) / spec.cell
                ix, iy = math.floor(ux), math.floor(uy)
                fx, fy = ux - ix, uy - iy
                for dx, wx in ((0, 1 - fx), (1, fx)):
                    for dy, wy in ((0, 1 - fy), (1, fy)):
                        if wx * wy > 1e-9:
                            key = (ix + dx, iy + dy)
                            weights[key] = weights.get(key, 0.0) + p * wx * wy
            shifts.append([(dx, dy, w) for (dx, dy), w in weights.items()])
        legs.append(_Leg(post, shifts, pre, moves))
    return legs


@dataclass(frozen=True)
class _Arrivals:
    """One leg's exact arrivals at one waypoint, on the square of cells round it that can reach
    it in one advance (``window``): ``matrix @ D`` over that square, see :func:`_arrivals`."""

    window: tuple[slice, slice]
    matrix: object  # scipy.sparse CSR, (h * wx * wy) square

    def add(self, moved: np.ndarray, handover: np.ndarray, turn) -> None:
        """``moved += S @ turn(handover)`` inside the window (both tables)."""
        turned = turn(handover)
        flat = turned.reshape(2, -1)
        moved[(slice(None), slice(None), *self.window)] += np.stack(
            [self.matrix @ row for row in flat]
        ).reshape(turned.shape)


def _window(moves: list[np.ndarray], n: int, cell: float, x: float, y: float, tolerance: float):
    """The cells from which one advance (any leg's) can land within ``tolerance`` of (x, y)."""
    reach = (tolerance + max(float(np.abs(m[..., :2]).max()) for m in moves) * cell) / cell + 2
    lo_i, hi_i = max(int(x / cell - reach), 0), min(int(x / cell + reach) + 1, n)
    lo_j, hi_j = max(int(y / cell - reach), 0), min(int(y / cell + reach) + 1, n)
    return slice(lo_i, hi_i), slice(lo_j, hi_j)


def _arrivals(
    moves: np.ndarray, window: tuple[slice, slice], cell: float, x: float, y: float, tolerance: float
):
    """The advance's exact arrivals at a waypoint, as a sparse operator ``S`` on ``window``:
    ``S @ D`` is, at each of its cells and headings, the expected bilinear read of ``D`` at the
    landings that fall within ``tolerance`` of (x, y). The sweep adds ``S @ (arrived - on)``: a
    landing inside the waypoint counts as arrived wherever it falls, not only as far as its
    grid corners do (reading a table that holds the arrival only at the cells inside it loses a
    landing near the edge to its corners outside: 4 to 7 pp of ceiling on a budget that binds,
    docs/missions.md). Only the window is read and written: the handover's turn costs a few
    hundred cells a heading, not the whole dish."""
    from scipy import sparse

    n_h = len(moves)
    si, sj = window
    wi, wj = si.stop - si.start, sj.stop - sj.start
    ii, jj = np.meshgrid(np.arange(si.start, si.stop), np.arange(sj.start, sj.stop), indexing="ij")
    rows, cols, vals = [], [], []
    for h in range(n_h):
        for ux, uy, p in moves[h]:
            px, py = ii + ux, jj + uy  # the landing, in cells
            inside = np.hypot(px * cell - x, py * cell - y) < tolerance
            if not inside.any():
                continue
            i0, j0 = np.floor(px[inside]).astype(np.int64), np.floor(py[inside]).astype(np.int64)
            fx, fy = px[inside] - i0, py[inside] - j0
            row = h * wi * wj + (ii[inside] - si.start) * wj + (jj[inside] - sj.start)
            for dx, wx in ((0, 1 - fx), (1, fx)):
                for dy, wy in ((0, 1 - fy), (1, fy)):
                    ci, cj = i0 + dx - si.start, j0 + dy - sj.start
                    ok = (ci >= 0) & (ci < wi) & (cj >= 0) & (cj < wj) & (wx * wy > 0)
                    rows.append(row[ok])
                    cols.append(h * wi * wj + ci[ok] * wj + cj[ok])
                    vals.append((p * wx * wy)[ok])
    size = n_h * wi * wj
    if not rows:
        return _Arrivals(window, sparse.csr_matrix((size, size), dtype=DTYPE))
    matrix = sparse.csr_matrix(
        (np.concatenate(vals).astype(DTYPE), (np.concatenate(rows), np.concatenate(cols))), shape=(size, size)
    )
    return _Arrivals(window, matrix)


def _still(part) -> bool:
    return part.kind == "point" and part.a == 0.0


def plan_mission(mission: Mission, model: MotionModel, spec: PlannerSpec | None = None) -> MissionPlan:
    """Solve ``mission`` for a robot that moves by ``model``; see the module's docstring."""
    spec = spec or PlannerSpec()
    times = SolveTimes()
    started = time.perf_counter()
    params = mission.params
    n = round(params.workspace / spec.cell) + 1
    n_h = round(360.0 / spec.angle_step)
    xs = spec.cell * np.arange(n)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    blocked = ~mission.free(gx, gy, clearance=params.body.half_height)
    goals = [np.hypot(gx - w.x, gy - w.y) < w.tolerance for w in mission.waypoints]
    legs = _leg_operators(model, spec, n_h)
    moving = [leg.moves for leg in legs if leg.moves is not None]
    windows = [
        _window(moving, n, spec.cell, w.x, w.y, w.tolerance) if moving else None for w in mission.waypoints
    ]
    arrivals = [
        [
            None if leg.moves is None else _arrivals(leg.moves, window, spec.cell, w.x, w.y, w.tolerance)
            for leg in legs
        ]
        for w, window in zip(mission.waypoints, windows, strict=True)
    ]
    pad = 1 + max(
        (max(abs(dx), abs(dy)) for leg in legs if leg.shifts for row in leg.shifts for dx, dy, _ in row),
        default=0,
    )
    discounts = np.array([1.0, spec.discount], DTYPE)[:, None, None, None]
    times.build = time.perf_counter() - started
    sweep = _Sweeper(legs, n, n_h, pad, discounts * ~blocked, times)

    count = len(mission.waypoints)
    zeros = np.zeros((2, n_h, n, n), DTYPE)
    done = np.ones((2, n_h, n, n), DTYPE)  # past the last waypoint
    success: list[np.ndarray] = [zeros[0]] * count
    landing: list[np.ndarray] = [zeros[1]] * count
    by_step: list[list[np.ndarray]] = [[] for _ in range(count)]  # [w][t - 1]: t steps left
    if mission.steps_per_waypoint is not None:
        # each waypoint its own budget (with a total too, the total is only checked in flight)
        after = done
        for w in reversed(range(count)):
            value = zeros
            for step in range(mission.steps_per_waypoint):
                keep = step < STEPS_KEPT or step == mission.steps_per_waypoint - 1
                value, kept = sweep(value, after, goals[w], arrivals[w], keep)
                if kept is not None:
                    landing[w] = kept[1]
                    if len(by_step[w]) < STEPS_KEPT:
                        by_step[w].append(_quantised(kept[0]))
            success[w] = value[0]
            after = value
    else:
        # one budget for the whole mission: waypoint w with t steps left lands on w's goal into
        # waypoint w + 1 with t - 1 left, so every waypoint advances a step together
        values = [zeros] * count
        for step in range(mission.steps_total):
            keep = step < STEPS_KEPT or step == mission.steps_total - 1
            new = []
            for w in range(count):
                value, kept = sweep(
                    values[w], values[w + 1] if w + 1 < count else done, goals[w], arrivals[w], keep
                )
                new.append(value)
                if kept is not None:
                    landing[w] = kept[1]
                    if len(by_step[w]) < STEPS_KEPT:
                        by_step[w].append(_quantised(kept[0]))
            values = new
        success = [v[0] for v in values]
    headings = -180.0 + spec.angle_step * np.arange(n_h)
    success = np.stack(success)
    success[:, :, blocked] = 0.0  # a robot there has already failed
    return MissionPlan(
        mission,
        spec,
        xs,
        headings,
        blocked,
        np.stack(success),
        np.stack(landing),
        np.stack(by_step),
        model,
        times,
    )


def _quantised(table: np.ndarray) -> np.ndarray:
    """A probability table in 16 bits (1.5e-5 a step: a fifth of the memory of float32 pairs)."""
    return np.rint(np.clip(table, 0.0, 1.0) * QUANTUM).astype(np.uint16)


class _Sweeper:
    """One step of value iteration for one waypoint, on both tables at once."""

    def __init__(
        self, legs: list[_Leg], n: int, n_h: int, pad: int, free_discounts: np.ndarray, times: SolveTimes
    ):
        self.legs, self.n, self.n_h, self.pad = legs, n, n_h, pad
        self.free_discounts, self.times = free_discounts.astype(DTYPE), times
        self.padded = np.zeros((2, n_h, n + 2 * pad, n + 2 * pad), DTYPE)

    def _turn(self, matrix: np.ndarray | None, table: np.ndarray) -> np.ndarray:
        if matrix is None:
            return table
        flat = table.reshape(2, self.n_h, -1)
        return np.matmul(matrix, flat).reshape(table.shape)

    def __call__(self, value, after, goal, arrivals, keep: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """V with a step more from V, ``after`` the value on arriving at this waypoint
        (``arrivals``: each leg's exact arrivals, :func:`_arrivals`); with ``keep``, also the
        landing values of both tables (the controller reads them; a sweep between the kept ones
        skips them)."""
        t0 = time.perf_counter()
        # where a step lands: blocked fails (``free_discounts`` is 0 there), the goal hands over
        # to the rest of the mission
        on = value * self.free_discounts
        landing = None
        if keep:
            landing = on.copy()
            np.copyto(landing, after, where=goal)
        handover = None
        t1 = time.perf_counter()
        q = []
        turns = advances = 0.0
        for leg, arrived in zip(self.legs, arrivals, strict=True):
            a = time.perf_counter()
            moved = self._turn(leg.post, on)
            b = time.perf_counter()
            if leg.shifts is not None:
                moved = self._advance(moved, leg.shifts)
                window = (slice(None), slice(None), *arrived.window)
                if handover is None:  # blocked landings hand nothing over
                    handover = (after[window] - on[window]) * self.free_discounts[:1][window]
                arrived.add(moved, handover, lambda table, post=leg.post: self._turn(post, table))
            c = time.perf_counter()
            q.append(self._turn(leg.pre, moved))
            turns += (b - a) + (time.perf_counter() - c)
            advances += c - b
        t2 = time.perf_counter()
        new = np.maximum(q[0], q[1])
        np.maximum(new, q[2], out=new)
        np.minimum(new, 1.0, out=new)
        t3 = time.perf_counter()
        self.times.masks += (t1 - t0) + (t3 - t2)
        self.times.turns += turns
        self.times.advances += advances
        self.times.sweeps += 1
        return new, landing

    def _advance(self, table: np.ndarray, shifts: list[list[tuple[int, int, float]]]) -> np.ndarray:
        """``E[table(h, x + move, y + move)]`` for each heading's bilinear shifts; off the grid is 0."""
        n, p = self.n, self.pad
        padded = self.padded
        padded[:, :, p : p + n, p : p + n] = table
        out = np.zeros_like(table)
        for h, row in enumerate(shifts):
            target = out[:, h]
            for dx, dy, w in row:
                target += DTYPE(w) * padded[:, h, p + dx : p + dx + n, p + dy : p + dy + n]
        return out
