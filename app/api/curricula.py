"""Curricula and presets: what a training run can be launched with."""

from __future__ import annotations

from collections.abc import Callable, Mapping

from fastapi import APIRouter
from pydantic import BaseModel
from pydantic_core import to_jsonable_python

from app.api.errors import NotFound, responses
from app.api.schemas.curricula import CurriculumOut, PresetOut
from lcn_core.rl.config import PRESET_REWARDS, PRESETS
from lcn_core.rl.curriculum import CURRICULA

router = APIRouter(tags=["curricula"], responses=responses(401, 422))


def known(table: Mapping[str, object], name: str, what: str) -> str:
    """``name`` if ``table`` has it; else a 404 that lists the names it has."""
    if name not in table:
        raise NotFound(f"no {what} {name!r}; known: {', '.join(table)}")
    return name


def curriculum_out(name: str) -> CurriculumOut:
    return CurriculumOut(name=name, stages=to_jsonable_python(list(CURRICULA[name].stages)))


def preset_out(name: str) -> PresetOut:
    return PresetOut(name=name, config=PRESETS[name].to_dict(), reward=PRESET_REWARDS[name])


def serve_catalogue(
    path: str,
    table: Mapping[str, object],
    out: Callable[[str], BaseModel],
    model: type,
    what: str,
    about: str,
) -> None:
    """``GET path``, every entry of ``table`` (a catalogue the code owns), and ``GET path/{name}``,
    one, as ``out`` presents it; an unknown name is a 404 listing the known ones."""

    async def listing() -> list:
        return [out(name) for name in table]

    async def one(name: str) -> BaseModel:
        return out(known(table, name, what))

    plural = path.rsplit("/", 1)[-1]
    router.get(path, response_model=list[model], name=f"list_{plural}", description=about)(listing)
    router.get(f"{path}/{{name}}", response_model=model, name=f"get_{what}", responses=responses(404))(one)


serve_catalogue(
    "/api/presets",
    PRESETS,
    preset_out,
    PresetOut,
    "preset",
    "DQN hyper-parameter presets (``fast``: our tuned default; ``thesis``: Table 9 as published).",
)
serve_catalogue(
    "/api/curricula", CURRICULA, curriculum_out, CurriculumOut, "curriculum", "Training curricula by name."
)
