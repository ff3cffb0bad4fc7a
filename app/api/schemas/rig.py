"""The rig: its state, commands, lease, audit log and closed-loop launches."""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.jobs.specs import DeploySettings, DeploySpec, Labels
from app.jobs.specs.common import ModelRun, PolicyId, Strict, one_model, one_of_policy_or_baseline
from app.jobs.specs.deploy import Controller
from lcn_core.rig.laser import STATES as INTERLOCK_STATES

InterlockState = Literal[INTERLOCK_STATES]  # type: ignore[valid-type]


class PoseOut(BaseModel):
    """The robot as the rig sees it, in workspace mm."""

    left: tuple[float, float]
    middle: tuple[float, float]
    right: tuple[float, float]
    angle_deg: float
    target: tuple[float, float] | None
    timestamp: float
    score: float


class RigStateOut(BaseModel):
    connected: bool
    kind: str
    interlock: InterlockState
    reason: str | None = Field(description="Why the rig is e-stopped or faulted.")
    armed: bool
    spot_mm: tuple[float, float] | None = Field(description="Where the mirror aims the laser (workspace mm).")
    motor_mm: tuple[float, float] | None
    homed: bool
    pose: PoseOut | None
    fires: int
    watchdog_trips: int
    commands: int = Field(description="Rig commands running or queued (a stop or e-stop cancels them all).")
    last_error: str | None
    events: list[str]
    lease_holder: str | None
    lease_expires_in_s: float | None


class JogHoldOut(BaseModel):
    hold_id: str
    renew_within_s: float = Field(description="Renew (POST .../jog/hold/ID) sooner than this, or it stops.")


class CameraCalibrationOut(BaseModel):
    file: str = Field(description="Where it was saved (LCN_CALIBRATION_FILE, or DATA_DIR/calibration.json).")
    reprojection_error_px: float
    worst_grid_error_mm: float = Field(description="The worst dot's distance from where the fit puts it, mm.")
    px_per_mm: float = Field(description="Pixels per mm at the image's centre.")
    warnings: list[str]


class SteeringPointOut(BaseModel):
    motor_mm: tuple[float, float]
    spot_mm: tuple[float, float] | None = Field(description="Where the camera saw the spot; null: not seen.")
    residual_mm: float | None


class SteeringOut(BaseModel):
    """The mirror's map the rig aims by."""

    kind: str = Field(description="thesis (the constants of docs/thesis.md) or fitted.")
    model: str | None = None
    matrix: list[list[float]] | None = None
    rms_residual_mm: float | None = None
    max_residual_mm: float | None = None
    file: str | None = Field(None, description="Where it was saved (LCN_STEERING_FILE loads it at start).")


class SteeringCalibrationOut(BaseModel):
    steering: SteeringOut
    seen: int = Field(description="Aims where the camera saw the spot (the others were left out of the fit).")
    points: list[SteeringPointOut]
    applied: bool = Field(description="The rig aims by the new map from now on.")


class FireOut(BaseModel):
    leg: int
    hit: str | None = Field(description="The leg the spot landed on; null: it missed and nothing moved.")
    spot_mm: tuple[float, float]
    settle_ms: float
    pose_before: PoseOut | None
    pose_after: PoseOut | None
    settled_at: float = Field(
        description="The server's performance-counter time when the mirror had settled."
    )


class RigCommandOut(BaseModel):
    command: str
    status: Literal["ok"]
    fire: FireOut | None = None
    state: RigStateOut


class LeaseRequest(Strict):
    holder: str = Field(min_length=1, max_length=80, description="Who takes control (shown to others).")
    join: bool = Field(
        False, description="Share a live lease of the same holder instead of refusing (the dashboard's tabs)."
    )


class AuditOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    at: datetime
    actor: str
    command: str
    arguments: dict[str, Any]
    result: str


class LeaseOut(BaseModel):
    lease_id: str = Field(description="Send as X-Rig-Lease with every controlling command.")
    holder: str
    expires_in_s: float


class DeployLaunch(DeploySettings, Labels):
    """A closed-loop run on the rig: a policy (or a controller) fires the legs it chooses."""

    model_run: ModelRun = None

    _one_model = field_validator("model_run")(one_model)

    baseline: Controller | None = Field(
        None,
        description="A controller instead of a policy: the greedy turn rule, random, the oracle, "
        "the film swimmer's edge rule (Algorithm 1), or explore (collects fires for identification, "
        "keeping the robot well inside the workspace).",
    )
    policy_id: PolicyId | None = Field(None, validate_default=True)

    _one_policy = field_validator("policy_id")(one_of_policy_or_baseline)

    def spec(self, policy: str) -> DeploySpec:
        return DeploySpec.model_validate(
            {**self.model_dump(exclude={"name", "tags", "model_run"}), "policy": policy}
        )
