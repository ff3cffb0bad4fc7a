"""Request and response bodies of the REST API (kept apart from the ORM models on purpose:
the registry can change its tables without changing what clients see)."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, StringConstraints

from app.db.statuses import RUN_KINDS, RUN_STATUSES
from app.jobs.spec import REPLAY_TRAJECTORIES
from lcn_core.budgets import CHECKPOINT_EVERY, EVAL_EPISODES
from lcn_core.rig.laser import STATES as INTERLOCK_STATES
from lcn_core.rl.config import PRESETS
from lcn_core.rl.curriculum import CURRICULA
from lcn_core.sim.rewards import REWARD_PRESETS
from lcn_core.sim.targets import SCHEDULE_NAMES


def _utc(moment: datetime) -> datetime:
    """SQLite gives back naive datetimes for timezone columns; they are UTC."""
    return moment if moment.tzinfo is not None else moment.replace(tzinfo=UTC)


UtcDateTime = Annotated[datetime, AfterValidator(_utc)]
PresetName = Literal[tuple(PRESETS)]  # type: ignore[valid-type]
CurriculumName = Literal[tuple(CURRICULA)]  # type: ignore[valid-type]
ScheduleName = Literal[tuple(SCHEDULE_NAMES)]  # type: ignore[valid-type]
RewardName = Literal[tuple(REWARD_PRESETS)]  # type: ignore[valid-type]
Tag = Annotated[str, StringConstraints(min_length=1, max_length=40, pattern=r"^[A-Za-z0-9_.:-]+$")]
Seed = Annotated[int, Field(ge=0, le=2**31 - 1)]
Point = tuple[Annotated[float, Field(ge=-1e4, le=1e4)], Annotated[float, Field(ge=-1e4, le=1e4)]]
InterlockState = Literal[INTERLOCK_STATES]  # type: ignore[valid-type]
RunStatus = Literal[RUN_STATUSES]  # the owner's tuple: app/db/statuses.py
RunKind = Literal[RUN_KINDS]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


# -- launching ------------------------------------------------------------------------------------
class StageSpec(Strict):
    """One curriculum stage, given in full (or, in ``stage_overrides``, just the settings to change)."""

    stage: Literal[1, 2, 3, 4] | None = Field(None, description="Randomness stage (required in a full spec).")
    name: str | None = Field(None, max_length=100)
    target: ScheduleName | Point | None = Field(
        None, description="None (the stage's thesis schedule), a schedule name or an (x, y) target."
    )
    reward: RewardName | None = None
    forward_noise: Literal["after", "before"] | None = None
    max_episode_steps: int | None = Field(None, ge=1, le=10_000)
    episodes: int | None = Field(None, ge=1, le=10_000_000)
    env_steps: int | None = Field(None, ge=1, le=1_000_000_000)
    stop_average_return: float | None = Field(None, ge=-1e9, le=1e9)
    average_window: int | None = Field(None, ge=1, le=100_000)
    save_return_threshold: float | None = Field(None, ge=-1e9, le=1e9)
    keep_replay: bool | None = None

    def settings(self) -> dict[str, Any]:
        return self.model_dump(exclude_none=True)


class CurriculumSpecIn(Strict):
    name: str = Field("custom", min_length=1, max_length=100)
    stages: list[StageSpec] = Field(min_length=1, max_length=20)


class RunLaunch(Strict):
    """A training run: a preset's curriculum, a named curriculum, a full spec, or one stage."""

    name: str | None = Field(None, min_length=1, max_length=200)
    tags: list[Tag] = Field(default_factory=list, max_length=20)
    preset: PresetName = Field("fast", description="DQN hyper-parameter preset (and default curriculum).")
    dqn: dict[str, Any] | None = Field(
        None, description='Hyper-parameters that replace the preset\'s, e.g. {"lr": 0.001}.'
    )
    curriculum: CurriculumName | None = Field(None, description="A named curriculum (default: the preset's).")
    curriculum_spec: CurriculumSpecIn | None = Field(None, description="A full curriculum given inline.")
    stage: Literal[1, 2, 3, 4] | None = Field(
        None, description="Train one stage (with episodes and/or steps)."
    )
    episodes: int | None = Field(None, ge=1, le=10_000_000, description="With stage: episodes to train.")
    steps: int | None = Field(None, ge=1, le=1_000_000_000, description="With stage: env steps to train.")
    stage_overrides: dict[Annotated[str, StringConstraints(pattern=r"^[0-9]{1,2}$")], StageSpec] | None = (
        Field(None, description='Settings to change per stage index, e.g. {"0": {"episodes": 100}}.')
    )
    seed: Seed = 0
    reward: RewardName | None = Field(
        None, description="One reward variant for every stage (default: each stage's own)."
    )
    eval_every: int = Field(10_000, ge=1, le=1_000_000_000)
    eval_episodes: int = Field(10_000, ge=1, le=1_000_000)
    final_eval_episodes: int = Field(
        100_000, ge=1, le=2_000_000, description="Episodes of the final policy's evaluation."
    )
    checkpoint_every: int = Field(CHECKPOINT_EVERY, ge=1, le=1_000_000_000)

    def job_config(self) -> dict[str, Any]:
        """The job dict :func:`app.jobs.spec.training_job` takes."""
        job = self.model_dump(
            exclude={"name", "tags", "curriculum_spec", "stage_overrides"}, exclude_none=True
        )
        if self.curriculum_spec is not None:
            job["curriculum_spec"] = {
                "name": self.curriculum_spec.name,
                "stages": [s.settings() for s in self.curriculum_spec.stages],
            }
        if self.stage_overrides:
            job["stage_overrides"] = {k: v.settings() for k, v in self.stage_overrides.items()}
        return job


