"""The viser scene: the workspace from above, the robot, its target, the laser spot, the trail,
the camera frame and a replay ghost.

Everything lives on ``server.scene`` (shared by every browser tab, replayed to late joiners). The
robot and the replay ghost are parent frames, so a move is one small position/orientation
message; the trail is one line-segment node whose points are replaced as it grows.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
import viser

from app.viz.geometry import SCENE_PER_MM, SceneFrame, body_mesh, leg_offsets, path_segments, yaw
from lcn_core.sim.params import LEG_NAMES

TRAIL_POINTS = 400
TRAIL_STEP_MM = 0.05  # a smaller move is not a new trail point
JUMP_MM = 5.0  # a bigger one is a reset (new episode): the trail starts again
CAMERA_PX_PER_MM = 8.0

ROBOT_COLOUR = (245, 150, 30)
GHOST_COLOUR = (150, 150, 160)
LEG_COLOURS = ((40, 110, 230), (30, 170, 80), (220, 50, 50))  # left, middle, right
TARGET_COLOUR = (20, 170, 60)
WORKSPACE_COLOUR = (30, 90, 200)
SPOT_IDLE, SPOT_FIRING = (240, 70, 70), (255, 0, 0)


@dataclass
class SceneState:
    """What the scene shows now (``GET /api/viz/scene`` returns it: tests and operators read it)."""

    robot_mm: tuple[float, float] | None = None
    robot_angle_deg: float | None = None
    target_mm: tuple[float, float] | None = None
    spot_mm: tuple[float, float] | None = None
    firing: bool = False
    trail_points: int = 0
    pose_updates: int = 0
    camera_frames: int = 0
    replay: dict[str, Any] | None = None
    legs_mm: list[tuple[float, float]] = field(default_factory=list)


def top_down_view(frame: np.ndarray, calibration: Any, scene_frame: SceneFrame) -> tuple[np.ndarray, float]:
    """The camera frame warped through its calibration onto the workspace around the circle
    (RGB, CAMERA_PX_PER_MM), and the half-width in mm it covers. Output pixel (u, v) shows
    workspace mm (cx - half + u / s, cy - half + v / s): viser draws an image's first row at the
    plane's -y edge, so rows run up in workspace y."""
    cx, cy = scene_frame.centre_mm
    half = scene_frame.radius_mm * 1.3
    size = int(2 * half * CAMERA_PX_PER_MM)
    scale = CAMERA_PX_PER_MM
    mm_from_out = np.array([[1 / scale, 0, cx - half], [0, 1 / scale, cy - half], [0, 0, 1]])
    warp = np.linalg.inv(np.asarray(calibration.homography)) @ mm_from_out
    top_down = cv2.warpPerspective(
        frame, warp, (size, size), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderValue=255
    )
    if top_down.ndim == 2:
        top_down = cv2.cvtColor(top_down, cv2.COLOR_GRAY2RGB)
    return top_down, half


