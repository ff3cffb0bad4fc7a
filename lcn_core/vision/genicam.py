"""Industrial lab cameras (Basler, FLIR, IDS, Allied Vision, ...) through GenICam, which OpenCV
does not speak: a frame source on ``harvesters`` and the camera maker's GenTL producer (a
``.cti`` file), named as ``LCN_CAMERA=genicam:/path/to/producer.cti#DEVICE`` (docs/vision.md,
"Cameras").

``DEVICE`` is the camera's id, serial number or user-defined name as the producer lists them
(left out: the first camera). The camera is set up before it streams: its pixel format (default
``Mono8``, the tracker's grey scale), and where given its exposure time (µs) and gain (dB); a
camera without such a feature, or a value it refuses, is a ConfigError naming the setting. A
reader thread fetches every buffer and keeps the newest (:class:`~lcn_core.vision.sources.NewestFrame`),
so it waits, skips and counts as the OpenCV source does; a camera that stops delivering (a
cable, a stalled stream) leaves :meth:`latest` timing out, which ends a closed loop with the
laser off (:class:`~lcn_core.errors.CameraFault`).
"""

from __future__ import annotations

import re
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lcn_core.errors import ConfigError
from lcn_core.vision.sources import LiveSource, NewestFrame

PREFIX = "genicam:"
FETCH_TIMEOUT_S = 0.5  # one wait of the reader for a buffer; it waits again until closed


@dataclass(frozen=True)
class GenICamSettings:
    """What a lab sets on its camera (``LCN_CAMERA_PIXEL_FORMAT``, ``..._EXPOSURE_US``, ``..._GAIN_DB``)."""

    pixel_format: str = "Mono8"
    exposure_us: float | None = None
    gain_db: float | None = None


def parse_camera(spec: str) -> tuple[Path, str | None]:
    """``genicam:PRODUCER.cti[#DEVICE]`` as the producer's path and the device (None: the first)."""
    if not spec.startswith(PREFIX):
        raise ConfigError("camera", f"a GenICam camera is named genicam:PRODUCER.cti[#DEVICE]; got {spec!r}")
    producer, _, device = spec[len(PREFIX) :].partition("#")
    path = Path(producer)
    if path.suffix != ".cti" or not path.is_file():
        raise ConfigError(
            "camera",
            f"genicam: needs the GenTL producer's .cti file (from the camera maker); no file {producer!r}",
        )
    return path, device or None


class GenICamSource(LiveSource):
    """A GenICam camera, streaming from construction until :meth:`close`."""

    def __init__(self, spec: str, settings: GenICamSettings | None = None) -> None:
        producer, device = parse_camera(spec)
        try:
            from harvesters.core import Harvester
        except ImportError:
            raise ConfigError(
                "camera", "a GenICam camera needs the harvesters package: pip install 'lcn-lab[genicam]'"
            ) from None
        self.settings = settings or GenICamSettings()
        self.harvester = Harvester()
        try:
            self.harvester.add_file(str(producer))
            self.harvester.update()
            self.device = self._choose(device)
            self.acquirer = self.harvester.create(self.device)
            self._configure(self.acquirer.remote_device.node_map)
            self.acquirer.start()
        except BaseException:
            self.harvester.reset()
            raise
        self.frames = NewestFrame()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="genicam-source", daemon=True)
        self._thread.start()

    def _choose(self, wanted: str | None) -> dict[str, str]:
        """The device to open: its search key for ``Harvester.create``."""
        found = self.harvester.device_info_list
        if not found:
            raise ConfigError("camera", "the GenTL producer lists no camera (is it connected and powered?)")
        if wanted is None:
            return {"id_": found[0].id_}
        for info in found:
            if wanted in (_info(info, "id_"), _info(info, "serial_number"), _info(info, "user_defined_name")):
                return {"id_": info.id_}
        names = ", ".join(f"{_info(info, 'id_')} (serial {_info(info, 'serial_number')})" for info in found)
        raise ConfigError("camera", f"no camera {wanted!r} on this producer; it lists {names}")

    def _configure(self, nodes) -> None:
        wanted = (
            ("camera_pixel_format", "PixelFormat", self.settings.pixel_format),
            ("camera_exposure_us", "ExposureTime", self.settings.exposure_us),
            ("camera_gain_db", "Gain", self.settings.gain_db),
        )
        for setting, feature, value in wanted:
            if value is None:
                continue
            if not nodes.has_node(feature):
                raise ConfigError(setting, f"this camera has no {feature} feature; leave the setting out")
            node = getattr(nodes, feature)
            try:
                node.value = value
            except Exception as error:  # the GenApi's own errors: out of range, not writable, not an entry
                allowed = getattr(node, "symbolics", None)
                if allowed is None and hasattr(node, "min"):
                    allowed = f"[{node.min}, {node.max}]"
                raise ConfigError(
                    setting, f"the camera refused {feature} = {value!r} (allowed: {allowed}): {error}"
                ) from None

    def _read(self) -> None:
        """The reader thread: fetches every buffer, keeps the newest as a grey image."""
        from genicam.gentl import TimeoutException

        while not self._stop.is_set():
            try:
                with self.acquirer.fetch(timeout=FETCH_TIMEOUT_S) as buffer:
                    component = buffer.payload.components[0]
                    image = to_grey(component.data, component.height, component.width, component.data_format)
            except TimeoutException:
                continue  # no frame yet: latest() tells its caller when it has waited too long
            except Exception:  # the camera is gone (a cable): no more frames; latest() times out
                if self._stop.wait(FETCH_TIMEOUT_S):
                    return
                continue
            self.frames.put(image)

    def close(self) -> None:
        """Stop the reader, then the stream, and let the producer go."""
        self._stop.set()
        self._thread.join(timeout=2 + FETCH_TIMEOUT_S)
        try:
            self.acquirer.stop()
            self.acquirer.destroy()
        finally:
            self.harvester.reset()


def _info(info, field: str) -> str | None:
    """A device's ``field`` as its producer lists it (None: one it does not give)."""
    try:
        return getattr(info, field)
    except Exception:  # the producer's NotAvailableException: not every device has every field
        return None


def to_grey(data: np.ndarray, height: int, width: int, pixel_format: str = "Mono8") -> np.ndarray:
    """A buffer's pixels as an 8-bit grey image: one channel as it is (Mono10, 12 or 16 shifted
    down to its top 8 bits), several channels (RGB, RGBa) averaged."""
    pixels = np.asarray(data).reshape(height, width, -1)
    if pixels.dtype != np.uint8:
        depth = re.search(r"(\d+)", pixel_format)
        bits = int(depth.group(1)) if depth and pixel_format.startswith("Mono") else 8 * pixels.itemsize
        pixels = (pixels >> max(bits - 8, 0)).astype(np.uint8)
    if pixels.shape[2] == 1:
        return np.ascontiguousarray(pixels[:, :, 0])
    return pixels[:, :, :3].mean(axis=2).astype(np.uint8)
