"""How a driver reaches a :class:`~lcn_core.rig.apt.emulator.Kdc101Model`: :class:`EmulatedPort`
(a pyserial-compatible port object in this process, also behind the ``kdc101emu://NAME`` URL that
:func:`register_emulator` makes) and :class:`Kdc101TcpServer`, which the driver opens as
``socket://127.0.0.1:PORT`` (``lcn emulator kdc101``)."""

from __future__ import annotations

import socket
import threading
import time

from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import FrameReader
from lcn_core.rig.apt.emulator import Kdc101Model
from lcn_core.rig.emulated_serial import register
from lcn_core.rig.tcp_device import TcpDevice

EMULATORS: dict[str, Kdc101Model] = {}  # what kdc101emu://NAME opens
# how often a read that is waiting asks the model what it says on its own: at the millisecond
# while a move is under way (its end is what a driver waits on), at 10 ms at rest (a status
# update every 0.1 s, an injected frame); a reply to what was written wakes the read at once
MOVING_POLL_S = 0.001
RESTING_POLL_S = 0.01


def register_emulator(name: str, model: Kdc101Model) -> str:
    """Make ``model`` reachable as ``kdc101emu://NAME`` through pyserial; returns the URL."""
    return register("lcn_core.rig.apt", "kdc101emu", EMULATORS, name, model)


class EmulatedPort:
    """A pyserial-compatible port on a :class:`Kdc101Model`, in this process (no sockets)."""

    def __init__(self, model: Kdc101Model, timeout: float | None = 0.1) -> None:
        self.model = model
        self.timeout = timeout
        self.is_open = True
        self.rts = False
        self._reader = FrameReader(sender=codec.HOST)
        self._out = bytearray()
        self._lock = threading.Lock()
        self._written = threading.Condition(self._lock)  # a reply is waiting to be read

    def _check(self) -> None:
        import serial

        if self.model.disconnected or not self.is_open:
            self.is_open = self.is_open and not self.model.disconnected
            raise serial.SerialException("device disconnected (emulated)")

    def write(self, data: bytes) -> int:
        self._check()
        with self._lock:
            for frame in self._reader.feed(bytes(data)):
                self._out += self.model.line_bytes(self.model.handle(frame))
            if self._out:
                self._written.notify_all()
        return len(data)

    def read(self, size: int = 1) -> bytes:
        deadline = time.monotonic() + (self.timeout or 0)
        with self._written:
            while True:
                self._check()
                self._out += self.model.line_bytes(self.model.advance())
                if self._out:
                    chunk = bytes(self._out[:size])
                    del self._out[:size]
                    return chunk
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    return b""
                poll = MOVING_POLL_S if self.model.motion is not None else RESTING_POLL_S
                self._written.wait(min(poll, remaining))

    @property
    def in_waiting(self) -> int:
        with self._lock:
            return len(self._out)

    def reset_input_buffer(self) -> None:
        with self._lock:
            self._out.clear()

    def reset_output_buffer(self) -> None:
        return None

    def flush(self) -> None:
        return None

    def close(self) -> None:
        self.is_open = False


class Kdc101TcpServer(TcpDevice):
    """The emulator as a TCP server (one client at a time): ``socket://HOST:PORT`` for the driver."""

    def __init__(self, model: Kdc101Model, host: str = "127.0.0.1", port: int = 0) -> None:
        super().__init__("kdc101-emulator", host, port)
        self.model = model

    def talk(self, connection: socket.socket) -> None:
        connection.settimeout(0.002)
        reader = FrameReader(sender=codec.HOST)
        while not self._stop.is_set():
            if self.model.disconnected:
                return
            try:
                chunk = connection.recv(4096)
                if not chunk:
                    return
                replies = [r for frame in reader.feed(chunk) for r in self.model.handle(frame)]
            except TimeoutError:
                replies = []
            except OSError:
                return
            replies += self.model.advance()
            if replies:
                try:
                    connection.sendall(self.model.line_bytes(replies))
                except OSError:
                    return
