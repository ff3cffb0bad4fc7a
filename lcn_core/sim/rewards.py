"""Reward specifications (thesis 6.1.3, Algorithms 2 and 3, Program 2 ``reward``).

The listings and the text disagree on the angle term; both are named presets:

=============== ==================== ==========================================
preset          angle term r2        source
=============== ==================== ==========================================
``thesis-code`` +1 / -5 (default)    Program 2 ``reward()``, what was trained
``thesis-text`` +2 / -10             Algorithm 3 in the text
=============== ==================== ==========================================

Everything else is shared: r1 = +5 closer, -2 farther, 0 unchanged; r3 = -1 per step; a
terminal step scores -100 outside the circle (checked first, as in ``getReward``) or +100 at
the target, replacing the shaping terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lcn_core.errors import ConfigError, require_choice, require_finite


@dataclass(frozen=True)
class RewardSpec:
    """Terms of the thesis reward; ``angle_threshold_deg`` is the "low angle" limit."""

    closer: float = 5.0
    farther: float = -2.0
    unchanged: float = 0.0
    angle_good: float = 1.0
    angle_bad: float = -5.0
    angle_threshold_deg: float = 25.0
    per_step: float = -1.0
    at_target: float = 100.0
    outside: float = -100.0

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            require_finite(f"reward.{name}", getattr(self, name))
        if not 0.0 < self.angle_threshold_deg < 180.0:
            raise ConfigError(
                "reward.angle_threshold_deg",
                f"must be in (0, 180); got {self.angle_threshold_deg!r}",
            )

    @property
    def cos_threshold(self) -> float:
        """``|angle| < threshold`` is tested as ``cos(angle) > cos(threshold)``.

        acos is decreasing, so the two agree except within a rounding unit of the threshold;
        testing the cosine lets the batch path skip acos in the reward and keeps the scalar and
        batch decisions identical.
        """
        return math.cos(math.radians(self.angle_threshold_deg))


REWARD_PRESETS: dict[str, RewardSpec] = {
    "thesis-code": RewardSpec(),
    "thesis-text": RewardSpec(angle_good=2.0, angle_bad=-10.0),
}

DEFAULT_REWARD = "thesis-code"


def resolve_reward(reward: str | RewardSpec) -> RewardSpec:
    """A preset name or a spec, as a spec."""
    if isinstance(reward, RewardSpec):
        return reward
    return REWARD_PRESETS[require_choice("reward", reward, REWARD_PRESETS)]
