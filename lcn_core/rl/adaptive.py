"""The oracle's controller for a robot that changes: it watches every fire (the online estimator,
docs/adaptation.md) and, on an alarm, re-plans on the current estimate in the background and
swaps the new plan in between two steps, never mid-fire.

``act_at`` is what the closed loop asks each step; ``observe`` is told each fire (its pose before
and after, as the fire log keeps it). Every decision is numbered with the plan that made it
(``version``, 0 the plan it started with), and every swap is kept with the fire it came at and
the alarms that asked for it, so a run can say which controller chose each step and on what.
"""

from __future__ import annotations

import threading
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lcn_core.identification.fires import Fire
from lcn_core.identification.online import Alarm, OnlineEstimator
from lcn_core.rl.oracle import Oracle, OracleSpec
from lcn_core.sim.motion import MotionModel


@dataclass(frozen=True)
class Swap:
    fire: int  # the fires the estimator had seen when the new plan came into use
    version: int
    asked_at: int  # the fire whose alarm asked for it
    alarms: tuple[Alarm, ...]
    model: MotionModel

    def to_dict(self) -> dict[str, Any]:
        return {
            "fire": self.fire,
            "version": self.version,
            "asked_at": self.asked_at,
            "alarms": [alarm.to_dict() for alarm in self.alarms],
            "model": self.model.to_dict(),
        }


@dataclass
class AdaptiveOracle:
    """``model``: the robot the first plan is for (an identification's); ``background``: re-plan
    on a thread (the rig), or at once, before the next step (a simulation, reproducible)."""

    model: MotionModel
    spec: OracleSpec = field(default_factory=OracleSpec)
    background: bool = True
    kind: str = "adaptive-oracle"
    version: int = 0
    swaps: list[Swap] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.estimator = OnlineEstimator(self.model)
        self.policy = Oracle(self.spec, model=self.model, ceiling=False).policy()
        self.meta: dict[str, Any] = {"adaptive": True}
        self._lock = threading.Lock()
        self._pending: tuple[Future, int, tuple[Alarm, ...], MotionModel] | None = None
        self._waiting: list[Alarm] = []  # alarms raised while a re-plan was under way
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="re-plan") if self.background else None

    def act_at(self, obs: np.ndarray, step: int) -> np.ndarray:
        self._swap_if_ready()
        return self.policy.act_at(obs, step)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.act_at(obs, 0)

    def observe(self, fire: Fire) -> list[Alarm]:
        """One fire; on an alarm, a re-plan on the current estimate (one at a time: an alarm
        during one asks for the next)."""
        alarms = self.estimator.observe(fire)
        with self._lock:
            self._waiting += alarms
            if self._waiting and self._pending is None:
                self._replan()
        return alarms

    def _replan(self) -> None:
        model = self.estimator.current_model()
        asked = (self.estimator.fires, tuple(self._waiting), model)
        self._waiting = []
        if self._pool is None:
            future: Future = Future()
            future.set_result(Oracle(self.spec, model=model, ceiling=False))
        else:
            future = self._pool.submit(Oracle, self.spec, model=model, ceiling=False)
        self._pending = (future, *asked)

    def _swap_if_ready(self) -> None:
        with self._lock:
            if self._pending is None or not self._pending[0].done():
                return
            future, asked_at, alarms, model = self._pending
            self._pending = None
            self.policy = future.result().policy()
            self.estimator.use(model)
            self.version += 1
            self.swaps.append(Swap(self.estimator.fires, self.version, asked_at, alarms, model))
            if self._waiting:
                self._replan()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
