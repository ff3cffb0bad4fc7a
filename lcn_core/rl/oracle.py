"""A dynamic-programming oracle: the best achievable success within K steps.

The swimmer's chance of success depends only on its distance ``d`` to the target and the
signed angle ``phi`` from its heading to the target, so value iteration runs on a grid over
``(d, phi)`` (1 unit x 1 degree by default) under the stage's noise:

- a side leg turns the body, which moves ``phi`` by the (random) rotation: a circular
  convolution along ``phi`` (anticlockwise ``a += r`` gives ``phi += r``);
- the middle leg moves 20 along the heading: ``d' = |(d sin phi, d cos phi - 20)|``,
  ``phi' = atan2(d sin phi, d cos phi - 20)``, read off the grid by bilinear interpolation,
  with stage 4's extra rotation as a convolution after (or before) the move;
- success is ``d' < 30`` after a move; rotations never succeed.

The boundary circle is ignored, so the computed success probability is an **upper bound**
(the ceiling) for any controller; the oracle's own policy, run in the real simulator with the
boundary, shows how close it is achievable. The ceiling is the exact ``K``-step objective
(undiscounted); the policy is taken from a second sweep that discounts success by ``discount``
per step, which breaks the ties of the undiscounted problem toward faster arrival (without it
a 50-step policy dawdles and leaves the circle).

The optimal K-step policy depends on the steps left. :meth:`OraclePolicy.act` is stationary
(the first-step decision of the K-step problem, what a caller that does not count steps gets);
:meth:`OraclePolicy.act_at` takes the step index and is what batched evaluation uses, since
its episodes all start together. Counting steps buys little: on 100,000 stage-4 episodes at 20
steps, ``act_at`` reaches the target in 98.03 % and the stationary ``act`` in 97.98 %, so a
learner that sees only the observation can come within a few hundredths of the ceiling.
"""

from __future__ import annotations

import copy
import threading
from collections import OrderedDict
from dataclasses import asdict
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from lcn_core.errors import ConfigError
from lcn_core.settings import Limits, Whole, settings
from lcn_core.sim.motion import Distribution, MotionModel, thesis_model
from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES
from lcn_core.sim.params import DEFAULT_PARAMS, SwimmerParams


@settings
class OracleSpec:
    """What the oracle solves: the stage's noise, the horizon, the grid and the policy's discount."""

    setting_kind: ClassVar[str] = "an oracle setting"
    stage: Annotated[Literal[STAGES], Field(description="Randomness stage.")] = 4  # type: ignore[valid-type]
    forward_noise: Annotated[
        Literal[FORWARD_NOISE_ORDERS],  # type: ignore[valid-type]
        Field(description="Stage 4's extra rotation: before or after the move."),
    ] = "after"
    horizon: Annotated[Whole, Limits(1, 1000), Field(description="Steps the plan looks ahead.")] = 20
    d_step: Annotated[float, Limits(0.05, 20.0), Field(description="Grid cell's distance (units).")] = 1.0
    angle_step: Annotated[
        float, Limits(0.1, 30.0), Field(description="Grid cell's angle (degrees; divides 360).")
    ] = 1.0
    discount: Annotated[
        float, Limits(0.0, 1.0, low_open=True), Field(description="The policy's discount per step.")
    ] = 0.99

    def __post_init__(self) -> None:
        if not float(360.0 / self.angle_step).is_integer():
            raise ConfigError("angle_step", f"must divide 360 (1, 0.5, 2, 5, ...); got {self.angle_step!r}")


def turn_kernel(samples_deg: np.ndarray, probs: np.ndarray, n_phi: int, angle_step: float) -> np.ndarray:
    """The probability of each grid shift of ``phi`` for a turn distributed as ``probs`` over
    ``samples_deg`` (V linear between grid angles)."""
    kernel = np.zeros(n_phi)
    pos = samples_deg / angle_step
    lo = np.floor(pos)
    frac = pos - lo
    np.add.at(kernel, lo.astype(np.int64) % n_phi, probs * (1 - frac))
    np.add.at(kernel, (lo.astype(np.int64) + 1) % n_phi, probs * frac)
    return kernel