class EvaluationLaunch(Strict):
    """Evaluate a registry policy (``policy_id``) or a baseline (``baseline``)."""

    policy_id: int | None = Field(None, ge=1, le=2**31 - 1, description="A policy artifact's id.")
    baseline: (
        Annotated[str, StringConstraints(pattern=r"^(random|oracle|greedy(:[0-9]{1,3}(\.[0-9]+)?)?)$")] | None
    ) = Field(None, description="random, greedy, greedy:DEGREES or oracle.")
    stage: Literal[1, 2, 3, 4] = 4
    schedule: ScheduleName | None = Field(None, description="Target schedule (default: the stage's).")
    target: Point | None = Field(None, description="One fixed (x, y) target instead of a schedule.")
    episodes: int = Field(EVAL_EPISODES, ge=1, le=2_000_000)
    max_steps: list[Annotated[int, Field(ge=1, le=10_000)]] = Field([20, 50], min_length=1, max_length=8)
    seed: Seed = 7
    forward_noise: Literal["after", "before"] = "after"
    trajectories: int = Field(
        REPLAY_TRAJECTORIES, ge=0, le=50, description="Episodes recorded step by step for replay."
    )
    name: str | None = Field(None, min_length=1, max_length=200)
    tags: list[Tag] = Field(default_factory=list, max_length=20)


SweepKey = Annotated[
    str, StringConstraints(max_length=100, pattern=r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z0-9_]+)*$")
]


class SweepLaunch(Strict):
    """A base training run and what to vary: every point crossed with every grid combination."""

    name: str | None = Field(None, min_length=1, max_length=200)
    tags: list[Tag] = Field(default_factory=list, max_length=20)
    base: RunLaunch = Field(default_factory=RunLaunch, description="The training run each child starts from.")
    grid: dict[SweepKey, Annotated[list[Any], Field(min_length=1, max_length=1000)]] = Field(
        default_factory=dict,
        max_length=10,
        description='Settings and their values, all combinations: {"seed": [0, 1], "dqn.lr": [0.01, 0.001]}.',
    )
    points: list[dict[SweepKey, Any]] | None = Field(
        None, max_length=1000, description="Settings for one child each (crossed with the grid)."
    )

    def spec(self) -> dict[str, Any]:
        """The sweep spec :func:`app.jobs.sweep.plan_sweep` takes."""
        return {"name": self.name, "base": self.base.job_config(), "grid": self.grid, "points": self.points}


class Validation(BaseModel):
    valid: bool
    kind: str
    resolved: dict[str, Any]


# -- runs -----------------------------------------------------------------------------------------
class RunOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    kind: str
    name: str
    tags: list[str]
    status: str
    created_at: UtcDateTime
    started_at: UtcDateTime | None
    finished_at: UtcDateTime | None
    error: str | None
    exit_code: int | None
    parent_id: int | None
    resumed_from_id: int | None


class RunListItem(RunOut):
    stage: int | None = Field(None, description="The stage of the last episode (an evaluation's stage).")
    success_rate: float | None = Field(
        None, description="First evaluation's success rate (a training run's final policy)."
    )


class RunPage(BaseModel):
    items: list[RunListItem]
    total: int
    limit: int
    offset: int


class StageOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    index: int
    name: str
    stage: int
    episodes: int
    env_steps: int
    reason: str | None


class ArtifactOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    run_id: int
    kind: str
    role: str
    sha256: str
    size_bytes: int
    criterion: str | None
    metrics: dict[str, Any]
    created_at: UtcDateTime
    download: str = Field(description="Path of the download endpoint.")


class EvaluationResultOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    policy_ref: str
    env_config: dict[str, Any]
    episodes: int
    max_steps: int
    success_rate: float
    ci_low: float
    ci_high: float
    mean_steps_success: float | None
    mean_return: float


class EpisodeOut(BaseModel):
    """One episode, or the mean of a bucket of them (numbers that are not finite come as null)."""

    index: int
    stage: int
    episode_return: float | None
    length: float | None
    success: float = Field(description="1/0 per episode; the success rate of a bucket when downsampled.")
    average_return: float | None
    q0: float | None
    epsilon: float | None
    env_steps: int
    wall_time: float | None


class TrajectorySummary(BaseModel):
    index: int
    stage: int
    target: tuple[float, float]
    max_steps: int
    outcome: str
    steps: int


class RunDetail(RunOut):
    config: dict[str, Any]
    package_version: str
    git_commit: str | None
    heartbeat_at: UtcDateTime | None
    episode_count: int
    last_episode: EpisodeOut | None
    stages: list[StageOut]
    artifacts: list[ArtifactOut]
    evaluations: list[EvaluationResultOut]
    summary: dict[str, Any] | None = Field(description="The run's summary.json, once it finished.")
    trajectories: list[TrajectorySummary] = Field(
        default_factory=list, description="Recorded episodes (GET .../trajectories/INDEX replays one)."
    )


class EpisodeSeries(BaseModel):
    run_id: int
    total: int = Field(description="Episodes recorded so far.")
    start: int
    end: int = Field(description="One past the last index covered.")
    bucket: int = Field(description="Episodes averaged per point (1: every episode).")
    episodes: list[EpisodeOut]


class SweepChild(BaseModel):
    id: int
    label: str = Field(description="What this child varied, e.g. seed=1 reward=thesis-text.")
    overrides: dict[str, Any]
    status: RunStatus
    error: str | None
    env_steps: int
    wall_s: float | None
    episodes_evaluated: int | None = Field(description="Episodes of the final policy's evaluation.")
    max_steps: int | None
    success_rate: float | None
    ci_low: float | None = Field(description="95 % interval of the success rate (Wilson).")
    ci_high: float | None
    mean_steps_success: float | None
    best_success_rate: float | None = Field(
        description="The run's best periodic policy, re-measured on the final evaluation's episodes."
    )
    best_ci_low: float | None
    best_ci_high: float | None
    rank: int | None = Field(description="1 = the best success; None until evaluated.")
    tied_with_best: bool = Field(description="Its interval overlaps the best child's.")


class SweepGroup(BaseModel):
    label: str
    overrides: dict[str, Any]
    runs: list[int]
    evaluated: int
    mean_success: float | None = Field(description="Mean success over the seeds evaluated.")
    ci_low: float | None = Field(description="95 % t interval across seeds (needs 2 or more).")
    ci_high: float | None


class SweepDetail(BaseModel):
    run: RunOut
    spec: dict[str, Any]
    counts: dict[str, int]
    children: list[SweepChild] = Field(description="Best first.")
    groups: list[SweepGroup] = Field(description="Children that differ only in their seed, pooled.")


class CancelOut(BaseModel):
    run_id: int
    status: Literal["cancelled", "cancelling"]


# -- evaluations ----------------------------------------------------------------------------------
class TrajectoryStepOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    step: int
    x: float
    y: float
    a: float
    action: int | None
    reward: float
    laser_x: float | None
    laser_y: float | None


class TrajectoryOut(TrajectorySummary):
    poses: list[TrajectoryStepOut]


class EvaluationOut(BaseModel):
    run: RunOut
    request: dict[str, Any]
    results: list[EvaluationResultOut]
    trajectories: list[TrajectorySummary]


# -- curricula and presets ------------------------------------------------------------------------
class PresetOut(BaseModel):
    name: str
    config: dict[str, Any]
    reward: str = Field(description="The reward a single-stage run of this preset learns from.")


class CurriculumOut(BaseModel):
    name: str
    stages: list[dict[str, Any]]


# -- rig ------------------------------------------------------------------------------------------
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


class JogRequest(Strict):
    dx_mm: float = Field(0.0, ge=-10, le=10, description="Workspace x step in mm.")
    dy_mm: float = Field(0.0, ge=-10, le=10, description="Workspace y step in mm.")


class GotoRequest(Strict):
    x_mm: float = Field(ge=0, le=100, description="Workspace x in mm.")
    y_mm: float = Field(ge=0, le=100, description="Workspace y in mm.")


