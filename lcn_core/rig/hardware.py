"""The rig on the bench: two real KDC101s, a laser source (an SC10 shutter or a line-protocol
laser) and a pose source (the camera tracker or the thesis's vision link)."""

from __future__ import annotations

from typing import Any

from lcn_core.rig.apt.kdc101 import Kdc101
from lcn_core.rig.laser import LaserSource
from lcn_core.rig.rig import PoseSource, Rig
from lcn_core.rig.steering import Area, LinearSteering, Steering


class HardwareRig(Rig):
    """Two real KDC101s, a laser source and a pose source."""

    kind = "hardware"

    def __init__(
        self,
        x_port: str,
        y_port: str,
        laser: LaserSource,
        pose_source: PoseSource,
        steering: Steering | None = None,
        area: Area | None = None,
        camera: tuple[Any, Any] | None = None,
        **options: Any,
    ) -> None:
        """``camera``: a frame source and its calibration (the tracker's), for the dashboard's
        view and the mirror's calibration (None: the rig sees no frames, e.g. the vision link)."""
        axes = (Kdc101(x_port, name="x").connect(), Kdc101(y_port, name="y").connect())
        for axis in axes:
            axis.enable()
        steering = steering or (LinearSteering(area=area) if area else LinearSteering())
        super().__init__(axes, steering, laser, pose_source, **options)
        self.camera = camera

    def camera_view(self):
        """The camera's newest frame (exposed now, not a buffered one) and its calibration."""
        if self.camera is None:
            return None
        source, calibration = self.camera
        return source.latest(2.0).image, calibration
