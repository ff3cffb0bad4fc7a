"""The lab's HTTP face: the camera's MJPEG stream and the operator's hands.

``GET /camera.mjpg`` is a ``multipart/x-mixed-replace`` stream of JPEG frames, as IP cameras and
mjpg-streamer serve it (OpenCV opens it by URL: ``LCN_CAMERA=http://HOST:PORT/camera.mjpg``);
``GET /frame.jpg`` one frame. The operator: ``GET /state``; ``POST /grid`` ``{"in": true}``,
``POST /robot`` ``{"x_mm", "y_mm", "angle_deg"}``, ``POST /target`` ``{"x_mm", "y_mm"}``, and
faults: ``POST /fault`` ``{"device", "fault", "on"}`` (:data:`lcn_core.lab.faults.FAULTS`). A bad
request is a 422 whose body names the field and the allowed values (docs/lab.md).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from lcn_core.errors import ConfigError, require_range
from lcn_core.lab.faults import LabFaults
from lcn_core.lab.view import FRAME_PERIOD_S, LabCamera

BOUNDARY = "lcnframe"


class LabHttpServer:
    """The camera and the operator on one port (0: any free one), each request on its own thread."""

    def __init__(
        self,
        camera: LabCamera,
        faults: LabFaults,
        state: Callable[[], dict],
        host: str = "127.0.0.1",
        port: int = 0,
    ):
        self.camera, self.faults, self.state = camera, faults, state
        self._stop = threading.Event()
        self.server = ThreadingHTTPServer((host, port), self._handler())
        self.server.daemon_threads = True
        self.address = self.server.server_address[:2]
        self._thread = threading.Thread(target=self.server.serve_forever, name="lab-http", daemon=True)

    @property
    def url(self) -> str:
        return f"http://{self.address[0]}:{self.address[1]}"

    def start(self) -> LabHttpServer:
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()  # ends the streams
        self.server.shutdown()
        self.server.server_close()
        self._thread.join(timeout=5)

    # -- the operator's hands ----------------------------------------------------------------
    def operate(self, path: str, body: dict[str, Any]) -> dict:
        world = self.camera.world
        if path == "/grid":
            placed = body.get("in")
            if not isinstance(placed, bool):
                raise ConfigError("in", f"must be true (the plate over the dish) or false; got {placed!r}")
            self.camera.grid_in = placed
        elif path == "/robot":
            x, y = (require_range(f, body.get(f)) for f in ("x_mm", "y_mm"))
            angle = require_range("angle_deg", body.get("angle_deg", 0.0), -360.0, 360.0)
            world.place(x, y, angle)
        elif path == "/target":
            x, y = (require_range(f, body.get(f)) for f in ("x_mm", "y_mm"))
            world.set_target((x, y))
        elif path == "/fault":
            self.faults.set(body.get("device"), body.get("fault"), body.get("on", True))
        else:
            raise LookupError(path)
        return self.state()

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        lab = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, format: str, *args: Any) -> None:  # the lab prints its own lines
                return None

            def _json(self, status: int, value: Any) -> None:
                data = json.dumps(value).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self) -> None:
                if self.path == "/state":
                    self._json(200, lab.state())
                elif self.path == "/frame.jpg":
                    jpeg, _ = lab.camera.jpeg()
                    self.send_response(200)
                    self.send_header("Content-Type", "image/jpeg")
                    self.send_header("Content-Length", str(len(jpeg)))
                    self.end_headers()
                    self.wfile.write(jpeg)
                elif self.path == "/camera.mjpg" and lab.camera.unplugged:
                    self._json(503, {"message": "the camera is unplugged (a fault the lab was asked for)"})
                elif self.path == "/camera.mjpg":
                    self._stream()
                else:
                    self._json(404, {"message": f"no {self.path}: /camera.mjpg, /frame.jpg, /state"})

            def do_POST(self) -> None:
                try:
                    length = int(self.headers.get("Content-Length") or 0)
                    body = json.loads(self.rfile.read(length) or b"{}")
                    if not isinstance(body, dict):
                        raise ConfigError("body", "must be a JSON object")
                    self._json(200, lab.operate(self.path, body))
                except LookupError:
                    self._json(404, {"message": f"no {self.path}: POST /grid, /robot, /target or /fault"})
                except ValueError as error:  # ConfigError, or a body that is not JSON
                    field = getattr(error, "field", "body")
                    self._json(422, {"field": field, "message": str(error)})

            def _stream(self) -> None:
                self.send_response(200)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-cache")
                self.send_header("Connection", "close")
                self.end_headers()
                next_at = time.monotonic()
                try:
                    while not lab._stop.is_set() and not lab.camera.unplugged:
                        if lab.camera.frozen:  # a stalled camera: the connection stays, no frames come
                            lab._stop.wait(FRAME_PERIOD_S)
                            next_at = time.monotonic()
                            continue
                        jpeg, _ = lab.camera.jpeg()
                        head = (
                            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n\r\n"
                        )
                        self.wfile.write(head.encode() + jpeg + b"\r\n")
                        self.wfile.flush()
                        next_at += FRAME_PERIOD_S
                        delay = next_at - time.monotonic()
                        if delay > 0:
                            lab._stop.wait(delay)
                        else:
                            next_at = time.monotonic()  # behind: skip, as a camera drops frames
                except OSError:  # the viewer left
                    return

        return Handler
