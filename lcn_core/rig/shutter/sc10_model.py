"""The Thorlabs SC10 shutter controller as an I/O-free model (the emulator's device).

ASCII commands end with a carriage return; every reply echoes the command, then a query's value
on its own line, then the ``> `` prompt (docs/safety.md has the command table). Modelled: the five
modes (1 manual, 2 auto, 3 single, 4 repeat, 5 external gate), the open timer on the model's own
clock (a single-mode ``ens`` opens for ``open`` ms and the *controller* closes the shutter, whatever
the host does), the interlock input, and the log of openings for tests.

An assumption to check on a real unit (the manual does not say it in so many words): changing the
mode ends any opening in progress and clears the enable. The driver relies on it to close the
shutter early (stop, e-stop).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from lcn_core.rig.shutter.line_device import LineModel

PROMPT = "> "
MODES = {1: "manual", 2: "auto", 3: "single", 4: "repeat", 5: "external gate"}
LIMITS = {"open": (0, 999_999), "shut": (0, 999_999), "rep": (1, 99), "trig": (0, 1), "xto": (0, 1)}
LIMITS["mode"] = (1, 5)
LIMITS["baud"] = (0, 1)


class Sc10Model(LineModel):
    terminator = "\r"

    def __init__(self, clock: Callable[[], float] = time.monotonic, firmware: str = "SC10 v1.0.6") -> None:
        super().__init__(clock)
        self.firmware = firmware
        self.values = {"mode": 1, "open": 100, "shut": 100, "rep": 1, "trig": 0, "xto": 0, "baud": 0}
        self.enabled = False
        self.interlock_tripped = False
        self._cycles_left = 0
        self._reopen_at: float | None = None  # auto and repeat modes: the next opening's start

    # -- the wire ---------------------------------------------------------------------------
    def _frame(self, command: str, value: str | None) -> str:
        """The whole reply: the echo, a query's value, the prompt."""
        return command + "\r" + (f"{value}\r" if value is not None else "") + PROMPT

    def _execute(self, command: str, now: float) -> str | None:
        if command == "id?":
            return f"THORLABS {self.firmware}"
        if command == "ens":
            self._toggle(now)
            return None
        if command == "ens?":
            return str(int(self.enabled))
        if command == "closed?":
            return str(int(not self.beam.open))
        if command == "interlock?":
            return str(int(self.interlock_tripped))
        if command in ("savp", "save", "resp"):
            return None
        if command == "default":
            self.values.update(mode=1, open=100, shut=100, rep=1, trig=0, xto=0)
            self._close(now)
            return None
        name, equals, raw = command.partition("=")
        if name.endswith("?") and name[:-1] in self.values:
            return str(self.values[name[:-1]])
        if equals and name in self.values:
            try:
                number = int(raw)
            except ValueError:
                return "CMD_ARG_INVALID"
            low, high = LIMITS[name]
            if not low <= number <= high:
                return "CMD_ARG_INVALID"
            if name == "mode" and number != self.values["mode"]:
                self._close(now)  # a mode change ends the opening (see the module docstring)
            self.values[name] = number
            return None
        return "CMD_NOT_DEFINED"

    # -- the shutter --------------------------------------------------------------------------
    def _toggle(self, now: float) -> None:
        mode = self.values["mode"]
        if self.enabled:
            self._close(now)
            return
        if self.interlock_tripped or mode == 5:
            return
        self.enabled = True
        seconds = self.values["open"] / 1000
        if mode == 1:
            self.beam.begin(now, None)
        elif mode == 3:
            self.beam.begin(now, seconds)
        else:  # auto (endless) and repeat (rep cycles) open and shut on their own
            self._cycles_left = self.values["rep"] if mode == 4 else -1
            self.beam.begin(now, seconds)

    def _close(self, now: float) -> None:
        self.enabled = False
        self._cycles_left = 0
        self._reopen_at = None
        self.beam.end(now)

    def trip_interlock(self, tripped: bool = True) -> None:
        """The interlock input: tripping it shuts the shutter at once and keeps it shut."""
        self.interlock_tripped = tripped
        if tripped:
            self._close(self.clock())

    def advance(self, now: float | None = None) -> None:
        """Let the controller's own timer run up to ``now``."""
        now = self.clock() if now is None else now
        while self.beam.closes_at is not None and now >= self.beam.closes_at:
            closed_at = self.beam.closes_at
            self.beam.advance(now)
            mode = self.values["mode"]
            if mode == 3:
                self.enabled = False
            elif mode in (2, 4):
                if mode == 4:
                    self._cycles_left -= 1
                if self._cycles_left == 0:
                    self.enabled = False
                    return
                reopen = closed_at + self.values["shut"] / 1000
                if now < reopen:  # shut for now; the next opening starts at `reopen`
                    self.beam.closes_at = None
                    self._reopen_at = reopen
                    return
                self.beam.begin(reopen, self.values["open"] / 1000)
        reopen = self._reopen_at
        if reopen is not None and now >= reopen and self.enabled:
            self._reopen_at = None
            self.beam.begin(reopen, self.values["open"] / 1000)
            self.advance(now)

    @property
    def openings(self) -> list[tuple[float, float | None]]:
        return self.beam.openings
