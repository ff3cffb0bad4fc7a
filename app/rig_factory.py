"""The rig the settings name, opened: the twin or the hardware, its beam gate, its steering and
where it sees the robot (README, "The rig and the console"; docs/architecture.md)."""

from __future__ import annotations

from app.config import Settings
from lcn_core.errors import ConfigError
from lcn_core.rig.hardware import HardwareRig
from lcn_core.rig.laser import LaserSource
from lcn_core.rig.rig import PoseSource, Rig
from lcn_core.rig.steering import FittedSteering
from lcn_core.sim.schedule import load_truth


def open_laser(settings: Settings) -> LaserSource:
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


def open_rig(settings: Settings) -> Rig | None:
    """The rig the settings name, connected; None for ``rig = "none"``."""
    if settings.rig == "none":
        return None
    laser = open_laser(settings)
    if settings.rig == "simulated":
        from lcn_core.rig.twin import SimulatedRig

        urls = (
            (settings.rig_x_port, settings.rig_y_port)
            if settings.rig_x_port and settings.rig_y_port
            else None
        )
        camera = None
        if settings.rig_camera:
            from lcn_core.vision.synthetic import SyntheticCamera

            camera = SyntheticCamera(noise_sigma=4.0)
        truth = load_truth(settings.rig_truth) if settings.rig_truth else None
        true_steering = (
            FittedSteering.load(settings.rig_true_steering) if settings.rig_true_steering else None
        )
        return SimulatedRig(
            stage=settings.rig_stage,
            truth=truth,
            steering=configured_steering(settings),
            true_steering=true_steering,
            axis_urls=urls,
            max_on_s=settings.rig_max_on_s,
            camera=camera,
            time_scale=settings.rig_time_scale,
            laser=laser,
        )

    if not (settings.rig_x_port and settings.rig_y_port):
        raise ConfigError("rig", "a hardware rig needs LCN_RIG_X_PORT and LCN_RIG_Y_PORT")
    pose_source, camera = hardware_pose_source(settings)
    return HardwareRig(
        settings.rig_x_port,
        settings.rig_y_port,
        laser,
        pose_source=pose_source,
        steering=configured_steering(settings),
        camera=camera,
        max_on_s=settings.rig_max_on_s,
    )


def configured_steering(settings: Settings) -> FittedSteering | None:
    """The mirror's calibration the settings name (None: the thesis's constants). Only an
    explicit ``steering_file`` is loaded: a calibration saved by default is used once named."""
    return FittedSteering.load(settings.steering_file) if settings.steering_file else None


def hardware_pose_source(settings: Settings) -> tuple[PoseSource, tuple | None]:
    """Where a hardware rig sees the robot: our tracker on a camera (whose frames, with its
    calibration, also let the mirror be calibrated), or the thesis's vision link."""
    if settings.rig_pose == "none":
        return (lambda: None), None
    if settings.rig_pose == "link":
        from lcn_core.rig.vision_link import VisionLinkController

        return VisionLinkController(port=settings.vision_port).pose_source(), None
    from lcn_core.vision.calibration import Calibration
    from lcn_core.vision.cameras import open_camera
    from lcn_core.vision.tracking import Tracker, tracked_pose_source

    source = open_camera(settings.camera, settings.genicam())
    path = settings.calibration_path()
    if not path.is_file():
        # not calibrated yet: the rig opens, sees no robot, and the Rig page (or
        # POST /api/rig/camera/calibrate) calibrates it from the grid plate, saving it here
        return (lambda: None), (source, None)
    calibration = Calibration.load(path)
    return tracked_pose_source(source, Tracker(calibration)), (source, calibration)
