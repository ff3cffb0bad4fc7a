"""The one owner of the rig in the server: commands, the controller lease, the audit log.

Only the client holding the lease (``POST /api/rig/lease``; it expires ``rig_lease_s`` after its
last use) may arm, aim, fire, home or reset. Anyone may read the state, disarm, stop or e-stop:
making the rig safe never waits for permission. Every command, refused ones included, is appended
to the registry's audit log with its arguments and outcome.
"""

from __future__ import annotations

import secrets
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings
from app.db import repository
from lcn_core.errors import ConfigError
from lcn_core.rig.apt.kdc101 import RigError
from lcn_core.rig.laser import RigRefused

NEEDS_LEASE = {"arm", "goto", "jog", "fire", "home", "reset", "reset_robot"}
DASHBOARD_HOLDER = "dashboard"  # the browser panel's tabs and its viser scene: one operator
MAKE_SAFE = {"disarm", "stop", "estop"}  # no lease, never queued, and they end a closed-loop run
COMMANDS = NEEDS_LEASE | MAKE_SAFE
HARDWARE_STAGE = 4  # a real robot has all the thesis's randomness


class LeaseConflict(RigRefused):
    """Another client controls the rig (or this one has no lease)."""


@dataclass
class Lease:
    lease_id: str
    holder: str
    expires_at: float

    def expires_in(self) -> float:
        return max(0.0, self.expires_at - time.monotonic())


def open_laser(settings: Settings) -> Any:
    """The beam gate the settings name (``LCN_LASER``, ``LCN_LASER_PORT``)."""
    kind = settings.laser or ("simulated" if settings.rig == "simulated" else None)
    if kind is None:
        raise ConfigError("laser", "a hardware rig needs LCN_LASER=sc10 or line (and LCN_LASER_PORT)")
    if kind == "simulated":
        if settings.rig != "simulated":
            raise ConfigError("laser", "the simulated laser belongs to the simulated rig; use sc10 or line")
        from lcn_core.rig.laser import SimulatedLaser

        return SimulatedLaser()
    if not settings.laser_port:
        raise ConfigError("laser_port", f"LCN_LASER={kind} needs LCN_LASER_PORT (a serial port or URL)")
    if kind == "sc10":
        from lcn_core.rig.shutter.sc10 import Sc10Shutter

        shutter = Sc10Shutter(settings.laser_port)
        shutter.identify()  # a wrong port fails here, before the rig starts
        return shutter
    from lcn_core.rig.shutter.line_laser import SerialLaser

    return SerialLaser(settings.laser_port)


def open_rig(settings: Settings) -> Any:
    """The rig the settings name, connected; None for ``rig = "none"``."""
    if settings.rig == "none":
        return None
    laser = open_laser(settings)
    if settings.rig == "simulated":
        from lcn_core.rig.rig import SimulatedRig

        urls = (
            (settings.rig_x_port, settings.rig_y_port)
            if settings.rig_x_port and settings.rig_y_port
            else None
        )
        camera = None
        if settings.rig_camera:
            from lcn_core.vision.synthetic import SyntheticCamera

            camera = SyntheticCamera(noise_sigma=4.0)
        return SimulatedRig(
            stage=settings.rig_stage,
            axis_urls=urls,
            max_on_s=settings.rig_max_on_s,
            camera=camera,
            time_scale=settings.rig_time_scale,
            laser=laser,
        )
    from lcn_core.rig.rig import HardwareRig

    if not (settings.rig_x_port and settings.rig_y_port):
        raise ConfigError("rig", "a hardware rig needs LCN_RIG_X_PORT and LCN_RIG_Y_PORT")
    return HardwareRig(
        settings.rig_x_port,
        settings.rig_y_port,
        laser,
        pose_source=hardware_pose_source(settings),
        max_on_s=settings.rig_max_on_s,
    )


def hardware_pose_source(settings: Settings) -> Any:
    """Where a hardware rig sees the robot: our tracker on a camera, or the thesis's vision link."""
    if settings.rig_pose == "none":
        return lambda: None
    if settings.rig_pose == "link":
        from lcn_core.rig.vision_link import VisionLinkController

        return VisionLinkController(port=settings.vision_port).pose_source()
    from lcn_core.vision.calibration import Calibration
    from lcn_core.vision.sources import OpenCVSource
    from lcn_core.vision.tracking import Tracker, tracked_pose_source

    if settings.calibration_file is None:
        raise ConfigError(
            "calibration_file", "a camera pose source needs LCN_CALIBRATION_FILE (lcn vision calibrate)"
        )
    camera = int(settings.camera) if settings.camera.isdigit() else settings.camera
    return tracked_pose_source(OpenCVSource(camera), Tracker(Calibration.load(settings.calibration_file)))


