"""The faults the lab injects on request (``POST /fault``), each on the device it belongs to.

| device | fault | what happens |
|---|---|---|
| ``x``, ``y`` (KDC101) | ``silent`` | the cube answers nothing (a dropped reply, every one while on) |
| | ``disconnect`` | the cable is pulled: the connection closes and a new one is dropped at once |
| | ``corrupt`` | line noise: one bit flipped in every third frame the cube sends |
| ``sc10`` | ``silent``, ``disconnect`` | the same, on the shutter (its own timer still ends a fire) |
| | ``late`` | every reply comes 0.3 s late |
| ``camera`` | ``freeze`` | the stream stalls: the connection stays, no frame comes |
| | ``disconnect`` | the cable is out: the streams end and a new one is refused (503) |
| ``robot`` | ``out_of_view`` | the camera does not see the robot |

``"on": false`` clears the fault. The list of injected faults is in ``GET /state`` (``faults``).
"""

from __future__ import annotations

import threading
import time

from lcn_core.errors import ConfigError
from lcn_core.lab.view import LabCamera
from lcn_core.rig.apt.emulator import Kdc101Model
from lcn_core.rig.shutter.sc10_model import Sc10Model

LATE_REPLY_S = 0.3
FAULTS: dict[str, tuple[str, ...]] = {
    "x": ("silent", "disconnect", "corrupt"),
    "y": ("silent", "disconnect", "corrupt"),
    "sc10": ("silent", "late", "disconnect"),
    "camera": ("freeze", "disconnect"),
    "robot": ("out_of_view",),
}


class LabFaults:
    def __init__(self, axes: tuple[Kdc101Model, Kdc101Model], shutter: Sc10Model, camera: LabCamera) -> None:
        self.devices = {"x": axes[0], "y": axes[1], "sc10": shutter}
        self.camera = camera
        self.log: list[dict] = []  # every change, in order, with the wall time
        self.active: set[tuple[str, str]] = set()
        self._lock = threading.Lock()

    def set(self, device: object, fault: object, on: object = True) -> None:
        """Switch ``fault`` of ``device`` on or off; a ConfigError names what is not allowed."""
        if device not in FAULTS:
            raise ConfigError("device", f"must be one of {', '.join(FAULTS)}; got {device!r}")
        if fault not in FAULTS[device]:
            raise ConfigError("fault", f"{device} can be {' or '.join(FAULTS[device])}; got {fault!r}")
        if not isinstance(on, bool):
            raise ConfigError("on", f"must be true or false; got {on!r}")
        with self._lock:
            self._apply(device, fault, on)
            (self.active.add if on else self.active.discard)((device, fault))
            self.log.append({"at": time.time(), "device": device, "fault": fault, "on": on})

    def _apply(self, device: str, fault: str, on: bool) -> None:
        if device == "camera":
            setattr(self.camera, "frozen" if fault == "freeze" else "unplugged", on)
        elif device == "robot":
            self.camera.robot_hidden = on
        elif fault == "late":
            self.devices[device].reply_delay_s = LATE_REPLY_S if on else 0.0
        else:
            name = {"disconnect": "disconnected", "corrupt": "corrupt"}.get(fault, "silent")
            setattr(self.devices[device], name, on)

    def clear(self) -> None:
        for device, fault in sorted(self.active):
            self.set(device, fault, False)
