"""What every emulated beam gate keeps: when its beam opened and closed, on an injected clock."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class BeamLog:
    """Open/close times of the beam, in the clock's seconds; ``advance`` ends a timed opening when
    its time is up (the device's own timer: no host command is needed for that)."""

    clock: Callable[[], float]
    openings: list[tuple[float, float | None]] = field(default_factory=list)  # (opened, closed)
    closes_at: float | None = None  # the running timed opening's end

    @property
    def open(self) -> bool:
        return bool(self.openings) and self.openings[-1][1] is None

    def begin(self, now: float, seconds: float | None) -> None:
        if not self.open:
            self.openings.append((now, None))
        self.closes_at = None if seconds is None else now + seconds

    def end(self, now: float) -> None:
        if self.open:
            opened, _ = self.openings[-1]
            self.openings[-1] = (opened, now)
        self.closes_at = None

    def advance(self, now: float) -> bool:
        """Close a timed opening whose time is up; True when it closed now. The close is logged
        at the timer's own end time (a real timer runs in hardware, not at the next poll)."""
        if self.open and self.closes_at is not None and now >= self.closes_at:
            self.end(self.closes_at)
            return True
        return False
