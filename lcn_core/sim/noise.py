"""Randomness stages (thesis 6.3 and 6.4, Tables 10 to 12).

=====  ==========================  ===================================  =====================
stage  rotation (actions 0 / 2)    forward (action 1)                   thesis target
=====  ==========================  ===================================  =====================
1      -25 / +25 deg               straight                             fixed (150, 400)
2      -90*U / +90*U, U ~ U(0,1)   straight                             fixed
3      -90*U / +90*U               straight                             six, cycled every 99
4      -90*U / +90*U               plus a rotation of -45*U1 + 45*U2    random, every 50
=====  ==========================  ===================================  =====================

The stage fixes the dynamics noise; the target schedule is a separate spec
(:mod:`lcn_core.sim.targets`), with the stage's thesis schedule as the default.

Random numbers are drawn at a fixed rate: every step draws ``draws_per_step`` uniforms whatever
the action (rotation U, then U1, U2), so a seed fixes the noise sequence independently of the
policy, and the scalar and batch implementations consume their generators identically.
"""

from __future__ import annotations

from typing import Annotated, ClassVar, Literal

from lcn_core.errors import require_choice
from lcn_core.settings import Limits, settings

FORWARD_NOISE_ORDERS = ("after", "before")
DEFAULT_FORWARD_NOISE_ORDER = "after"


@settings
class NoiseSpec:
    """How much each action's effect varies.

    Without ``random_rotation`` a side leg turns the body by the fixed
    :attr:`SwimmerParams.rotation_deg` (25 deg); with it, by ``random_rotation_max_deg * U``.

    ``forward_noise_order`` says when stage 4's extra forward rotation is applied:

    - ``"after"`` (default): the swimmer moves along the heading it had when the middle leg was
      lit, and the asymmetric flow turns it during the move. The move direction is then the one
      the vision measured before firing, which is what the controller sees on the rig, and it is
      the natural reading of Table 12 ("forward movement with random rotation"). The benchmarks'
      figures (``benchmarks/bench_train.py``) use it.
    - ``"before"``: the body turns first and then moves along the perturbed heading; a harder
      variant (lower success ceiling) kept for comparison.
    """

    setting_kind: ClassVar[str] = "a noise setting"
    random_rotation: bool = False
    random_rotation_max_deg: Annotated[float, Limits(0.0, 180.0)] = 90.0
    forward_rotation_max_deg: Annotated[float, Limits(0.0, 180.0)] = 0.0
    forward_noise_order: Literal[FORWARD_NOISE_ORDERS] = DEFAULT_FORWARD_NOISE_ORDER  # type: ignore[valid-type]

    @property
    def forward_noise(self) -> bool:
        return self.forward_rotation_max_deg > 0.0


STAGES = (1, 2, 3, 4)


def noise_for_stage(stage: int, forward_noise: str = DEFAULT_FORWARD_NOISE_ORDER) -> NoiseSpec:
    """The thesis noise of ``stage`` (1 to 4)."""
    require_choice("stage", stage, STAGES)
    require_choice("forward_noise", forward_noise, FORWARD_NOISE_ORDERS)
    return NoiseSpec(
        random_rotation=stage >= 2,
        forward_rotation_max_deg=45.0 if stage >= 4 else 0.0,
        forward_noise_order=forward_noise,
    )
