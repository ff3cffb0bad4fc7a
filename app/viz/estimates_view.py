"""The viser panel's view of a robot that changes (docs/adaptation.md): an adaptive deploy run's
estimate of one leg's part over the fires, with its 95 % band, against the model in use, from
the registry's snapshots (the Rig page's and the report's figure, in the scene's panel)."""

from __future__ import annotations

from typing import Any

import numpy as np
import viser
import viser.uplot
from sqlalchemy.orm import Session, sessionmaker

from app.db import repository
from lcn_core.sim.motion import COMPONENTS, LEGS

NO_RUN = "(none)"
PARTS = tuple(f"{leg} {part}" for leg in LEGS for part in COMPONENTS)
ADAPTIVE_RUNS_LISTED = 30


class EstimateView:
    """A run picker, a part picker and the plot; ``refresh`` is cheap when nothing is new."""

    def __init__(self, gui: Any, factory: sessionmaker[Session]) -> None:
        self.factory = factory
        self.run = gui.add_dropdown("Adaptive run", (NO_RUN,))
        self.part = gui.add_dropdown("Leg and part", PARTS, initial_value="left pre_turn_deg")
        self.run.on_update(lambda _: self.refresh())
        self.part.on_update(lambda _: self.refresh())
        self.summary = gui.add_markdown("Pick a closed loop that re-planned when the robot changed.")
        self.plot = gui.add_uplot(
            data=self._empty(),
            series=(
                viser.uplot.Series(label="fire"),
                viser.uplot.Series(label="estimate", stroke="#1f6fd1", width=2),
                viser.uplot.Series(label="95 % low", stroke="rgba(31,111,209,0.35)", width=1),
                viser.uplot.Series(label="95 % high", stroke="rgba(31,111,209,0.35)", width=1),
                viser.uplot.Series(label="model in use", stroke="#d04020", width=2, dash=(6, 4)),
            ),
            title="The robot's estimate",
            scales={"x": {"time": False}},
            aspect=1.4,
        )
        self._shown: tuple | None = None

    @staticmethod
    def _empty() -> tuple[np.ndarray, ...]:
        return tuple(np.zeros(1) for _ in range(5))

    def refresh_runs(self) -> None:
        """The adaptive deploy runs, newest first (a changed list only is sent)."""
        with self.factory.begin() as session:
            runs = repository.list_runs(session, limit=3 * ADAPTIVE_RUNS_LISTED, kind="deploy")
            labels = tuple(f"{r.id} {r.name}" for r in runs if r.config.get("adaptive"))
        labels = labels[:ADAPTIVE_RUNS_LISTED]
        if (NO_RUN, *labels) != tuple(self.run.options):
            current = self.run.value
            self.run.options = (NO_RUN, *labels)
            if current in labels:
                self.run.value = current

    def refresh(self) -> None:
        head = self.run.value.split(" ", 1)[0]
        if not head.isdigit():
            return
        run_id = int(head)
        leg, part = self.part.value.split(" ")
        with self.factory.begin() as session:
            rows = [
                r for r in repository.estimates_of(session, run_id) if (r["leg"], r["part"]) == (leg, part)
            ]
        shown = (run_id, leg, part, len(rows))
        if shown == self._shown:
            return
        self._shown = shown
        if not rows:
            self.plot.data = self._empty()
            self.summary.content = f"Run {run_id}: no estimate kept yet (every 25 fires)."
            return

        def column(values: list[float | None]) -> np.ndarray:
            return np.array([np.nan if v is None else v for v in values], dtype=np.float64)

        self.plot.data = (
            column([r["fire"] for r in rows]),
            column([r["mean"] for r in rows]),
            column([r["ci_low"] for r in rows]),
            column([r["ci_high"] for r in rows]),
            column([r["in_use"]["mean"] for r in rows]),
        )
        last = rows[-1]
        mean = "not measured" if last["mean"] is None else f"{last['mean']:.2f}"
        self.summary.content = (
            f"Run {run_id}, {leg} {part}: at fire {last['fire']} the estimate is {mean}, the model "
            f"in use {last['in_use']['mean']:.2f} (plan {last['plan']})."
        )
