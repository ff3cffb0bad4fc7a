"""The viser page's controls: the rig (legs, jog pad, arm, e-stop, click to aim), a curriculum
launcher, training curves, replay of recorded episodes, and an adaptive run's estimate of its
robot (``estimates_view.py``).

Callbacks run on viser's thread pool, several at a time: rig commands go through the
:class:`~app.rig_service.RigService` (its lease, its audit log, its one command thread), registry
reads open their own sessions. A refused or failed command becomes a red notification in the
page and the status line, never a silent no-op.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable
from typing import Any

import numpy as np
import viser
import viser.uplot
from pydantic import ValidationError
from sqlalchemy.orm import Session, sessionmaker

from app.db import repository
from app.jobs import deploy
from app.jobs.specs import DeploySpec, TrainSpec
from app.rig_service import DASHBOARD_HOLDER, RigService
from app.viz.estimates_view import EstimateView
from app.viz.geometry import ray_hits_floor
from app.viz.markdown import plain
from app.viz.mission_view import MissionView
from app.viz.scene import WorkspaceScene
from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigError, RigRefused
from lcn_core.rl.config import PRESETS
from lcn_core.rl.curriculum import CURRICULA, resolve_curriculum
from lcn_core.sim.motion import MotionModel, thesis_model
from lcn_core.sim.params import LEG_NAMES, LEGS_BY_K, Action

log = logging.getLogger("lcn.viz")
ACTOR = "viser scene"
PRESET_CURRICULUM = "(the preset's)"
NO_RUN = "(none)"
JOG = {"←": (-1.0, 0.0), "↑": (0.0, 1.0), "↓": (0.0, -1.0), "→": (1.0, 0.0)}
CURVE_POINTS = 2000
AVERAGE_OF = 5  # the thesis's Figure 27 averages the last 5 episodes


def validation_text(error: ValidationError) -> str:
    return "; ".join(f"{'.'.join(map(str, e['loc'])) or 'body'}: {e['msg']}" for e in error.errors())


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    values = np.nan_to_num(values.astype(np.float64))
    sums = np.cumsum(values)
    out = sums.copy()
    out[window:] = sums[window:] - sums[:-window]
    return out / np.minimum(np.arange(1, len(values) + 1), window)


class ControlPanel:
    def __init__(
        self,
        server: viser.ViserServer,
        scene: WorkspaceScene,
        factory: sessionmaker[Session],
        rig: Callable[[], RigService | None],
        submit_training: Callable[..., int],
    ) -> None:
        self.server, self.scene, self.factory = server, scene, factory
        self.rig, self.submit_training = rig, submit_training
        self.lease_id: str | None = None
        self.last_message = "ready"
        self._replay: dict[str, Any] | None = None
        self._replay_lock = threading.Lock()
        self._runs_seen: tuple = ()
        self._curves_shown: tuple[int, int] | None = None
        gui = server.gui
        gui.configure_theme(control_width="large", show_share_button=False)
        gui.main_panel.dock_right()
        self.status = gui.add_markdown("**Rig:** connecting…")
        tabs = gui.add_tab_group()
        with tabs.add_tab("Rig", viser.Icon.TARGET):
            self._rig_controls(gui)
        with tabs.add_tab("Train", viser.Icon.CHART_LINE):
            self._train_controls(gui)
        with tabs.add_tab("Replay", viser.Icon.PLAYER_PLAY):
            self._replay_controls(gui)
        with tabs.add_tab("Robot", viser.Icon.CHART_DOTS):  # a robot that changes: its estimate
            self.estimates = EstimateView(gui, factory)
        with tabs.add_tab("Mission", viser.Icon.ROUTE):  # draw, plan and fly a mission
            self.missions = MissionView(gui, server, scene.frame, self._rig_model, self.fly_mission)
        server.scene.on_click()(self._on_scene_click)

    # -- the rig ------------------------------------------------------------------------------
    def _rig_controls(self, gui: Any) -> None:
        self.estop = gui.add_button(
            "E-STOP", color="red", icon=viser.Icon.ALERT_OCTAGON, hint="Space on the panel"
        )
        self.estop.on_click(lambda event: self.making_safe(event, "estop", RigService.estop))
        with gui.add_folder("Interlock"):
            gui.add_button("Arm", color="orange").on_click(
                lambda event: self.command(event, "arm", RigService.arm)
            )
            gui.add_button("Disarm").on_click(
                lambda event: self.making_safe(event, "disarm", RigService.disarm)
            )
            gui.add_button("Reset e-stop").on_click(
                lambda event: self.command(event, "reset", RigService.reset)
            )
        with gui.add_folder("Legs (set_k)"):
            self.on_time = gui.add_number("On-time (s)", initial_value=0.5, min=0.05, max=10.0, step=0.05)
            for k, name in LEGS_BY_K.items():
                button = gui.add_button(f"Fire {name}", color="green", hint=f"Leg {k} (key {k} on the panel)")
                button.on_click(
                    lambda event, k=k: self.command(
                        event, "fire", RigService.fire, leg=k, duration_s=float(self.on_time.value)
                    )
                )
        with gui.add_folder("Laser"):
            self.jog_step = gui.add_number("Jog step (mm)", initial_value=1.0, min=0.01, max=10.0, step=0.01)
            self.jog = gui.add_button_group("Jog", tuple(JOG))
            self.jog.on_click(self._on_jog)
            self.click_aims = gui.add_checkbox("Click aims the laser", initial_value=True)
            gui.add_button("Home axes").on_click(lambda event: self.command(event, "home", RigService.home))
            gui.add_button("Put robot back").on_click(self._on_reset_robot)

    def command(self, event: Any, name: str, act: Callable[..., Any], **arguments: Any) -> bool:
        """A controlling rig command (``act``, a RigService method) as the dashboard operator,
        taking or sharing the dashboard's lease; say what happened either way."""
        service = self.rig()
        client = getattr(event, "client", None)
        if service is None:
            return self._fail(client, name, "no rig is connected")
        try:
            self.lease_id = service.acquire(DASHBOARD_HOLDER, self.lease_id, join=True).lease_id
            result = act(service, self.lease_id, ACTOR, **arguments)
        except (RigRefused, RigError, ConfigError) as error:
            return self._fail(client, name, str(error))
        detail = ""
        if name == "fire":
            detail = f": hit {result.hit}" if result.hit else ": missed (nothing moved)"
        self.last_message = f"{name} ok{detail}"
        return True

    def making_safe(self, event: Any, name: str, act: Callable[[RigService, str], None]) -> bool:
        """Disarm or e-stop: no lease, never refused for want of one."""
        service = self.rig()
        client = getattr(event, "client", None)
        if service is None:
            return self._fail(client, name, "no rig is connected")
        try:
            act(service, ACTOR)
        except RigError as error:
            return self._fail(client, name, str(error))
        self.last_message = f"{name} ok"
        return True

    def _fail(self, client: Any, name: str, message: str) -> bool:
        self.last_message = f"{name} refused: {message}"
        log.info("viser %s", self.last_message)
        if client is not None:
            client.add_notification(f"{name} refused", message, color="red", auto_close_seconds=8.0)
        return False

    def _on_jog(self, event: Any) -> None:
        dx, dy = JOG[event.target.value]
        step = float(self.jog_step.value)
        self.command(event, "jog", RigService.jog, dx_mm=dx * step, dy_mm=dy * step)

    def _on_reset_robot(self, event: Any) -> None:
        if self.command(event, "reset_robot", RigService.reset_robot):
            self.scene.clear_trail()

    def _on_scene_click(self, event: Any) -> None:
        hit = ray_hits_floor(event.ray_origin, event.ray_direction)
        if hit is not None and self.missions.wants_clicks:  # the Mission tab's drawing comes first
            self.missions.click(*hit)
            return
        if not self.click_aims.value:
            return
        if hit is not None:
            x_mm, y_mm = self.scene.frame.to_mm(*hit)
            self.command(event, "goto", RigService.goto, x_mm=round(x_mm, 3), y_mm=round(y_mm, 3))

    def _rig_model(self) -> MotionModel:
        """The robot a mission is planned for: the rig's stage's (the twin's truth stays hidden)."""
        service = self.rig()
        return thesis_model(service.stage if service is not None else 4)

    def fly_mission(self, mission: dict[str, Any]) -> str:
        """The Mission tab's mission, flown once on the rig as a deploy run (the pose planner
        its controller), sharing the dashboard's lease; says what happened."""
        service = self.rig()
        if service is None:
            return "Not flown: no rig is connected"
        on_time = float(self.on_time.value)
        try:
            spec = DeploySpec.model_validate(
                {
                    "mission": mission,
                    "baseline": "oracle",
                    "policy": "oracle",
                    "episodes": 1,
                    "fire_duration_s": on_time,
                }
            )
            self.lease_id = service.acquire(DASHBOARD_HOLDER, self.lease_id, join=True).lease_id
            run_id = deploy.launch(service, self.factory, spec, self.lease_id, tags=["viser", "mission"])
        except ValidationError as error:
            return f"Not flown: {validation_text(error)}"
        except (RigRefused, RigError, ConfigError) as error:
            return f"Not flown: {error}"
        self.last_message = f"mission flying: deploy run {run_id}"
        return f"Flying: deploy run {run_id} (the Replay tab shows it once it ends)"

    # -- training -----------------------------------------------------------------------------
    def _train_controls(self, gui: Any) -> None:
        with gui.add_folder("Launch a curriculum"):
            self.preset = gui.add_dropdown("Preset", tuple(PRESETS), initial_value="fast")
            self.curriculum = gui.add_dropdown("Curriculum", (PRESET_CURRICULUM, *CURRICULA))
            self.episodes = gui.add_number(
                "Episodes per stage", initial_value=0, min=0, max=1_000_000, step=1
            )
            self.overrides = gui.add_text("Stage overrides (JSON)", initial_value="")
            self.seed = gui.add_number("Seed", initial_value=0, min=0, max=2**31 - 1, step=1)
            gui.add_button("Launch", color="blue", icon=viser.Icon.ROCKET).on_click(self._on_launch)
            self.launch_result = gui.add_markdown("Episodes per stage 0: the curriculum's own budgets.")
        self.curves_run = gui.add_dropdown("Curves of run", (NO_RUN,))
        self.curves_run.on_update(lambda _: self.refresh_curves())
        self.curves = gui.add_uplot(
            data=(np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)),
            series=(
                viser.uplot.Series(label="episode"),
                viser.uplot.Series(label="reward", stroke="rgba(90,120,200,0.6)", width=1),
                viser.uplot.Series(label=f"average of last {AVERAGE_OF}", stroke="#d04020", width=2),
                viser.uplot.Series(label="Q0", stroke="#20a040", width=2),
            ),
            title="Training (thesis Figure 27)",
            scales={"x": {"time": False}},
            aspect=1.4,
        )

    def launch_request(self) -> dict[str, Any]:
        body: dict[str, Any] = {"preset": self.preset.value, "seed": int(self.seed.value)}
        if self.curriculum.value != PRESET_CURRICULUM:
            body["curriculum"] = self.curriculum.value
        overrides: dict[str, Any] = {}
        if int(self.episodes.value) > 0:
            count = len(resolve_curriculum(body.get("curriculum") or body["preset"]).stages)
            overrides = {str(i): {"episodes": int(self.episodes.value)} for i in range(count)}
        if self.overrides.value.strip():
            try:
                extra = json.loads(self.overrides.value)
            except ValueError as error:
                raise ConfigError(
                    "stage overrides", f'must be JSON like {{"0": {{"episodes": 50}}}}: {error}'
                ) from None
            if not isinstance(extra, dict):
                raise ConfigError("stage overrides", 'must be a JSON object like {"0": {"episodes": 50}}')
            for key, value in extra.items():
                overrides[key] = {**overrides.get(key, {}), **value} if isinstance(value, dict) else value
        if overrides:
            body["stage_overrides"] = overrides
        return body

    def _on_launch(self, event: Any) -> None:
        try:
            spec = TrainSpec.model_validate(self.launch_request())
            run_id = self.submit_training(spec, name=None, tags=["viser"])
        except ValidationError as error:
            self.launch_result.content = f"**Not launched:** {plain(validation_text(error))}"
            return
        except ConfigError as error:
            self.launch_result.content = f"**Not launched:** {plain(error)}"
            return
        self.launch_result.content = f"Queued run **{run_id}**; its curves follow below."
        self.refresh_lists(force=True)
        label = next((o for o in self.curves_run.options if self._run_id(o) == run_id), None)
        if label is not None:
            self.curves_run.value = label

    def refresh_curves(self) -> None:
        run_id = self._run_id(self.curves_run.value)
        if run_id is None:
            return
        with self.factory.begin() as session:
            last = repository.last_episode(session, run_id)
            total = 0 if last is None else last.index + 1
            if (run_id, total) == self._curves_shown:
                return  # nothing new since the last refresh
            self._curves_shown = (run_id, total)
            if total > CURVE_POINTS:
                bucket = -(-total // CURVE_POINTS)
                rows = repository.episode_buckets(session, run_id, 0, total, bucket)
            else:
                rows = repository.episode_rows(session, run_id, 0, total)
        if not rows:
            self.curves.data = (np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1))
            return
        index = np.array([r["index"] for r in rows], dtype=np.float64)
        reward = np.array([np.nan if r["episode_return"] is None else r["episode_return"] for r in rows])
        q0 = np.array([np.nan if r["q0"] is None else r["q0"] for r in rows])
        self.curves.data = (index, reward, running_mean(reward, AVERAGE_OF), q0)

    # -- replay -------------------------------------------------------------------------------
    def _replay_controls(self, gui: Any) -> None:
        self.replay_run = gui.add_dropdown("Replay run", (NO_RUN,))
        self.replay_index = gui.add_number("Episode", initial_value=0, min=0, max=49, step=1)
        self.replay_step = gui.add_slider("Step", min=0, max=1, step=1, initial_value=0)
        self.replay_play = gui.add_checkbox("Play", initial_value=False)
        self.replay_info = gui.add_markdown("Pick an evaluation or deploy run.")
        self.replay_run.on_update(lambda _: self.load_replay())
        self.replay_index.on_update(lambda _: self.load_replay())
        self.replay_step.on_update(lambda _: self.show_step())

    def load_replay(self) -> None:
        run_id = self._run_id(self.replay_run.value)
        trajectory = None
        if run_id is not None:
            index = int(self.replay_index.value)
            with self.factory.begin() as session:
                trajectory = repository.trajectory_replay(session, run_id, index)
            if trajectory is None:
                self.replay_info.content = f"**No episode:** run {run_id} recorded no episode {index}"
            else:
                trajectory["run_id"] = run_id
        with self._replay_lock:
            self._replay = trajectory
        self.scene.show_replay(None)
        if trajectory is None:
            return
        steps = len(trajectory["poses"])
        self.replay_step.max = max(1, steps - 1)
        if self.replay_step.value == 0:
            self.show_step()
        else:
            self.replay_step.value = 0  # its callback shows step 0

    def show_step(self) -> None:
        with self._replay_lock:
            trajectory = self._replay
        if trajectory is None:
            return
        step = int(self.replay_step.value)
        self.scene.show_replay(trajectory, step)
        pose = trajectory["poses"][min(step, len(trajectory["poses"]) - 1)]
        action = pose.get("action")
        leg = "-" if action is None else LEG_NAMES[Action(action)]
        self.replay_info.content = (
            f"Run {trajectory['run_id']}, episode {trajectory['index']} ({plain(trajectory['outcome'])}): "
            f"step {step} of {len(trajectory['poses']) - 1}, leg {leg}, reward {pose['reward']:.2f}"
        )

    def advance_play(self) -> None:
        """Called by the scene's clock: one step per tick while Play is ticked."""
        if not self.replay_play.value or self._replay is None:
            return
        last = len(self._replay["poses"]) - 1
        if self.replay_step.value >= last:
            self.replay_play.value = False
        else:
            self.replay_step.value = int(self.replay_step.value) + 1

    # -- lists and status ---------------------------------------------------------------------
    @staticmethod
    def _run_label(run_id: int, kind: str, name: str) -> str:
        return f"{run_id} {kind}: {name[:40]}"

    @staticmethod
    def _run_id(label: str) -> int | None:
        head = label.split(" ", 1)[0]
        return int(head) if head.isdigit() else None

    def refresh_lists(self, force: bool = False) -> None:
        """Keep the run pickers current (cheap queries; changed lists only are sent)."""
        with self.factory.begin() as session:
            train = repository.list_runs(session, limit=30, kind="train")
            replays = repository.runs_with_trajectories(session, limit=30)
            train_labels = tuple(self._run_label(r.id, r.kind, r.name) for r in train)
            replay_labels = tuple(self._run_label(r.id, r.kind, r.name) for r, _ in replays)
        seen = (train_labels, replay_labels)
        if seen == self._runs_seen and not force:
            return
        self._runs_seen = seen
        self._set_options(self.curves_run, train_labels)
        self._set_options(self.replay_run, replay_labels)

    @staticmethod
    def _set_options(dropdown: Any, labels: tuple[str, ...]) -> None:
        current = dropdown.value
        by_id = {label.split(" ", 1)[0]: label for label in labels}
        dropdown.options = (NO_RUN, *labels)
        kept = by_id.get(current.split(" ", 1)[0])
        if kept is not None and kept != dropdown.value:
            dropdown.value = kept

    def show_status(self, state: Any, lease: Any) -> None:
        pose = state.pose
        where = (
            "robot not seen"
            if pose is None
            else f"robot at ({pose.middle[0]:.2f}, {pose.middle[1]:.2f}) mm, {pose.angle_deg:.0f}°"
        )
        spot = (
            "spot unknown"
            if state.spot_mm is None
            else f"spot ({state.spot_mm[0]:.2f}, {state.spot_mm[1]:.2f})"
        )
        holder = "" if lease is None or lease.expires_in() <= 0 else f" · lease: {plain(lease.holder)}"
        reason = f" ({plain(state.reason)})" if state.reason else ""
        text = (
            f"**Rig:** {state.kind} · **{state.interlock.upper()}**{reason}{holder}  \n"
            f"{where} · {spot} · fires {state.fires}  \nlast: {plain(self.last_message)}"
        )
        if text != self.status.content:
            self.status.content = text

    def tick(self, now: float, last_lists: float) -> float:
        """The periodic work of the clock thread; returns when the lists were last refreshed."""
        if now - last_lists > 3.0:
            self.refresh_lists()
            if self._run_id(self.curves_run.value) is not None:
                self.refresh_curves()
            self.estimates.refresh_runs()
            self.estimates.refresh()
            return now
        return last_lists
