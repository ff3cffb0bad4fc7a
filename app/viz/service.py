"""The viser server of the dashboard: started and stopped by the FastAPI lifespan, bound to
127.0.0.1 only and refusing everything without the relay's per-start secret
(:mod:`app.viz.guarded_server`; browsers reach it through the authenticated proxy in
:mod:`app.api.viz_relay`), and one clock thread that keeps it current.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Any

from sqlalchemy.orm import Session, sessionmaker

from app.rig_service import RigService
from app.viz.geometry import SceneFrame
from app.viz.guarded_server import start_guarded_viser
from app.viz.panel import ControlPanel
from app.viz.scene import WorkspaceScene
from lcn_core.workspace import WorkspaceTransform

log = logging.getLogger("lcn.viz")
TICK_S = 0.1  # rig state -> scene; the state read is cheap (no device traffic)
PLAY_EVERY = 3  # replay advances every third tick
CAMERA_EVERY_S = 1.0


def scene_frame(service: RigService | None) -> SceneFrame:
    return SceneFrame(service.rig.workspace if service is not None else WorkspaceTransform())


class DashboardViz:
    def __init__(
        self,
        factory: sessionmaker[Session],
        rig: Callable[[], RigService | None],
        submit_training: Callable[..., int],
    ) -> None:
        self.server, self.relay_secret = start_guarded_viser("lcn-lab")
        self.rig = rig
        self.scene = WorkspaceScene(self.server, scene_frame(rig()))
        self.panel = ControlPanel(self.server, self.scene, factory, rig, submit_training)
        self.ticks = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="viser-clock", daemon=True)

    @property
    def port(self) -> int:
        return self.server.get_port()

    def start(self) -> DashboardViz:
        self.panel.refresh_lists(force=True)
        self.follow_rig()  # the first answer already shows the rig
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self.server.stop()

    def _run(self) -> None:
        last_lists = last_camera = time.monotonic()
        while not self._stop.wait(TICK_S):
            try:
                now = time.monotonic()
                self.follow_rig()
                if self.ticks % PLAY_EVERY == 0:
                    self.panel.advance_play()
                if now - last_camera > CAMERA_EVERY_S:
                    last_camera = now
                    self.follow_camera()
                last_lists = self.panel.tick(now, last_lists)
                self.ticks += 1
            except Exception:  # the scene is a view: a bad tick is logged, the next one tries again
                log.exception("viser scene update failed")
                time.sleep(1.0)

    def follow_rig(self) -> None:
        service = self.rig()
        if service is None:
            return
        state = service.state()
        self.scene.show_rig(state.pose, state.spot_mm, state.interlock == "firing")
        self.panel.show_status(state, service.live_lease())

    def follow_camera(self) -> None:
        service = self.rig()
        frame = service.rig.camera_view() if service is not None else None
        if frame is not None and self.server.get_clients():
            self.scene.show_camera(*frame)

    def state(self) -> dict[str, Any]:
        return {
            "port": self.port,
            "clients": len(self.server.get_clients()),
            "ticks": self.ticks,
            "status": self.panel.status.content,
            "last_message": self.panel.last_message,
            **self.scene.snapshot(),
            "mission": self.panel.missions.state(),
        }
