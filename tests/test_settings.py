"""A settings record declares its limits once: they check a record built in Python, name the
field in the error, and are the JSON schema's (lcn_core/settings.py)."""

from __future__ import annotations

from dataclasses import replace
from typing import Annotated, ClassVar

import pytest
from pydantic import Field, TypeAdapter

from lcn_core.errors import ConfigError
from lcn_core.settings import Limits, Whole, settings


@settings
class Dish:
    setting_kind: ClassVar[str] = "a dish setting"
    radius: Annotated[float, Limits(0.0, 500.0, low_open=True), Field(description="Its radius.")] = 250.0
    robots: Annotated[Whole, Limits(1, 8)] = 1


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"radius": 0.0}, r"^radius: must be in \(0, 500\]; got 0.0$"),
        ({"radius": float("nan")}, r"^radius: must be in \(0, 500\]; got nan$"),
        ({"robots": True}, r"^robots: must be a whole number; got True$"),
        ({"robots": 2.5}, r"^robots: must be a whole number; got 2.5$"),
        ({"robots": 9}, r"^robots: must be in \[1, 8\]; got 9$"),
        ({"lid": 1}, r"^lid: is not a dish setting; known: radius, robots$"),
    ],
)
def test_a_bad_value_is_a_config_error_naming_the_field_and_its_range(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        Dish(**kwargs)


def test_replace_and_positional_arguments_are_checked_the_same_way():
    dish = Dish(100.0, 3.0)  # a whole float is a whole number
    assert (dish.radius, dish.robots) == (100.0, 3)
    with pytest.raises(ConfigError, match=r"^robots: must be in \[1, 8\]; got 0$"):
        replace(dish, robots=0)
    with pytest.raises(ConfigError, match=r"^radius: "):  # the field's name, not its position
        Dish(-1.0)
    with pytest.raises(TypeError, match="takes 2 settings; got 3 positional"):
        Dish(100.0, 2, 3)


def test_the_limits_are_the_json_schemas():
    properties = TypeAdapter(Dish).json_schema()["properties"]
    assert properties["radius"]["exclusiveMinimum"] == 0.0 and properties["radius"]["maximum"] == 500.0
    assert properties["radius"]["description"] == "Its radius."
    assert (properties["robots"]["minimum"], properties["robots"]["maximum"]) == (1, 8)
