"""Curricula and presets: what a training run can be launched with."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic_core import to_jsonable_python

from app.api.errors import NotFound, responses
from app.api.schemas.curricula import CurriculumOut, PresetOut
from lcn_core.rl.config import PRESET_REWARDS, PRESETS
from lcn_core.rl.curriculum import CURRICULA

router = APIRouter(tags=["curricula"], responses=responses(401, 422))


def curriculum_out(name: str) -> CurriculumOut:
    return CurriculumOut(name=name, stages=to_jsonable_python(list(CURRICULA[name].stages)))


def preset_out(name: str) -> PresetOut:
    return PresetOut(name=name, config=PRESETS[name].to_dict(), reward=PRESET_REWARDS[name])


@router.get("/api/presets", response_model=list[PresetOut])
async def list_presets() -> list[PresetOut]:
    """DQN hyper-parameter presets (``fast``: our tuned default; ``thesis``: Table 9 as published)."""
    return [preset_out(name) for name in PRESETS]


@router.get("/api/presets/{name}", response_model=PresetOut, responses=responses(404))
async def get_preset(name: str) -> PresetOut:
    if name not in PRESETS:
        raise NotFound(f"no preset {name!r}; known: {', '.join(PRESETS)}")
    return preset_out(name)


@router.get("/api/curricula", response_model=list[CurriculumOut])
async def list_curricula() -> list[CurriculumOut]:
    return [curriculum_out(name) for name in CURRICULA]


@router.get("/api/curricula/{name}", response_model=CurriculumOut, responses=responses(404))
async def get_curriculum(name: str) -> CurriculumOut:
    if name not in CURRICULA:
        raise NotFound(f"no curriculum {name!r}; known: {', '.join(CURRICULA)}")
    return curriculum_out(name)
