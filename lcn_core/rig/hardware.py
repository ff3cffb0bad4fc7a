"""The rig on the bench: two real KDC101s, a laser source (an SC10 shutter or a line-protocol
laser) and a pose source (the camera tracker or the thesis's vision link)."""

from __future__ import annotations

import time
from typing import Any

from lcn_core.rig.apt.kdc101 import Kdc101
from lcn_core.rig.laser import LaserSource
from lcn_core.rig.rig import PoseSource, Rig
from lcn_core.rig.steering import Area, LinearSteering, Steering
from lcn_core.workspace import RobotPose

# a frame that reaches us this soon after the shutter closed may have been exposed while the beam
# was on (a camera's exposure, its encoder and the stream's buffers lag): the spot on a leg pad
# hides the pad and the tracker reports FAIL, so the pose after a fire waits for a later frame
LIT_FRAME_LAG_S = 0.12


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

    def _pose_after(self) -> RobotPose | None:
        """The robot after a fire, from a frame exposed after the beam closed (None: the camera
        gave no frame in time, or the tracker lost the robot)."""
        if self.camera is not None:
            source, _ = self.camera
            closed = time.monotonic()
            try:
                while source.latest(2.0).timestamp < closed + LIT_FRAME_LAG_S:
                    pass
            except (TimeoutError, EOFError):
                return None
        return self.observe()
