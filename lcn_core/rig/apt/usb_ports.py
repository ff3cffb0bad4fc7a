"""Finding a K-Cube by its serial number among the USB serial ports (docs/apt.md)."""

from __future__ import annotations

from lcn_core.rig.errors import RigError

THORLABS_VID = 0x0403
THORLABS_KCUBE_PID = 0xFAF0


def find_port(serial_number: str) -> str:
    """The device path of the KDC101 whose USB serial string is ``serial_number``."""
    from serial.tools import list_ports

    cubes = [p for p in list_ports.comports() if p.vid == THORLABS_VID and p.pid == THORLABS_KCUBE_PID]
    for port in cubes:
        if port.serial_number == str(serial_number):
            return port.device
    found = ", ".join(f"{p.serial_number} at {p.device}" for p in cubes) or "none"
    raise RigError(
        f"no KDC101 with serial number {serial_number} is connected (Thorlabs K-Cubes found: {found})"
    )