class RigService:
    def __init__(self, rig: Any, factory: sessionmaker[Session], lease_s: float = 30.0) -> None:
        self.rig = rig
        self.factory = factory
        self.lease_s = lease_s
        self.lease: Lease | None = None
        self._lock = threading.RLock()
        # stop and e-stop run on threads of their own: never behind a request in the shared pool
        self.safety_pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="rig-safety")
        self._deploy_claimed = False
        self._deploy: threading.Thread | None = None
        self._deploy_run: int | None = None
        self._deploy_stop = threading.Event()

    # -- the lease ----------------------------------------------------------------------------
    def acquire(self, holder: str, lease_id: str | None = None, join: bool = False) -> Lease:
        """Take the free (or expired) lease, or renew your own; another holder's is a conflict.
        ``join``: a live lease of the same holder is shared rather than refused (the dashboard's
        panel tabs and viser scene are one operator at one screen)."""
        with self._lock:
            now = time.monotonic()
            current = self.lease
            if join and current is not None and current.expires_at > now and current.holder == holder:
                lease_id = current.lease_id
            if current is not None and current.expires_at > now and current.lease_id != lease_id:
                raise LeaseConflict(
                    f"{current.holder!r} controls the rig for {current.expires_in():.0f} s more "
                    "(the lease expires when unused)"
                )
            if current is not None and current.lease_id == lease_id and current.expires_at > now:
                current.expires_at = now + self.lease_s
                return current
            self.lease = Lease(secrets.token_urlsafe(16), holder, now + self.lease_s)
            self._audit(holder, "lease", {}, "granted")
            return self.lease

    def release(self, lease_id: str | None) -> None:
        with self._lock:
            if self.lease is not None and self.lease.lease_id == lease_id:
                self._audit(self.lease.holder, "lease", {}, "released")
                self.lease = None

    def _holder(self, lease_id: str | None) -> str:
        with self._lock:
            lease = self.lease
            if lease is None or lease.expires_at <= time.monotonic():
                raise LeaseConflict("take the rig lease first: POST /api/rig/lease")
            if lease.lease_id != lease_id:
                raise LeaseConflict(
                    f"{lease.holder!r} controls the rig; send your X-Rig-Lease or wait for it"
                )
            if self.deploying():
                raise LeaseConflict(
                    f"deploy run {self._deploy_run} is using the rig (cancel it to take over)"
                )
            lease.expires_at = time.monotonic() + self.lease_s
            return lease.holder

    # -- commands -----------------------------------------------------------------------------
    def run(
        self, command: str, lease_id: str | None, actor: str, timeout: float = 60.0, **arguments: Any
    ) -> Any:
        """Run ``command`` and wait for it; every outcome is audited."""
        if command not in COMMANDS:
            raise ConfigError("command", f"must be one of {sorted(COMMANDS)}; got {command!r}")
        who = actor
        if command in MAKE_SAFE:
            self._deploy_stop.set()  # a closed loop ends with the stop (its fire is cancelled too)
        try:
            if command in NEEDS_LEASE:
                who = self._holder(lease_id)
            result = self._dispatch(command, arguments).wait(timeout)
        except (RigError, ConfigError) as error:
            self._audit(who, command, arguments, f"{type(error).__name__}: {error}"[:200])
            raise
        self._audit(who, command, arguments, "ok")
        return result

    def _dispatch(self, command: str, arguments: dict[str, Any]) -> Any:
        rig = self.rig
        if command == "reset_robot":
            if not hasattr(rig, "reset_robot"):
                raise RigRefused("only the simulated rig has a robot to put back")
            from lcn_core.rig.rig import completed_status

            return completed_status("reset_robot", rig.reset_robot())
        if command == "fire":
            return rig.fire(arguments["leg"], arguments["duration_s"])
        if command == "goto":
            return rig.goto(arguments["x_mm"], arguments["y_mm"])
        if command == "jog":
            return rig.jog(arguments["dx_mm"], arguments["dy_mm"])
        return getattr(rig, command)()

    def _audit(self, actor: str, command: str, arguments: dict[str, Any], result: str) -> None:
        with self.factory.begin() as session:
            repository.append_audit(session, actor, command, arguments, result)

    # -- closed-loop runs ("deploy" jobs) ------------------------------------------------------
    def deploying(self) -> bool:
        return self._deploy is not None and self._deploy.is_alive()

    def claim_deploy(self, lease_id: str | None) -> str:
        """Reserve the rig for one closed-loop run, atomically: the lease holder's name, or a
        refusal naming the run that has it. The rig must already be armed: arming is the
        operator's act, never a closed loop's. :meth:`start_deploy` or :meth:`release_deploy`
        must follow."""
        with self._lock:
            if self.deploying():
                raise RigRefused(f"closed-loop run {self._deploy_run} is running (cancel it first)")
            if self._deploy_claimed:
                raise RigRefused("another closed-loop run is starting")
            holder = self._holder(lease_id)
            state = self.rig.interlock.state
            if state != "armed":
                raise RigRefused(f"a closed-loop run needs an armed rig; it is {state} (arm it first)")
            self._deploy_claimed = True
            return holder

    def release_deploy(self) -> None:
        with self._lock:
            self._deploy_claimed = False

    def start_deploy(self, run_id: int, job: dict[str, Any], policy: Any, holder: str) -> None:
        """Run ``job`` (episodes of the closed loop) on the rig, in a thread of this server: the
        rig service owns the hardware, so deploy runs never go to a worker process."""
        with self._lock:
            self._deploy_stop = threading.Event()
            self._deploy_run = run_id
            self._audit(holder, "deploy", {"run_id": run_id, **job}, "started")
            self._deploy = threading.Thread(
                target=self._deploy_loop,
                args=(run_id, job, policy, holder),
                name=f"deploy-{run_id}",
                daemon=True,
            )
            self._deploy.start()
            self._deploy_claimed = False

    def cancel_deploy(self, run_id: int) -> bool:
        if self._deploy_run == run_id and self._deploy is not None and self._deploy.is_alive():
            self._deploy_stop.set()
            return True
        return False

    def _deploy_loop(self, run_id: int, job: dict[str, Any], policy: Any, holder: str) -> None:
        from lcn_core.rig.closed_loop import ClosedLoop
        from lcn_core.rl.evaluation import EvalResult, wilson_interval
        from lcn_core.sim.config import make_config

        rig, stop = self.rig, self._deploy_stop
        transform = rig.workspace
        stage = self.stage
        loop = ClosedLoop(
            rig,
            policy,
            transform=transform,
            config=make_config(stage=stage),
            fire_duration_s=job["fire_duration_s"],
            frame_period_s=job["frame_period_s"],
            should_stop=stop.is_set,
        )
        outcomes = []
        try:
            with self.factory.begin() as session:
                repository.mark_running(session, run_id, f"rig-service:{threading.get_ident()}")
            targets = job["targets"] or []
            for episode in range(job["episodes"]):
                if stop.is_set():
                    break
                target = tuple(targets[episode % len(targets)]) if targets else None
                if hasattr(rig, "reset_robot"):
                    rig.reset_robot(job["seed"] + episode, target_mm=target)
                pose = rig.observe()
                target = target or (pose.target if pose is not None else None)
                if target is None:
                    raise RigRefused("no target: give targets, or show a target marker to the camera")
                outcome = loop.run_episode(target, job["max_steps"])
                outcomes.append(outcome)
                with self.factory.begin() as session:
                    if outcome.records:
                        repository.add_trajectory(
                            session,
                            outcome.rows(),
                            transform.to_sim(*target),
                            stage,
                            job["max_steps"],
                            run_id=run_id,
                        )
                    for record in outcome.records:
                        if record.action is not None:
                            fired = {"episode": episode, "step": record.step, "leg": record.action + 1}
                            repository.append_audit(session, holder, "fire", fired, f"deploy run {run_id}")
                    repository.heartbeat(session, run_id)
                if outcome.outcome == "fault":
                    raise RigError(outcome.detail)
                if outcome.outcome == "stopped":
                    stop.set()
                    break
            successes = sum(o.success for o in outcomes)
            if outcomes:
                low, high = wilson_interval(successes, len(outcomes))
                steps = [o.steps for o in outcomes if o.success]
                result = EvalResult(
                    job["max_steps"],
                    len(outcomes),
                    successes / len(outcomes),
                    low,
                    high,
                    sum(steps) / len(steps) if steps else float("nan"),
                    0.0,
                    sum(o.outcome == "boundary" for o in outcomes) / len(outcomes),
                    sum(o.outcome == "step limit" for o in outcomes) / len(outcomes),
                )
                with self.factory.begin() as session:
                    repository.add_evaluation(
                        session, result, job["policy"], {"rig": rig.kind}, run_id, job["policy_id"]
                    )
            status = "cancelled" if stop.is_set() else "succeeded"
            with self.factory.begin() as session:
                repository.finish_run(session, run_id, status, exit_code=0)
        except Exception as error:  # the run records why; the laser is already off (ClosedLoop)
            rig.stop()
            with self.factory.begin() as session:
                repository.finish_run(session, run_id, "failed", error=f"{type(error).__name__}: {error}")
        finally:
            self._audit(holder, "deploy", {"run_id": run_id}, f"ended after {len(outcomes)} episodes")

    @property
    def stage(self) -> int:
        """The randomness stage a policy on this rig is resolved and scored for: the twin's own,
        and for a real robot the thesis's full randomness (4)."""
        env = getattr(self.rig, "env", None)
        return env.config.stage if env is not None else HARDWARE_STAGE

    def state(self) -> Any:
        return self.rig.state()

    def make_safe(self, reason: str) -> None:
        """Laser off, axes stopped, closed loop ended, queue cancelled: the first thing a
        shutdown does (an e-stop that latches, so nothing fires again until a reset)."""
        self._deploy_stop.set()
        self.rig.estop(reason)

    def close(self) -> None:
        self.make_safe("the server is stopping")
        if self._deploy is not None:
            self._deploy.join(timeout=5)
        self.rig.close()
        self.safety_pool.shutdown(wait=False)
