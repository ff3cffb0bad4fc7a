"""Where the lab's beam lands, and what it does there: the SC10's openings become fires.

The emulated SC10 keeps its own log of every opening (``Sc10Model.beam``); this watcher follows
that log and the actuators' true positions through the hidden mirror. An opening that the
controller's own timer ended (a single-mode fire run to its end) with the spot on the same leg at
its start and its end fires that leg in the world, as the twin's fire does; an opening the host
cut short (a stop, an e-stop: a mode change) moves nothing, as on the twin.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from lcn_core.rig.apt.emulator import Kdc101Model
from lcn_core.rig.shutter.sc10_model import Sc10Model
from lcn_core.rig.steering import Steering
from lcn_core.rig.world import World

WATCH_PERIOD_S = 0.001  # as fine as the SC10 emulator's own timer
TIMER_SLACK_S = 0.002  # an opening this close to its set time ran to its end


@dataclass(frozen=True)
class LabFire:
    """One opening of the shutter as the lab saw it (its own log, for the invariants)."""

    opened: float  # the SC10 model's clock
    closed: float
    set_s: float | None  # the open time the controller was timing (None: manual, host-ended)
    spot_mm: tuple[float, float]
    leg: str | None  # the leg it fired, or None

    def to_dict(self) -> dict:
        return {
            "opened": self.opened,
            "closed": self.closed,
            "on_s": self.closed - self.opened,
            "set_s": self.set_s,
            "spot_mm": list(self.spot_mm),
            "leg": self.leg,
        }


class BeamOnDish:
    """Follows the shutter's log on its own thread and fires the legs the beam lands on."""

    def __init__(
        self, world: World, shutter: Sc10Model, axes: tuple[Kdc101Model, Kdc101Model], mirror: Steering
    ):
        self.world, self.shutter, self.axes, self.mirror = world, shutter, axes, mirror
        self.fires: list[LabFire] = []
        self._seen = 0  # openings of the log dealt with
        self._start: tuple[float | None, int | None] | None = None  # the open one: set time, leg
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="lab-beam", daemon=True)

    def start(self) -> BeamOnDish:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)

    def spot(self) -> tuple[float, float]:
        """Where the beam would land now (mm), through the true mirror."""
        return self.mirror.to_workspace(*(axis.position_mm() for axis in self.axes))

    def beam_on(self) -> bool:
        return self.shutter.beam.open

    def _watch(self) -> None:
        while not self._stop.wait(WATCH_PERIOD_S):
            self.step()

    def step(self) -> None:
        """Deal with every opening the log holds that this has not dealt with yet."""
        with self._lock:
            openings = list(self.shutter.openings)
            while self._seen < len(openings):
                opened, closed = openings[self._seen]
                if self._start is None:  # first sight of this opening: where the beam starts
                    set_s = self.shutter.values["open"] / 1000 if self.shutter.values["mode"] == 3 else None
                    self._start = (set_s, self.world.leg_under(self.spot()))
                if closed is None:
                    return
                set_s, leg_at_start = self._start
                spot = self.spot()
                ran_out = set_s is not None and closed - opened >= set_s - TIMER_SLACK_S
                hit = None
                if ran_out and leg_at_start is not None and self.world.leg_under(spot) == leg_at_start:
                    hit = self.world.light(spot)
                self.fires.append(LabFire(opened, closed, set_s, spot, hit))
                self._seen += 1
                self._start = None
