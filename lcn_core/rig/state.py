"""What the rig reports: a fire's result and the rig's state (plain values, no device traffic)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lcn_core.workspace import RobotPose


@dataclass(frozen=True)
class FireResult:
    leg: int
    hit: str | None  # the leg the spot actually landed on (None: a miss)
    spot_mm: tuple[float, float]
    settle_ms: float
    pose_before: RobotPose | None
    pose_after: RobotPose | None
    settled_at: float = 0.0  # time.perf_counter() when the mirror had settled


@dataclass(frozen=True)
class RigState:
    kind: str
    interlock: str
    reason: str | None
    spot_mm: tuple[float, float] | None
    motor_mm: tuple[float, float] | None
    homed: bool
    pose: RobotPose | None
    fires: int
    watchdog_trips: int
    last_error: str | None
    events: list[str] = field(default_factory=list)
    commands: int = 0  # running or queued

    @property
    def armed(self) -> bool:
        return self.interlock in ("armed", "firing")
