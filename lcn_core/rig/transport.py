"""Opening a device's serial line, whatever carries it (a USB-serial port, or a ``socket://``
URL to a serial-over-TCP bridge or to one of our emulators).

Over TCP, Nagle's algorithm holds a small write back while an earlier one is unacknowledged; a
KDC101's keepalive gets no reply, so a MOVE_STOP sent just after one could wait for the peer's
delayed ACK (about 40 ms). Small frames are sent at once here (TCP_NODELAY).
"""

from __future__ import annotations

import contextlib
import socket
from typing import Any


def no_delay(sock: socket.socket) -> None:
    with contextlib.suppress(OSError):
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)


def open_serial(url: str, **options: Any) -> Any:
    """``serial.serial_for_url(url, **options)``, with TCP_NODELAY on a socket:// line."""
    import serial

    port = serial.serial_for_url(url, **options)
    sock = getattr(port, "_socket", None)
    if isinstance(sock, socket.socket):
        no_delay(sock)
    return port
