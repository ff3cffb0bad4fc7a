"""The ``Rig`` interface: state, observe, fire leg k, goto, jog, home, stop, e-stop.

Every action returns a :class:`~lcn_core.rig.status.RigStatus` to wait on with a timeout
(Bluesky/ophyd style); the actions run one at a time, in order, on the rig's
:class:`~lcn_core.rig.command_queue.CommandQueue`. ``stop()``, ``estop()`` and ``disarm()`` do not
queue: they act at once from the caller's thread, whatever is running, and cancel the queue.

A fire aims the mirror at the leg's position (through the steering model), waits for both axes
to settle, then opens the laser for the duration under the interlock's watchdog. Any hardware
error during a command puts the rig in the ``fault`` state with the laser off.

The two rigs: :class:`~lcn_core.rig.twin.SimulatedRig` (the digital twin) and
:class:`~lcn_core.rig.hardware.HardwareRig` (two real KDC101s, a laser source, a pose source).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from lcn_core.errors import CameraFault, ConfigError
from lcn_core.rig.apt.codec import StatusBits
from lcn_core.rig.apt.kdc101 import Kdc101
from lcn_core.rig.command_queue import CommandQueue
from lcn_core.rig.errors import RigError, RigRefused
from lcn_core.rig.laser import Interlock, LaserSource
from lcn_core.rig.state import FireResult, RigState
from lcn_core.rig.status import AllOf, RigStatus
from lcn_core.rig.steering import Steering
from lcn_core.sim.params import LEGS_BY_K
from lcn_core.workspace import RobotPose, WorkspaceTransform

LEGS = LEGS_BY_K  # the thesis's k (1, 2, 3) -> the leg it fires
HOLD_MAX_SPEED_MM_S = 2.0  # a held jog's fastest, on the workspace (the Z812 runs 2.6 mm/s at most)
HOLD_ACCELERATION_MM_S2 = 4.0
if TYPE_CHECKING:
    import numpy as np

    from lcn_core.vision.calibration import Calibration

PoseSource = Callable[[], RobotPose | None]


# the mirror's calibration: a stream behind its camera (a busy machine, a slow link) delivers the
# frames exposed while the beam was on after it closed, so a flash looks at every frame from
# halfway through the pulse until SPOT_LATE_S after it (and the next aim's dark frame is taken no
# sooner), and an aim is flashed again before its spot is called not seen; a rig whose frames
# are made when asked for (the twin's) sets Rig.frames_late_s to 0
SPOT_LATE_S = 0.5
SPOT_FLASHES = 3
REAL_ROBOT_STAGE = 4  # a real robot has all the thesis's randomness


class Rig:
    kind = "rig"
    frames_late_s = SPOT_LATE_S  # how long after its exposure a camera frame may still arrive

    def __init__(
        self,
        axes: tuple[Kdc101, Kdc101],
        steering: Steering,
        laser: LaserSource,
        pose_source: PoseSource,
        max_on_s: float = 10.0,
        settle_tolerance_mm: float = 0.002,
        move_timeout_s: float = 30.0,
        workspace: WorkspaceTransform | None = None,
    ) -> None:
        """``pose_source``: where the rig sees the robot (a camera tracker, the thesis's vision
        link, the twin's simulator); None when it sees none."""
        self.workspace = workspace or WorkspaceTransform()  # mm <-> simulator units, for all who ask
        self.axes = axes
        self.steering = steering
        self.pose_source = pose_source
        self._last_flash_closed = -math.inf  # the mirror calibration's last flash (monotonic s)
        self.last_pose: RobotPose | None = None
        self.settle_tolerance_mm = settle_tolerance_mm
        self.move_timeout_s = move_timeout_s
        self.events: list[str] = []
        self.interlock = Interlock(laser, max_on_s=max_on_s, on_event=self._event)
        self.last_error: str | None = None
        self.commands = CommandQueue(self.kind, on_fault=self._fault)

    # -- bookkeeping --------------------------------------------------------------------------
    def note(self, text: str) -> None:
        """An event for the operator (the Rig page's list), said by whoever drives the rig."""
        self._event(text)

    def _event(self, text: str) -> None:
        self.events.append(f"{time.strftime('%H:%M:%S')} {text}")
        del self.events[:-50]

    def _fault(self, error: RigError) -> None:
        """Hardware trouble ended a command: the laser goes off, the rig shows why."""
        self.last_error = str(error)
        self.interlock.fault(str(error))

    def cancel_commands(self, reason: str) -> int:
        return self.commands.cancel(reason)

    def close(self) -> None:
        self.estop("rig closed")
        self.commands.close()
        for axis in self.axes:
            axis.close()
        self.interlock.laser.close()

    # -- state --------------------------------------------------------------------------------
    def observe(self) -> RobotPose | None:
        """The robot now, from the pose source (None: not seen); a camera that gives no frame is
        a refusal of whatever needed the pose (nothing has moved or fired for it)."""
        try:
            self.last_pose = self.pose_source()
        except CameraFault as error:
            self.last_pose = None
            raise RigRefused(f"cannot see the robot: {error}") from None
        return self.last_pose

    def camera_view(self) -> tuple[np.ndarray, Calibration] | None:
        """A frame of the robot now and the calibration that maps it to mm, for the dashboard's
        scene (None: this rig shows no camera)."""
        return None

    def known_pose(self) -> RobotPose | None:
        """The pose to show in :meth:`state` without asking the camera or the link again
        (a state read must stay cheap: the dashboard polls it)."""
        return self.last_pose

    def state(self) -> RigState:
        """From the last known axis statuses: no device traffic, safe to call often."""
        statuses = [axis.last_status for axis in self.axes]
        motor = spot = None
        homed = False
        if all(s is not None for s in statuses):
            motor = tuple(axis.scale.mm(s.position) for axis, s in zip(self.axes, statuses, strict=True))
            spot = self.steering.to_workspace(*motor)
            homed = all(s.bits & StatusBits.HOMED for s in statuses)
        return RigState(
            kind=self.kind,
            interlock=self.interlock.state,
            reason=self.interlock.reason,
            spot_mm=spot,
            motor_mm=motor,
            homed=homed,
            pose=self.known_pose(),
            fires=self.interlock.fires,
            watchdog_trips=self.interlock.watchdog_trips,
            last_error=self.last_error,
            events=list(self.events[-10:]),
            commands=self.commands.pending,
        )

    # -- commands -----------------------------------------------------------------------------
    def arm(self) -> RigStatus:
        return self.commands.submit("arm", self.interlock.arm)

    def disarm(self) -> RigStatus:
        """Laser off and disarmed now; every queued command is cancelled (never waits behind one)."""
        self.cancel_commands("disarm")
        self.interlock.disarm()
        return RigStatus.completed("disarm")

    def reset(self) -> RigStatus:
        """Clear a latched e-stop or fault (the rig comes back disarmed); an actuator whose line
        was lost is connected again first (a reset fails, and the rig stays latched, while its
        cable is still out)."""
        self.last_error = None

        def run() -> None:
            for axis in self.axes:
                if axis.disconnected is not None:
                    axis.reconnect()
                    axis.enable()
            self.interlock.reset()

        return self.commands.submit("reset", run)

    def goto(self, x_mm: float, y_mm: float) -> RigStatus:
        self._refuse_if_latched()
        motor = self.steering.to_motor(x_mm, y_mm)  # bad targets are refused before queueing
        return self.commands.submit("goto", lambda: self._aim(motor))

    def jog(self, dx_mm: float, dy_mm: float) -> RigStatus:
        self._refuse_if_latched()

        def run() -> float:
            here = self.state().spot_mm or self.steering.to_workspace(
                *(a.status().position_mm for a in self.axes)
            )
            return self._aim(self.steering.to_motor(here[0] + dx_mm, here[1] + dy_mm))

        return self.commands.submit("jog", run)

    def jog_hold(
        self, dx: int, dy: int, speed_mm_s: float, held: Callable[[], bool], period_s: float = 0.02
    ) -> RigStatus:
        """Move the spot in direction (``dx``, ``dy``) (each -1, 0 or 1) at ``speed_mm_s`` while
        ``held()`` is true (the operator still presses), and no further than the mirror's allowed
        area: the axes move towards the area's edge along a straight line, and stop when released.

        Why not MOT_MOVE_VELOCITY: an axis that runs "until told" would pass the area's edge if the
        stop came late; an absolute move to the edge cannot. Both axes move in proportion (their
        velocities and accelerations scaled alike), so the motor path is a straight segment, and
        so is its image under the affine or projective steering: it stays in the (convex) area.
        A stop or e-stop ends it like any command (its wait is the queue's pause)."""
        if dx not in (-1, 0, 1) or dy not in (-1, 0, 1) or (dx, dy) == (0, 0):
            raise ConfigError("direction", f"dx and dy must be -1, 0 or 1, not both 0; got ({dx}, {dy})")
        if not 0 < speed_mm_s <= HOLD_MAX_SPEED_MM_S:
            raise ConfigError("speed_mm_s", f"must be in (0, {HOLD_MAX_SPEED_MM_S:g}] mm/s; got {speed_mm_s}")
        area = self.steering.area
        self._refuse_if_latched()

        def run() -> tuple[float, float]:
            here = self.state().spot_mm or self.steering.to_workspace(
                *(a.status().position_mm for a in self.axes)
            )
            edge = area.edge_from(here, (dx, dy))
            start = tuple(a.status().position_mm for a in self.axes)
            end = self.steering.to_motor(*edge)
            length = math.dist(here, edge)
            if length < 1e-6:
                return here  # at the edge already
            saved = [axis.velocity_params() for axis in self.axes]
            try:
                for axis, a, b in zip(self.axes, start, end, strict=True):
                    share = abs(b - a) / length  # motor mm per workspace mm along the line
                    axis.set_velocity_params(
                        max(1e-3, min(speed_mm_s * share, HOLD_MAX_SPEED_MM_S)),
                        max(1e-3, min(HOLD_ACCELERATION_MM_S2 * share, HOLD_ACCELERATION_MM_S2)),
                    )
                moving = AllOf(
                    *(
                        self.commands.gated(lambda axis=axis, b=b: axis.move_to(b))
                        for axis, b in zip(self.axes, end, strict=True)
                        if abs(b - axis.status().position_mm) > 1e-6
                    )
                )
                ticks = 0
                while held() and not moving.done:
                    self.commands.pause(period_s)  # a stop or e-stop ends it here
                    ticks += 1
                    if ticks % 5 == 0:  # the spot as it goes, for the panel's scene and state
                        for axis in self.axes:
                            axis.status()
                if not moving.done:  # released: stop where it is
                    for axis in self.axes:
                        axis.stop(immediate=False)
            finally:
                for axis, (velocity, acceleration) in zip(self.axes, saved, strict=True):
                    axis.set_velocity_params(velocity, acceleration)
            return self.steering.to_workspace(*(a.status().position_mm for a in self.axes))

        return self.commands.submit("jog-hold", run)

    def home(self) -> RigStatus:
        self._refuse_if_latched()

        def run() -> list[float]:
            if self.interlock.state == "firing":
                raise RigRefused("cannot home while firing")
            for axis in self.axes:  # the parameter round trips stay outside the gate
                axis.set_home_velocity(1.0)
            homing = AllOf(
                *(self.commands.gated(lambda axis=axis: axis.home(velocity_mm_s=None)) for axis in self.axes)
            )
            homing.wait(self.move_timeout_s * 4)
            return [axis.status().position_mm for axis in self.axes]

        return self.commands.submit("home", run)

    def fire(
        self,
        leg: int,
        duration_s: float = 1.0,
        pose: RobotPose | None = None,
        unless: Callable[[], bool] | None = None,
    ) -> RigStatus:
        """Fire leg ``leg`` (1 left, 2 middle, 3 right, the thesis's ``set_k``) for ``duration_s``,
        aiming at the leg in ``pose`` (a closed loop passes the pose it decided on) or, without
        one, in a fresh observation. ``unless``: the caller's stop (:meth:`CommandQueue.submit`)."""
        if leg not in LEGS:
            raise ConfigError("leg", f"must be 1 (left), 2 (middle) or 3 (right); got {leg!r}")
        if not 0 < duration_s <= self.interlock.max_on_s:
            raise ConfigError(
                "duration_s", f"must be in (0, {self.interlock.max_on_s:g}] s; got {duration_s}"
            )
        self._refuse_unless_armed()
        return self.commands.submit("fire", lambda: self._fire(leg, duration_s, pose), unless=unless)

    def calibrate_steering(
        self, columns: int = 4, rows: int = 4, flash_s: float = 0.1, model: str = "homography"
    ) -> RigStatus:
        """Calibrate the mirror from the camera (:mod:`lcn_core.rig.steering_calibration`): aim
        over a ``columns`` x ``rows`` grid of the allowed area, flash the laser for ``flash_s`` at
        each aim, find the spot, fit. The result (a ``SteeringCalibration``) is not applied: the
        caller decides. One queued command: a stop or an e-stop ends it with the laser off."""
        from lcn_core.rig.steering_calibration import (
            STEERING_MODELS,
            aim_grid,
            fit_pairs,
            seen_area,
        )

        if model not in STEERING_MODELS:
            raise ConfigError("model", f"must be 'affine' or 'homography'; got {model!r}")
        if not 0 < flash_s <= min(1.0, self.interlock.max_on_s):
            raise ConfigError(
                "flash_s", f"must be in (0, {min(1.0, self.interlock.max_on_s):g}] s; got {flash_s}"
            )
        area = self.steering.area
        self._refuse_unless_armed()
        view = self.camera_view()
        if view is None:
            raise RigRefused("cannot calibrate the mirror: this rig has no camera to see the spot")
        aims = aim_grid(seen_area(area, *view), columns, rows)

        def run():
            motors, spots = [], []
            for aim in aims:
                self._aim(self.steering.to_motor(*aim))
                motors.append(tuple(axis.status().position_mm for axis in self.axes))
                spot = None
                for _ in range(SPOT_FLASHES):
                    if (spot := self._flash_for_spot(flash_s)) is not None:
                        break
                spots.append(spot)
            self._event(
                f"mirror calibrated: the spot seen at {sum(s is not None for s in spots)} of {len(aims)} aims"
            )
            return fit_pairs(motors, spots, model, area)

        return self.commands.submit("calibrate-steering", run)

    def stop(self) -> RigStatus:
        """Queued commands cancelled, laser off and both axes stopped, now; the rig stays armed."""
        stopping = self._send_stops()  # first: never behind the gate (a laser-on may hold it)
        self.cancel_commands("stop")
        stopping += self._send_stops()  # again: a move that passed the gate just before the cancel
        self.interlock.end_fire()
        self._await_stops(stopping)
        return RigStatus.completed("stop")

    def estop(self, reason: str = "e-stop pressed") -> RigStatus:
        """Queued commands cancelled, laser off, axes stopped, disarmed; latched until ``reset()``."""
        stopping = self._send_stops()
        self.cancel_commands(f"e-stop ({reason})")
        stopping += self._send_stops()
        self.interlock.estop(reason)
        self._await_stops(stopping)
        return RigStatus.completed("estop")

    def calibrate_camera(self, origin_mm: tuple[float, float], *plate: Any, **options: Any) -> RigStatus:
        """Calibrate the camera from the dot-grid plate in its view: a hardware rig's alone (the
        twin's synthetic camera is calibrated on its own grid when it starts); the plate's
        options are :meth:`HardwareRig.calibrate_camera`'s."""
        raise RigRefused(f"the {self.kind} rig has no camera of its own to calibrate")

    def reset_robot(self, seed: int | None = None, target_mm: tuple[float, float] | None = None) -> RobotPose:
        """Put the robot back at its start pose (a new episode): the twin's alone."""
        raise RigRefused("only the simulated rig has a robot to put back")

    @property
    def stage(self) -> int:
        """The randomness stage a policy on this rig is resolved and scored for: a real robot
        has all the thesis's randomness (the twin says its own)."""
        return REAL_ROBOT_STAGE

    def begin_mission(
        self, start_mm: tuple[float, float], angle_deg: float, target_mm: tuple[float, float]
    ) -> bool:
        """Start a mission's flight: True if the rig put the robot at the mission's start. A real
        robot is where it is: False, and the flight starts from wherever the camera sees it."""
        return False

    def aim_mission(self, target_mm: tuple[float, float]) -> None:
        """The waypoint a mission's robot heads for now: a simulated dish shows it as its target
        (a real dish has nothing to show)."""

    def begin_episode(self, seed: int, target_mm: tuple[float, float] | None) -> bool:
        """Start a closed loop's episode: True if the rig put the robot at a start pose. A real
        robot is where it is (nobody can put it back), so here: False, and the loop starts from
        wherever the camera sees it."""
        return False

    # -- internals ----------------------------------------------------------------------------
    def _refuse_if_latched(self) -> None:
        if self.interlock.state in ("estopped", "fault"):
            raise RigRefused(f"the rig is {self.interlock.state} ({self.interlock.reason}); reset it first")

    def _refuse_unless_armed(self) -> None:
        self._refuse_if_latched()
        if self.interlock.state == "disarmed":
            raise RigRefused("cannot fire: the rig is disarmed (arm it first)")

    def _send_stops(self) -> list[tuple[Kdc101, threading.Event]]:
        """MOVE_STOP to both axes at once (not one axis after the other); their stopped events."""
        stopping = []
        for axis in self.axes:
            try:
                stopping.append((axis, axis.send_stop(immediate=True)))
            except RigError as error:
                self.last_error = str(error)
        return stopping

    def _await_stops(self, stopping: list[tuple[Kdc101, threading.Event]]) -> None:
        for axis, event in stopping:
            if not event.wait(axis.timeout_s):
                self.last_error = f"{axis.name}: no MOVE_STOPPED within {axis.timeout_s:g} s after MOVE_STOP"

    def _aim(self, motor: tuple[float, float]) -> float:
        """Move both axes (x without waiting, then y) and wait until both settled; returns ms."""
        for axis, position in zip(self.axes, motor, strict=True):
            axis.check_travel(position)
        started = time.perf_counter()
        moving = AllOf(
            *(
                self.commands.gated(lambda axis=axis, position=position: axis.move_to(position))
                for axis, position in zip(self.axes, motor, strict=True)
            )
        )
        moving.wait(self.move_timeout_s)
        for axis, position in zip(self.axes, motor, strict=True):
            reached = axis.status().position_mm
            if abs(reached - position) > self.settle_tolerance_mm:
                raise RigError(f"{axis.name}: settled at {reached:.4f} mm, not {position:.4f} mm")
        return (time.perf_counter() - started) * 1000

    def _fire(self, leg: int, duration_s: float, pose: RobotPose | None = None) -> FireResult:
        self._refuse_unless_armed()
        before = pose if pose is not None else self.observe()
        if before is None:
            raise RigRefused("cannot fire: no robot pose (is the camera tracking the robot?)")
        settle_ms = self._aim(self.steering.to_motor(*before.leg(leg)))
        settled_at = time.perf_counter()
        spot = self._landing_spot()
        self.commands.gated(lambda: self.interlock.begin_fire(duration_s))
        try:
            hit = self._light(spot, duration_s)
        finally:
            self.interlock.end_fire()
        after = self._pose_after()
        self._event(f"fire leg {leg} ({LEGS[leg]}): {'hit ' + hit if hit else 'missed'}")
        return FireResult(leg, hit, spot, settle_ms, before, after, settled_at)

    def _flash_for_spot(self, duration_s: float) -> tuple[float, float] | None:
        """One flash at the current aim and the spot it shows (None: no frame showed it). The
        frame without the beam is taken :attr:`frames_late_s` after the last flash closed, so that
        a late frame of that flash (its spot at the last aim) is never read as this one's; the
        laser is on for ``duration_s`` through the interlock and closed after the frame halfway
        through it, as before; then each frame that arrives until :attr:`frames_late_s` after the
        close is compared with the dark one, until one shows the spot."""
        from lcn_core.rig.steering_calibration import find_spot

        self.commands.pause(max(0.0, self._last_flash_closed + self.frames_late_s - time.monotonic()))
        view = self.camera_view()
        if view is None:
            raise RigRefused("no camera: the spot cannot be seen")
        dark, calibration = view

        def spot_in_next_frame() -> tuple[float, float] | None:
            lit = self.camera_view()
            if lit is None:
                raise RigRefused("the camera stopped giving frames")
            return find_spot(dark, lit[0], calibration)

        self.commands.gated(lambda: self.interlock.begin_fire(duration_s))
        # the beam closes at the flash's end even while the halfway frame is still being taken
        # (a slow host): the pulse is flash_s, never the watchdog's
        closer = threading.Timer(duration_s, self.interlock.end_fire)
        closer.daemon = True
        closer.start()
        try:
            self.commands.pause(duration_s / 2)
            spot = spot_in_next_frame()
        finally:
            closer.cancel()
            self.interlock.end_fire()
            self._last_flash_closed = time.monotonic()
        while spot is None and time.monotonic() < self._last_flash_closed + self.frames_late_s:
            spot = spot_in_next_frame()
        return spot

    def _landing_spot(self) -> tuple[float, float]:
        return self.steering.to_workspace(*(axis.status().position_mm for axis in self.axes))

    def _pose_after(self) -> RobotPose | None:
        """The robot after a fire (None: not seen). Never raises: the fire has happened, and a
        camera that cannot show it after is no failure of the fire (its answer must say done)."""
        try:
            return self.observe()
        except RigRefused:
            return None

    def _light(self, spot: tuple[float, float], duration_s: float) -> str | None:
        """The laser is on: wait out the pulse (the hardware robot reacts by itself)."""
        self.commands.pause(duration_s)
        return None
