"""What the pyserial URL handlers of the in-process emulators share (``kdc101emu://NAME``,
``shutteremu://NAME``): a registry of emulators by name, and a port with no output buffer to
flush and no modem lines to set. Each handler supplies only how its bytes reach its model."""

from __future__ import annotations

from typing import Any
from urllib.parse import urlsplit

from serial.serialutil import SerialBase, SerialException


def register(package: str, scheme: str, registry: dict[str, Any], name: str, model: Any) -> str:
    """Make ``model`` reachable as ``SCHEME://NAME`` through pyserial (its handler module is
    ``protocol_SCHEME`` in ``package``); returns the URL."""
    import serial

    if package not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(package)
    registry[name] = model
    return f"{scheme}://{name}"


class EmulatedSerial(SerialBase):
    """A pyserial port to a registered emulator in this process."""

    def registered(self, scheme: str, registry: dict[str, Any]) -> Any:
        """The emulator this port's URL names, or a SerialException listing those registered."""
        name = urlsplit(self.portstr or "").netloc
        model = registry.get(name)
        if model is None:
            known = ", ".join(sorted(registry)) or "none"
            raise SerialException(
                f"{scheme}://{name}: no emulator registered under that name (registered: {known})"
            )
        return model

    def reset_output_buffer(self) -> None:
        return None  # a write reaches the model at once

    def _update_rts_state(self) -> None:
        return None  # no modem lines

    def _update_dtr_state(self) -> None:
        return None
