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
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app.db import repository
from lcn_core.errors import ConfigError
from lcn_core.identification.fires import Fire
from lcn_core.rig.errors import RigCancelled, RigError, RigRefused, RigTimeout
from lcn_core.rig.rig import Rig
from lcn_core.rig.state import FireResult, RigState
from lcn_core.rig.status import RigStatus, Status
from lcn_core.rig.steering_calibration import SteeringCalibration
from lcn_core.vision.calibration import Calibration
from lcn_core.workspace import RobotPose

DASHBOARD_HOLDER = "dashboard"  # the browser panel's tabs and its viser scene: one operator


class LeaseConflict(RigRefused):
    """Another client controls the rig (or this one has no lease)."""


@dataclass
class Lease:
    lease_id: str
    holder: str
    expires_at: float

    def expires_in(self) -> float:
        return max(0.0, self.expires_at - time.monotonic())


HOLD_LAPSE_S = 0.5  # a held jog stops this long after its last renewal


@dataclass
class HeldJog:
    hold_id: str
    renewed_at: float
    released: bool = False
    ended_by: str | None = None  # why it ended, once it has: what a late renewal is told

    def pressed(self) -> bool:
        return not self.released and time.monotonic() - self.renewed_at < HOLD_LAPSE_S

    def why_ended(self, failed: bool) -> str:
        """Why the jog's move finished: let go, not renewed in time, stopped, or at the edge."""
        if self.released:
            return "released"
        if not self.pressed():
            return f"lapsed: not renewed within {HOLD_LAPSE_S:g} s"
        return "stopped" if failed else "at the edge of the mirror's allowed area"


