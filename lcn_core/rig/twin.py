"""The digital twin: the swimmer simulator, two emulated KDC101s driven through the real driver,
and the steering model.

The swimmer reacts to where the spot actually lands (computed from the actuators' real positions
through the twin's *true* steering, which may differ from the controller's calibration): on a leg
it fires that leg; anywhere else nothing.
"""

from __future__ import annotations

import itertools
import time
from typing import TYPE_CHECKING, Any

from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.apt.emulator_transports import register_emulator
from lcn_core.rig.apt.kdc101 import Kdc101
from lcn_core.rig.laser import LaserSource, SimulatedLaser
from lcn_core.rig.rig import PoseSource, Rig
from lcn_core.rig.steering import LinearSteering, Steering
from lcn_core.rig.world import World
from lcn_core.sim.motion import MotionModel
from lcn_core.sim.schedule import MotionSchedule
from lcn_core.workspace import RobotPose, WorkspaceTransform

if TYPE_CHECKING:
    import numpy as np

    from lcn_core.vision.calibration import Calibration
    from lcn_core.vision.synthetic import SyntheticCamera


_twin_ids = itertools.count(1)


class SimulatedRig(Rig):
    """The digital twin (see the module docstring)."""

    kind = "simulated"
    frames_late_s = 0.0  # camera_view renders the frame when asked for: none arrives late

    def __init__(
        self,
        stage: int = 1,
        seed: int = 0,
        target: Any = None,
        steering: Steering | None = None,
        true_steering: Steering | None = None,
        workspace: WorkspaceTransform | None = None,
        hit_radius_mm: float = 0.5,
        axis_urls: tuple[str, str] | None = None,
        max_on_s: float = 10.0,
        camera: SyntheticCamera | None = None,
        time_scale: float = 1.0,
        laser: LaserSource | None = None,
        pose_source: PoseSource | None = None,
        truth: MotionModel | MotionSchedule | None = None,
    ) -> None:
        """``laser``: the beam gate (default a :class:`SimulatedLaser`; the twin can drive an
        emulated SC10 too). ``camera`` (a :class:`~lcn_core.vision.synthetic.SyntheticCamera`):
        the pose comes from its frames through the real tracking pipeline instead of the simulator's state.
        ``time_scale`` > 1 runs the emulated actuators that much faster than real time (for
        long closed-loop tests; the motion profiles stay the same). ``pose_source``: how the
        controller sees the robot (default: the camera's frames if there is a camera, else the
        simulator's own state). ``truth``: a motion model the robot moves by instead of the
        stage's thesis noise (a robot that is not the thesis's, for identification on the twin)."""
        steering = steering or LinearSteering()
        self.true_steering = true_steering or steering
        self.models: list[Kdc101Model] = []
        if axis_urls is None:  # in-process emulators, placed where the workspace centre needs them
            twin = next(_twin_ids)
            centre = steering.to_motor(*(workspace or WorkspaceTransform()).to_mm(250.0, 250.0))
            urls = []
            for name, serial, start in (("x", 27000001, centre[0]), ("y", 27000002, centre[1])):
                clock = time.monotonic if time_scale == 1.0 else (lambda: time.monotonic() * time_scale)
                model = Kdc101Model(Kdc101Config(serial=serial, start_mm=start), clock=clock)
                self.models.append(model)
                urls.append(register_emulator(f"twin{twin}-{name}", model))
            axis_urls = tuple(urls)
        # the keepalive on the emulators' clock: a cube stops its unsolicited messages (an end of
        # move among them) after 50 without one, and a twin running faster than real time makes
        # 50 moves well within a real second
        keepalive_s = 1.0 / time_scale
        axes = tuple(
            Kdc101(url, name=name, keepalive_s=keepalive_s).connect()
            for url, name in zip(axis_urls, ("x", "y"), strict=True)
        )
        for axis in axes:
            axis.enable()
        super().__init__(
            axes,
            steering,
            laser or SimulatedLaser(),
            pose_source or self.seen_pose,
            max_on_s=max_on_s,
            workspace=workspace,
        )
        from lcn_core.vision.synthetic import RobotShape

        shape = camera.shape if camera is not None else RobotShape()  # where the legs are, in mm
        self.world = World(stage, seed, target, truth, self.workspace, shape, hit_radius_mm)
        self.env = self.world.env
        self._mission_target: tuple[float, float] | None = None  # the waypoint the world shows
        self.camera, self.tracker, self.last_track = camera, None, None
        if camera is not None:
            from lcn_core.vision.tracking import synthetic_tracker

            self.tracker = synthetic_tracker(camera)

    @property
    def stage(self) -> int:
        """The randomness stage its simulated robot moves with."""
        return self.world.stage

    def seen_pose(self) -> RobotPose | None:
        """The pose as the controller sees it: the simulator's state, or the camera's frame
        through the tracker (None when the tracker reports FAIL)."""
        if self.camera is None:
            return self.true_pose()
        truth = self.true_pose()
        frame = self.camera.render((*truth.middle, truth.angle_deg), truth.target)
        self.last_track = self.tracker.track(frame, timestamp=time.time())
        return self.last_track.pose

    def known_pose(self) -> RobotPose:
        return self.true_pose()  # the twin knows its robot

    def camera_view(self) -> tuple[np.ndarray, Calibration] | None:
        """A frame of the robot now and the calibration that maps it to mm (None: no camera)."""
        if self.camera is None:
            return None
        truth = self.true_pose()
        spot = (
            self._landing_spot() if self.interlock.state == "firing" else None
        )  # the beam, where it really lands
        frame = self.camera.render((*truth.middle, truth.angle_deg), truth.target, spot_mm=spot)
        return frame, self.tracker.calibration

    def true_pose(self) -> RobotPose:
        return self.world.pose()

    @property
    def outcome(self) -> str | None:
        """How the simulated robot's episode ended (None: it goes on)."""
        return self.world.outcome

    def _pose_after(self) -> RobotPose:
        return self.true_pose()  # for the report only: no need to film it

    def _landing_spot(self) -> tuple[float, float]:
        return self.true_steering.to_workspace(*(axis.status().position_mm for axis in self.axes))

    def _light(self, spot: tuple[float, float], duration_s: float) -> str | None:
        self.commands.pause(duration_s)  # a stop cuts the pulse short: the robot does not move
        ended = self.world.outcome
        hit = self.world.light(spot)  # physics acts on the real robot, not on what the camera saw
        if ended is None and self.world.outcome is not None:
            self._event(f"robot: {self.world.outcome}")
        return hit

    def begin_mission(
        self, start_mm: tuple[float, float], angle_deg: float, target_mm: tuple[float, float]
    ) -> bool:
        """The twin puts its robot down at the mission's start, swimming on past its targets."""
        self.world.begin_mission(*start_mm, angle_deg, target_mm)
        self._mission_target = target_mm
        return True

    def aim_mission(self, target_mm: tuple[float, float]) -> None:
        if target_mm != self._mission_target:
            self.world.set_target(target_mm)  # the robot stays where it is, swimming on
            self._mission_target = target_mm

    def begin_episode(self, seed: int, target_mm: tuple[float, float] | None) -> bool:
        """The twin puts its robot back at the stage's start pose for each episode."""
        self.reset_robot(seed, target_mm=target_mm)
        return True

    def reset_robot(self, seed: int | None = None, target_mm: tuple[float, float] | None = None) -> RobotPose:
        """Put the simulated robot back at its start pose (a new episode), optionally with a
        given target instead of the stage's schedule."""
        return self.world.reset(seed, target_mm)
