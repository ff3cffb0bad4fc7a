"""Settings: ``LCN_*`` environment variables and an optional TOML file, with defaults that need
nothing installed.

Precedence, highest first: arguments to ``Settings(...)`` (the CLI's flags), ``LCN_*`` environment
variables, a ``.env`` file in the working folder, then the TOML file named by ``LCN_CONFIG_FILE``
(default ``lcn.toml`` in the working folder, when it exists).
"""

from __future__ import annotations

import ipaddress
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import (
    BaseSettings,
    NoDecode,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

if TYPE_CHECKING:
    from lcn_core.vision.genicam import GenICamSettings

LOOPBACK_NAMES = ("localhost", "127.0.0.1", "::1")


def config_file() -> Path:
    return Path(os.environ.get("LCN_CONFIG_FILE", "lcn.toml"))


class Settings(BaseSettings):
    """Where the dashboard listens, who may use it, and where it keeps its data.

    The defaults run on a laptop with nothing else installed: the dashboard on
    http://127.0.0.1:8000 and everything it writes under ``./lcn-data``.
    """

    model_config = SettingsConfigDict(env_prefix="LCN_", env_file=".env", extra="ignore")

    host: str = Field("127.0.0.1", description="Interface to listen on (127.0.0.1 = this computer only).")
    port: int = Field(8000, ge=1, le=65535, description="TCP port of the dashboard.")
    data_dir: Path = Field(Path("lcn-data"), description="Folder for the registry, policies and logs.")
    database_url: str | None = Field(
        None,
        description="Registry database; default: SQLite at DATA_DIR/registry.sqlite3. "
        "PostgreSQL: postgresql+psycopg://user@host:5432/name",
    )

    token: SecretStr | None = Field(
        None,
        description="Access token for the API and the panel; default: generated at first start and kept "
        "in DATA_DIR/token (mode 0600). Required when HOST is not a loopback address.",
    )
    allowed_hosts: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="Comma-separated extra Host names the server answers to (a DNS-rebinding guard); "
        "localhost, 127.0.0.1, ::1 and HOST itself are always allowed.",
    )

    rig: Literal["simulated", "hardware", "none"] = Field(
        "simulated", description="The rig the server owns: the digital twin, real KDC101s and laser, or none."
    )
    rig_stage: int = Field(1, ge=1, le=4, description="Randomness stage of the simulated robot (1 = none).")
    rig_truth: Path | None = Field(
        None,
        description="Simulated rig: a motion model (JSON) its robot moves by instead of the stage's thesis "
        "noise, hidden from the controllers (docs/identification.md), or a motion schedule: a robot that "
        "changes with its fires (docs/adaptation.md).",
    )
    rig_x_port: str | None = Field(
        None, description="x-axis KDC101: a device path, a pyserial URL or its serial number (27...)."
    )
    rig_y_port: str | None = Field(None, description="y-axis KDC101, as rig_x_port.")
    laser: Literal["simulated", "sc10", "line"] | None = Field(
        None,
        description="The beam gate: the twin's simulated laser, a Thorlabs SC10 shutter controller, or a "
        "controller speaking the line protocol (docs/safety.md). Default: simulated on the simulated rig; "
        "a hardware rig must name sc10 or line.",
    )
    laser_port: str | None = Field(
        None, description="The SC10's or the line controller's serial port or pyserial URL (socket://...)."
    )
    rig_time_scale: float = Field(
        1.0,
        ge=1,
        le=1000,
        description="Simulated rig: run the emulated actuators this much faster (demos, tests).",
    )
    rig_camera: bool = Field(
        False, description="Simulated rig: see the robot through the synthetic camera and the tracker."
    )
    rig_pose: Literal["camera", "link", "none"] = Field(
        "camera",
        description="Hardware rig: the robot's pose from our tracker on a camera, from an external vision "
        "program over the thesis's TCP link, or none (no firing).",
    )
    camera: str = Field(
        "0",
        description="Hardware rig: the camera: an index, a device, a video file or a stream URL (OpenCV), "
        "or genicam:PRODUCER.cti#DEVICE (an industrial camera through its GenTL producer).",
    )
    camera_pixel_format: str = Field(
        "Mono8", min_length=1, description="A GenICam camera's PixelFormat (Mono8: the tracker's grey scale)."
    )
    camera_exposure_us: float | None = Field(
        None, gt=0, description="A GenICam camera's ExposureTime in µs (none: as the camera is set)."
    )
    camera_gain_db: float | None = Field(
        None, ge=0, description="A GenICam camera's Gain in dB (none: as the camera is set)."
    )
    calibration_file: Path | None = Field(
        None, description="Hardware rig: the camera calibration (JSON); none: DATA_DIR/calibration.json."
    )
    vision_port: int = Field(4000, ge=1, le=65535, description="The vision link's port (rig_pose = link).")
    steering_file: Path | None = Field(
        None,
        description="The mirror's calibration (JSON, lcn rig calibrate-steering writes it) the rig aims by "
        "instead of the thesis's constants; a calibration is saved here (default DATA_DIR/steering.json).",
    )
    rig_true_steering: Path | None = Field(
        None,
        description="Simulated rig: the mirror it really has (a steering JSON), hidden from the controller, "
        "so that a calibration has something to find.",
    )
    rig_max_on_s: float = Field(10.0, gt=0, le=60, description="Longest a laser fire may last (watchdog), s.")
    rig_lease_s: float = Field(
        30.0, gt=0, le=3600, description="A controller lease lapses this long after its use."
    )
    viser: bool = Field(
        True, description="Serve the viser scene at /viser/ (its own server listens on 127.0.0.1 only)."
    )

    max_parallel_jobs: int = Field(
        1,
        ge=1,
        le=4096,
        description="Background jobs running at once (1 on 2 cores); executor = ray: default the "
        "cluster's CPUs over ray_job_cpus.",
    )
    executor: Literal["local", "ray"] = Field(
        "local",
        description="Where jobs run: worker processes on this computer, or tasks on a Ray cluster "
        "(the ray extra: pip install 'lcn-lab[ray]').",
    )
    ray_address: str | None = Field(
        None,
        description="executor = ray: the cluster to join (auto, HOST:6379 or ray://HOST:10001); "
        "default: a private Ray instance on this computer.",
    )
    ray_num_cpus: int | None = Field(
        None, ge=1, le=4096, description="executor = ray: CPUs of the private instance (default: all)."
    )
    ray_job_cpus: float = Field(1.0, gt=0, le=256, description="executor = ray: CPUs each job reserves.")
    run_jobs: bool = Field(
        True, description="Start queued jobs; false keeps them queued (maintenance, a read-only dashboard)."
    )
    worker_nice: int = Field(
        10,
        ge=0,
        le=19,
        description="Niceness of job workers, so the dashboard answers quickly while they train.",
    )
    heartbeat_timeout_s: float = Field(60.0, gt=0, description="A worker silent this long is marked failed.")
    cancel_grace_s: float = Field(20.0, gt=0, description="Seconds between SIGTERM and SIGKILL on cancel.")
    upload_quota_mib: int = Field(
        4096, ge=1, le=2**30, description="The most the kept analysis uploads may hold together, MiB."
    )

    @field_validator("allowed_hosts", mode="before")
    @classmethod
    def _split_hosts(cls, value: object) -> object:
        if isinstance(value, str):
            return [part.strip() for part in value.split(",") if part.strip()]
        return value

    @field_validator("token")
    @classmethod
    def _token_length(cls, value: SecretStr | None) -> SecretStr | None:
        if value is not None and len(value.get_secret_value()) < 16:
            raise ValueError(
                "must be at least 16 characters (generate one: python -m secrets or openssl rand)"
            )
        return value

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        toml = TomlConfigSettingsSource(settings_cls, toml_file=config_file())
        return init_settings, env_settings, dotenv_settings, toml, file_secret_settings

    def resolved_database_url(self) -> str:
        """The registry's URL: ``LCN_DATABASE_URL``, else the embedded SQLite file in the data folder."""
        return self.database_url or f"sqlite:///{Path(self.data_dir).resolve() / 'registry.sqlite3'}"

    def make_data_dir(self) -> Path:
        """The data folder, made (or kept) readable by its owner only: it holds the audit log,
        configurations, policies and the token, which other local users have no business reading."""
        folder = Path(self.data_dir)
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
        if folder.stat().st_mode & 0o077:
            folder.chmod(0o700)
        return folder

    def run_dir(self, run_id: int) -> Path:
        """A run's folder (policies, checkpoints, history, log): the one place it is spelled."""
        return Path(self.data_dir) / "runs" / f"run-{run_id}"

    def genicam(self) -> GenICamSettings:
        """What a GenICam camera is set to before it streams (``camera_pixel_format`` ...)."""
        from lcn_core.vision.genicam import GenICamSettings

        return GenICamSettings(self.camera_pixel_format, self.camera_exposure_us, self.camera_gain_db)

    def calibration_path(self) -> Path:
        """Where the camera's calibration is kept: ``calibration_file``, or DATA_DIR/calibration.json."""
        return (
            Path(self.calibration_file) if self.calibration_file else Path(self.data_dir) / "calibration.json"
        )

    def steering_path(self) -> Path:
        """Where the mirror's calibration is kept: ``steering_file``, or DATA_DIR/steering.json."""
        return Path(self.steering_file) if self.steering_file else Path(self.data_dir) / "steering.json"

    def run_summary(self, run_id: int) -> dict[str, Any] | None:
        """The run's ``summary.json`` (what its job kept of the result), or None before it has one."""
        try:
            return json.loads((self.run_dir(run_id) / "summary.json").read_text())
        except (OSError, ValueError):
            return None

    def is_loopback(self) -> bool:
        if self.host in LOOPBACK_NAMES:
            return True
        try:
            return ipaddress.ip_address(self.host).is_loopback
        except ValueError:
            return False

    def host_allow_list(self) -> set[str]:
        """Host header names (without port) this server answers to."""
        names = {*LOOPBACK_NAMES, *(h.lower() for h in self.allowed_hosts)}
        if self.host not in ("0.0.0.0", "::", ""):
            names.add(self.host.lower())
        return names
