"""The Z812 actuator's trapezoidal motion, as the emulator plays it: accelerate, cruise, decelerate
(or a triangle when the move is too short to reach the cruise speed)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class MotionProfile:
    """A trapezoidal move (or home, or jog) in counts: where the carriage is at any moment."""

    kind: str  # "move", "home", "jog"
    start: float
    end_position: float  # counts
    start_time: float
    duration: float
    peak_velocity: float  # counts/s
    acceleration: float  # counts/s^2
    stopped_by_limit: bool = False

    def position_at(self, now: float) -> float:
        t = min(max(now - self.start_time, 0.0), self.duration)
        distance = self.end_position - self.start
        sign = 1.0 if distance >= 0 else -1.0
        total = abs(distance)
        ramp = self.peak_velocity / self.acceleration if self.acceleration > 0 else 0.0
        if total == 0:
            return self.start
        if 2 * ramp >= self.duration:  # triangular profile
            half = self.duration / 2
            travelled = (
                0.5 * self.acceleration * t * t
                if t <= half
                else total - 0.5 * self.acceleration * (self.duration - t) ** 2
            )
        elif t < ramp:
            travelled = 0.5 * self.acceleration * t * t
        elif t > self.duration - ramp:
            travelled = total - 0.5 * self.acceleration * (self.duration - t) ** 2
        else:
            travelled = 0.5 * self.acceleration * ramp * ramp + self.peak_velocity * (t - ramp)
        return self.start + sign * min(travelled, total)

    def velocity_at(self, now: float) -> float:
        dt = 1e-3
        return (self.position_at(now + dt) - self.position_at(now)) / dt


def profile_duration(distance: float, velocity: float, acceleration: float) -> tuple[float, float]:
    """(duration, peak velocity) of a trapezoidal move over ``distance`` (all in one unit)."""
    distance = abs(distance)
    if distance == 0:
        return 0.0, 0.0
    if acceleration <= 0:
        return distance / velocity, velocity
    ramp_distance = velocity * velocity / acceleration  # accelerate + decelerate
    if distance <= ramp_distance:
        peak = math.sqrt(distance * acceleration)
        return 2 * peak / acceleration, peak
    return 2 * velocity / acceleration + (distance - ramp_distance) / velocity, velocity
