"""Settings as typed records that carry their limits and help text once (docs/architecture.md,
"One validation system").

A core setting (the DQN's hyper-parameters, a Q-network's shape) is a :func:`settings` class: a
frozen pydantic dataclass whose fields say their type, their :class:`Limits` and their
description. The same declaration validates a record built in Python (a bad value raises
:class:`~lcn_core.errors.ConfigError` naming the field and the range), validates it nested in a
job spec (the API's 422 names ``dqn.lr``), and writes the JSON schema the panel's forms and the
CLI's help are built from. Nothing checks a limit by hand a second time.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from typing import Annotated, Any, TypeVar

from pydantic import BeforeValidator, ConfigDict, GetCoreSchemaHandler, ValidationError
from pydantic.dataclasses import dataclass as pydantic_dataclass
from pydantic_core import PydanticCustomError, core_schema

from lcn_core.errors import ConfigError

Record = TypeVar("Record")


def _number(value: float) -> str:
    """A bound as a person writes it: 10000000, not 1e+07; 0.001."""
    return str(int(value)) if float(value).is_integer() and abs(value) < 1e15 else f"{value:g}"


@dataclasses.dataclass(frozen=True)
class Limits:
    """A number's allowed range, open or closed at each end; None: unbounded. Also says the
    range in the JSON schema (minimum, exclusiveMinimum, ...), so a form's input and a CLI's
    help show what the validator accepts."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def text(self) -> str:
        """The range as it reads in an error: ``[1, inf)``, ``(0, 1]``."""
        left = "-inf" if self.low is None else _number(self.low)
        right = "inf" if self.high is None else _number(self.high)
        opening = "(" if self.low_open or self.low is None else "["
        closing = ")" if self.high_open or self.high is None else "]"
        return f"{opening}{left}, {right}{closing}"

    def check(self, value: Any) -> Any:
        if value is None:  # an optional setting left unset (``float | None``)
            return value
        number = float(value)
        inside = math.isfinite(number)
        if inside and self.low is not None:
            inside = number > self.low if self.low_open else number >= self.low
        if inside and self.high is not None:
            inside = number < self.high if self.high_open else number <= self.high
        if not inside:
            raise PydanticCustomError("range", "must be in {range}", {"range": self.text()})
        return value

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler) -> Any:
        return core_schema.no_info_after_validator_function(self.check, handler(source))

    def __get_pydantic_json_schema__(self, schema: Any, handler: Any) -> dict[str, Any]:
        out = dict(handler(schema))
        for bound, is_open, closed_key, open_key in (
            (self.low, self.low_open, "minimum", "exclusiveMinimum"),
            (self.high, self.high_open, "maximum", "exclusiveMaximum"),
        ):
            if bound is not None:
                out[open_key if is_open else closed_key] = bound
        return out


def _not_a_bool(value: Any) -> Any:
    """A whole number is never ``True``: pydantic's lax mode would read it as 1."""
    if isinstance(value, bool):
        raise PydanticCustomError("int_type", "must be a whole number")
    return value


Whole = Annotated[int, BeforeValidator(_not_a_bool)]
"""A whole number (``3`` or ``3.0``, never ``True`` or ``3.5``); add :class:`Limits` for its range."""


def known_fields(model: Any) -> dict[str, Any]:
    """A pydantic model's or settings record's fields by name."""
    return getattr(model, "model_fields", None) or getattr(model, "__pydantic_fields__", {})


def _inner(model: Any, location: tuple[Any, ...]) -> Any:
    """The model or record that holds the last part of ``location`` (an unknown key's owner)."""
    for part in location[:-1]:
        field = known_fields(model).get(str(part))
        kinds = [field.annotation] if field is not None else []
        while kinds:
            kind = kinds.pop()
            if known_fields(kind):
                model = kind
                break
            kinds += [k for k in getattr(kind, "__args__", ()) if k is not type(None)]
    return model


