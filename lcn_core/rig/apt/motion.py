"""What a KDC101 driver hands back: a motion in progress (a :class:`~lcn_core.rig.status.Status`
its caller waits on), an axis's status, and the device's own errors (docs/apt.md)."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Protocol

from lcn_core.rig import status as rig_status
from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import DcStatus
from lcn_core.rig.apt.units import AxisScale
from lcn_core.rig.errors import RigError, RigTimeout


class Driver(Protocol):
    """What a motion asks of the driver that started it (``kdc101.Kdc101``)."""

    name: str
    scale: AxisScale
    move_timeout_s: float

    def stop(self, immediate: bool = True, timeout: float | None = None) -> None: ...

    def status(self) -> AxisStatus: ...


class DeviceError(RigError):
    """The controller reported an error (HW_RICHRESPONSE / HW_RESPONSE)."""

    def __init__(self, axis: str, code: int, text: str, msg_ident: int | None = None) -> None:
        about = f" (answering {codec.NAMES.get(msg_ident, hex(msg_ident))})" if msg_ident else ""
        super().__init__(f"{axis}: device error {code}: {text}{about}")
        self.code, self.text, self.msg_ident = code, text, msg_ident


@dataclass(frozen=True)
class AxisStatus:
    position_mm: float
    homed: bool
    moving: bool
    enabled: bool
    forward_limit: bool
    reverse_limit: bool
    error: bool
    bits: int


class Motion(rig_status.Status):
    """A move, jog or home in progress: ``wait(timeout)`` returns the final position in mm
    (``x & y`` waits for two axes at once)."""

    def __init__(self, driver: Driver, kind: str, target_mm: float | None) -> None:
        self.driver, self.kind, self.target_mm = driver, kind, target_mm
        self._done = threading.Event()
        self.error: BaseException | None = None
        self.final: DcStatus | None = None
        self.stopped = False
        self.serial = 0  # the driver numbers its motions, to tell which a stop's answer belongs to

    def _finish(
        self, final: DcStatus | None = None, error: BaseException | None = None, stopped: bool = False
    ):
        self.final, self.error, self.stopped = final, error, stopped
        self._done.set()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def wait(self, timeout: float | None = None) -> float:
        timeout = self.driver.move_timeout_s if timeout is None else timeout
        if not self._done.wait(timeout):
            try:
                self.driver.stop(immediate=True)
            finally:
                what = f"{self.kind} to {self.target_mm:.4f} mm" if self.target_mm is not None else self.kind
                raise RigTimeout(
                    f"{self.driver.name}: {what} did not complete within {timeout:g} s; axis stopped"
                )
        if self.error is not None:
            raise self.error
        if self.stopped and self.kind != "stop":
            raise RigError(f"{self.driver.name}: {self.kind} ended early (stopped or at a limit switch)")
        return self.driver.scale.mm(self.final.position) if self.final else self.driver.status().position_mm
