"""The generic beam gate's line protocol as an I/O-free model (a small microcontroller switching a
TTL shutter or laser; 115200 8N1, one command a line, one reply line each)::

    ARM | DISARM | ON | ON <ms> | OFF | POWER <watts> | STATE?
    -> OK <command>  |  ERR <command> <text>  |  STATE <armed 0/1> <on 0/1> <watts>

Every reply names its command, so a late reply cannot pass as the answer to the next one.
``ON <ms>`` is the device-timed fire: the firmware turns the output off after ``ms`` whatever
the host does (1 to 60000 ms).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from lcn_core.rig.shutter.line_device import LineModel

MAX_TIMED_MS = 60_000


class LineLaserModel(LineModel):
    terminator = "\n"

    def __init__(self, clock: Callable[[], float] = time.monotonic, max_power_w: float = 2.5) -> None:
        super().__init__(clock)
        self.max_power_w = max_power_w
        self.armed = False
        self.power_w = 1.0

    @property
    def on(self) -> bool:
        return self.beam.open

    def _frame(self, command: str, value: str) -> str:
        return value + "\n"

    def _execute(self, command: str, now: float) -> str:
        verb, _, argument = command.partition(" ")
        if command == "ARM":
            self.armed = True
        elif command == "DISARM":
            self.beam.end(now)
            self.armed = False
        elif command == "OFF":
            self.beam.end(now)
        elif verb == "ON":
            if not self.armed:
                return f"ERR {command} not armed"
            if argument:
                if not argument.isdigit() or not 1 <= int(argument) <= MAX_TIMED_MS:
                    return f"ERR {command} the time must be 1 to {MAX_TIMED_MS} ms"
                self.beam.begin(now, int(argument) / 1000)
            else:
                self.beam.begin(now, None)
        elif verb == "POWER":
            try:
                watts = float(argument)
            except ValueError:
                return f"ERR {command} not a number"
            if not 0 <= watts <= self.max_power_w:
                return f"ERR {command} out of range"
            self.power_w = watts
        elif command == "STATE?":
            return f"STATE {int(self.armed)} {int(self.on)} {self.power_w:.3f}"
        else:
            return f"ERR {command} unknown command"
        return f"OK {command}"

    @property
    def openings(self) -> list[tuple[float, float | None]]:
        return self.beam.openings
