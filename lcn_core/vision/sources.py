"""Frame sources with latest-frame semantics: a camera or video file through OpenCV, an image
folder, and the synthetic camera (:class:`lcn_core.vision.synthetic.SyntheticSource`).

A live source runs a reader thread that keeps only the newest frame: a slow consumer skips the
stale ones (counted in ``dropped``) instead of falling behind, and every frame carries the
``time.monotonic()`` at which it was grabbed, so a pose can say how old it is.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import cv2
import numpy as np

from lcn_core.errors import ConfigError
from lcn_core.vision.synthetic import Frame, SyntheticSource

__all__ = ["Frame", "ImageFolderSource", "LiveSource", "NewestFrame", "OpenCVSource", "SyntheticSource"]

REOPEN_WAIT_S = 0.5  # between tries to open a live stream that broke off


class NewestFrame:
    """What a live source's reader thread hands over: only the newest frame, each returned once.

    The reader puts every frame it reads (stamped with the ``time.monotonic()`` it
    arrived at); a frame replaced before anyone took it is counted in ``dropped``. Every live
    source (OpenCV, GenICam) keeps its frames in one of these, so all wait and skip alike."""

    def __init__(self) -> None:
        self.dropped = 0
        self.received = 0  # frames read from the camera, all told
        self.ended = False
        self._latest: Frame | None = None
        self._taken = 0
        self._condition = threading.Condition()

    def put(self, image: np.ndarray) -> None:
        """A frame that just arrived (grey scale: a colour one is converted)."""
        if image.ndim == 3:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        with self._condition:
            self.received += 1
            if self._latest is not None and self._latest.index > self._taken:
                self.dropped += 1  # never consumed: stale now
            self._latest = Frame(image, time.monotonic(), self.received)
            self._condition.notify_all()

    def end(self) -> None:
        """No frame will come again (a video file played to its end)."""
        with self._condition:
            self.ended = True
            self._condition.notify_all()

    def latest(self, timeout: float = 2.0) -> Frame:
        """The newest frame not returned before (waits up to ``timeout`` for one)."""
        with self._condition:
            ready = self._condition.wait_for(
                lambda: (self._latest is not None and self._latest.index > self._taken) or self.ended, timeout
            )
            if not ready:
                raise TimeoutError(f"no new frame within {timeout:g} s")
            if self._latest is None or self._latest.index <= self._taken:
                raise EOFError("the video has ended")
            self._taken = self._latest.index
            return self._latest


class LiveSource:
    """What every live source shares: its reader thread's :class:`NewestFrame` and the counts."""

    frames: NewestFrame

    @property
    def dropped(self) -> int:
        return self.frames.dropped

    @property
    def received(self) -> int:
        return self.frames.received

    def latest(self, timeout: float = 2.0) -> Frame:
        """The newest frame not returned before (waits up to ``timeout`` for one)."""
        return self.frames.latest(timeout)


class OpenCVSource(LiveSource):
    """A camera (an index or a device path) or a video file, read on its own thread.

    A file is played at its recorded frame rate (``realtime``) or as fast as it decodes."""

    def __init__(self, source: int | str, realtime: bool = True) -> None:
        self.source = source
        self.reopened = 0  # a live stream that broke off and was opened again
        self.capture = cv2.VideoCapture(source)
        if not self.capture.isOpened():
            raise ConfigError(
                "source", f"OpenCV cannot open {source!r} (a camera index, device or video file)"
            )
        self.is_file = isinstance(source, str) and Path(source).is_file()
        fps = self.capture.get(cv2.CAP_PROP_FPS) or 25.0
        self.period_s = 1.0 / fps if self.is_file and realtime else 0.0
        self.frames = NewestFrame()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="opencv-source", daemon=True)
        self._thread.start()

    def _read(self) -> None:
        """The reader thread: the only one that touches the capture (OpenCV's is not safe to
        release while another thread reads or opens it), which it releases on its way out."""
        try:
            self._read_frames()
        finally:
            self.capture.release()

    def _read_frames(self) -> None:
        while not self._stop.is_set():
            started = time.monotonic()
            ok, image = self.capture.read()
            if not ok and not self.is_file:  # a live stream broke off (a camera stalled, a cable):
                self._reopen()  # open it again, as the camera comes back; meanwhile no frames
                continue
            if not ok:
                self.frames.end()
                return
            self.frames.put(image)
            if self.period_s:
                self._stop.wait(max(0.0, self.period_s - (time.monotonic() - started)))

    def _reopen(self) -> None:
        self.capture.release()
        while not self._stop.wait(REOPEN_WAIT_S):
            self.capture = cv2.VideoCapture(self.source)
            if self.capture.isOpened():
                self.reopened += 1
                return

    def close(self) -> None:
        """Stop the reader; it releases the capture itself (at once, or once an open or a read
        it is blocked in returns)."""
        self._stop.set()
        self._thread.join(timeout=2)


class ImageFolderSource:
    """The images of a folder in name order, one per call (grey scale)."""

    def __init__(self, folder: str | Path, pattern: str = "*.png") -> None:
        self.paths = sorted(Path(folder).glob(pattern))
        if not self.paths:
            raise ConfigError("folder", f"no {pattern} images in {folder}")
        self.position = 0

    def latest(self, timeout: float = 0.0) -> Frame:
        if self.position >= len(self.paths):
            raise EOFError(f"all {len(self.paths)} images were read")
        path = self.paths[self.position]
        self.position += 1
        image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise ConfigError("folder", f"{path} is not an image OpenCV can read")
        return Frame(image, time.monotonic(), self.position)

    def close(self) -> None:
        """Nothing to release (every source has a close: the rig closes whichever it has)."""


def grab(source: object, count: int) -> list[np.ndarray]:
    """``count`` frames from any source (e.g. to calibrate from a live camera)."""
    return [source.latest().image for _ in range(count)]
