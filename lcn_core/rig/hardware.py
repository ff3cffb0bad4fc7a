"""The rig on the bench: two real KDC101s, a laser source (an SC10 shutter or a line-protocol
laser) and a pose source (the camera tracker or the thesis's vision link)."""

from __future__ import annotations

import time
from typing import Any

from lcn_core.rig.apt.kdc101 import Kdc101
from lcn_core.rig.errors import RigRefused
from lcn_core.rig.laser import LaserSource
from lcn_core.rig.rig import PoseSource, Rig
from lcn_core.rig.status import RigStatus
from lcn_core.rig.steering import Area, LinearSteering, Steering
from lcn_core.vision.calibration import Calibration, calibrate
from lcn_core.vision.tracking import Tracker, tracked_pose_source
from lcn_core.workspace import GRID_PITCH_MM, RobotPose

# a frame that reaches us this soon after the shutter closed may have been exposed while the beam
# was on (a camera's exposure, its encoder and the stream's buffers lag): the spot on a leg pad
# hides the pad and the tracker reports FAIL, so the pose after a fire waits for a later frame
LIT_FRAME_LAG_S = 0.12
POSE_AFTER_S = 2.0  # the most a fire waits, after the beam closed, for a frame that shows the robot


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
        view and the mirror's calibration (None: the rig sees no frames, e.g. the vision link); a
        calibration of None: the camera is not calibrated yet (:meth:`calibrate_camera`)."""
        axes = (Kdc101(x_port, name="x").connect(), Kdc101(y_port, name="y").connect())
        for axis in axes:
            axis.enable()
        steering = steering or (LinearSteering(area=area) if area else LinearSteering())
        super().__init__(axes, steering, laser, pose_source, **options)
        self.camera = camera

    def close(self) -> None:
        """The rig's devices, and the camera's reader (which would go on opening a lost stream)."""
        super().close()
        if self.camera is not None:
            self.camera[0].close()

    def camera_view(self):
        """The camera's newest frame (exposed now, not a buffered one) and its calibration (None:
        no camera, or one not calibrated yet, whose frames cannot be placed in the workspace)."""
        if self.camera is None or self.camera[1] is None:
            return None
        source, calibration = self.camera
        return source.latest(2.0).image, calibration

    def calibrate_camera(
        self,
        origin_mm: tuple[float, float],
        pattern: tuple[int, int] = (6, 5),
        pitch_mm: float = GRID_PITCH_MM,
        frames: int = 3,
    ) -> RigStatus:
        """Calibrate the camera from the dot-grid plate in its view (``origin_mm``: where the
        plate's reference dot lies in the workspace; docs/vision.md) and track the robot by the
        calibration from now on; the status's value is the :class:`Calibration`. Nothing moves
        and the laser stays off; a view without the grid is a ConfigError naming ``images``."""
        if self.camera is None:
            raise RigRefused("cannot calibrate the camera: this rig has none (LCN_RIG_POSE=camera)")
        source = self.camera[0]

        def run() -> Calibration:
            calibration = calibrate(
                [source.latest(2.0).image for _ in range(frames)], pattern, pitch_mm, origin_mm
            )
            self.use_calibration(calibration)
            return calibration

        return self.commands.submit("calibrate-camera", run)

    def use_calibration(self, calibration: Calibration) -> None:
        """See through ``calibration`` from now on: the camera's view and the tracker's poses."""
        source = self.camera[0]
        self.camera = (source, calibration)
        self.pose_source = tracked_pose_source(source, Tracker(calibration))

    def _pose_after(self) -> RobotPose | None:
        """The robot after a fire, from a frame exposed after the beam closed: the first frame
        that reached us ``LIT_FRAME_LAG_S`` after the close, or a later one while the tracker
        cannot find the robot in it (a late lit frame), for up to ``POSE_AFTER_S`` (None: the
        camera gave none in time, or the robot is not to be seen)."""
        if self.camera is None:
            return super()._pose_after()
        source = self.camera[0]
        closed = time.monotonic()
        try:
            while source.latest(2.0).timestamp < closed + LIT_FRAME_LAG_S:
                pass
        except (TimeoutError, EOFError):
            return None
        while (pose := super()._pose_after()) is None and time.monotonic() < closed + POSE_AFTER_S:
            pass
        return pose
