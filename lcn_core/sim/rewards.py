"""Reward specifications (thesis 6.1.3, Algorithms 2 and 3, Program 2 ``reward``).

The listings and the text disagree on the angle term; both are named presets, plus ours:

=============== ==================== ==========================================
preset          angle term r2        source
=============== ==================== ==========================================
``thesis-code`` +1 / -5 (default)    Program 2 ``reward()``, what was trained
``thesis-text`` +2 / -10             Algorithm 3 in the text
``potential``   none                 ours: success and potential-based shaping
=============== ==================== ==========================================

The thesis presets share r1 = +5 closer, -2 farther, 0 unchanged; r3 = -1 per step; a terminal
step scores -100 outside the circle (checked first, as in ``getReward``) or +100 at the target,
replacing the shaping terms.

``potential`` is what the ``"fast"`` trainer preset learns from. Its only shaping is
potential-based (Ng, Harada and Russell, 1999): with ``phi(s) = -potential * d`` a step earns
``potential_gamma * phi(s') - phi(s) = potential * (d - potential_gamma * d')``, and the step
that reaches the target earns ``at_target + potential * d`` (the terminal potential is 0). With
``potential_gamma`` equal to the learner's discount this leaves the optimal policy that of the
bare objective, +10 at the target, discounted by time: the DP oracle's stationary policy for
that objective (:mod:`lcn_core.rl.oracle`, discount 0.95) reaches the target within 20 steps in
97.9 % of stage-4 episodes. The thesis's sign-only terms do not have that property:
better-fitting learners (more gradient steps, wider networks) drift on them towards policies
that succeed in only 93 to 94 % of episodes.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar

from lcn_core.errors import require_choice
from lcn_core.settings import Limits, settings

Term = Annotated[float, Limits()]  # any finite reward


@settings
class RewardSpec:
    """Terms of the thesis reward; ``angle_threshold_deg`` is the "low angle" limit."""

    setting_kind: ClassVar[str] = "a reward term"
    closer: Term = 5.0
    farther: Term = -2.0
    unchanged: Term = 0.0
    angle_good: Term = 1.0
    angle_bad: Term = -5.0
    angle_threshold_deg: Annotated[float, Limits(0.0, 180.0, low_open=True, high_open=True)] = 25.0
    per_step: Term = -1.0
    at_target: Term = 100.0
    outside: Term = -100.0
    potential: Term = 0.0
    potential_gamma: Annotated[float, Limits(0.0, 1.0)] = 1.0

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
    "potential": RewardSpec(
        closer=0.0,
        farther=0.0,
        angle_good=0.0,
        angle_bad=0.0,
        per_step=0.0,
        at_target=10.0,
        outside=-10.0,
        potential=1.0 / 20.0,  # one unit of reward per step length gained
        potential_gamma=0.95,  # the "fast" preset's gamma
    ),
}

DEFAULT_REWARD = "thesis-code"


def resolve_reward(reward: str | RewardSpec) -> RewardSpec:
    """A preset name or a spec, as a spec."""
    if isinstance(reward, RewardSpec):
        return reward
    return REWARD_PRESETS[require_choice("reward", reward, REWARD_PRESETS)]
