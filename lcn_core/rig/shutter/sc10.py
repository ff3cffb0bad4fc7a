"""The Thorlabs SC10 shutter controller as the rig's beam gate (RS-232, 9600 8N1, CR-terminated
ASCII; each reply echoes its command and ends with the ``>`` prompt; docs/safety.md).

Arming puts the controller in single mode with the internal trigger; a fire writes the open time
and sends ``ens``, and the *controller* shuts the shutter after it, so a dead or killed host
cannot leave the beam on. Closing early (stop, e-stop) switches to manual mode and back, which
ends the opening. A reply whose echo is not its command is a fault: the driver closes the shutter
and raises.
"""

from __future__ import annotations

import contextlib

from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigError, RigRefused
from lcn_core.rig.shutter.line_port import LinePort

MAX_OPEN_MS = 999_999
MANUAL, SINGLE = 1, 3


class Sc10Shutter:
    def __init__(self, url: str, name: str = "SC10 shutter", timeout_s: float = 0.5) -> None:
        self.name = name
        self.line = LinePort(url, name, 9600, timeout_s)
        self.armed = False

    # -- the wire -----------------------------------------------------------------------------
    def _command(self, command: str) -> str | None:
        """The command's value (None for a setting), after checking the echo."""
        with self.line.lock:
            raw = self.line.exchange(command, b"\r", b">")
            lines = [part.strip() for part in raw.replace("\n", "\r").split("\r") if part.strip()]
            if not lines or lines[-1] != ">" or lines[0] != command:
                self._force_shut()  # mode=1 once more, straight on the line (no echo check)
                what = f"the reply {raw!r}" if raw else f"no reply within {self.line.timeout_s:g} s"
                raise RigError(f"{self.name}: {what} to {command!r}: out of step; shutter closed")
        value = lines[1] if len(lines) > 2 else None
        if value in ("CMD_NOT_DEFINED", "CMD_ARG_INVALID"):
            raise RigError(f"{self.name}: {command!r} refused: {value}")
        return value

    def _query(self, command: str) -> int:
        value = self._command(command)
        try:
            return int(value or "")
        except ValueError:
            raise RigError(f"{self.name}: {command!r} answered {value!r}, not a number") from None

    def _force_shut(self) -> None:
        with contextlib.suppress(RigError):
            self.line.exchange(f"mode={MANUAL}", b"\r", b">")

    # -- what the interlock needs -------------------------------------------------------------
    def identify(self) -> str:
        return self._command("id?") or ""

    def arm(self) -> None:
        if self._query("interlock?"):
            raise RigRefused(f"{self.name}: its interlock input is tripped (the shutter cannot open)")
        self._command(f"mode={SINGLE}")
        self._command("trig=0")
        self.armed = True

    def disarm(self) -> None:
        self.armed = False  # first: a disarm that fails half-way must not leave a fire possible
        self.output(False)
        self._command(f"mode={MANUAL}")

    def output(self, on: bool) -> None:
        """Off: shut now if open (and confirm it). On is only ever timed (:meth:`output_for`)."""
        if on:
            raise RigRefused(f"{self.name}: opens only for a timed fire")
        self._command(f"mode={MANUAL}")  # first, unconditionally: a mode change ends any opening
        if self.armed:
            self._command(f"mode={SINGLE}")
        if self._query("closed?") != 1:
            raise RigError(f"{self.name}: the shutter did not report closed")

    def output_for(self, seconds: float) -> None:
        """Open for ``seconds``, timed by the controller (1 ms to 999.999 s)."""
        if not self.armed:
            raise RigRefused(f"{self.name}: not armed")
        milliseconds = max(1, round(seconds * 1000))
        if milliseconds > MAX_OPEN_MS:
            raise ConfigError("duration_s", f"must be at most {MAX_OPEN_MS / 1000:g} s; got {seconds}")
        if self._query("ens?") != 0:  # ens toggles: never send it while an opening runs
            raise RigError(f"{self.name}: an opening is already in progress")
        self._command(f"open={milliseconds}")
        # right before the opening: single mode, or the controller would not time it (a manual
        # mode's ens opens until told to close, and a killed host would leave the beam on)
        if (mode := self._query("mode?")) != SINGLE:
            self._force_shut()
            raise RigError(f"{self.name}: in mode {mode}, not single ({SINGLE}): it would not time the fire")
        self._command("ens")

    def set_power(self, watts: float) -> None:
        raise ConfigError("power_w", "the SC10 only gates the beam: set the power on the laser itself")

    def close(self) -> None:
        with contextlib.suppress(RigError):
            self.output(False)
        self.line.close()