def _rule(error: Mapping[str, Any], model: Any) -> str:
    context = error.get("ctx") or {}
    kind = error.get("type", "")
    for key, symbol in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<")):
        if key in context:
            return f"must be {symbol} {context[key]}"
    if kind == "too_short":
        least = context.get("min_length", 1)
        return "must be a non-empty list" if least == 1 else f"must have at least {least} items"
    if kind in ("list_type", "tuple_type"):
        return "must be a list of values"
    if kind == "too_long":
        return f"must have at most {context.get('max_length')} items"
    if kind == "literal_error":
        return f"must be one of {context.get('expected')}"
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):
        owner = _inner(model, tuple(error.get("loc", ())))
        known = ", ".join(known_fields(owner))
        return f"is not {getattr(owner, 'setting_kind', 'a setting')}; known: {known}"
    if kind == "missing":
        return "is required"
    kinds = (("int_", "a whole number"), ("float_", "a finite number"), ("bool_", "true or false"))
    for prefix, rule in kinds:
        if kind.startswith(prefix):
            return f"must be {rule}"
    return str(error.get("msg", "is invalid")).replace("Value error, ", "")


def error_path(error: Mapping[str, Any]) -> tuple[str, ...]:
    """Where a pydantic error is, without the names of a union's members (``literal[...]``, a
    motion model's ``kind=normal`` tag): the keys a person wrote."""
    return tuple(str(part) for part in error.get("loc", ()) if not _MEMBER.search(str(part)))


_MEMBER = re.compile(r"\[|^kind=")  # pydantic's ``literal['a']``, ``function-after[...]``; our tags


def config_error(error: ValidationError, model: Any, prefix: str = "") -> ConfigError:
    """The first problem of ``error`` as a ConfigError: ``field.path: rule; got value`` (a
    ConfigError a record's own cross-field check raised keeps its field, under the path; a
    value that fits none of a union's kinds gets each kind's rule)."""
    problems = error.errors()
    first = problems[0]
    location = list(error_path(first))
    raised = (first.get("ctx") or {}).get("error")
    if isinstance(raised, ConfigError):
        return ConfigError(prefix + ".".join([*location, raised.field]), raised.message)
    rules = [_rule(p, model) for p in problems if list(error_path(p)) == location]
    message = "; or ".join(dict.fromkeys(rules))
    quiet = ("missing", "extra_forbidden", "unexpected_keyword_argument", "value_error")
    if first.get("type") not in quiet and "input" in first:
        message += f"; got {first['input']!r}"
    return ConfigError(prefix + ".".join(location) or "body", message)


def parse(model: type[Record], data: Any, prefix: str = "", whole: str = "spec") -> Record:
    """``model`` (a pydantic model) from plain data (a file's JSON, a CLI's arguments, a registry
    row), or a ConfigError naming the bad field under ``prefix`` (``whole``: what data that is
    not an object is called, when there is no prefix)."""
    if not isinstance(data, Mapping):
        raise ConfigError(prefix.rstrip(".") or whole, f"must be an object of settings; got {data!r}")
    try:
        return model.model_validate(dict(data))  # type: ignore[attr-defined]
    except ValidationError as error:
        raise config_error(error, model, prefix) from None


def settings(cls: type[Record] | None = None, *, arbitrary_types: bool = False) -> Any:
    """``cls`` as a frozen, validated settings record: unknown keys are errors, every field is
    checked on construction (``dataclasses.replace`` too), and a bad value is a ConfigError.
    ``arbitrary_types``: a field may be a plain class (checked by ``isinstance``; a curriculum
    stage's motion model); such a field has no JSON schema, so an override leaves it out."""

    def record_of(cls: type[Record]) -> type[Record]:
        config = ConfigDict(extra="forbid", arbitrary_types_allowed=arbitrary_types)
        record = pydantic_dataclass(frozen=True, config=config)(cls)
        validated_init = record.__init__
        names = [f.name for f in dataclasses.fields(record)]

        def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
            if len(args) > len(names):
                raise TypeError(f"{record.__name__} takes {len(names)} settings; got {len(args)} positional")
            named = dict(zip(names, args, strict=False))  # an error names the field, not "1"
            try:
                validated_init(self, **named, **kwargs)
            except ValidationError as error:
                raise config_error(error, record) from None

        __init__.__doc__ = validated_init.__doc__
        record.__init__ = __init__  # type: ignore[method-assign]
        return record

    return record_of if cls is None else record_of(cls)
