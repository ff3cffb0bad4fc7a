"""The upload inspector: one lower-priority process that reads an uploaded video or angle CSV
and says what it is, and writes a video's first frame as a PNG beside it.

Why a process: parsing a 512 MiB CSV or decoding an 8000 x 8000 frame takes a core for seconds,
and in the dashboard's process that would hold the interpreter lock the rig's e-stop needs.
Why it starts with the dashboard: a process started on first use pays spawn, numpy and OpenCV
(over a second on a busy machine) on the first upload, which a person then waits for.

This module imports no web framework: the child process unpickles :func:`inspect_upload` from it
and should import only what inspecting needs.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import threading
import time
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from pathlib import Path
from typing import Any

FIRST_FRAME = "first-frame.png"


def inspect_upload(path: Path) -> dict[str, Any]:
    """What the file is, or a ConfigError saying why it cannot be analysed. A video's first frame
    is written to ``first-frame.png`` in the same folder, so showing it costs the server nothing."""
    import cv2
    import numpy as np

    from lcn_core.errors import ConfigError
    from lcn_core.vision import bending

    if path.suffix.lower() == ".csv":
        series = bending.AngleSeries.read_csv(path)
        return {"kind": "csv", "frames": len(series.found), "fps": None, "width": None, "height": None}
    frames, fps = bending.read_frames(path)
    first = next(frames, None)
    if first is None:
        raise ConfigError("video", "it has no frames")
    ok, png = cv2.imencode(".png", np.asarray(first))
    if not ok:
        raise ConfigError("video", "its first frame cannot be encoded as PNG")
    (path.parent / FIRST_FRAME).write_bytes(png.tobytes())
    return {"kind": "video", "frames": None, "fps": fps, "width": first.shape[1], "height": first.shape[0]}


def warm_up() -> int:
    """Import what inspecting needs, so the first upload finds it loaded; the process's id."""
    import cv2  # noqa: F401
    import numpy  # noqa: F401

    import lcn_core.vision.bending  # noqa: F401

    return os.getpid()


def _start_child(dashboard_pid: int) -> None:
    """The inspector process's set-up: a lower priority, and an exit when the dashboard is gone.

    Why the watch: a dashboard killed outright (SIGKILL, a crash) never shuts its pool down, and
    the worker holds its own end of the pool's pipe, so it would wait for ever with the 300 MB it
    imported. Its parent changes when the dashboard dies (POSIX reparents it)."""
    with contextlib.suppress(OSError):
        os.nice(10)
    threading.Thread(target=_exit_without, args=(dashboard_pid,), name="dashboard-watch", daemon=True).start()


def _exit_without(dashboard_pid: int) -> None:
    while os.getppid() == dashboard_pid:
        time.sleep(0.5)
    os._exit(0)


class UploadInspector:
    """One inspector process, started (and warmed) by :meth:`start` and kept for every upload."""

    def __init__(self) -> None:
        self._pool: ProcessPoolExecutor | None = None
        self.warmed: Future[int] | None = None

    def start(self) -> UploadInspector:
        """Spawn the process and begin its imports; returns at once (the warm-up runs there)."""
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                1, mp_context=get_context("spawn"), initializer=_start_child, initargs=(os.getpid(),)
            )
            self.warmed = self._pool.submit(warm_up)
        return self

    async def inspect(self, path: Path) -> dict[str, Any]:
        """:func:`inspect_upload` in the inspector process, awaited without blocking the loop."""
        pool = self.start()._pool
        assert pool is not None
        try:
            return await asyncio.get_running_loop().run_in_executor(pool, inspect_upload, path)
        except BrokenProcessPool:  # the process died (killed, out of memory): the next upload gets a new one
            self.close()
            raise RuntimeError("the upload inspector process died while reading the file") from None

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
