"""The laser and the software interlock that decides when it may be on.

:class:`LaserSource` is what a rig needs of a beam gate: arm, disarm, output off, a fire timed by
the device itself (``output_for``), and power where it can be set. :class:`SimulatedLaser`
records its pulses; the hardware gates (the Thorlabs SC10 shutter controller and the generic
line protocol) live in :mod:`lcn_core.rig.shutter`. docs/safety.md describes the layers.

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
from typing import Protocol

from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigError, RigRefused

STATES = ("disarmed", "armed", "firing", "estopped", "fault")  # the Interlock's states, as the API shows them


class LaserSource(Protocol):
    name: str

    def arm(self) -> None: ...

    def disarm(self) -> None: ...

    def output(self, on: bool) -> None: ...

    def output_for(self, seconds: float) -> None: ...

    def set_power(self, watts: float) -> None: ...

    def close(self) -> None: ...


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

    def output_for(self, seconds: float) -> None:
        """On; the twin has no device timer, so the interlock's watchdog is what ends a fire."""
        self.output(True)

    def set_power(self, watts: float) -> None:
        if not 0 <= watts <= self.max_power_w:
            raise ConfigError("power_w", f"must be in [0, {self.max_power_w:g}] W; got {watts}")
        self.power_w = watts

    def close(self) -> None:
        self.output(False)


class Interlock:
    """Owns the laser's output: nothing else turns it on."""

    def __init__(
        self, laser: LaserSource, max_on_s: float = 10.0, on_event: Callable[[str], None] | None = None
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
                self._device("arm", self.laser.arm)
                self.state = "armed"
                self.on_event("armed")

    def disarm(self) -> None:
        with self._lock:
            self._output_off()
            if self.state in ("armed", "firing"):
                self._device("disarm", self.laser.disarm)
                self.state = "disarmed"
                self.on_event("disarmed")

    def _device(self, what: str, call: Callable[[], None]) -> None:
        """A mode change on the beam gate; one that fails leaves the gate in a state nobody knows
        (an SC10 half-way out of single mode would open untimed), so it latches a fault."""
        try:
            call()
        except RigError as error:
            self.fault(f"{what} failed: {error}")
            raise

    def begin_fire(self, duration_s: float) -> None:
        """Output on for at most ``duration_s`` (and never beyond ``max_on_s``)."""
        with self._lock:
            if not 0 < duration_s <= self.max_on_s:
                raise ConfigError("duration_s", f"must be in (0, {self.max_on_s:g}] s; got {duration_s}")
            if self.state != "armed":
                hint = "arm the rig first" if self.state == "disarmed" else f"reason: {self.reason}"
                raise RigRefused(f"cannot fire: the rig is {self.state} ({hint})")
            # the watchdog first: nothing between the output going on and its guard existing
            self._watchdog = threading.Timer(duration_s + 0.05, self._watchdog_trip)
            self._watchdog.daemon = True
            self._watchdog.start()
            self.state = "firing"
            try:
                self.laser.output_for(duration_s)  # the device's own timer ends it, whatever we do
            except BaseException as error:  # whatever failed, the output ends off
                self._watchdog.cancel()
                self._watchdog = None
                if isinstance(error, RigError):
                    self.fault(f"fire failed: {error}")
                else:
                    self.state = "armed"
                    with contextlib.suppress(RigError):
                        self._output_off()
                raise
            self.fires += 1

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
        """Output off and latched as a fault; an e-stop already latched keeps its own reason."""
        with self._lock:
            with contextlib.suppress(RigError):
                self._output_off()
            if self.state == "estopped":
                self.on_event(f"fault while e-stopped: {reason}")
                return
            self.state, self.reason = "fault", reason
            self.on_event(f"fault: {reason}")

    def reset(self) -> None:
        with self._lock:
            if self.state in ("estopped", "fault"):
                self.state, self.reason = "disarmed", None
                self.on_event("reset")
