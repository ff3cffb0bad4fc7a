"""One emulated laboratory: the world, its devices on their transports, and their lines.

:class:`Lab` builds the world (:class:`~lcn_core.rig.world.World`, the twin's physics), the two
KDC101 + Z812 emulators and the SC10 emulator as TCP servers (the real bytes), the beam watcher
that turns the shutter's openings into fires through the hidden true mirror, and the HTTP face
(camera and operator). ``lcn lab`` runs one in its own process; :meth:`Lab.settings` are the
``LCN_*`` values that point ``lcn serve`` at it (docs/lab.md).
"""

from __future__ import annotations

from lcn_core.lab.beam import BeamOnDish
from lcn_core.lab.faults import LabFaults
from lcn_core.lab.http import LabHttpServer
from lcn_core.lab.view import LabCamera
from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import Frame, MsgId
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.apt.emulator_transports import Kdc101TcpServer
from lcn_core.rig.shutter.emulator import LineTcpServer
from lcn_core.rig.shutter.sc10_model import Sc10Model
from lcn_core.rig.steering import Steering
from lcn_core.rig.world import World
from lcn_core.sim.motion import MotionModel
from lcn_core.sim.schedule import MotionSchedule

MOVES = {
    MsgId.MOT_MOVE_ABSOLUTE,
    MsgId.MOT_MOVE_RELATIVE,
    MsgId.MOT_MOVE_JOG,
    MsgId.MOT_MOVE_VELOCITY,
    MsgId.MOT_MOVE_HOME,
}
SERIALS = (27000001, 27000002)  # the x and y cubes' serial numbers
DEFAULT_PORT_BASE = 4100  # x cube 4101, y cube 4102, SC10 4103, camera and operator 4180


class LabCube(Kdc101Model):
    """A KDC101 that keeps its own log of every command that moved it: when it arrived (its
    clock, ``time.monotonic``) and what it was, for checks made from the devices' side."""

    def __init__(self, config: Kdc101Config) -> None:
        super().__init__(config)
        self.moves: list[tuple[float, str]] = []

    def handle(self, frame: Frame) -> list[Frame]:
        if frame.msg_id in MOVES and not (self.silent or self.disconnected):
            self.moves.append((self.clock(), codec.NAMES.get(frame.msg_id, hex(frame.msg_id))))
        return super().handle(frame)


class Lab:
    def __init__(
        self,
        stage: int = 4,
        seed: int = 0,
        truth: MotionModel | MotionSchedule | None = None,
        mirror: Steering | None = None,
        host: str = "127.0.0.1",
        port_base: int = DEFAULT_PORT_BASE,
    ) -> None:
        """``port_base`` 0: every device on a free port the system picks (tests, several labs)."""
        from lcn_core.lab.mirror import thesis_with_error

        self.mirror = mirror or thesis_with_error()
        self.world = World(stage=stage, seed=seed, truth=truth)
        # the cubes start where the true mirror puts the spot on the dish's centre
        centre = self.mirror.to_motor(*self.world.dish_mm()[0])
        self.axes = tuple(
            LabCube(Kdc101Config(serial=serial, start_mm=start))
            for serial, start in zip(SERIALS, centre, strict=True)
        )
        self.shutter = Sc10Model()
        self.beam = BeamOnDish(self.world, self.shutter, self.axes, self.mirror)
        self.camera = LabCamera(self.world, self.beam)
        self.faults = LabFaults(self.axes, self.shutter, self.camera)

        def port(offset: int) -> int:
            return 0 if port_base == 0 else port_base + offset

        self.servers = {
            "x": Kdc101TcpServer(self.axes[0], host, port(1)),
            "y": Kdc101TcpServer(self.axes[1], host, port(2)),
            "sc10": LineTcpServer(self.shutter, host, port(3)),
        }
        self.http = LabHttpServer(self.camera, self.faults, self.state, host, port(80))

    def start(self) -> Lab:
        for server in self.servers.values():
            server.start()
        self.beam.start()
        self.http.start()
        return self

    def close(self) -> None:
        self.http.close()
        self.beam.close()
        for server in self.servers.values():
            server.close()

    def __enter__(self) -> Lab:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def camera_url(self) -> str:
        return f"{self.http.url}/camera.mjpg"

    def settings(self) -> dict[str, str]:
        """The ``LCN_*`` settings for ``lcn serve`` on this lab's hardware path."""
        return {
            "LCN_RIG": "hardware",
            "LCN_RIG_X_PORT": self.servers["x"].url,
            "LCN_RIG_Y_PORT": self.servers["y"].url,
            "LCN_LASER": "sc10",
            "LCN_LASER_PORT": self.servers["sc10"].url,
            "LCN_CAMERA": self.camera_url,
        }

    def lines(self) -> list[str]:
        """A line per device, for the operator."""
        return [
            f"KDC101 x (serial {SERIALS[0]}, Z812) at {self.servers['x'].url}",
            f"KDC101 y (serial {SERIALS[1]}, Z812) at {self.servers['y'].url}",
            f"SC10 shutter controller at {self.servers['sc10'].url}",
            f"camera (1280 x 1024, 25 fps, MJPEG) at {self.camera_url}",
            f"operator (grid plate, robot, target marker) at {self.http.url}/state",
        ]

    def state(self) -> dict:
        """What the operator sees on the bench, and the lab's own logs."""
        pose = self.world.pose()
        (cx, cy), radius = self.world.dish_mm()
        return {
            "robot": {
                "middle_mm": list(pose.middle),
                "angle_deg": pose.angle_deg,
                "legs_mm": [list(pose.left), list(pose.middle), list(pose.right)],
            },
            "target_mm": None if pose.target is None else list(pose.target),
            "outcome": self.world.outcome,
            "dish": {"centre_mm": [cx, cy], "radius_mm": radius},
            "grid": {"in": self.camera.grid_in, "origin_mm": list(self.camera.grid_origin_mm())},
            "shutter": {"open": self.beam.beam_on(), "openings": len(self.shutter.openings)},
            "spot_mm": list(self.beam.spot()),
            "fires": [fire.to_dict() for fire in self.beam.fires],
            "moves": sorted(
                [at, axis, name]
                for axis, cube in zip("xy", self.axes, strict=True)
                for at, name in cube.moves
            ),
            "clock": "time.monotonic",
            "frames": self.camera.index,
            "streams": [stream.to_dict() for stream in self.http.streams],
            "faults": sorted(f"{device}:{fault}" for device, fault in self.faults.active),
            "faults_injected": sum(entry["on"] for entry in self.faults.log),
        }
