"""The rig's commands as the API takes them (``app/api/rig.py``) and its clients check them
before sending (``lcn rig``): one owner below both, so a client never imports the API's
schemas, and a bad value is refused with the same words on either side."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import ConfigDict, Field, field_validator

from app.jobs.specs.common import Strict
from lcn_core.workspace import GRID_PITCH_MM


class RigCommand(Strict):
    """A command that moves a motor or fires the laser: strict types too (``"leg": true`` is not
    leg 1, ``"duration_s": "0.01"`` is not a number); an int is still a float."""

    model_config = ConfigDict(extra="forbid", strict=True)


class JogRequest(RigCommand):
    dx_mm: float = Field(0.0, ge=-10, le=10, description="Workspace x step in mm.")
    dy_mm: float = Field(0.0, ge=-10, le=10, description="Workspace y step in mm.")


def an_integer(value: Any) -> Any:
    """``true`` == 1 and ``2.0`` == 2 to a Literal; neither is the integer a command names."""
    if type(value) is not int:
        raise ValueError(f"must be an integer; got {value!r}")
    return value


class JogHoldRequest(RigCommand):
    """Press and hold: the spot moves in (dx, dy) until released, stopped, or the mirror's
    allowed area's edge; renew it at least every half second or it stops by itself."""

    dx: Literal[-1, 0, 1] = Field(0, description="Workspace x direction: -1, 0 or 1.")
    dy: Literal[-1, 0, 1] = Field(0, description="Workspace y direction: -1, 0 or 1.")
    speed_mm_s: float = Field(0.5, gt=0, le=2.0, description="Speed of the spot along the workspace, mm/s.")

    _integers = field_validator("dx", "dy", mode="before")(classmethod(lambda cls, v: an_integer(v)))


class GotoRequest(RigCommand):
    x_mm: float = Field(ge=0, le=100, description="Workspace x in mm.")
    y_mm: float = Field(ge=0, le=100, description="Workspace y in mm.")


class FireRequest(RigCommand):
    """The thesis's ``set_k``: 1 left leg, 2 middle, 3 right leg."""

    leg: Literal[1, 2, 3]
    duration_s: float = Field(1.0, gt=0, le=10, description="Laser on-time in s (the watchdog ends it).")

    _integer = field_validator("leg", mode="before")(classmethod(lambda cls, v: an_integer(v)))


class SteeringCalibrationRequest(RigCommand):
    """Calibrate the mirror from the camera: aims over a grid of what the camera sees, a short
    flash at each (set the laser to low power, or take the camera's laser filter out, first)."""

    columns: int = Field(4, ge=2, le=20, description="Aims across.")
    rows: int = Field(4, ge=2, le=20, description="Aims down.")
    flash_s: float = Field(
        0.1, gt=0, le=1, description="Laser on-time at each aim, s (the camera sees it halfway)."
    )
    model: Literal["affine", "homography"] = Field("homography", description="The map fitted to the pairs.")


class CameraCalibrationRequest(RigCommand):
    """Calibrate the camera from the dot-grid plate, laid in its view first (docs/vision.md)."""

    origin_x_mm: float = Field(
        ge=-500, le=500, description="Where the plate's reference dot (first column, bottom row) lies: x, mm."
    )
    origin_y_mm: float = Field(ge=-500, le=500, description="The reference dot's y in the workspace, mm.")
    columns: int = Field(6, ge=3, le=40, description="Dots per row of the plate.")
    rows: int = Field(5, ge=3, le=40, description="Rows of dots on the plate.")
    pitch_mm: float = Field(GRID_PITCH_MM, gt=0, le=100, description="The dots' spacing, mm.")
    frames: int = Field(3, ge=1, le=20, description="Frames to average the calibration over.")
