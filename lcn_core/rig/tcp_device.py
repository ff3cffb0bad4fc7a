"""An emulated device behind a TCP port, one client at a time, as a serial-over-TCP bridge would
serve it; the drivers open it as ``socket://HOST:PORT``. Subclasses speak the protocol
(:meth:`talk`); this owns the listener, the accept loop and the lifecycle."""

from __future__ import annotations

import socket
import threading
from typing import Self

from lcn_core.rig.transport import no_delay


class TcpDevice:
    def __init__(self, name: str, host: str = "127.0.0.1", port: int = 0) -> None:
        self._listener = socket.create_server((host, port))
        self._listener.settimeout(0.05)
        self.address = self._listener.getsockname()[:2]
        self._stop = threading.Event()
        self._threads = [threading.Thread(target=self._serve, name=f"{name}-{self.port}", daemon=True)]

    @property
    def port(self) -> int:
        return self.address[1]

    @property
    def url(self) -> str:
        return f"socket://{self.address[0]}:{self.port}"

    def start(self) -> Self:
        for thread in self._threads:
            thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        for thread in self._threads:
            thread.join(timeout=5)
        self._listener.close()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                connection, _ = self._listener.accept()
            except TimeoutError:
                continue
            no_delay(connection)  # replies go out at once, as a device's would
            with connection:
                self.talk(connection)

    def talk(self, connection: socket.socket) -> None:
        """Serve one client until it leaves, the device disconnects or the server closes."""
        raise NotImplementedError
