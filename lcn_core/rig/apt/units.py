"""Z812 actuator on a KDC101: encoder counts and APT velocity/acceleration units per mm.

``T = 2048 / 6e6`` s is the KDC101's sampling interval; velocity is ``counts/mm * T * 65536``
per mm/s and acceleration ``counts/mm * T**2 * 65536`` per mm/s^2 (reference note, section 6).
The older 34304 counts/mm figure (512 x 67) differs by 0.73 %: counts per mm is therefore a
per-axis setting, defaulting to the current documentation's 34554.96.
"""

from __future__ import annotations

from dataclasses import dataclass

SAMPLE_INTERVAL_S = 2048 / 6e6
Z812_COUNTS_PER_MM = 34554.96
Z812_TRAVEL_MM = 12.0
Z812_MAX_VELOCITY = 2.6  # mm/s
Z812_MAX_ACCELERATION = 4.0  # mm/s^2


@dataclass(frozen=True)
class AxisScale:
    counts_per_mm: float = Z812_COUNTS_PER_MM

    def counts(self, mm: float) -> int:
        return round(mm * self.counts_per_mm)

    def mm(self, counts: int) -> float:
        return counts / self.counts_per_mm

    def velocity_units(self, mm_per_s: float) -> int:
        return round(mm_per_s * self.counts_per_mm * SAMPLE_INTERVAL_S * 65536)

    def velocity_mm_s(self, units: int) -> float:
        return units / (self.counts_per_mm * SAMPLE_INTERVAL_S * 65536)

    def acceleration_units(self, mm_per_s2: float) -> int:
        return round(mm_per_s2 * self.counts_per_mm * SAMPLE_INTERVAL_S**2 * 65536)

    def acceleration_mm_s2(self, units: int) -> float:
        return units / (self.counts_per_mm * SAMPLE_INTERVAL_S**2 * 65536)
