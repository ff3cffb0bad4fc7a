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

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lcn_core.errors import require_choice, require_int, require_range
from lcn_core.sim.motion import Distribution, MotionModel, thesis_model
from lcn_core.sim.noise import FORWARD_NOISE_ORDERS, STAGES
from lcn_core.sim.params import DEFAULT_PARAMS, SwimmerParams


@dataclass(frozen=True)
class OracleSpec:
    stage: int = 4
    forward_noise: str = "after"
    horizon: int = 20
    d_step: float = 1.0
    angle_step: float = 1.0
    discount: float = 0.99

    def __post_init__(self) -> None:
        require_choice("stage", self.stage, STAGES)
        require_choice("forward_noise", self.forward_noise, FORWARD_NOISE_ORDERS)
        require_int("horizon", self.horizon, low=1, high=1000)
        require_range("d_step", self.d_step, 0.05, 20.0)
        require_range("angle_step", self.angle_step, 0.1, 30.0)
        if not float(360.0 / self.angle_step).is_integer():
            require_choice("angle_step", self.angle_step, [1.0, 0.5, 2.0, 3.0, 5.0])
        require_range("discount", self.discount, 0.0, 1.0, low_open=True)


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


class Turn:
    """A random turn applied to a value table: ``E[V(d, phi + s)]``, the circulant's product
    computed as a circular cross-correlation along ``phi`` by FFT (n log n a row, not n²)."""

    def __init__(self, samples_deg: np.ndarray, probs: np.ndarray, n_phi: int, angle_step: float) -> None:
        self.n_phi = n_phi
        self.spectrum = np.conj(np.fft.rfft(turn_kernel(samples_deg, probs, n_phi, angle_step)))

    def __call__(self, value: np.ndarray) -> np.ndarray:
        turned = np.fft.irfft(np.fft.rfft(value, axis=-1) * self.spectrum, n=self.n_phi, axis=-1)
        return np.maximum(turned, 0.0, out=turned)  # a probability: no rounding below 0 (1e-20)


