"""pyserial URL handler ``kdc101emu://NAME``: the in-process KDC101 emulator registered as NAME.

pyserial finds this module as ``protocol_kdc101emu`` in a package listed in
``serial.protocol_handler_packages`` (:func:`lcn_core.rig.apt.emulator_transports.register_emulator` adds it).
"""

from __future__ import annotations

from serial.serialutil import SerialException

from lcn_core.rig.apt import emulator_transports as emulator
from lcn_core.rig.emulated_serial import EmulatedSerial


class Serial(EmulatedSerial):
    def open(self) -> None:
        if self._port is None:
            raise SerialException("kdc101emu: no port given")
        model = self.registered("kdc101emu", emulator.EMULATORS)
        self._emulated = emulator.EmulatedPort(model, timeout=self._timeout)
        self.is_open = True

    def close(self) -> None:
        if self.is_open:
            self._emulated.close()
        self.is_open = False

    def _reconfigure_port(self) -> None:
        if getattr(self, "_emulated", None) is not None:
            self._emulated.timeout = self._timeout

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise SerialException("port not open")
        return self._emulated.read(size)

    def write(self, data: bytes) -> int:
        if not self.is_open:
            raise SerialException("port not open")
        return self._emulated.write(bytes(data))

    @property
    def in_waiting(self) -> int:
        return self._emulated.in_waiting

    def reset_input_buffer(self) -> None:
        self._emulated.reset_input_buffer()