def circulant(samples_deg: np.ndarray, probs: np.ndarray, n_phi: int, angle_step: float) -> np.ndarray:
    """Matrix ``M`` with ``(V @ M)[:, j] = E[V(phi_j + s)]`` for the shift ``s`` distributed as
    ``probs`` over ``samples_deg``, with V linear between grid angles."""
    kernel = turn_kernel(samples_deg, probs, n_phi, angle_step)
    j = np.arange(n_phi)
    return kernel[(j[:, None] - j[None, :]) % n_phi]


def rfft(table: np.ndarray) -> np.ndarray:
    """The spectrum along the last axis. SciPy's FFT, not NumPy's: three times faster on the
    oracle's single-precision rows (1.9 against 6.1 ms for a 561 x 360 table there and back on
    the 2-core development machine), which is most of a re-plan's sweep."""
    from scipy import fft  # imported by a solve, not by the dashboard that imports the oracle

    return fft.rfft(table, axis=-1)


def irfft(spectrum: np.ndarray, n: int) -> np.ndarray:
    from scipy import fft

    return fft.irfft(spectrum, n=n, axis=-1)


class Turn:
    """A random turn applied to a value table: ``E[V(d, phi + s)]``, the circulant's product
    computed as a circular cross-correlation along ``phi`` by FFT (n log n a row, not n²), in
    the fast path's single precision. Turns compose by multiplying spectra, and one spectrum of
    a table serves every turn applied to it (:meth:`of_spectrum`)."""

    def __init__(self, samples_deg: np.ndarray, probs: np.ndarray, n_phi: int, angle_step: float) -> None:
        self.n_phi = n_phi
        kernel = turn_kernel(samples_deg, probs, n_phi, angle_step).astype(FAST_DTYPE)
        self.spectrum = np.conj(rfft(kernel))

    def __call__(self, value: np.ndarray) -> np.ndarray:
        return self.of_spectrum(rfft(value))

    def of_spectrum(self, spectrum: np.ndarray) -> np.ndarray:
        """The turn of the table whose ``rfft`` along ``phi`` is ``spectrum``."""
        turned = irfft(spectrum * self.spectrum, self.n_phi)
        return np.maximum(turned, 0.0, out=turned)  # a probability: no rounding below 0 (1e-20)

    def then(self, other: Turn | None) -> Turn:
        """This turn followed by ``other`` (either order: turns commute)."""
        if other is None:
            return self
        both = copy.copy(self)
        both.spectrum = self.spectrum * other.spectrum
        return both


class Matrix:
    """A turn as the dense circulant (the reference the FFT is checked and timed against)."""

    def __init__(self, samples_deg: np.ndarray, probs: np.ndarray, n_phi: int, angle_step: float) -> None:
        self.matrix = circulant(samples_deg, probs, n_phi, angle_step)

    def __call__(self, value: np.ndarray) -> np.ndarray:
        return value @ self.matrix


FAST_DTYPE = np.float32  # the fast path's tables: half the memory traffic of float64, ~1e-6 off it
ADVANCE_CACHE_SIZE = 2  # advance operators kept (about 60 MB each at the default grid)
_advance_cache: OrderedDict[tuple, tuple[np.ndarray, Any]] = OrderedDict()
_advance_cache_lock = threading.Lock()


def forget_advances() -> None:
    """Empty the advance operators' cache (a benchmark's cold solve)."""
    with _advance_cache_lock:
        _advance_cache.clear()


def _moves(distribution: Distribution) -> bool:
    return not (distribution.kind == "point" and distribution.a == 0.0)


