"""The laser and the software interlock that decides when it may be on.

:class:`LaserSource` is what a rig needs of a laser: arm, disarm, output on/off, and power where
it can be set. :class:`SimulatedLaser` records its pulses; :class:`SerialLaser` drives a
TTL-controlled shutter or laser through a small microcontroller speaking this line protocol
(115200 8N1, one ASCII command per line, one reply line each)::

    ARM | DISARM | ON | OFF | POWER <watts> | STATE?
    -> OK  |  ERR <text>  |  (to STATE?) STATE <armed 0/1> <on 0/1> <watts>

:class:`Interlock` is the state machine ``disarmed -> armed -> firing``: a fire needs armed, the
aim checked and the mirror settled; every fire has a maximum on-time enforced by a watchdog
thread; an e-stop turns the output off, disarms and latches until :meth:`Interlock.reset`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from lcn_core.errors import ConfigError
from lcn_core.rig.apt.kdc101 import RigError

STATES = ("disarmed", "armed", "firing", "estopped", "fault")  # the Interlock's states, as the API shows them


class RigRefused(RigError):
    """A command the rig's present state does not allow (fire while disarmed, anything after e-stop)."""


class LaserSource(Protocol):
    name: str

    def arm(self) -> None: ...

    def disarm(self) -> None: ...

    def output(self, on: bool) -> None: ...

    def set_power(self, watts: float) -> None: ...


@dataclass
class SimulatedLaser:
    """A laser that keeps a log of when it was on (for the digital twin and tests)."""

    name: str = "simulated laser"
    max_power_w: float = 2.5
    armed: bool = False
    on: bool = False
    power_w: float = 1.0
    pulses: list[tuple[float, float]] = field(default_factory=list)  # (on at, off at), monotonic s
    _on_since: float | None = None

    def arm(self) -> None:
        self.armed = True

    def disarm(self) -> None:
        self.output(False)
        self.armed = False

    def output(self, on: bool) -> None:
        if on and not self.armed:
            raise RigRefused(f"{self.name}: output on while not armed")
        now = time.monotonic()
        if on and not self.on:
            self._on_since = now
        if not on and self.on and self._on_since is not None:
            self.pulses.append((self._on_since, now))
        self.on = on

    def set_power(self, watts: float) -> None:
        if not 0 <= watts <= self.max_power_w:
            raise ConfigError("power_w", f"must be in [0, {self.max_power_w:g}] W; got {watts}")
        self.power_w = watts


class SerialLaser:
    """A shutter or laser behind the line protocol above, on any pyserial URL."""

    def __init__(
        self, url: str, name: str = "laser", max_power_w: float = 2.5, timeout_s: float = 1.0
    ) -> None:
        import serial

        self.name, self.max_power_w, self.timeout_s = name, max_power_w, timeout_s
        self._port = serial.serial_for_url(url, baudrate=115200, timeout=timeout_s)
        self._lock = threading.Lock()

    def _command(self, line: str) -> str:
        import serial

        with self._lock:
            try:
                self._port.write(line.encode() + b"\n")
                reply = self._port.readline().decode(errors="replace").strip()
            except (OSError, serial.SerialException) as error:
                raise RigError(f"{self.name}: the serial link failed: {error}") from None
        if not reply:
            raise RigError(f"{self.name}: no reply to {line!r} within {self.timeout_s:g} s")
        if reply.startswith("ERR"):
            raise RigError(f"{self.name}: {line!r} refused: {reply[3:].strip()}")
        return reply

    def arm(self) -> None:
        self._command("ARM")

    def disarm(self) -> None:
        self._command("DISARM")

    def output(self, on: bool) -> None:
        self._command("ON" if on else "OFF")

    def set_power(self, watts: float) -> None:
        if not 0 <= watts <= self.max_power_w:
            raise ConfigError("power_w", f"must be in [0, {self.max_power_w:g}] W; got {watts}")
        self._command(f"POWER {watts:.3f}")

    def state(self) -> tuple[bool, bool, float]:
        _, armed, on, watts = self._command("STATE?").split()
        return armed == "1", on == "1", float(watts)

    def close(self) -> None:
        self._port.close()


class Interlock:
    """Owns the laser's output: nothing else turns it on."""

    def __init__(
        self, laser: Any, max_on_s: float = 10.0, on_event: Callable[[str], None] | None = None
    ) -> None:
        self.laser = laser
        self.max_on_s = max_on_s
        self.state = "disarmed"
        self.reason: str | None = None
        self.on_event = on_event or (lambda _: None)
        self._lock = threading.RLock()
        self._watchdog: threading.Timer | None = None
        self.fires = 0
        self.watchdog_trips = 0

    def arm(self) -> None:
        with self._lock:
            if self.state in ("estopped", "fault"):
                raise RigRefused(f"the rig is {self.state} ({self.reason}); reset it before arming")
            if self.state == "disarmed":
                self.laser.arm()
                self.state = "armed"
                self.on_event("armed")

    def disarm(self) -> None:
        with self._lock:
            self._output_off()
            if self.state in ("armed", "firing"):
                self.laser.disarm()
                self.state = "disarmed"
                self.on_event("disarmed")

    def begin_fire(self, duration_s: float) -> None:
        """Output on for at most ``duration_s`` (and never beyond ``max_on_s``)."""
        with self._lock:
            if not 0 < duration_s <= self.max_on_s:
                raise ConfigError("duration_s", f"must be in (0, {self.max_on_s:g}] s; got {duration_s}")
            if self.state != "armed":
                hint = "arm the rig first" if self.state == "disarmed" else f"reason: {self.reason}"
                raise RigRefused(f"cannot fire: the rig is {self.state} ({hint})")
            self.laser.output(True)
            self.state = "firing"
            self.fires += 1
            self._watchdog = threading.Timer(duration_s + 0.05, self._watchdog_trip)
            self._watchdog.daemon = True
            self._watchdog.start()

    def end_fire(self) -> None:
        with self._lock:
            if self.state == "firing":
                self._output_off()
                self.state = "armed"

    def _watchdog_trip(self) -> None:
        with self._lock:
            if self.state == "firing":
                self.watchdog_trips += 1
                self._output_off()
                self.state = "armed"
                self.on_event("watchdog: the laser was on past its fire time and was turned off")

    def _output_off(self) -> None:
        if self._watchdog is not None:
            self._watchdog.cancel()
            self._watchdog = None
        try:
            self.laser.output(False)
        except RigError as error:  # the output could not be confirmed off: that is a fault
            self.state, self.reason = "fault", str(error)
            raise

    def estop(self, reason: str = "e-stop pressed") -> None:
        """Output off, disarmed, latched until :meth:`reset`. Never raises on the way down."""
        with self._lock:
            with contextlib.suppress(RigError):
                self._output_off()
            with contextlib.suppress(RigError):
                self.laser.disarm()
            self.state, self.reason = "estopped", reason
            self.on_event(f"e-stop: {reason}")

    def fault(self, reason: str) -> None:
        with self._lock:
            with contextlib.suppress(RigError):
                self._output_off()
            self.state, self.reason = "fault", reason
            self.on_event(f"fault: {reason}")

    def reset(self) -> None:
        with self._lock:
            if self.state in ("estopped", "fault"):
                self.state, self.reason = "disarmed", None
                self.on_event("reset")
