"""The errors every layer shares: bad configuration (and the checks that raise it), and a
camera that stopped giving frames.

Every message names the argument and what it accepts, so a physicist reading a traceback (or a
422 body built from it) knows what to change.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any


class CameraFault(RuntimeError):
    """The camera gave no frame in time, or its stream ended: whatever watches through it stops
    (a closed loop ends its episode with the laser off and says so)."""


class ConfigError(ValueError):
    """Bad input: names the field and the allowed values or range."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field
        self.message = message

    def within(self, prefix: str) -> ConfigError:
        """The same error for this setting inside ``prefix`` (``lr`` inside ``dqn``: ``dqn.lr``)."""
        return ConfigError(f"{prefix}.{self.field}", self.message)

    def __reduce__(self) -> tuple[Any, ...]:  # crosses process boundaries (a pool, a Ray task) intact
        return type(self), (self.field, self.message)


def require_choice(field: str, value: Any, allowed: Iterable[Any]) -> Any:
    """Return ``value`` if it is one of ``allowed``, else raise naming the choices."""
    options = list(allowed)
    if value not in options:
        shown = ", ".join(repr(o) for o in options)
        raise ConfigError(field, f"must be one of {shown}; got {value!r}")
    return value


def require_finite(field: str, value: Any) -> float:
    """Return ``value`` as a float if it is a finite real number."""
    if isinstance(value, bool):
        raise ConfigError(field, f"must be a finite number; got {value!r}")
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(field, f"must be a finite number; got {value!r}") from None
    if not math.isfinite(number):
        raise ConfigError(field, f"must be a finite number; got {value!r}")
    return number


def require_range(
    field: str,
    value: Any,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> float:
    """Return ``value`` as a float if it is finite and inside the given bounds."""
    number = require_finite(field, value)
    too_low = low is not None and (number <= low if low_open else number < low)
    too_high = high is not None and (number >= high if high_open else number > high)
    if too_low or too_high:
        left = "-inf" if low is None else f"{low:g}"
        right = "inf" if high is None else f"{high:g}"
        bracket = ("(" if low_open or low is None else "[") + left + ", " + right
        bracket += ")" if high_open or high is None else "]"
        raise ConfigError(field, f"must be in {bracket}; got {value!r}")
    return number


def require_int(field: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` as an int if it is a whole number inside [low, high]."""
    whole = hasattr(value, "__index__") or (isinstance(value, float) and value.is_integer())
    if isinstance(value, bool) or not whole:
        raise ConfigError(field, f"must be a whole number; got {value!r}")
    number = int(value)
    if (low is not None and number < low) or (high is not None and number > high):
        left = "-inf" if low is None else str(low)
        right = "inf" if high is None else str(high)
        raise ConfigError(field, f"must be a whole number in [{left}, {right}]; got {value!r}")
    return number
