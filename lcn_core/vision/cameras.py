"""The camera a setting names (``LCN_CAMERA``, ``lcn vision ... --camera``): one place that
tells a GenICam camera from what OpenCV opens (docs/vision.md, "Cameras")."""

from __future__ import annotations

from lcn_core.vision.genicam import PREFIX, GenICamSettings, GenICamSource
from lcn_core.vision.sources import OpenCVSource


def open_camera(spec: str, genicam: GenICamSettings | None = None) -> OpenCVSource | GenICamSource:
    """``genicam:PRODUCER.cti[#DEVICE]`` (an industrial camera through its GenTL producer), a
    camera index (``0``), or a device, a video file or a stream URL (OpenCV opens those)."""
    if spec.startswith(PREFIX):
        return GenICamSource(spec, genicam)
    return OpenCVSource(int(spec) if spec.isdigit() else spec)
