"""A fire as a measurement: which leg, the pose before and after (simulator units, degrees),
and optionally the on-time and the power; read from a lab's CSV or from the registry's fire log.

A fire is decomposed into the model's three parts (:func:`decompose`): the advance is the
distance moved, the turn before it is the direction of the move against the heading before,
and the turn after it the rest of the body's rotation. Below :data:`ADVANCE_FLOOR` the direction
of a move is tracking noise, so the whole rotation counts as the turn before and the turn after
is not measured (docs/identification.md).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lcn_core.errors import ConfigError

ADVANCE_FLOOR = 1.0  # simulator units (0.1 mm on the thesis's rig): below it a move has no direction
REQUIRED_COLUMNS = ("leg", "x0", "y0", "a0", "x1", "y1", "a1")
OPTIONAL_COLUMNS = ("on_time_s", "power_w")


@dataclass(frozen=True)
class Fire:
    leg: int  # the thesis's k: 1 left, 2 middle, 3 right
    x0: float
    y0: float
    a0: float
    x1: float
    y1: float
    a1: float
    on_time_s: float | None = None
    power_w: float | None = None


def wrap(degrees: np.ndarray) -> np.ndarray:
    """Angles to [-180, 180)."""
    return (np.asarray(degrees) + 180.0) % 360.0 - 180.0


def decompose(fires: Iterable[Fire]) -> dict[str, np.ndarray]:
    """Arrays ``pre_turn_deg``, ``advance``, ``post_turn_deg`` (NaN where not measured), ``leg``,
    ``on_time_s`` and ``power_w`` (NaN where not given), one entry per fire."""
    rows = list(fires)
    x0, y0, a0, x1, y1, a1 = (
        np.array([getattr(f, n) for f in rows], dtype=np.float64) for n in REQUIRED_COLUMNS[1:]
    )
    dx, dy = x1 - x0, y1 - y0
    advance = np.hypot(dx, dy)
    direction = np.degrees(np.arctan2(-dx, dy))  # the heading a move of (dx, dy) went along
    moved = advance >= ADVANCE_FLOOR
    turn = wrap(a1 - a0)
    pre = np.where(moved, wrap(direction - a0), turn)
    post = np.where(moved, wrap(turn - pre), np.nan)

    def optional(name: str) -> np.ndarray:
        return np.array(
            [math.nan if getattr(f, name) is None else getattr(f, name) for f in rows], dtype=np.float64
        )

    return {
        "leg": np.array([f.leg for f in rows], dtype=np.int64),
        "pre_turn_deg": pre,
        "advance": advance,
        "post_turn_deg": post,
        "on_time_s": optional("on_time_s"),
        "power_w": optional("power_w"),
    }


def read_fires_csv(path: str | Path) -> list[Fire]:
    """A lab's recordings from a file (see :func:`parse_fires_csv`)."""
    try:
        with Path(path).open(newline="") as handle:
            text = handle.read()
    except (OSError, UnicodeDecodeError) as error:
        why = getattr(error, "strerror", None) or error
        raise ConfigError("fires", f"cannot read {path}: {why}") from None
    return parse_fires_csv(text, str(path))


def parse_fires_csv(text: str, name: str = "the CSV") -> list[Fire]:
    """A lab's recordings, one fire a row: ``leg,x0,y0,a0,x1,y1,a1[,on_time_s,power_w]``. A bad
    row is a ConfigError naming ``name``, the line and the column. The one parser of a fires CSV:
    ``lcn identify --fires`` and the panel (through the API) both use it."""
    reader = csv.DictReader(io.StringIO(text, newline=""))
    header = [field.strip() for field in reader.fieldnames or []]
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise ConfigError(
            "fires",
            f"{name} line 1: missing column(s) {', '.join(missing)}; need {','.join(REQUIRED_COLUMNS)}",
        )
    fires = []
    for row in reader:
        values = {k.strip(): (v or "").strip() for k, v in row.items() if k is not None}
        fires.append(_fire(values, f"{name} line {reader.line_num}"))
    if not fires:
        raise ConfigError("fires", f"{name}: no fires (only a header)")
    return fires


def _number(values: dict[str, str], name: str, where: str, optional: bool = False) -> float | None:
    text = values.get(name, "")
    if text == "" and optional:
        return None
    try:
        number = float(text)
    except ValueError:
        raise ConfigError("fires", f"{where}: {name} must be a number; got {text!r}") from None
    if not math.isfinite(number):
        raise ConfigError("fires", f"{where}: {name} must be finite; got {text!r}")
    return number


def _fire(values: dict[str, str], where: str) -> Fire:
    if values.get("leg") not in ("1", "2", "3"):
        raise ConfigError(
            "fires", f"{where}: leg must be 1, 2 or 3 (the thesis's k); got {values.get('leg')!r}"
        )
    numbers = {name: _number(values, name, where) for name in REQUIRED_COLUMNS[1:]}
    on_time = _number(values, "on_time_s", where, optional=True)
    power = _number(values, "power_w", where, optional=True)
    if on_time is not None and on_time <= 0:
        raise ConfigError("fires", f"{where}: on_time_s must be > 0; got {on_time}")
    if power is not None and power < 0:
        raise ConfigError("fires", f"{where}: power_w must be >= 0; got {power}")
    return Fire(int(values["leg"]), **numbers, on_time_s=on_time, power_w=power)
