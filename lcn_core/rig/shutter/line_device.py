"""What the two beam-gate models share (the SC10's and the generic line protocol's): the model's
own clock and log of openings, the commands the wire delivered, the faults on demand, and the
order of handling a line. Each model says how it executes a command and frames the reply."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, ClassVar

from lcn_core.rig.shutter.timing import BeamLog


class LineModel:
    terminator: ClassVar[str]  # what ends a command on the wire

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self.beam = BeamLog(clock)
        self.received: list[str] = []
        self.silent = False  # a fault on demand: nothing answers (the cable is out)
        self.disconnected = False
        self.reply_delay_s = 0.0  # a fault on demand: replies come this late (transports honour it)

    def advance(self, now: float | None = None) -> None:
        """Let the device's own timers run up to ``now``."""
        self.beam.advance(self.clock() if now is None else now)

    def handle(self, command: str) -> str:
        """One command line (without its terminator) -> the whole reply ("" while silent)."""
        now = self.clock()
        self.advance(now)  # a timed opening that ended before this command is over first
        self.received.append(command)
        if self.silent:
            return ""
        return self._frame(command, self._execute(command.strip(), now))

    def _execute(self, command: str, now: float) -> Any:
        raise NotImplementedError

    def _frame(self, command: str, value: Any) -> str:
        raise NotImplementedError
