"""The lab's HTTP face: the camera's MJPEG stream and the operator's hands.

``GET /camera.mjpg`` is a ``multipart/x-mixed-replace`` stream of JPEG frames, as IP cameras and
mjpg-streamer serve it (OpenCV opens it by URL: ``LCN_CAMERA=http://HOST:PORT/camera.mjpg``);
``GET /frame.jpg`` one frame. The operator: ``GET /state``; ``POST /grid`` ``{"in": true}``,
``POST /robot`` ``{"x_mm", "y_mm", "angle_deg"}``, ``POST /target`` ``{"x_mm", "y_mm"}``,
``POST /episode`` ``{"seed", "x_mm", "y_mm"}`` (the simulator's seeded episode, its start pose
and draws, towards that target: a benchmark pairs the lab with the simulator so), and faults:
``POST /fault`` ``{"device", "fault", "on"}`` (:data:`lcn_core.lab.faults.FAULTS`).
A bad request is a 422 whose body names the field and the allowed values (docs/lab.md).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from lcn_core.errors import ConfigError, require_int, require_range
from lcn_core.lab.faults import LabFaults
from lcn_core.lab.view import FRAME_BUFFER, FRAME_PERIOD_S, LabCamera

BOUNDARY = "lcnframe"


@dataclass
class StreamCount:
    """One viewer's stream, as the camera counts it: frames sent, how late the latest of them
    went out, and frames of the sensor's clock skipped because the stream fell more than the
    camera's buffer behind (view.py, FRAME_BUFFER), each skip put down to what held it: the
    previous frame's write to the viewer (a slow reader: TCP pushed back), the previous frame's
    rendering (the lab's own work), or a late wake (a machine too busy to run the stream)."""

    opened: float  # time.monotonic
    sent: int = 0
    late: int = 0  # frames sent more than a frame period after their exposure
    latest_s: float = 0.0  # the most any frame was sent after its exposure
    skipped: int = 0
    skipped_writing: int = 0
    skipped_rendering: int = 0
    skipped_waking: int = 0
    closed: float | None = None

    def count_sent(self, after_exposure_s: float) -> None:
        self.sent += 1
        self.late += after_exposure_s > FRAME_PERIOD_S
        self.latest_s = max(self.latest_s, after_exposure_s)

    def count_skip(self, frames: int, render_s: float, write_s: float, held: bool) -> None:
        """``frames`` skipped; ``held``: the previous frame's rendering and writing took the
        stream past the buffer (else it woke that late)."""
        self.skipped += frames
        if not held:
            self.skipped_waking += frames
        elif write_s >= render_s:
            self.skipped_writing += frames
        else:
            self.skipped_rendering += frames

    def to_dict(self) -> dict:
        return {
            "opened": self.opened,
            "sent": self.sent,
            "late": self.late,
            "latest_s": round(self.latest_s, 4),
            "skipped": self.skipped,
            "skipped_writing": self.skipped_writing,
            "skipped_rendering": self.skipped_rendering,
            "skipped_waking": self.skipped_waking,
            "closed": self.closed,
        }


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
        self.streams: list[StreamCount] = []  # every /camera.mjpg viewer's, in order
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
            swims_on = body.get("swims_on", False)
            if not isinstance(swims_on, bool):
                raise ConfigError(
                    "swims_on", f"must be true (a mission: past the marker) or false; got {swims_on!r}"
                )
            world.place(x, y, angle)
            world.keeps_swimming = swims_on
        elif path == "/target":
            x, y = (require_range(f, body.get(f)) for f in ("x_mm", "y_mm"))
            world.set_target((x, y))
        elif path == "/episode":
            seed = require_int("seed", body.get("seed"), 0, 2**31 - 1)
            target = tuple(require_range(f, body.get(f)) for f in ("x_mm", "y_mm"))
            world.check_in_dish(*target, field="x_mm")
            world.reset(seed, target)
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
                    self._json(
                        404, {"message": f"no {self.path}: POST /grid, /robot, /target, /episode or /fault"}
                    )
                except ValueError as error:  # ConfigError, or a body that is not JSON
                    field = getattr(error, "field", "body")
                    self._json(422, {"field": field, "message": str(error)})

            def _stream(self) -> None:
                self.send_response(200)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-cache")
                self.send_header("Connection", "close")
                self.end_headers()
                camera, count = lab.camera, StreamCount(time.monotonic())
                lab.streams.append(count)
                last = camera.frame_due() - 1  # the last frame sent
                render_s = write_s = 0.0  # the previous frame's
                ended = camera.clock()
                try:
                    while not lab._stop.is_set() and not camera.unplugged:
                        lab._stop.wait(max(0.0, camera.frame_time(last + 1) - camera.clock()))
                        if camera.frozen:  # a stalled camera: the connection stays, no frames come
                            last = camera.frame_due()
                            continue
                        began = camera.clock()
                        owed = camera.frame_due(began) - last  # frames exposed and not yet sent
                        if owed > FRAME_BUFFER:  # gone from the camera's buffer
                            held = ended > camera.frame_time(last + 1 + FRAME_BUFFER)
                            count.count_skip(owed - FRAME_BUFFER, render_s, write_s, held)
                            last += owed - FRAME_BUFFER
                        jpeg, index = camera.jpeg(last + 1)
                        rendered = camera.clock()
                        head = (
                            f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(jpeg)}\r\n"
                            f"X-Frame-Index: {index}\r\n\r\n"
                        )
                        self.wfile.write(head.encode() + jpeg + b"\r\n")
                        self.wfile.flush()
                        count.count_sent(rendered - camera.frame_time(index))
                        last, ended = index, camera.clock()
                        render_s, write_s = rendered - began, ended - rendered
                except OSError:  # the viewer left
                    return
                finally:
                    count.closed = time.monotonic()

        return Handler
