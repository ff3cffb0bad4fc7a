"""The ``Rig`` interface: state, observe, fire leg k, goto, jog, home, stop, e-stop.

Every action returns a :class:`RigStatus` to wait on with a timeout (Bluesky/ophyd style); the
actions run one at a time, in order, on the rig's own worker thread. ``stop()`` and ``estop()``
do not queue: they act at once from the caller's thread, whatever is running.

A fire aims the mirror at the leg's position (through the steering model), waits for both axes
to settle, then opens the laser for the duration under the interlock's watchdog. Any hardware
error during a command puts the rig in the ``fault`` state with the laser off.

:class:`SimulatedRig` is the digital twin: the swimmer simulator, two emulated KDC101s driven
through the real driver, and the steering model. The swimmer reacts to where the spot actually
lands (computed from the actuators' real positions through the twin's *true* steering, which may
differ from the controller's calibration): on a leg it fires that leg; anywhere else nothing.
:class:`HardwareRig` is two real KDC101s, a laser source and a pose source (the camera tracker).
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import CancelledError, Future, ThreadPoolExecutor
from concurrent.futures import TimeoutError as FutureTimeout
from dataclasses import dataclass, field
from typing import Any

from lcn_core.errors import ConfigError
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model, register_emulator
from lcn_core.rig.apt.kdc101 import Kdc101, RigError, RigTimeout
from lcn_core.rig.laser import Interlock, RigCancelled, RigRefused, SimulatedLaser
from lcn_core.rig.steering import Area, LinearSteering
from lcn_core.sim.params import LEG_NAMES, LEGS_BY_K, from_thesis_k
from lcn_core.workspace import RobotPose, WorkspaceTransform

LEGS = LEGS_BY_K  # the thesis's k (1, 2, 3) -> the leg it fires


@dataclass(frozen=True)
class FireResult:
    leg: int
    hit: str | None  # the leg the spot actually landed on (None: a miss)
    spot_mm: tuple[float, float]
    settle_ms: float
    pose_before: RobotPose | None
    pose_after: RobotPose | None
    settled_at: float = 0.0  # time.perf_counter() when the mirror had settled


@dataclass(frozen=True)
class RigState:
    kind: str
    interlock: str
    reason: str | None
    spot_mm: tuple[float, float] | None
    motor_mm: tuple[float, float] | None
    homed: bool
    pose: RobotPose | None
    fires: int
    watchdog_trips: int
    last_error: str | None
    events: list[str] = field(default_factory=list)
    commands: int = 0  # running or queued

    @property
    def armed(self) -> bool:
        return self.interlock in ("armed", "firing")


class RigStatus:
    """A command in progress; ``wait(timeout)`` gives its result or raises its error (a command
    that a stop, e-stop or disarm cancelled raises :class:`RigCancelled` naming which)."""

    def __init__(self, name: str, future: Future, cancelled_by: Callable[[], str] | None = None) -> None:
        self.name, self.future = name, future
        self._cancelled_by = cancelled_by or (lambda: "a stop")

    @property
    def done(self) -> bool:
        return self.future.done()

    def wait(self, timeout: float | None = 30.0) -> Any:
        try:
            return self.future.result(timeout)
        except CancelledError:
            raise RigCancelled(f"{self.name} was cancelled by {self._cancelled_by()}") from None
        except FutureTimeout:
            raise RigTimeout(f"{self.name} did not finish within {timeout:g} s") from None


def completed_status(name: str, value: Any = None) -> RigStatus:
    future: Future = Future()
    future.set_result(value)
    return RigStatus(name, future)


class Rig:
    kind = "rig"

    def __init__(
        self,
        axes: tuple[Kdc101, Kdc101],
        steering: Any,
        laser: Any,
        max_on_s: float = 10.0,
        settle_tolerance_mm: float = 0.002,
        move_timeout_s: float = 30.0,
        workspace: WorkspaceTransform | None = None,
    ) -> None:
        self.workspace = workspace or WorkspaceTransform()  # mm <-> simulator units, for all who ask
        self.axes = axes
        self.steering = steering
        self.settle_tolerance_mm = settle_tolerance_mm
        self.move_timeout_s = move_timeout_s
        self.events: list[str] = []
        self.interlock = Interlock(laser, max_on_s=max_on_s, on_event=self._event)
        self.last_error: str | None = None
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix=f"{self.kind}-commands")
        # Cancellation: stop, e-stop and disarm bump the generation under the gate; a command runs
        # only while the generation it was queued in is current, and every motor move or laser on
        # passes the gate, so nothing starts after a stop has returned.
        self._gate = threading.Lock()
        self._generation = 0
        self._cancel_reasons: dict[int, str] = {}
        self._pending: set[Future] = set()
        self._running_generation = -1
        self._aborted = threading.Event()  # set while the running command is being cancelled

    # -- bookkeeping --------------------------------------------------------------------------
    def _event(self, text: str) -> None:
        self.events.append(f"{time.strftime('%H:%M:%S')} {text}")
        del self.events[:-50]

    def _submit(self, name: str, action: Callable[[], Any]) -> RigStatus:
        with self._gate:
            generation = self._generation

        def cancelled_by() -> str:
            return self._cancel_reasons.get(generation + 1, "a stop")

        def run() -> Any:
            with self._gate:
                if generation != self._generation:
                    raise RigCancelled(f"{name} was cancelled by {cancelled_by()}")
                self._running_generation = generation
                self._aborted.clear()
            try:
                return action()
            except (RigRefused, ConfigError):
                raise
            except RigError as error:
                if generation != self._generation:  # the stop that cancelled it ended the move early
                    raise RigCancelled(f"{name} was cancelled by {cancelled_by()}") from None
                self.last_error = str(error)  # hardware trouble: the laser goes off, the rig shows why
                self.interlock.fault(str(error))
                raise
            finally:
                self._running_generation = -1

        future = self._executor.submit(run)
        with self._gate:
            self._pending.add(future)
        future.add_done_callback(self._forget)
        return RigStatus(name, future, cancelled_by)

    def _forget(self, future: Future) -> None:
        with self._gate:
            self._pending.discard(future)

    def cancel_commands(self, reason: str) -> int:
        """Cancel every queued command and abort the running one; returns how many were queued.
        After this returns, no command of before moves an axis or turns the laser on."""
        with self._gate:
            self._generation += 1
            self._cancel_reasons[self._generation] = reason
            self._cancel_reasons.pop(self._generation - 20, None)
            self._aborted.set()
            pending = list(self._pending)
        return sum(future.cancel() for future in pending)

    def _gated(self, act: Callable[[], Any]) -> Any:
        """Run ``act`` (a move, a home, laser on) only if the running command was not cancelled;
        held under the gate so that a cancel cannot slip in between the check and the act."""
        with self._gate:
            if self._running_generation != self._generation:
                raise RigCancelled(f"cancelled by {self._cancel_reasons.get(self._generation, 'a stop')}")
            return act()

    def _pause(self, seconds: float) -> None:
        """Sleep that a cancel cuts short (it then raises RigCancelled)."""
        if self._aborted.wait(seconds):
            raise RigCancelled(f"cancelled by {self._cancel_reasons.get(self._generation, 'a stop')}")

    def close(self) -> None:
        self.estop("rig closed")
        self._executor.shutdown(wait=True, cancel_futures=True)
        for axis in self.axes:
            axis.close()
        close_laser = getattr(self.interlock.laser, "close", None)
        if close_laser is not None:
            close_laser()

    # -- state --------------------------------------------------------------------------------
    def observe(self) -> RobotPose | None:
        raise NotImplementedError

    def known_pose(self) -> RobotPose | None:
        """The pose to show in :meth:`state` without asking the camera or the link again
        (a state read must stay cheap: the dashboard polls it)."""
        return getattr(self, "last_pose", None)

    def state(self) -> RigState:
        """From the last known axis statuses: no device traffic, safe to call often."""
        statuses = [axis.last_status for axis in self.axes]
        motor = spot = None
        homed = False
        if all(s is not None for s in statuses):
            motor = tuple(axis.scale.mm(s.position) for axis, s in zip(self.axes, statuses, strict=True))
            spot = self.steering.to_workspace(*motor)
            homed = all(s.bits & 0x400 for s in statuses)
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
            commands=len(self._pending),
        )

    # -- commands -----------------------------------------------------------------------------
    def arm(self) -> RigStatus:
        return self._submit("arm", self.interlock.arm)

    def disarm(self) -> RigStatus:
        """Laser off and disarmed now; every queued command is cancelled (never waits behind one)."""
        self.cancel_commands("disarm")
        self.interlock.disarm()
        return completed_status("disarm")

    def reset(self) -> RigStatus:
        """Clear a latched e-stop or fault (the rig comes back disarmed)."""
        self.last_error = None
        return self._submit("reset", self.interlock.reset)

    def goto(self, x_mm: float, y_mm: float) -> RigStatus:
        self._refuse_if_latched()
        motor = self.steering.to_motor(x_mm, y_mm)  # bad targets are refused before queueing
        return self._submit("goto", lambda: self._aim(motor))

    def jog(self, dx_mm: float, dy_mm: float) -> RigStatus:
        self._refuse_if_latched()

        def run() -> Any:
            here = self.state().spot_mm or self.steering.to_workspace(
                *(a.status().position_mm for a in self.axes)
            )
            return self._aim(self.steering.to_motor(here[0] + dx_mm, here[1] + dy_mm))

        return self._submit("jog", run)

    def home(self) -> RigStatus:
        self._refuse_if_latched()

        def run() -> Any:
            if self.interlock.state == "firing":
                raise RigRefused("cannot home while firing")
            for axis in self.axes:  # the parameter round trips stay outside the gate
                axis.set_home_velocity(1.0)
            motions = [self._gated(lambda axis=axis: axis.home(velocity_mm_s=None)) for axis in self.axes]
            for motion in motions:
                motion.wait(self.move_timeout_s * 4)
            return [axis.status().position_mm for axis in self.axes]

        return self._submit("home", run)

    def fire(self, leg: int, duration_s: float = 1.0, pose: RobotPose | None = None) -> RigStatus:
        """Fire leg ``leg`` (1 left, 2 middle, 3 right, the thesis's ``set_k``) for ``duration_s``,
        aiming at the leg in ``pose`` (a closed loop passes the pose it decided on) or, without
        one, in a fresh observation."""
        if leg not in LEGS:
            raise ConfigError("leg", f"must be 1 (left), 2 (middle) or 3 (right); got {leg!r}")
        if not 0 < duration_s <= self.interlock.max_on_s:
            raise ConfigError(
                "duration_s", f"must be in (0, {self.interlock.max_on_s:g}] s; got {duration_s}"
            )
        self._refuse_unless_armed()
        return self._submit("fire", lambda: self._fire(leg, duration_s, pose))

    def stop(self) -> RigStatus:
        """Queued commands cancelled, laser off and both axes stopped, now; the rig stays armed."""
        stopping = self._send_stops()  # first: never behind the gate (a laser-on may hold it)
        self.cancel_commands("stop")
        stopping += self._send_stops()  # again: a move that passed the gate just before the cancel
        self.interlock.end_fire()
        self._await_stops(stopping)
        return completed_status("stop")

    def estop(self, reason: str = "e-stop pressed") -> RigStatus:
        """Queued commands cancelled, laser off, axes stopped, disarmed; latched until ``reset()``."""
        stopping = self._send_stops()
        self.cancel_commands(f"e-stop ({reason})")
        stopping += self._send_stops()
        self.interlock.estop(reason)
        self._await_stops(stopping)
        return completed_status("estop")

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
        motions = [
            self._gated(lambda axis=axis, position=position: axis.move_to(position))
            for axis, position in zip(self.axes, motor, strict=True)
        ]
        for motion in motions:
            motion.wait(self.move_timeout_s)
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
        self._gated(lambda: self.interlock.begin_fire(duration_s))
        try:
            hit = self._light(spot, duration_s)
        finally:
            self.interlock.end_fire()
        after = self._pose_after()
        self._event(f"fire leg {leg} ({LEGS[leg]}): {'hit ' + hit if hit else 'missed'}")
        return FireResult(leg, hit, spot, settle_ms, before, after, settled_at)

    def _landing_spot(self) -> tuple[float, float]:
        return self.steering.to_workspace(*(axis.status().position_mm for axis in self.axes))

    def _pose_after(self) -> RobotPose | None:
        return self.observe()

    def _light(self, spot: tuple[float, float], duration_s: float) -> str | None:
        """The laser is on: wait out the pulse (the hardware robot reacts by itself)."""
        self._pause(duration_s)
        return None


_twin_ids = itertools.count(1)


class SimulatedRig(Rig):
    """The digital twin (see the module docstring)."""

    kind = "simulated"

    def __init__(
        self,
        stage: int = 1,
        seed: int = 0,
        target: Any = None,
        steering: Any = None,
        true_steering: Any = None,
        workspace: WorkspaceTransform | None = None,
        hit_radius_mm: float = 0.5,
        axis_urls: tuple[str, str] | None = None,
        max_on_s: float = 10.0,
        camera: Any = None,
        time_scale: float = 1.0,
        laser: Any = None,
    ) -> None:
        """``laser``: the beam gate (default a :class:`SimulatedLaser`; the twin can drive an
        emulated SC10 too). ``camera`` (a :class:`~lcn_core.vision.synthetic.SyntheticCamera`):
        the pose comes from its frames through the real tracking pipeline instead of the simulator's state.
        ``time_scale`` > 1 runs the emulated actuators that much faster than real time (for
        long closed-loop tests; the motion profiles stay the same)."""
        from lcn_core.sim.env import SwimmerEnv

        self.hit_radius_mm = hit_radius_mm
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
        axes = tuple(
            Kdc101(url, name=name).connect() for url, name in zip(axis_urls, ("x", "y"), strict=True)
        )
        for axis in axes:
            axis.enable()
        super().__init__(axes, steering, laser or SimulatedLaser(), max_on_s=max_on_s, workspace=workspace)
        self.env = SwimmerEnv(stage=stage, target=target)
        self.seed = seed
        self.env.reset(seed=seed)
        self.outcome: str | None = None
        self._lock_env = threading.Lock()
        from lcn_core.vision.synthetic import RobotShape

        self.shape = camera.shape if camera is not None else RobotShape()  # where the legs are, in mm
        self.camera, self.tracker, self.last_track = camera, None, None
        if camera is not None:
            from lcn_core.vision.calibration import calibrate
            from lcn_core.vision.tracking import Tracker

            grid, dots = camera.render_grid()
            self.tracker = Tracker(calibrate([grid], origin_mm=tuple(dots[-6])), shape=camera.shape)

    def observe(self) -> RobotPose | None:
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

    def camera_view(self) -> tuple[Any, Any] | None:
        """A frame of the robot now and the calibration that maps it to mm (None: no camera)."""
        if self.camera is None:
            return None
        truth = self.true_pose()
        return self.camera.render((*truth.middle, truth.angle_deg), truth.target), self.tracker.calibration

    def true_pose(self) -> RobotPose:
        with self._lock_env:
            x, y, a = self.env.pose
            target = self.env.target
        left, middle, right = self.shape.legs(*self.workspace.to_mm(x, y), a)
        return RobotPose(
            left=tuple(map(float, left)),
            middle=tuple(map(float, middle)),
            right=tuple(map(float, right)),
            angle_deg=a,
            target=None if target is None else self.workspace.to_mm(*target),
            timestamp=time.time(),
        )

    def _pose_after(self) -> RobotPose:
        return self.true_pose()  # for the report only: no need to film it

    def _landing_spot(self) -> tuple[float, float]:
        return self.true_steering.to_workspace(*(axis.status().position_mm for axis in self.axes))

    def _light(self, spot: tuple[float, float], duration_s: float) -> str | None:
        pose = self.true_pose()  # physics acts on the real robot, not on what the camera saw
        distances = {k: math.dist(spot, pose.leg(k)) for k in LEGS}
        k = min(distances, key=distances.get)
        self._pause(duration_s)  # a stop cuts the pulse short: the robot does not move
        if distances[k] > self.hit_radius_mm:
            return None
        with self._lock_env:
            if self.outcome is None:
                _, _, terminated, _, info = self.env.step(int(from_thesis_k(k)))
                if terminated:
                    self.outcome = info["termination"]
                    self._event(f"robot: {self.outcome}")
        return LEG_NAMES[from_thesis_k(k)]

    def reset_robot(self, seed: int | None = None, target_mm: tuple[float, float] | None = None) -> RobotPose:
        """Put the simulated robot back at its start pose (a new episode), optionally with a
        given target instead of the stage's schedule."""
        options = None
        if target_mm is not None:
            options = {"target": self.workspace.to_sim(*target_mm)}
        with self._lock_env:
            self.env.reset(seed=self.seed if seed is None else seed, options=options)
            self.outcome = None
        return self.true_pose()


class HardwareRig(Rig):
    """Two real KDC101s, a laser source and a pose source."""

    kind = "hardware"

    def __init__(
        self,
        x_port: str,
        y_port: str,
        laser: Any,
        pose_source: Callable[[], RobotPose | None],
        steering: Any = None,
        area: Area | None = None,
        **options: Any,
    ) -> None:
        axes = (Kdc101(x_port, name="x").connect(), Kdc101(y_port, name="y").connect())
        for axis in axes:
            axis.enable()
        steering = steering or (LinearSteering(area=area) if area else LinearSteering())
        super().__init__(axes, steering, laser, **options)
        self.pose_source = pose_source

    def observe(self) -> RobotPose | None:
        self.last_pose = self.pose_source()
        return self.last_pose