class RigService:
    def __init__(
        self,
        rig: Rig,
        factory: sessionmaker[Session],
        lease_s: float = 30.0,
        command_timeout_s: float = 60.0,
    ) -> None:
        self.rig = rig
        self.factory = factory
        self.lease_s = lease_s
        self.command_timeout_s = command_timeout_s  # how long a command may wait in the queue to start
        self.lease: Lease | None = None
        self._lock = threading.RLock()
        # stop and e-stop run on threads of their own: never behind a request in the shared pool
        self.safety_pool = ThreadPoolExecutor(max_workers=2, thread_name_prefix="rig-safety")
        self._deploy_claimed = False
        self._deploy: threading.Thread | None = None
        self._deploy_run: int | None = None
        self._deploy_stop = threading.Event()
        self._deploy_lease_id: str | None = None
        self._holds: dict[str, HeldJog] = {}

    # -- the lease ----------------------------------------------------------------------------
    def acquire(self, holder: str, lease_id: str | None = None, join: bool = False) -> Lease:
        """Take the free (or expired) lease, or renew your own; another holder's is a conflict.
        ``join``: a live lease of the same holder is shared rather than refused (the dashboard's
        panel tabs and viser scene are one operator at one screen)."""
        with self._lock:
            now = time.monotonic()
            current = self._live(now)
            if join and current is not None and current.holder == holder:
                lease_id = current.lease_id
            if current is not None and current.lease_id != lease_id:
                raise LeaseConflict(
                    f"{current.holder!r} controls the rig for {current.expires_in():.0f} s more "
                    "(the lease expires when unused)"
                )
            if current is not None:
                current.expires_at = now + self.lease_s
                return current
            self.lease = Lease(secrets.token_urlsafe(16), holder, now + self.lease_s)
            self.audit(holder, "lease", {}, "granted")
            return self.lease

    def live_lease(self) -> Lease | None:
        """The lease, if it is live: within its lifetime since its last use, or held by the closed
        loop now running (a loop of any length keeps the lease it was started with)."""
        with self._lock:
            return self._live(time.monotonic())

    def _live(self, now: float) -> Lease | None:
        lease = self.lease
        if lease is None:
            return None
        if lease.lease_id == self._deploy_lease_id and (self.deploying() or self._deploy_claimed):
            lease.expires_at = max(lease.expires_at, now + self.lease_s)
        return lease if lease.expires_at > now else None

    def release(self, lease_id: str | None) -> None:
        with self._lock:
            if self.lease is not None and self.lease.lease_id == lease_id:
                self.audit(self.lease.holder, "lease", {}, "released")
                self.lease = None

    def _holder(self, lease_id: str | None) -> str:
        with self._lock:
            lease = self._live(time.monotonic())
            if lease is None:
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

    # -- commands: one method each, all through _execute (lease check and audit in one place) ---
    def arm(self, lease_id: str | None, actor: str) -> None:
        return self._execute("arm", lease_id, actor, {}, lambda rig: rig.arm())

    def goto(self, lease_id: str | None, actor: str, x_mm: float, y_mm: float) -> float:
        """Aim the spot at (x, y) mm; the settle time in ms."""
        arguments = {"x_mm": x_mm, "y_mm": y_mm}
        return self._execute("goto", lease_id, actor, arguments, lambda rig: rig.goto(x_mm, y_mm))

    def jog(self, lease_id: str | None, actor: str, dx_mm: float, dy_mm: float) -> float:
        arguments = {"dx_mm": dx_mm, "dy_mm": dy_mm}
        return self._execute("jog", lease_id, actor, arguments, lambda rig: rig.jog(dx_mm, dy_mm))

    def fire(self, lease_id: str | None, actor: str, leg: int, duration_s: float) -> FireResult:
        """The thesis's ``set_k``: aim at leg ``leg`` (1, 2, 3), settle, laser on for ``duration_s``."""
        arguments = {"leg": leg, "duration_s": duration_s}
        result = self._execute("fire", lease_id, actor, arguments, lambda rig: rig.fire(leg, duration_s))
        self.log_fire(result, duration_s, actor)
        return result

    # -- the held jog: moves while the operator presses, stops on release or a lapsed renewal ----
    def hold_jog(self, lease_id: str | None, actor: str, dx: int, dy: int, speed_mm_s: float) -> str:
        """Start a held jog (:meth:`Rig.jog_hold`); its id, to renew (at least every
        ``HOLD_LAPSE_S``) and release. A renewal that lapses (the page closed, the network gone)
        releases it: a dead man's handle, so a lost release never leaves the spot running."""
        who = self._holder(lease_id)
        hold = HeldJog(secrets.token_urlsafe(8), time.monotonic())
        arguments = {"dx": dx, "dy": dy, "speed_mm_s": speed_mm_s}
        try:
            status = self.rig.jog_hold(dx, dy, speed_mm_s, hold.pressed)
        except (RigError, ConfigError) as error:
            self.audit(who, "jog-hold", arguments, f"{type(error).__name__}: {error}"[:200])
            raise
        with self._lock:
            self._holds = {k: v for k, v in self._holds.items() if not v.released}
            self._holds[hold.hold_id] = hold
        self.audit(who, "jog-hold", arguments, "started")

        def ended(future: Any) -> None:
            hold.ended_by = hold.why_ended(future.cancelled() or future.exception() is not None)
            hold.released = True
            self.audit(who, "jog-hold", {"hold_id": hold.hold_id}, f"ended: {hold.ended_by}"[:200])

        status.future.add_done_callback(ended)
        return hold.hold_id

    def renew_jog(self, hold_id: str) -> str | None:
        """Keep a held jog going: None, or why it has ended (released, lapsed, stopped, at the
        area's edge), for the operator to be told."""
        with self._lock:
            hold = self._holds.get(hold_id)
        if hold is None:
            return "no such held jog (it ended long ago, or never was)"
        if not hold.pressed():
            return hold.ended_by or hold.why_ended(failed=False)
        hold.renewed_at = time.monotonic()
        return None

    def release_jog(self, hold_id: str) -> None:
        with self._lock:
            hold = self._holds.get(hold_id)
        if hold is not None:
            hold.released = True

    def calibrate_steering(
        self,
        lease_id: str | None,
        actor: str,
        columns: int,
        rows: int,
        flash_s: float,
        model: str,
        save_to: Path,
    ) -> SteeringCalibration:
        """Calibrate the mirror from the camera (:meth:`Rig.calibrate_steering`), save the fitted
        map to ``save_to`` and aim by it from now on; the ``SteeringCalibration``."""
        arguments = {"columns": columns, "rows": rows, "flash_s": flash_s, "model": model}
        timeout = 30.0 + columns * rows * (flash_s + 10.0)
        result = self._execute(
            "calibrate-steering",
            lease_id,
            actor,
            arguments,
            lambda rig: rig.calibrate_steering(columns, rows, flash_s, model),
            timeout=timeout,
        )
        result.steering.save(save_to)
        with self._lock:
            self.rig.steering = result.steering  # the next aim uses it
        self.audit(actor, "steering-applied", {"file": str(save_to)}, "ok")
        return result

    def calibrate_camera(
        self,
        lease_id: str | None,
        actor: str,
        origin_mm: tuple[float, float],
        pattern: tuple[int, int],
        pitch_mm: float,
        frames: int,
        save_to: Path,
    ) -> Calibration:
        """Calibrate the camera from the grid plate in its view (:meth:`HardwareRig.calibrate_camera`),
        save it to ``save_to`` and track by it from now on; the ``Calibration``."""
        arguments = {
            "origin_mm": list(origin_mm),
            "pattern": list(pattern),
            "pitch_mm": pitch_mm,
            "frames": frames,
        }
        result = self._execute(
            "calibrate-camera",
            lease_id,
            actor,
            arguments,
            lambda rig: rig.calibrate_camera(origin_mm, pattern=pattern, pitch_mm=pitch_mm, frames=frames),
            timeout=30.0 + 5.0 * frames,
        )
        result.save(save_to)
        self.audit(actor, "camera-calibration-applied", {"file": str(save_to)}, "ok")
        return result

    def log_fire(self, result: FireResult, duration_s: float, source: str, run_id: int | None = None) -> None:
        """Keep a fire in the fire log, as identification reads it (simulator units, degrees);
        a fire with no pose before or after measured nothing and is not kept."""
        if result.pose_before is None or result.pose_after is None:
            return
        to_sim = self.rig.workspace.to_sim
        fire = Fire(
            result.leg,
            *to_sim(*result.pose_before.middle),
            result.pose_before.angle_deg,
            *to_sim(*result.pose_after.middle),
            result.pose_after.angle_deg,
            on_time_s=duration_s,
        )
        with self.factory.begin() as session:
            repository.add_fires(session, [fire], source, run_id=run_id, hit=result.hit)

    def home(self, lease_id: str | None, actor: str) -> list[float]:
        return self._execute("home", lease_id, actor, {}, lambda rig: rig.home())

    def reset(self, lease_id: str | None, actor: str) -> None:
        return self._execute("reset", lease_id, actor, {}, lambda rig: rig.reset())

    def reset_robot(self, lease_id: str | None, actor: str) -> RobotPose:
        """The twin's robot back at its start pose."""
        return self._execute(
            "reset_robot",
            lease_id,
            actor,
            {},
            lambda rig: RigStatus.completed("reset_robot", rig.reset_robot()),
        )

    # making safe: no lease, never queued, and each ends a closed loop (its fire is cancelled too)
    def disarm(self, actor: str) -> None:
        return self._execute("disarm", None, actor, {}, lambda rig: rig.disarm(), makes_safe=True)

    def stop(self, actor: str) -> None:
        return self._execute("stop", None, actor, {}, lambda rig: rig.stop(), makes_safe=True)

    def estop(self, actor: str) -> None:
        return self._execute("estop", None, actor, {}, lambda rig: rig.estop(), makes_safe=True)

    def _execute(
        self,
        command: str,
        lease_id: str | None,
        actor: str,
        arguments: dict[str, Any],
        start: Callable[[Rig], RigStatus],
        makes_safe: bool = False,
        timeout: float | None = None,
    ) -> Any:
        """Check the lease (unless it makes the rig safe), start the command, wait for it, and
        audit the outcome, refusals included. A reply says what happened: a command that could
        not start within ``timeout`` is taken off the queue (it will never run) and answers
        RigTimeout; one that started is waited for to its end."""
        who = actor
        if makes_safe:
            self._deploy_stop.set()
        try:
            if not makes_safe:
                who = self._holder(lease_id)
            result = self._wait(command, start(self.rig), timeout or self.command_timeout_s)
        except (RigError, ConfigError) as error:
            self.audit(who, command, arguments, f"{type(error).__name__}: {error}"[:200])
            raise
        self.audit(who, command, arguments, "ok")
        return result

    def _wait(self, command: str, status: Status, timeout: float) -> Any:
        try:
            return status.wait(timeout)
        except RigTimeout:
            if not isinstance(status, RigStatus) or status.future.cancel():
                raise RigTimeout(
                    f"{command} did not start within {timeout:g} s (the rig was busy); "
                    "it was taken off the queue and will not happen"
                ) from None
        # it is running: its own limits (the driver's timeouts, the fire's on-time) bound it
        try:
            return status.wait(timeout + self.rig.interlock.max_on_s + 60.0)
        except RigTimeout:
            self.rig.stop()  # a command that outlived every limit is ended, whatever it was doing
            raise RigTimeout(f"{command} did not finish: the rig was stopped") from None

    def audit(self, actor: str, command: str, arguments: dict[str, Any], result: str) -> None:
        """Append to the registry's audit log (append-only)."""
        with self.factory.begin() as session:
            repository.append_audit(session, actor, command, arguments, result)

    # -- the closed loop (app/jobs/deploy.py): at most one holds the rig ------------------------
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
            self._deploy_lease_id = lease_id  # kept live while the loop runs (_live)
            # this launch's own stop event, from the claim on: a stop, e-stop or disarm while the
            # controller resolves (seconds for the oracle) sets it, and start_deploy then refuses
            self._deploy_stop = threading.Event()
            return holder

    def release_deploy(self) -> None:
        with self._lock:
            self._deploy_claimed = False

    def start_deploy(
        self, run_id: int, holder: str, job: Callable[[threading.Event], None], arguments: dict[str, Any]
    ) -> None:
        """Run the claimed closed loop ``job`` on a thread of this server, with the stop event
        that every stop, e-stop and disarm sets; RigCancelled if one came since the claim."""
        with self._lock:
            if self._deploy_stop.is_set():
                self.audit(holder, "deploy", {"run_id": run_id, **arguments}, "cancelled before it started")
                raise RigCancelled("the closed-loop launch was cancelled by a stop, e-stop or disarm")
            self._deploy_run = run_id
            self.audit(holder, "deploy", {"run_id": run_id, **arguments}, "started")
            self._deploy = threading.Thread(
                target=job, args=(self._deploy_stop,), name=f"deploy-{run_id}", daemon=True
            )
            self._deploy.start()
            self._deploy_claimed = False

    def deploy_ended(self, run_id: int, episodes: int) -> None:
        """The loop's end: its lease gets a fresh lifetime, for the operator to decide what next,
        and the Rig page says the rig's state (a loop never disarms: the operator does)."""
        with self._lock:
            if self.lease is not None and self.lease.lease_id == self._deploy_lease_id:
                self.lease.expires_at = time.monotonic() + self.lease_s
            self._deploy_lease_id = None
        state = self.rig.interlock.state
        advice = ": disarm it, or start another run" if state == "armed" else ""
        self.rig.note(f"closed-loop run {run_id} ended after {episodes} episodes; the rig is {state}{advice}")

    def cancel_deploy(self, run_id: int) -> bool:
        if self._deploy_run == run_id and self.deploying():
            self._deploy_stop.set()
            return True
        return False

    @property
    def stage(self) -> int:
        """The randomness stage a policy on this rig is resolved and scored for (``Rig.stage``)."""
        return self.rig.stage

    def state(self) -> RigState:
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
