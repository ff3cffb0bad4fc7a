"""One command, one reply, on a serial line that may have fallen out of step.

Before every command the input is flushed (a reply that came after its timeout is thrown away,
never taken as the next command's answer); the caller checks that the reply names its command.
"""

from __future__ import annotations

import threading
from typing import Any

from lcn_core.rig.errors import RigError
from lcn_core.rig.transport import open_serial


class LinePort:
    def __init__(self, url: str, name: str, baudrate: int, timeout_s: float) -> None:
        self.name, self.timeout_s = name, timeout_s
        self.port: Any = open_serial(url, baudrate=baudrate, timeout=timeout_s)
        self.lock = threading.RLock()

    def exchange(self, command: str, end: bytes, until: bytes) -> str:
        """Send ``command`` + ``end`` and read up to ``until``; '' when nothing came in time."""
        import serial

        with self.lock:
            try:
                self.port.reset_input_buffer()
                self.port.write(command.encode() + end)
                return self.port.read_until(until).decode(errors="replace")
            except (OSError, serial.SerialException) as error:
                raise RigError(f"{self.name}: the serial link failed: {error}") from None

    def close(self) -> None:
        self.port.close()