class Matrix:
    """A turn as the dense circulant (the reference the FFT is checked and timed against)."""

    def __init__(self, samples_deg: np.ndarray, probs: np.ndarray, n_phi: int, angle_step: float) -> None:
        self.matrix = circulant(samples_deg, probs, n_phi, angle_step)

    def __call__(self, value: np.ndarray) -> np.ndarray:
        return value @ self.matrix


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
    ) -> None:
        """``model``: the motion to plan for (default: the spec's thesis stage). ``fast``: turns
        by FFT and the advance's quadrature as one sparse operator (re-planning while the robot
        swims, docs/adaptation.md); False: the dense circulants and a gather per quadrature value,
        the straightforward reference it is checked and timed against (``bench_adapt.py``)."""
        self.spec = spec
        self.fast = fast
        self.params = params
        self.model = model or thesis_model(spec.stage, spec.forward_noise, params)
        d_max = 2 * params.circle.radius + 3 * params.step_length
        self.d = np.arange(0.0, d_max + spec.d_step, spec.d_step)
        self.n_phi = round(360.0 / spec.angle_step)
        self.phi = -180.0 + spec.angle_step * np.arange(self.n_phi)
        self._build_operators()
        self.ceiling_table, self.discounted_value, self.policy_tables = self._sweeps()

    def _build_operators(self) -> None:
        """Per leg (action 0 left, 1 middle, 2 right): its turns as circulants over ``phi`` and
        its advances as moves read off the grid (one per quadrature value of the advance)."""
        step = self.spec.angle_step
        d, phi = np.meshgrid(self.d, np.radians(self.phi), indexing="ij")
        turn = Turn if self.fast else Matrix
        self.legs = []
        for leg in self.model.by_action():
            pre, post = (
                turn(*part.discretised(), self.n_phi, step) if _moves(part) else None
                for part in (leg.pre_turn_deg, leg.post_turn_deg)
            )
            moves = (
                []
                if not _moves(leg.advance)
                else [
                    (probability, self._move_operator(d, phi, advance))
                    for advance, probability in zip(*leg.advance.quadrature(), strict=True)
                ]
            )
            if self.fast and moves:
                moves = self._sparse_moves(moves)
            self.legs.append((pre, moves, post))

    def _sparse_moves(self, moves: list[tuple[float, tuple]]) -> tuple[np.ndarray, Any]:
        """The advance's quadrature values as one operator: the chance of arriving from each cell
        (a constant) and a sparse matrix that takes the value table after the move to the
        expected value of not arriving (its bilinear reads, weighted by each value's chance).
        Every row has the same four reads per value, so the matrix is built in CSR directly."""
        from scipy import sparse

        shape = (len(self.d), self.n_phi)
        cells = shape[0] * shape[1]
        reads = 4 * len(moves)
        columns = np.empty((cells, reads), np.int64)
        weights = np.empty((cells, reads))
        arrived = np.zeros(cells)
        for q, (probability, (success, i0, wd, j0, j1, wp)) in enumerate(moves):
            arrived += probability * success.ravel()
            stay = probability * (~success).ravel()
            i0, wd, j0, j1, wp = (a.ravel() for a in (i0, wd, j0, j1, wp))
            base = i0 * self.n_phi
            for r, (column, weight) in enumerate(
                (
                    (base + j0, (1 - wd) * (1 - wp)),
                    (base + j1, (1 - wd) * wp),
                    (base + self.n_phi + j0, wd * (1 - wp)),
                    (base + self.n_phi + j1, wd * wp),
                )
            ):
                columns[:, 4 * q + r] = column
                weights[:, 4 * q + r] = stay * weight
        matrix = sparse.csr_matrix(
            (weights.ravel(), columns.ravel(), np.arange(0, cells * reads + 1, reads)), shape=(cells, cells)
        )
        return arrived.reshape(shape), matrix

    def _move_operator(self, d: np.ndarray, phi: np.ndarray, advance: float) -> tuple:
        """Where a move of ``advance`` along the heading takes every grid cell, and whether it arrives."""
        rx, ry = d * np.sin(phi), d * np.cos(phi) - advance
        moved_d = np.hypot(rx, ry)
        moved_phi = np.degrees(np.arctan2(rx, ry))
        pos_d = np.clip(moved_d / self.spec.d_step, 0, len(self.d) - 1 - 1e-9)
        i0 = np.floor(pos_d).astype(np.int64)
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
        """The expected value of firing this leg: turn before, advance (arriving or not), turn after."""
        pre, moves, post = leg
        after = post(value) if post is not None else value
        if not moves:
            reached = discount * after
        elif isinstance(moves, tuple):  # the sparse operator (fast): both sweeps' tables at once
            arrived, matrix = moves
            flat = after.reshape(len(after), -1)
            reached = arrived + discount * (matrix @ flat.T).T.reshape(after.shape)
        elif len(moves) == 1:
            success = moves[0][1][0]
            reached = success + (~success) * discount * self._moved(after, moves[0][1])
        else:
            reached = sum(p * (m[0] + (~m[0]) * discount * self._moved(after, m)) for p, m in moves)
        return pre(reached) if pre is not None else reached

    def _sweeps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Both value iterations (the ceiling's, undiscounted, and the policy's, discounted) in
        one pass of K steps; returns the ceiling's V_K, the policy's V_K and its policies."""
        if not self.fast:
            ceiling = self._sweep(discount=1.0)[0]
            return (ceiling, *self._sweep(discount=self.spec.discount))
        discounts = np.array([1.0, self.spec.discount])[:, None, None]
        value = np.zeros((2, len(self.d), self.n_phi))
        policies = np.empty((self.spec.horizon, *value.shape[1:]), np.int8)
        for k in range(self.spec.horizon):
            q = [self._leg_value(value, leg, discounts) for leg in self.legs]
            best = q[0][1].copy()  # the policy's: the first leg of the highest value, as argmax picks
            policy = np.zeros(best.shape, np.int8)
            for action in (1, 2):
                better = q[action][1] > best
                policy[better] = action
                np.maximum(best, q[action][1], out=best)
            policies[k] = policy
            value = np.maximum(np.maximum(q[0], q[1]), q[2])
        return value[0], value[1], policies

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
        pos_d = np.clip(np.asarray(d, np.float64) / self.spec.d_step, 0, len(self.d) - 1 - 1e-9)
        i0 = np.floor(pos_d).astype(np.int64)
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
