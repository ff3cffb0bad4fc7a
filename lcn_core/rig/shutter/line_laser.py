"""The generic beam gate behind the line protocol of :mod:`.line_model` (a TTL shutter or laser
switched by a small microcontroller), on any pyserial URL.

A fire is device-timed (``ON <ms>``): the firmware ends it even if this process dies. A reply that
does not name its command, or none in time, means the line is out of step or dead: the driver
then sends ``OFF`` at once and raises, and the interlock latches a fault.
"""

from __future__ import annotations

import contextlib

from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigError, RigRefused
from lcn_core.rig.shutter.line_model import MAX_TIMED_MS
from lcn_core.rig.shutter.line_port import LinePort


class SerialLaser:
    def __init__(
        self, url: str, name: str = "laser", max_power_w: float = 2.5, timeout_s: float = 1.0
    ) -> None:
        self.name, self.max_power_w = name, max_power_w
        self.line = LinePort(url, name, 115200, timeout_s)

    def _command(self, command: str) -> str:
        with self.line.lock:
            reply = self.line.exchange(command, b"\n", b"\n").strip()
            answers = reply in (f"OK {command}",) or reply.startswith(f"ERR {command} ")
            answers = answers or (command == "STATE?" and reply.startswith("STATE "))
            if not answers:
                self._force_off()
                what = f"the reply {reply!r}" if reply else f"no reply within {self.line.timeout_s:g} s"
                raise RigError(f"{self.name}: {what} to {command!r}: out of step; output turned off")
        if reply.startswith("ERR"):
            text = reply[len(f"ERR {command} ") :]
            refusal = RigRefused if "not armed" in text else RigError
            raise refusal(f"{self.name}: {command!r} refused: {text}")
        return reply

    def _force_off(self) -> None:
        """OFF, best effort, on a line we no longer trust (its reply is not waited for long)."""
        with contextlib.suppress(RigError):
            self.line.exchange("OFF", b"\n", b"\n")

    def arm(self) -> None:
        self._command("ARM")

    def disarm(self) -> None:
        self._command("DISARM")

    def output(self, on: bool) -> None:
        self._command("ON" if on else "OFF")

    def output_for(self, seconds: float) -> None:
        """On for ``seconds``, timed by the device (1 ms to 60 s)."""
        milliseconds = max(1, round(seconds * 1000))
        if milliseconds > MAX_TIMED_MS:
            raise ConfigError("duration_s", f"must be at most {MAX_TIMED_MS / 1000:g} s; got {seconds}")
        self._command(f"ON {milliseconds}")

    def set_power(self, watts: float) -> None:
        if not 0 <= watts <= self.max_power_w:
            raise ConfigError("power_w", f"must be in [0, {self.max_power_w:g}] W; got {watts}")
        self._command(f"POWER {watts:.3f}")

    def state(self) -> tuple[bool, bool, float]:
        _, armed, on, watts = self._command("STATE?").split()
        return armed == "1", on == "1", float(watts)

    def close(self) -> None:
        self.line.close()
