"""pyserial URL handler ``kdc101emu://NAME``: the in-process KDC101 emulator registered as NAME.

pyserial finds this module as ``protocol_kdc101emu`` in a package listed in
``serial.protocol_handler_packages`` (:func:`lcn_core.rig.apt.emulator_transports.register_emulator` adds it).
"""

from __future__ import annotations

from urllib.parse import urlsplit

from serial.serialutil import SerialBase, SerialException

from lcn_core.rig.apt import emulator_transports as emulator


class Serial(SerialBase):
    def open(self) -> None:
        if self._port is None:
            raise SerialException("kdc101emu: no port given")
        name = urlsplit(self.portstr).netloc
        model = emulator.EMULATORS.get(name)
        if model is None:
            known = ", ".join(sorted(emulator.EMULATORS)) or "none"
            raise SerialException(
                f"kdc101emu://{name}: no emulator registered under that name (registered: {known})"
            )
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

    def reset_output_buffer(self) -> None:
        return None

    def _update_rts_state(self) -> None:
        return None

    def _update_dtr_state(self) -> None:
        return None