class Oracle:
    """Solves the DP once; :attr:`ceiling_table` and :attr:`policy_table` hold the results."""

    def __init__(
        self,
        spec: OracleSpec,
        params: SwimmerParams = DEFAULT_PARAMS,
        model: MotionModel | None = None,
        fast: bool = True,
        ceiling: bool = True,
    ) -> None:
        """``model``: the motion to plan for (default: the spec's thesis stage). ``fast``: turns
        by FFT in single precision, one spectrum of the table for every turn of it, and the
        advance's quadrature as one cached sparse operator (re-planning while the robot swims,
        docs/adaptation.md); False: the dense circulants and a gather per quadrature value in
        double precision, the straightforward reference it is checked and timed against
        (``bench_adapt.py``). ``ceiling`` False: the policy's sweep only (a re-plan needs no
        ceiling; :attr:`ceiling_table` is then None), half the work."""
        self.spec = spec
        self.fast = fast
        self.params = params
        self.model = model or thesis_model(spec.stage, spec.forward_noise, params)
        d_max = 2 * params.circle.radius + 3 * params.step_length
        self.d = np.arange(0.0, d_max + spec.d_step, spec.d_step)
        self.n_phi = round(360.0 / spec.angle_step)
        self.phi = -180.0 + spec.angle_step * np.arange(self.n_phi)
        self._build_operators()
        self.ceiling_table, self.discounted_value, self.policy_tables = self._sweeps(ceiling)

    def _build_operators(self) -> None:
        """Per leg (action 0 left, 1 middle, 2 right): its turns (before, after) and its advance.
        Dense: circulants, and a move read off the grid per quadrature value. Fast: FFT turns
        (a leg that does not advance only turns: its two turns as one), and the advance as one
        sparse operator."""
        step = self.spec.angle_step
        turn = Turn if self.fast else Matrix
        self.legs = []
        for leg in self.model.by_action():
            pre, post = (
                turn(*part.discretised(), self.n_phi, step) if _moves(part) else None
                for part in (leg.pre_turn_deg, leg.post_turn_deg)
            )
            if not _moves(leg.advance):
                if self.fast:
                    pre, post = (pre.then(post) if pre is not None else post), None
                self.legs.append((pre, None, post))
                continue
            advances = leg.advance.quadrature()
            moves = self._sparse_moves(*advances) if self.fast else self._dense_moves(*advances)
            self.legs.append((pre, moves, post))

    def _dense_moves(self, advances: np.ndarray, probabilities: np.ndarray) -> list[tuple[float, tuple]]:
        d, phi = np.meshgrid(self.d, np.radians(self.phi), indexing="ij")
        return [
            (probability, self._move_operator(d, phi, advance))
            for advance, probability in zip(advances, probabilities, strict=True)
        ]

    def _sparse_moves(self, advances: np.ndarray, probabilities: np.ndarray) -> tuple[np.ndarray, Any]:
        """The advance's quadrature values as one operator: the chance of arriving from each cell
        (a constant) and a sparse matrix that takes the value table after the move to the
        expected value of not arriving (its bilinear reads, weighted by each value's chance).
        Every row has the same four reads per value, so the matrix is built in CSR directly.
        The last :data:`ADVANCE_CACHE_SIZE` are kept: a re-plan for a change in a turn, the
        usual change, reuses the advance's (building it is most of a short solve)."""
        key = (
            self.spec.d_step,
            self.spec.angle_step,
            len(self.d),
            self.params.proximity,
            tuple(np.round(advances, 12)),
            tuple(np.round(probabilities, 12)),
        )
        with _advance_cache_lock:
            if key in _advance_cache:
                _advance_cache.move_to_end(key)
                return _advance_cache[key]
        operator = self._build_sparse_moves(advances, probabilities)
        with _advance_cache_lock:
            _advance_cache[key] = operator
            while len(_advance_cache) > ADVANCE_CACHE_SIZE:
                _advance_cache.popitem(last=False)
        return operator

    def _build_sparse_moves(self, advances: np.ndarray, probabilities: np.ndarray) -> tuple[np.ndarray, Any]:
        """Every quadrature value's move at once, each row's reads laid out contiguously (value
        by value, four corners each) so that the CSR arrays are written in one pass."""
        from scipy import sparse

        grid = (self.d.astype(FAST_DTYPE), np.radians(self.phi).astype(FAST_DTYPE))
        d, phi = np.meshgrid(*grid, indexing="ij")
        shape = (len(self.d), self.n_phi)
        cells = shape[0] * shape[1]
        reads = 4 * len(advances)
        along = advances.astype(FAST_DTYPE)[None, :]
        success, i0, wd, j0, j1, wp = self._move_operator(d.reshape(-1, 1), phi.reshape(-1, 1), along)
        arrived = np.zeros(cells)
        for q, probability in enumerate(probabilities):  # summed in order, as the reference is
            arrived += probability * success[:, q]
        stay = np.where(success, 0.0, probabilities[None, :])  # double, as each weight's product
        base = (i0 * self.n_phi).astype(np.int32)
        j0, j1 = j0.astype(np.int32), j1.astype(np.int32)
        columns = np.stack((base + j0, base + j1, base + self.n_phi + j0, base + self.n_phi + j1), axis=-1)
        corners = np.stack(((1 - wd) * (1 - wp), (1 - wd) * wp, wd * (1 - wp), wd * wp), axis=-1)
        weights = (corners * stay[..., None]).astype(FAST_DTYPE)
        if columns.min() < 0 or columns.max() >= cells:  # scipy reads out of bounds unchecked
            raise RuntimeError(f"advance operator: a read outside the {shape} grid")
        matrix = sparse.csr_matrix(
            (
                weights.reshape(-1),
                columns.reshape(-1),
                np.arange(0, cells * reads + 1, reads, dtype=np.int32),
            ),
            shape=(cells, cells),
        )
        return arrived.reshape(shape).astype(FAST_DTYPE), matrix

    def _move_operator(self, d: np.ndarray, phi: np.ndarray, advance: float | np.ndarray) -> tuple:
        """Where a move of ``advance`` along the heading takes every grid cell, and whether it arrives."""
        rx, ry = d * np.sin(phi), d * np.cos(phi) - advance
        moved_d = np.hypot(rx, ry)
        moved_phi = np.degrees(np.arctan2(rx, ry))
        pos_d = np.clip(moved_d / self.spec.d_step, 0, len(self.d) - 1)
        i0 = np.minimum(np.floor(pos_d).astype(np.int64), len(self.d) - 2)  # the last cell: wd 1
        pos_phi = (moved_phi + 180.0) / self.spec.angle_step
        j0 = np.floor(pos_phi)
        j0i = j0.astype(np.int64) % self.n_phi
        return moved_d < self.params.proximity, i0, pos_d - i0, j0i, (j0i + 1) % self.n_phi, pos_phi - j0

    @staticmethod
    def _moved(value: np.ndarray, move: tuple) -> np.ndarray:
        _, i0, wd, j0, j1, wp = move
        i1 = i0 + 1
        return (1 - wd) * ((1 - wp) * value[i0, j0] + wp * value[i0, j1]) + wd * (
            (1 - wp) * value[i1, j0] + wp * value[i1, j1]
        )

    def _leg_value(self, value: np.ndarray, leg: tuple, discount: float) -> np.ndarray:
        """The expected value of firing this leg (dense reference): turn before, advance
        (arriving or not), turn after."""
        pre, moves, post = leg
        after = post(value) if post is not None else value
        if not moves:
            reached = discount * after
        elif len(moves) == 1:
            success = moves[0][1][0]
            reached = success + (~success) * discount * self._moved(after, moves[0][1])
        else:
            reached = sum(p * (m[0] + (~m[0]) * discount * self._moved(after, m)) for p, m in moves)
        return pre(reached) if pre is not None else reached

    def _fast_leg_value(
        self, value: np.ndarray, spectrum: np.ndarray, leg: tuple, discounts: np.ndarray
    ) -> np.ndarray:
        """The same, fast: ``value`` holds one table a sweep, ``spectrum`` is its ``rfft``."""
        pre, moves, post = leg
        if moves is None:  # a leg that only turns: its turns are one (``pre``)
            return discounts * (pre.of_spectrum(spectrum) if pre is not None else value)
        after = post.of_spectrum(spectrum) if post is not None else value
        arrived, matrix = moves
        flat = after.reshape(len(after), -1)
        stayed = np.stack([matrix @ row for row in flat]).reshape(after.shape)  # matvecs: fastest
        reached = arrived + discounts * stayed
        return pre(reached) if pre is not None else reached

    def _sweeps(self, with_ceiling: bool) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
        """The value iterations (the ceiling's, undiscounted, and the policy's, discounted) in
        one pass of K steps; returns the ceiling's V_K (None without it), the policy's V_K and
        its policies."""
        if not self.fast:
            ceiling = self._sweep(discount=1.0)[0] if with_ceiling else None
            return (ceiling, *self._sweep(discount=self.spec.discount))
        discounts = np.array([1.0, self.spec.discount][0 if with_ceiling else 1 :], FAST_DTYPE)
        discounts = discounts[:, None, None]
        value = np.zeros((len(discounts), len(self.d), self.n_phi), FAST_DTYPE)
        policies = np.empty((self.spec.horizon, *value.shape[1:]), np.int8)
        for k in range(self.spec.horizon):
            spectrum = rfft(value)
            q = [self._fast_leg_value(value, spectrum, leg, discounts) for leg in self.legs]
            best = q[0][-1].copy()  # the policy's: the first leg of the highest value, as argmax picks
            policy = np.zeros(best.shape, np.int8)
            for action in (1, 2):
                better = q[action][-1] > best
                policy[better] = action
                np.maximum(best, q[action][-1], out=best)
            policies[k] = policy
            value = np.maximum(np.maximum(q[0], q[1]), q[2])
            np.minimum(value, 1.0, out=value)  # a probability: single precision's rounding above 1
        return (value[0] if with_ceiling else None), value[-1], policies

    def _sweep(self, discount: float) -> tuple[np.ndarray, np.ndarray]:
        """K steps of value iteration; returns V_K and the policies for 1..K steps left."""
        value = np.zeros((len(self.d), self.n_phi))
        policies = np.empty((self.spec.horizon, *value.shape), np.int8)
        for k in range(self.spec.horizon):
            q = np.stack([self._leg_value(value, leg, discount) for leg in self.legs])
            policies[k] = q.argmax(axis=0)
            value = q.max(axis=0)
        return value, policies

    def value_at(self, table: np.ndarray, d: np.ndarray, angle: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of a value table at observed distances and angles."""
        pos_d = np.clip(np.asarray(d, np.float64) / self.spec.d_step, 0, len(self.d) - 1)
        i0 = np.minimum(np.floor(pos_d).astype(np.int64), len(self.d) - 2)
        wd = pos_d - i0
        pos_phi = (np.asarray(angle, np.float64) + 180.0) / self.spec.angle_step
        j0f = np.floor(pos_phi)
        wp = pos_phi - j0f
        j0 = j0f.astype(np.int64) % self.n_phi
        j1 = (j0 + 1) % self.n_phi
        return (1 - wd) * ((1 - wp) * table[i0, j0] + wp * table[i0, j1]) + wd * (
            (1 - wp) * table[i0 + 1, j0] + wp * table[i0 + 1, j1]
        )

    def ceiling(self, start_obs: np.ndarray) -> float:
        """Mean optimal K-step success probability over these first observations."""
        return float(self.value_at(self.ceiling_table, start_obs[:, 0], start_obs[:, 1]).mean())

    def policy(self, ceiling: float | None = None) -> OraclePolicy:
        return OraclePolicy(self.spec, self.policy_tables, ceiling)


class OraclePolicy:
    """The oracle's policy tables, read at the nearest grid cell of the observed (d, angle)."""

    kind = "oracle"

    def __init__(self, spec: OracleSpec, tables: np.ndarray, ceiling: float | None = None) -> None:
        self.spec = spec
        self.tables = np.asarray(tables, np.int8)  # (steps left - 1, d, angle)
        self.ceiling = ceiling
        self.meta: dict[str, Any] = {"ceiling": ceiling, **asdict(spec)}

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Stationary: the decision with the whole horizon ahead."""
        return self.act_at(obs, 0)

    def act_at(self, obs: np.ndarray, step: int) -> np.ndarray:
        """The decision at 0-based ``step`` of an episode (``horizon - step`` steps left)."""
        obs = np.asarray(obs)
        table = self.tables[max(self.spec.horizon - 1 - step, 0)]
        i = np.clip(np.rint(obs[:, 0] / self.spec.d_step), 0, table.shape[0] - 1).astype(np.int64)
        j = np.rint((obs[:, 1] + 180.0) / self.spec.angle_step).astype(np.int64) % table.shape[1]
        return table[i, j].astype(np.int64)

    def to_file_payload(self) -> dict[str, Any]:
        return {"spec": asdict(self.spec), "tables": self.tables, "ceiling": self.ceiling}

    @classmethod
    def from_file_payload(cls, payload: dict[str, Any], meta: dict[str, Any]) -> OraclePolicy:
        return cls(OracleSpec(**payload["spec"]), payload["tables"], payload.get("ceiling"))
