"""The thesis's vision <-> controller TCP link (docs/thesis.md, *The vision link*), both peers.

The **controller** listens (port 4000 by default); for every pose it wants it takes the vision
program's connection, writes the ASCII string ``send`` and reads 8 big-endian IEEE-754 doubles
``[xl, yl, x, y, xr, yr, angle, 99]``, then closes the connection (as the MATLAB listing does).
A reply is accepted only when all 8 values arrived within the timeout and the last is 99; short,
corrupt (not finite), wrong-check and late replies are rejected and counted, and the previous
pose is kept. The **vision** peer connects to the controller, answers every ``send`` with the
pose its tracker gives, and reconnects whenever the connection closes.

Either half can face the thesis's other half: our controller (``VisionLinkController``, a pose
source for :class:`~lcn_core.rig.rig.HardwareRig`) with NI Vision Builder, or our tracker
(``VisionLinkPeer``) with the MATLAB controller.
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from lcn_core.workspace import RobotPose

DEFAULT_PORT = 4000
REQUEST = b"send"
CHECK_VALUE = 99.0
REPLY = struct.Struct(">8d")


@dataclass
class LinkStats:
    accepted: int = 0
    short: int = 0
    corrupt: int = 0
    wrong_check: int = 0
    timeouts: int = 0
    connections: int = 0
    last_error: str | None = None
    history: list[str] = field(default_factory=list)

    def reject(self, kind: str, text: str) -> None:
        setattr(self, kind, getattr(self, kind) + 1)
        self.last_error = text
        self.history = [*self.history[-19:], text]


def encode_pose(pose: RobotPose) -> bytes:
    return REPLY.pack(*pose.left, *pose.middle, *pose.right, pose.angle_deg, CHECK_VALUE)


def decode_pose(data: bytes, timestamp: float) -> RobotPose:
    values = REPLY.unpack(data)
    return RobotPose(values[0:2], values[2:4], values[4:6], values[6], None, timestamp, 1.0)


class VisionLinkController:
    """The controller's side: a listening socket and ``request()`` for a pose."""

    def __init__(self, host: str = "127.0.0.1", port: int = DEFAULT_PORT, timeout_s: float = 60.0) -> None:
        self.timeout_s = timeout_s
        self._listener = socket.create_server((host, port))
        self.port = self._listener.getsockname()[1]
        self.stats = LinkStats()
        self.last_pose: RobotPose | None = None
        self._lock = threading.Lock()

    def request(self, timeout_s: float | None = None) -> RobotPose | None:
        """Ask for a pose; the new one, or None (rejected or no answer: ``last_pose`` is kept)."""
        timeout = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout
        with self._lock:
            self._listener.settimeout(timeout)
            try:
                connection, _ = self._listener.accept()
            except TimeoutError:
                self.stats.reject("timeouts", f"no vision program connected within {timeout:g} s")
                return None
            self.stats.connections += 1
            with connection:
                try:
                    connection.sendall(REQUEST)
                    data = self._read(connection, deadline)
                except OSError as error:
                    self.stats.reject("short", f"the link failed: {error}")
                    return None
            if data is None:
                return None
            pose = self._check(data)
            if pose is not None:
                self.last_pose = pose
            return pose

    def _read(self, connection: socket.socket, deadline: float) -> bytes | None:
        data = b""
        while len(data) < REPLY.size:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                self.stats.reject("timeouts", f"only {len(data)} of {REPLY.size} bytes before the timeout")
                return None
            connection.settimeout(remaining)
            try:
                chunk = connection.recv(REPLY.size - len(data))
            except TimeoutError:
                continue
            if not chunk:
                self.stats.reject("short", f"the reply ended after {len(data)} of {REPLY.size} bytes")
                return None
            data += chunk
        return data

    def _check(self, data: bytes) -> RobotPose | None:
        values = REPLY.unpack(data)
        if not all(math.isfinite(v) for v in values):
            self.stats.reject("corrupt", f"the reply holds values that are not finite: {values}")
            return None
        if values[7] != CHECK_VALUE:
            self.stats.reject("wrong_check", f"check value {values[7]!r}, not 99")
            return None
        self.stats.accepted += 1
        return decode_pose(data, time.time())

    def pose_source(self, timeout_s: float = 2.0) -> Callable[[], RobotPose | None]:
        """For :class:`HardwareRig`: a fresh pose per call, or None when none came."""
        return lambda: self.request(timeout_s)

    def close(self) -> None:
        self._listener.close()


class VisionLinkPeer:
    """The vision side: connects to the controller and answers every ``send`` with ``pose_of()``."""

    def __init__(
        self, pose_of: Callable[[], RobotPose | None], host: str = "127.0.0.1", port: int = DEFAULT_PORT
    ) -> None:
        self.pose_of, self.host, self.port = pose_of, host, port
        self.answered = 0
        self.reconnects = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="vision-link-peer", daemon=True)

    def start(self) -> VisionLinkPeer:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                with socket.create_connection((self.host, self.port), timeout=1.0) as connection:
                    self.reconnects += 1
                    self._serve(connection)
            except OSError:
                self._stop.wait(0.05)  # the controller is not listening (yet): try again

    def _serve(self, connection: socket.socket) -> None:
        connection.settimeout(0.2)
        buffer = b""
        while not self._stop.is_set():
            try:
                chunk = connection.recv(64)
            except TimeoutError:
                continue
            if not chunk:
                return  # the controller closed: reconnect for the next request
            buffer += chunk
            while REQUEST in buffer:
                buffer = buffer.split(REQUEST, 1)[1]
                pose = self.pose_of()
                if pose is not None:  # a FAIL sends nothing: the controller keeps its last pose
                    self.answered += 1
                    connection.sendall(encode_pose(pose))
