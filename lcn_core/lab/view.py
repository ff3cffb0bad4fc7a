"""The lab's camera: frames of the world as the thesis's DCC1545M would see them.

1280 x 1024 monochrome at 25 fps (the synthetic camera's renderer: the robot with its three
legs, the target marker, sensor noise, optional tilt and lens distortion), the laser spot while
the shutter is open (it leaks through the camera's filter), or the dot-grid plate when the
operator has put it in.

Frames come on the camera's own clock, as a sensor's do: frame ``n`` is exposed at ``n`` frame
periods after the camera started, rendered once, whoever asks, so every viewer gets the same
frame. Like a real camera's driver (the DCC1545M's image memory ring), the camera keeps its last
:data:`FRAME_BUFFER` frames: a stream held up for a moment (a busy machine) sends the frames it
owes late, in order; only a stream more than the buffer behind skips frames, and counts them.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import cv2
import numpy as np

from lcn_core.lab.beam import BeamOnDish
from lcn_core.rig.world import World
from lcn_core.vision.synthetic import SyntheticCamera

FRAME_PERIOD_S = 1 / 25  # the DCC1545M's 25 fps
JPEG_QUALITY = 90
FRAME_BUFFER = 8  # frames the camera keeps for a stream that is behind (0.32 s at 25 fps)


class LabCamera:
    def __init__(
        self,
        world: World,
        beam: BeamOnDish,
        camera: SyntheticCamera | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.world, self.beam = world, beam
        self.camera = camera or SyntheticCamera(shape=world.shape, noise_sigma=4.0)
        self.grid_in = False  # the dot-grid plate lies over the dish
        self.frozen = False  # a fault: the camera sends no more frames (its stream stalls)
        self.robot_hidden = False  # a fault: the robot out of the camera's view
        self.unplugged = False  # a fault: the camera's cable out (streams end, none opens)
        self.index = 0  # the newest frame rendered
        self.clock = clock  # the frame clock's time (the lab's: time.monotonic)
        self.started = clock()  # the frame clock's zero
        self._frames: dict[int, bytes] = {}  # the last FRAME_BUFFER frames, JPEG, by index
        self._lock = threading.Lock()

    def grid_origin_mm(self) -> tuple[float, float]:
        """The plate's reference dot (its first column, bottom row), in workspace mm: where the
        operator lays it, what a calibration from it names as its origin."""
        _, dots = self.camera.render_grid()
        return float(dots[-6][0]), float(dots[-6][1])

    def render(self) -> np.ndarray:
        """The frame the sensor exposes now."""
        if self.grid_in:
            return self.camera.render_grid()[0]
        self.beam.step()  # the shutter's log dealt with first: a frame never shows the dish behind it
        pose = self.world.pose()
        spot = self.beam.spot() if self.beam.beam_on() else None
        seen = None if self.robot_hidden else (*pose.middle, pose.angle_deg)
        return self.camera.render(seen, pose.target, spot_mm=spot)

    def frame_due(self, now: float | None = None) -> int:
        """The index of the frame the sensor exposes at ``now`` (its clock: one a frame period)."""
        return 1 + int(((self.clock() if now is None else now) - self.started) / FRAME_PERIOD_S)

    def frame_time(self, index: int) -> float:
        """When frame ``index`` is exposed (on :attr:`clock`)."""
        return self.started + (index - 1) * FRAME_PERIOD_S

    def jpeg(self, index: int | None = None) -> tuple[bytes, int]:
        """Frame ``index`` (None: the one exposed now) as JPEG, and its index, rendered once,
        whoever asks. A frame asked for after its time, still in the buffer, is rendered then
        (the world as it is then: late by the delay the asker reports, never skipped)."""
        with self._lock:
            due = self.frame_due()
            index = due if index is None else min(index, due)
            if index <= max(self.index, due) - FRAME_BUFFER:
                raise LookupError(f"frame {index} is gone from the camera's buffer (now at {due})")
            if index not in self._frames:
                ok, encoded = cv2.imencode(".jpg", self.render(), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
                if not ok:
                    raise RuntimeError("OpenCV could not encode the frame as JPEG")
                self._frames[index] = encoded.tobytes()
                self.index = max(self.index, index)
                for old in [i for i in self._frames if i <= self.index - FRAME_BUFFER]:
                    del self._frames[old]
            return self._frames[index], index