class FireRequest(Strict):
    """The thesis's ``set_k``: 1 left leg, 2 middle, 3 right leg."""

    leg: Literal[1, 2, 3]
    duration_s: float = Field(1.0, gt=0, le=10, description="Laser on-time in s (the watchdog ends it).")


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


class DeployLaunch(Strict):
    """A closed-loop run on the rig: a policy (or a controller) fires the legs it chooses."""

    policy_id: int | None = Field(None, ge=1, le=2**31 - 1, description="A policy artifact's id.")
    baseline: Literal["greedy", "random", "oracle", "edge"] | None = Field(
        None,
        description="A controller instead of a policy: the greedy turn rule, random, the oracle, "
        "or the film swimmer's edge rule (Algorithm 1).",
    )
    episodes: int = Field(5, ge=1, le=500)
    max_steps: int = Field(20, ge=1, le=500)
    fire_duration_s: float = Field(0.5, gt=0, le=10)
    frame_period_s: float = Field(
        0.04, gt=0, le=10, description="A pose older than two periods stops the run."
    )
    targets: list[Point] | None = Field(
        None, max_length=100, description="Targets in mm, in turn (default: the marker)."
    )
    seed: Seed = 0
    name: str | None = Field(None, min_length=1, max_length=200)
    tags: list[Tag] = Field(default_factory=list, max_length=20)


class LeaseRequest(Strict):
    holder: str = Field(min_length=1, max_length=80, description="Who takes control (shown to others).")
    join: bool = Field(
        False, description="Share a live lease of the same holder instead of refusing (the dashboard's tabs)."
    )


class AuditOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    at: UtcDateTime
    actor: str
    command: str
    arguments: dict[str, Any]
    result: str


class LeaseOut(BaseModel):
    lease_id: str = Field(description="Send as X-Rig-Lease with every controlling command.")
    holder: str
    expires_in_s: float


# -- bending-strip analyses ------------------------------------------------------------------------
class UploadOut(BaseModel):
    upload_id: str
    filename: str
    size_bytes: int
    kind: Literal["video", "csv"]
    frames: int | None = Field(description="Rows of a CSV (a video's count is known once measured).")
    fps: float | None = Field(description="The video's frame rate, when it records one.")
    width: int | None
    height: int | None


class AnalysisLaunch(Strict):
    """Analyse an upload: the strip's fixed base and axis (videos), the light period (found from
    the curve when not given) and whether to fit the photothermal model."""

    upload_id: str = Field(pattern=r"^[A-Za-z0-9_-]{8,40}$", description="From POST /api/analyses/uploads.")
    base: tuple[Annotated[float, Field(ge=0, le=20_000)], Annotated[float, Field(ge=0, le=20_000)]] | None = (
        Field(None, description="The strip's fixed base, pixels [x, y] (videos).")
    )
    axis_deg: float = Field(90.0, ge=0, lt=360, description="The fixed axis: 0 = image right, 90 = up.")
    fps: float | None = Field(None, gt=0, le=10_000, description="Frame rate (default: the video's).")
    light_on_s: float | None = Field(None, ge=0, le=1e6)
    light_off_s: float | None = Field(None, ge=0, le=1e6)
    fit: bool = True
    contact: bool = Field(False, description="The model may touch the substrate.")
    name: str | None = Field(None, min_length=1, max_length=200)
    tags: list[Tag] = Field(default_factory=list, max_length=20)


class AnalysisOut(BaseModel):
    run: RunOut
    request: dict[str, Any]
    frames: int | None
    found: int | None = Field(description="Frames where the strip was found.")
    figures: dict[str, Any] | None = Field(description="Light on/off, total bend, rates, times.")
    model: dict[str, Any] | None = Field(description="Fitted parameters, their standard errors, RMS.")
    series: dict[str, list[Any]] | None = Field(description="time_s, angle_deg (null: not found), found.")
    model_curve: list[float] | None = Field(description="The fitted model at each time_s.")


# -- session and service --------------------------------------------------------------------------
class TokenLogin(Strict):
    token: str = Field(min_length=1, max_length=512)


class SessionOut(BaseModel):
    authenticated: bool
    via: str
    csrf_token: str | None = Field(description="Send as X-CSRF-Token with changes made through the cookie.")


class VersionOut(BaseModel):
    version: str
    git_commit: str | None
    simulator: str
    python: str
    torch: str


class JobsOut(BaseModel):
    running: list[int]
    queued: list[int]
    max_parallel_jobs: int = Field(description="Jobs that run at once (on Ray: the cluster's job slots).")
    executor: Literal["local", "ray"]
    run_jobs: bool
