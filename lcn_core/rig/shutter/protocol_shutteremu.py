"""pyserial URL handler ``shutteremu://NAME``: an in-process emulated beam gate registered as NAME
(:func:`lcn_core.rig.shutter.emulator.register_emulator`)."""

from __future__ import annotations

import time

from serial.serialutil import SerialException

from lcn_core.rig.emulated_serial import EmulatedSerial
from lcn_core.rig.shutter import emulator


class Serial(EmulatedSerial):
    def open(self) -> None:
        model = self.registered("shutteremu", emulator.EMULATORS)
        self._session = emulator.LineSession(model)
        self._ready_at = 0.0
        self.is_open = True

    def close(self) -> None:
        self.is_open = False

    def _reconfigure_port(self) -> None:
        return None

    def _check(self) -> None:
        if not self.is_open or self._session.model.disconnected:
            raise SerialException("device disconnected (emulated)")

    def read(self, size: int = 1) -> bytes:
        deadline = time.monotonic() + (self._timeout or 0)
        delay = self._session.model.reply_delay_s
        while True:
            self._check()
            if self._session.out and (not delay or time.monotonic() >= self._ready_at):
                return self._session.take(size)
            if time.monotonic() >= deadline:
                return b""
            time.sleep(0.0005)

    def write(self, data: bytes) -> int:
        self._check()
        self._ready_at = time.monotonic() + self._session.model.reply_delay_s
        self._session.feed(bytes(data))
        return len(data)

    @property
    def in_waiting(self) -> int:
        return len(self._session.out)

    def reset_input_buffer(self) -> None:
        with self._session.lock:
            self._session.out.clear()