class WorkspaceScene:
    """The drawing half of the dashboard scene; :mod:`app.viz.panel` holds the controls."""

    def __init__(self, server: viser.ViserServer, frame: SceneFrame) -> None:
        self.server, self.frame = server, frame
        self.state = SceneState()
        self._lock = threading.Lock()
        self._trail: list[tuple[float, float, float]] = []
        scene = server.scene
        scene.set_up_direction("+z")
        radius = frame.radius_mm * SCENE_PER_MM
        server.initial_camera.position = (0.0, -0.001, radius * 2.0)
        server.initial_camera.look_at = (0.0, 0.0, 0.0)
        scene.add_grid(
            "/grid",
            width=24.0,
            height=24.0,
            plane="xy",
            cell_size=0.5,
            section_size=2.5,
            position=(0, 0, -0.01),
        )
        scene.add_line_segments(
            "/reach", frame.area_segments(), colors=(170, 170, 170), thickness=1.5, thickness_units="screen"
        )
        scene.add_line_segments(
            "/workspace",
            frame.workspace_segments(),
            colors=WORKSPACE_COLOUR,
            thickness=3.0,
            thickness_units="screen",
        )
        self.target = scene.add_icosphere("/target", radius=0.06, color=TARGET_COLOUR, visible=False)
        scene.add_label("/target/label", "target", position=(0.0, 0.12, 0.0), font_screen_scale=0.8)
        self.robot = scene.add_frame("/robot", show_axes=False, visible=False)
        vertices, faces = body_mesh()
        scene.add_mesh_simple("/robot/body", vertices, faces, color=ROBOT_COLOUR, side="double")
        for name, offset, colour in zip(LEG_NAMES.values(), leg_offsets(), LEG_COLOURS, strict=True):
            scene.add_icosphere(f"/robot/leg_{name}", radius=0.025, color=colour, position=offset)
        self.spot = scene.add_icosphere("/laser", radius=0.05, color=SPOT_IDLE, visible=False)
        self.trail = scene.add_line_segments(
            "/trail",
            path_segments(np.zeros((1, 3))),
            colors=(200, 40, 200),
            thickness=2.0,
            thickness_units="screen",
        )
        self.ghost = scene.add_frame("/replay/robot", show_axes=False, visible=False)
        scene.add_mesh_simple(
            "/replay/robot/body", vertices, faces, color=GHOST_COLOUR, opacity=0.8, side="double"
        )
        self.replay_path = scene.add_line_segments(
            "/replay/path",
            path_segments(np.zeros((1, 3))),
            colors=GHOST_COLOUR,
            thickness=2.0,
            thickness_units="screen",
            visible=False,
        )
        self.replay_target = scene.add_icosphere(
            "/replay/target", radius=0.05, color=(120, 200, 140), visible=False
        )
        self.camera_plane: Any = None

    # -- the live rig -------------------------------------------------------------------------
    def show_rig(self, pose: Any, spot_mm: tuple[float, float] | None, firing: bool) -> None:
        """Follow the rig's state (a :class:`~lcn_core.rig.state.RigState`'s pose and spot)."""
        with self._lock, self.server.atomic():
            state = self.state
            if pose is not None:
                middle = (float(pose.middle[0]), float(pose.middle[1]))
                if state.robot_mm != middle or state.robot_angle_deg != pose.angle_deg:
                    self.robot.position = self.frame.to_scene(*middle)
                    self.robot.wxyz = yaw(pose.angle_deg)
                    self.robot.visible = True
                    self._extend_trail(middle)
                    state.robot_mm, state.robot_angle_deg = middle, float(pose.angle_deg)
                    state.legs_mm = [tuple(map(float, pose.leg(k))) for k in (1, 2, 3)]
                    state.pose_updates += 1
                target = None if pose.target is None else (float(pose.target[0]), float(pose.target[1]))
                if target != state.target_mm:
                    if target is not None:
                        self.target.position = self.frame.to_scene(*target)
                    self.target.visible = target is not None
                    state.target_mm = target
            if spot_mm is not None:
                spot = (float(spot_mm[0]), float(spot_mm[1]))
                if spot != state.spot_mm or firing != state.firing:
                    x, y, _ = self.frame.to_scene(*spot)
                    self.spot.position = (x, y, 0.01)
                    self.spot.color = SPOT_FIRING if firing else SPOT_IDLE
                    self.spot.radius = 0.1 if firing else 0.05
                    self.spot.visible = True
                    state.spot_mm, state.firing = spot, firing

    def _extend_trail(self, middle: tuple[float, float]) -> None:
        last = self.state.robot_mm
        if last is not None:
            moved = float(np.hypot(middle[0] - last[0], middle[1] - last[1]))
            if moved > JUMP_MM:
                self._trail.clear()
            elif moved < TRAIL_STEP_MM and self._trail:
                return
        self._trail.append(self.frame.to_scene(*middle))
        del self._trail[:-TRAIL_POINTS]
        self.trail.points = path_segments(np.asarray(self._trail))
        self.state.trail_points = len(self._trail)

    def clear_trail(self) -> None:
        with self._lock:
            self._trail.clear()
            self.trail.points = path_segments(np.zeros((1, 3)))
            self.state.trail_points = 0

    def show_camera(self, frame: np.ndarray, calibration: Any) -> None:
        """The camera frame, warped through its calibration onto the workspace plane (so it
        lines up with the drawn circle and robot), as a background image under everything."""
        top_down, half = top_down_view(frame, calibration, self.frame)
        extent = 2 * half * SCENE_PER_MM
        with self._lock:
            if self.camera_plane is None:
                self.camera_plane = self.server.scene.add_image(
                    "/camera",
                    top_down,
                    extent,
                    extent,
                    format="jpeg",
                    jpeg_quality=70,
                    position=(0, 0, -0.005),
                )
            else:
                self.camera_plane.image = top_down
            self.state.camera_frames += 1

    # -- replay -------------------------------------------------------------------------------
    def show_replay(self, trajectory: dict[str, Any] | None, step: int = 0) -> None:
        """A recorded episode (an API trajectory body): its path in grey, the ghost at ``step``."""
        with self._lock, self.server.atomic():
            if trajectory is None or not trajectory["poses"]:
                self.ghost.visible = self.replay_path.visible = self.replay_target.visible = False
                self.state.replay = None
                return
            poses = trajectory["poses"]
            step = max(0, min(step, len(poses) - 1))
            key = (trajectory.get("run_id"), trajectory.get("index"))
            current = self.state.replay or {}
            if (current.get("run_id"), current.get("index")) != key:
                points = np.array([self.frame.sim_to_scene(p["x"], p["y"]) for p in poses])
                self.replay_path.points = path_segments(points)
                self.replay_target.position = self.frame.sim_to_scene(*trajectory["target"])
            pose = poses[step]
            self.ghost.position = self.frame.sim_to_scene(pose["x"], pose["y"])
            self.ghost.wxyz = yaw(pose["a"])
            self.ghost.visible = self.replay_path.visible = self.replay_target.visible = True
            self.state.replay = {
                "run_id": key[0],
                "index": key[1],
                "step": step,
                "steps": len(poses),
                "x": pose["x"],
                "y": pose["y"],
                "a": pose["a"],
                "action": pose.get("action"),
                "outcome": trajectory.get("outcome"),
            }

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            state = self.state
            return {
                "robot_mm": state.robot_mm,
                "robot_angle_deg": state.robot_angle_deg,
                "legs_mm": list(state.legs_mm),
                "target_mm": state.target_mm,
                "spot_mm": state.spot_mm,
                "firing": state.firing,
                "trail_points": state.trail_points,
                "pose_updates": state.pose_updates,
                "camera_frames": state.camera_frames,
                "replay": dict(state.replay) if state.replay else None,
            }
