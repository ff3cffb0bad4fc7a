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
from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings
from app.db import repository
from app.db.engine import session_scope
from lcn_core.errors import ConfigError
from lcn_core.rig.apt.kdc101 import RigError
from lcn_core.rig.laser import RigRefused

NEEDS_LEASE = {"arm", "goto", "jog", "fire", "home", "reset", "reset_robot"}
COMMANDS = NEEDS_LEASE | {"disarm", "stop", "estop"}


class LeaseConflict(RigRefused):
    """Another client controls the rig (or this one has no lease)."""


@dataclass
class Lease:
    lease_id: str
    holder: str
    expires_at: float

    def expires_in(self) -> float:
        return max(0.0, self.expires_at - time.monotonic())


def open_rig(settings: Settings) -> Any:
    """The rig the settings name, connected; None for ``rig = "none"``."""
    if settings.rig == "none":
        return None
    if settings.rig == "simulated":
        from lcn_core.rig.rig import SimulatedRig

        urls = (
            (settings.rig_x_port, settings.rig_y_port)
            if settings.rig_x_port and settings.rig_y_port
            else None
        )
        return SimulatedRig(stage=settings.rig_stage, axis_urls=urls, max_on_s=settings.rig_max_on_s)
    from lcn_core.rig.laser import SerialLaser
    from lcn_core.rig.rig import HardwareRig

    if not (settings.rig_x_port and settings.rig_y_port and settings.laser_port):
        raise ConfigError("rig", "a hardware rig needs LCN_RIG_X_PORT, LCN_RIG_Y_PORT and LCN_LASER_PORT")
    laser = SerialLaser(settings.laser_port)
    return HardwareRig(
        settings.rig_x_port,
        settings.rig_y_port,
        laser,
        pose_source=lambda: None,
        max_on_s=settings.rig_max_on_s,
    )


class RigService:
    def __init__(self, rig: Any, factory: sessionmaker[Session], lease_s: float = 30.0) -> None:
        self.rig = rig
        self.factory = factory
        self.lease_s = lease_s
        self.lease: Lease | None = None
        self._lock = threading.Lock()

    # -- the lease ----------------------------------------------------------------------------
    def acquire(self, holder: str, lease_id: str | None = None) -> Lease:
        """Take the free (or expired) lease, or renew your own; another holder's is a conflict."""
        with self._lock:
            now = time.monotonic()
            current = self.lease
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
        with session_scope(self.factory) as session:
            repository.append_audit(session, actor, command, arguments, result)

    def state(self) -> Any:
        return self.rig.state()

    def close(self) -> None:
        self.rig.close()
