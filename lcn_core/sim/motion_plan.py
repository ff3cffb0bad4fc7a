"""A :class:`~lcn_core.sim.motion.MotionModel` compiled for the dynamics: per part of a move
(turn before, advance, turn after), a value per action computed from the step's uniforms with the
same expressions, in the same order, in the scalar and the batch path.

Uniforms are drawn at a fixed rate whatever the action, so a seed fixes the noise independently
of the policy: the side legs share one block of slots (only one leg acts per step), the middle
leg has the block after it, and within a leg each part takes its distribution's uniforms in
turn. The thesis's stages come out as the listing's draws: ``U`` for a side leg's turn, then
``U1, U2`` for the middle leg's (stage 4).

A :class:`~lcn_core.sim.motion.MotionEnsemble` compiles into one plan whose tables hold a value
per (variant, action): an env moving by variant ``v`` looks its leg up at ``3 v + action``, so
the episodes of many plausible robots are stepped by the same numpy calls. A single model is the
ensemble of one (index = action), so its plan and its episodes are what they always were.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

from lcn_core.sim.motion import COMPONENTS, MotionEnsemble, MotionModel

MIDDLE = 1  # the action of the middle leg: the reset's forward pre-step


@dataclass(frozen=True)
class PartPlan:
    """``value[i] = sum of coef[i] * u[slot] + sum of sd[i] * z(u[slot], u[slot + 1]) + base[i]``,
    each sum in slot order, for the index ``i = 3 variant + action``; parts that are 0 for every
    index are skipped."""

    base: tuple[float, ...] | None
    linear: tuple[tuple[int, tuple[float, ...]], ...]
    normal: tuple[tuple[int, tuple[float, ...]], ...]
    size: int = 3  # indices: 3 per variant
    nonzero: bool = field(init=False)  # some action's value can differ from 0

    def __post_init__(self) -> None:
        # the scalar path's terms per action, zeros left out: adding +-0.0 changes no sum, so
        # the value is the batch's bit for bit
        per_action = []
        for action in range(self.size):
            linear = tuple((slot, coef[action]) for slot, coef in self.linear if coef[action] != 0.0)
            normal = tuple((slot, sd[action]) for slot, sd in self.normal if sd[action] != 0.0)
            base = 0.0 if self.base is None else self.base[action]
            per_action.append((linear, normal, base))
        object.__setattr__(self, "_per_action", tuple(per_action))
        object.__setattr__(self, "nonzero", self.base is not None or bool(self.linear) or bool(self.normal))

    def value(self, action: int, u: tuple[float, ...]) -> float:
        """The scalar path's value for the index ``action`` (plain floats; ``batch._advance``
        writes the same out for the compiled loop)."""
        linear, normal, base = self._per_action[action]
        total = None
        for slot, coef in linear:
            term = coef * u[slot]
            total = term if total is None else total + term
        for slot, sd in normal:
            term = sd * (math.sqrt(-2.0 * math.log1p(-u[slot])) * math.cos(2.0 * math.pi * u[slot + 1]))
            total = term if total is None else total + term
        if total is None:
            return base
        return total if base == 0.0 else base + total


@dataclass(frozen=True)
class MotionPlan:
    pre: PartPlan
    advance: PartPlan
    post: PartPlan
    draws_per_step: int  # uniforms each step, whatever the action
    middle_offset: int  # where the middle leg's block starts
    middle_draws: int  # the reset's forward pre-step draws these (the rest are 0)
    heading_after_pre: bool  # some leg turns before it advances: the move needs the new heading
    heading_at_end: bool
    variants: int = 1  # models in the tables (an ensemble's); index = 3 variant + action


def _uses(leg_parts: list) -> int:
    return sum(d.uniforms for d in leg_parts)


@lru_cache(maxsize=64)
def compile_plan(model: MotionModel | MotionEnsemble) -> MotionPlan:
    variants = model.variants if isinstance(model, MotionEnsemble) else (model,)
    size = 3 * len(variants)
    all_legs = [m.by_action() for m in variants]
    side_block = max(
        _uses([legs[side].component(c) for c in COMPONENTS]) for legs in all_legs for side in (0, 2)
    )
    middle_block = max(_uses([legs[MIDDLE].component(c) for c in COMPONENTS]) for legs in all_legs)
    offsets = (0, side_block, 0)
    linear: dict[str, dict[int, list[float]]] = {c: {} for c in COMPONENTS}
    normal: dict[str, dict[int, list[float]]] = {c: {} for c in COMPONENTS}
    base: dict[str, list[float]] = {c: [0.0] * size for c in COMPONENTS}
    for variant, legs in enumerate(all_legs):
        for action, leg in enumerate(legs):
            index, slot = 3 * variant + action, offsets[action]
            for c in COMPONENTS:
                d = leg.component(c)
                if d.kind == "point":
                    base[c][index] = d.a
                elif d.kind == "uniform":
                    linear[c].setdefault(slot, [0.0] * size)[index] = d.b - d.a
                    base[c][index] = d.a
                elif d.kind == "triangular":
                    linear[c].setdefault(slot, [0.0] * size)[index] = -d.b
                    linear[c].setdefault(slot + 1, [0.0] * size)[index] = d.b
                    base[c][index] = d.a
                else:
                    normal[c].setdefault(slot, [0.0] * size)[index] = d.b
                    base[c][index] = d.a
                slot += d.uniforms
    parts = {
        c: PartPlan(
            base=tuple(base[c]) if any(base[c]) else None,
            linear=tuple((s, tuple(coef)) for s, coef in sorted(linear[c].items()) if any(coef)),
            normal=tuple((s, tuple(sd)) for s, sd in sorted(normal[c].items()) if any(sd)),
            size=size,
        )
        for c in COMPONENTS
    }
    turns_then_moves = any(
        _maybe_nonzero(leg.pre_turn_deg) and _maybe_nonzero(leg.advance) for legs in all_legs for leg in legs
    )
    return MotionPlan(
        pre=parts["pre_turn_deg"],
        advance=parts["advance"],
        post=parts["post_turn_deg"],
        draws_per_step=side_block + middle_block,
        middle_offset=side_block,
        middle_draws=middle_block,
        heading_after_pre=turns_then_moves,
        heading_at_end=parts["post_turn_deg"].nonzero
        or (parts["pre_turn_deg"].nonzero and not turns_then_moves),
        variants=len(variants),
    )


def _maybe_nonzero(distribution) -> bool:
    return not (distribution.kind == "point" and distribution.a == 0.0)
