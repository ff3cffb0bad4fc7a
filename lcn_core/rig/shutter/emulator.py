"""Transports for the emulated beam gates (:mod:`.sc10_model`, :mod:`.line_model`), in the style of
the KDC101 emulator's: ``shutteremu://NAME`` through pyserial for in-process tests, and a TCP
server (``lcn emulator sc10|line``) that the drivers open as ``socket://127.0.0.1:PORT``. The TCP
server lets the model's timer run every millisecond, so a timed opening ends on time even when no
host talks to it (the SIGKILL test relies on that)."""

from __future__ import annotations

import socket
import threading
import time

from lcn_core.rig.emulated_serial import register
from lcn_core.rig.shutter.line_device import LineModel
from lcn_core.rig.tcp_device import TcpDevice

EMULATORS: dict[str, LineModel] = {}  # what shutteremu://NAME opens


def register_emulator(name: str, model: LineModel) -> str:
    """Make ``model`` reachable as ``shutteremu://NAME`` through pyserial; returns the URL."""
    return register("lcn_core.rig.shutter", "shutteremu", EMULATORS, name, model)


class LineSession:
    """Bytes in, command lines to the model, replies out (one connection's state)."""

    def __init__(self, model: LineModel, lock: threading.Lock | None = None) -> None:
        self.model = model
        self._in = bytearray()
        self.out = bytearray()
        self.lock = lock or threading.Lock()  # shared with a timer thread that advances the model

    def feed(self, data: bytes) -> None:
        end = self.model.terminator.encode()
        with self.lock:
            self._in += data
            while end in self._in:
                line, _, rest = bytes(self._in).partition(end)
                self._in = bytearray(rest)
                self.out += self.model.handle(line.decode(errors="replace").strip("\r\n")).encode()

    def take(self, size: int) -> bytes:
        with self.lock:
            self.model.advance()
            chunk = bytes(self.out[:size])
            del self.out[:size]
            return chunk


class LineTcpServer(TcpDevice):
    """The model as a TCP server, one client at a time (a new client replaces a dead one), with a
    timer thread that lets the model's own clock run every millisecond."""

    def __init__(self, model: LineModel, host: str = "127.0.0.1", port: int = 0) -> None:
        super().__init__("shutter-emulator", host, port)
        self.model = model
        self._model_lock = threading.Lock()  # the timer and the connection take turns on the model
        self._threads.append(threading.Thread(target=self._tick, name="shutter-emulator-timer", daemon=True))

    def _tick(self) -> None:
        while not self._stop.wait(0.001):
            with self._model_lock:
                self.model.advance()

    def talk(self, connection: socket.socket) -> None:
        connection.settimeout(0.01)
        session = LineSession(self.model, self._model_lock)
        while not self._stop.is_set() and not self.model.disconnected:
            try:
                chunk = connection.recv(4096)
                if not chunk:
                    return
                session.feed(chunk)
            except TimeoutError:
                pass
            except OSError:
                return
            delay = self.model.reply_delay_s
            if session.out:
                if delay:
                    time.sleep(delay)
                try:
                    connection.sendall(session.take(len(session.out)))
                except OSError:
                    return
