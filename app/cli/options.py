"""A job spec's settings as command-line options, so that ``lcn``'s options, defaults, choices
and help are the spec's own and cannot drift from the API's (docs/architecture.md, "Job specs").

Each field ``some_name`` becomes ``--some-name``: a ``Literal`` gives its choices, a list takes
one or more values, a pair takes two, a bool is ``--x/--no-x``, an object is JSON (inline, or
the path of a JSON file). Options
default to "not given", so the spec's own defaults apply; the help shows them.
"""

from __future__ import annotations

import argparse
import json
import types
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from app.jobs.specs.common import GivenOnly, Strict
from lcn_core.settings import Limits, parse


def _plain(annotation: Any) -> Any:
    """The annotation without ``None`` and ``Annotated`` wrappers."""
    while get_origin(annotation) is Annotated:
        annotation = get_args(annotation)[0]
    if get_origin(annotation) in (Union, types.UnionType):
        kinds = [a for a in get_args(annotation) if a is not type(None)]
        if len(kinds) == 1:
            return _plain(kinds[0])
    return annotation


def _json(text: str) -> Any:
    """JSON given inline, or the path of a JSON file (``--model model.json``)."""
    if not text.lstrip().startswith(("{", "[")):
        try:
            text = Path(text).read_text()
        except OSError as error:
            raise argparse.ArgumentTypeError(f"neither JSON nor a readable file: {error}") from None
    try:
        return json.loads(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"not JSON: {error}") from None


def _argument(annotation: Any) -> dict[str, Any]:
    kind = _plain(annotation)
    origin = get_origin(kind)
    if kind is bool:
        return {"action": argparse.BooleanOptionalAction}
    if origin is Literal:
        values = get_args(kind)
        return {"type": type(values[0]), "choices": values}
    if kind in (int, float, str):
        return {"type": kind}
    if origin is list:
        inner = _plain(get_args(kind)[0])
        return {"type": inner if inner in (int, float, str) else _json, "nargs": "+"}
    if origin is tuple:
        inner = [_plain(a) for a in get_args(kind)]
        return {"type": inner[0], "nargs": len(inner), "metavar": ("X", "Y")[: len(inner)] or None}
    return {"type": _json, "metavar": "JSON"}


def _limits(field: FieldInfo) -> str:
    """What a setting accepts, as its help says it: a range or the choices."""
    rules, kinds = list(field.metadata), [field.annotation]
    while kinds:  # the limits may sit inside an Optional's Annotated
        kind = kinds.pop()
        if get_origin(kind) is Annotated:
            rules += get_args(kind)[1:]
            kinds.append(get_args(kind)[0])
        elif get_origin(kind) in (Union, types.UnionType):
            kinds += get_args(kind)
    for rule in rules:
        if isinstance(rule, Limits):
            return f" in {rule.text()}"
    kind = _plain(field.annotation)
    return f" one of {'/'.join(map(str, get_args(kind)))}" if get_origin(kind) is Literal else ""


def _help(field: FieldInfo) -> str:
    text = field.description or ""
    inner = _plain(field.annotation)
    if isinstance(inner, type) and issubclass(inner, GivenOnly):  # a JSON object of some settings
        keys = ", ".join(f"{name}{_limits(sub)}" for name, sub in inner.model_fields.items())
        text = f"{text} Keys: {keys}."
    default = field.get_default(call_default_factory=True)
    if default is not PydanticUndefined and default is not None and default != []:
        shown = " ".join(map(str, default)) if isinstance(default, list | tuple) else default
        text = f"{text} (default {shown})".strip()
    return text.replace("%", "%%")  # argparse formats help strings with %


def add_spec_options(
    parser: argparse.ArgumentParser,
    model: type[Strict],
    skip: tuple[str, ...] = (),
    aliases: dict[str, str] | None = None,
) -> None:
    """An option per field of ``model`` but those in ``skip``; ``aliases`` adds an older spelling."""
    kind = model.setting_kind.split(" ", 1)[1]
    group = parser.add_argument_group(f"{kind}s (the same as the API's)")
    for name, field in model.model_fields.items():
        if name in skip:
            continue
        flags = [f"--{name.replace('_', '-')}"]
        if aliases and name in aliases:
            flags.append(aliases[name])
        group.add_argument(
            *flags, dest=name, default=argparse.SUPPRESS, help=_help(field), **_argument(field.annotation)
        )


def spec_from_args(model: type[BaseModel], args: argparse.Namespace, **extra: Any) -> Any:
    """The spec from the options given (and ``extra``); a ConfigError names the bad one."""
    given = {name: getattr(args, name) for name in model.model_fields if hasattr(args, name)}
    return parse(model, {**given, **extra})
