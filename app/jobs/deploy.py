"""The closed-loop job ("deploy"): a policy or a controller drives the rig, episode after
episode: observe, choose a leg, fire it, settle. Each episode's trajectory, every fire (in the
audit log) and the success rate with its interval go to the registry.

It runs on a thread of the server rather than in a worker process, because the rig service owns
the hardware; :class:`~app.rig_service.RigService` keeps the one closed loop that may hold the rig
and ends it with every stop, e-stop and disarm.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from sqlalchemy.orm import Session, sessionmaker

from app.db import repository
from app.jobs.specs import DeploySpec, registry_config
from app.jobs.specs.common import motion_model
from app.rig_service import RigService
from lcn_core.errors import ConfigError
from lcn_core.identification.explore import ExploreRule
from lcn_core.rig.closed_loop import ClosedLoop, EdgeRule, LoopOutcome
from lcn_core.rig.errors import RigCancelled, RigError, RigRefused
from lcn_core.rig.rig import Rig
from lcn_core.rig.state import FireResult
from lcn_core.rl.acting import Policy
from lcn_core.rl.adaptive import AdaptiveOracle, Swap
from lcn_core.workspace import WorkspaceTransform

if TYPE_CHECKING:
    from lcn_core.identification.fires import Fire
    from lcn_core.missions.planner import MissionPlan


SNAPSHOT_EVERY_FIRES = 25  # an adaptive loop's estimate kept every so many fires, and at each alarm


def controller(spec: DeploySpec, stage: int) -> Policy | EdgeRule | MissionPlan:
    """What chooses the legs: the film swimmer's edge rule, a baseline, a policy file, or for a
    mission the pose planner's plan (solved here, before the run starts: seconds)."""
    from lcn_core.rl.policies import resolve_policy

    spec.check()
    if spec.mission is not None:
        from lcn_core.missions.mission import Mission
        from lcn_core.missions.planner import plan_mission
        from lcn_core.sim.motion import thesis_model

        return plan_mission(Mission.from_dict(spec.mission), motion_model(spec.model) or thesis_model(stage))
    if spec.adaptive:
        if spec.baseline != "oracle":
            raise ConfigError(
                "adaptive", f"re-planning is the oracle's; got {spec.baseline or spec.policy!r}"
            )
        from lcn_core.rl.oracle import OracleSpec
        from lcn_core.sim.motion import thesis_model

        model = motion_model(spec.model) or thesis_model(stage)
        return AdaptiveOracle(model, OracleSpec(stage=stage, horizon=spec.max_steps))
    if spec.baseline == "edge":
        return EdgeRule()
    if spec.baseline == "explore":
        return ExploreRule(spec.seed)
    return resolve_policy(spec.policy, stage, spec.max_steps, model=motion_model(spec.model))


def watched_fire(fired: FireResult, workspace: WorkspaceTransform) -> Fire | None:
    """A fire as the online estimator reads it (simulator units, as the fire log keeps it);
    None where the camera did not see the robot before or after."""
    from lcn_core.identification.fires import Fire

    if fired.pose_before is None or fired.pose_after is None:
        return None
    before, after = (workspace.to_sim(*pose.middle) for pose in (fired.pose_before, fired.pose_after))
    return Fire(fired.leg, *before, fired.pose_before.angle_deg, *after, fired.pose_after.angle_deg)


def launch(
    service: RigService,
    factory: sessionmaker[Session],
    spec: DeploySpec,
    lease_id: str | None,
    name: str | None = None,
    tags: Sequence[str] = (),
) -> int:
    """Start a closed loop on the rig: the lease holder's, on an armed rig, one at a time (a
    refusal names the run that has it). The run is created ``running``: the job runner starts
    only queued runs, and this one is the rig's."""
    holder = service.claim_deploy(lease_id)  # atomic: a second launch is refused here
    try:
        chooser = controller(spec, service.stage)
        what = spec.baseline or f"policy {spec.policy_id}"
        if spec.mission is not None:
            what = f"mission {spec.mission['name']!r}"
        with factory.begin() as session:
            run = repository.create_run(
                session,
                "deploy",
                name or f"deploy {what} on the {service.rig.kind} rig",
                {**registry_config(spec), "rig": service.rig.kind},  # which rig it ran on, for the record
                tags=tags,
                status="running",
            )
            run_id = run.id

        def job(stop: threading.Event) -> None:
            run_closed_loop(service, factory, run_id, spec, chooser, holder, stop)

        try:
            service.start_deploy(run_id, holder, job, spec.model_dump(mode="json"))
        except RigCancelled as cancelled:  # a stop came while the controller was resolved
            with factory.begin() as session:
                repository.finish_run(session, run_id, "cancelled", error=str(cancelled))
            raise
    finally:
        service.release_deploy()  # a no-op once the run started
    return run_id


def run_closed_loop(
    service: RigService,
    factory: sessionmaker[Session],
    run_id: int,
    spec: DeploySpec,
    chooser: Policy | EdgeRule,
    holder: str,
    stop: threading.Event,
) -> None:
    """The episodes of one deploy run, to its end: ``succeeded``, ``cancelled`` (a stop) or
    ``failed`` with the reason (the laser is already off: the closed loop ends every episode so)."""
    from lcn_core.sim.config import make_config

    rig: Rig = service.rig
    stage = service.stage
    loop = ClosedLoop(
        rig,
        None if spec.mission is not None else chooser,  # a mission's flight chooses its own legs
        transform=rig.workspace,
        config=make_config(stage=stage),
        fire_duration_s=spec.fire_duration_s,
        frame_period_s=spec.frame_period_s,
        should_stop=stop.is_set,
        on_fire=lambda fired: on_fire(fired),
    )

    snapshots: list[tuple[int, dict]] = []  # the estimate's, not yet in the registry

    def on_fire(fired: FireResult) -> None:
        service.log_fire(fired, spec.fire_duration_s, f"deploy run {run_id}", run_id)
        if isinstance(chooser, AdaptiveOracle) and (fire := watched_fire(fired, rig.workspace)) is not None:
            alarms = chooser.observe(fire)
            for alarm in alarms:  # the estimate it will re-plan on: the audit's re-plan
                service.audit(holder, "robot-changed", alarm.to_dict(), f"deploy run {run_id}: {alarm}")
                rig.note(f"closed loop: {alarm}; re-planning on the estimate")
            if alarms or chooser.estimator.fires % SNAPSHOT_EVERY_FIRES == 0:
                snapshots.append((chooser.version, chooser.estimator.snapshot()))

    outcomes: list[LoopOutcome] = []
    recorded_swaps = 0  # an adaptive controller's plans already in the audit log
    progress = LoopProgress()
    try:
        with factory.begin() as session:
            repository.mark_running(session, run_id, f"rig-service:{threading.get_ident()}")
        for episode in range(spec.episodes):
            if stop.is_set():
                break
            if spec.mission is not None:
                outcome = _mission_episode(rig, loop, chooser)
            else:
                outcome = _episode(rig, loop, spec, episode, stage)
            if outcome is None:  # stopped while waiting for the robot
                break
            outcomes.append(outcome)
            swaps = chooser.swaps[recorded_swaps:] if isinstance(chooser, AdaptiveOracle) else []
            recorded_swaps += len(swaps)
            _record_episode(factory, run_id, rig, outcome, episode, spec, stage, holder, progress, swaps)
            _record_estimates(factory, run_id, snapshots)
            if outcome.outcome == "fault":
                raise RigError(outcome.detail)
            if outcome.outcome == "stopped":
                stop.set()
                break
        if outcomes and spec.baseline != "explore":  # an explore run collects fires: no success to rate
            with factory.begin() as session:
                repository.add_evaluation(
                    session,
                    loop_result(outcomes, spec.max_steps),
                    spec.policy,
                    {"rig": rig.kind},
                    run_id,
                    spec.policy_id,
                )
        with factory.begin() as session:
            repository.finish_run(session, run_id, "cancelled" if stop.is_set() else "succeeded", exit_code=0)
    except Exception as error:  # the run records why; the laser is already off (ClosedLoop)
        rig.stop()
        # a registry that fails here too leaves the run "running": cancelling it then ends it
        with contextlib.suppress(Exception), factory.begin() as session:
            repository.finish_run(session, run_id, "failed", error=f"{type(error).__name__}: {error}")
    finally:
        if isinstance(chooser, AdaptiveOracle):
            chooser.close()  # a re-plan under way is dropped
            snapshots.append((chooser.version, chooser.estimator.snapshot()))  # where the run ended
            with contextlib.suppress(Exception):  # a registry that failed above: the run says why
                _record_estimates(factory, run_id, snapshots)
        service.audit(holder, "deploy", {"run_id": run_id}, f"ended after {len(outcomes)} episodes")
        service.deploy_ended(run_id, len(outcomes))


def episode_target(spec: DeploySpec, episode: int, rig: Rig, stage: int) -> tuple[float, float] | None:
    """Episode ``episode``'s target in mm: drawn as stage-4 training draws them
    (``random_targets``, seeded by seed + episode), the next of ``targets``, or None (the
    marker the camera sees)."""
    if spec.random_targets:
        import numpy as np

        from lcn_core.sim.config import make_config
        from lcn_core.sim.targets import RandomTargets

        params = make_config(stage=stage).params
        x, y = RandomTargets().sample(np.random.default_rng(spec.seed + episode), 1, params)[0]
        return rig.workspace.to_mm(float(x), float(y))
    targets = spec.targets or []
    return tuple(targets[episode % len(targets)]) if targets else None


def _episode(rig: Rig, loop: ClosedLoop, spec: DeploySpec, episode: int, stage: int) -> LoopOutcome | None:
    """One episode: on the twin from its start pose, on hardware from where the robot is (once
    it is seen inside the workspace); None if a stop came while waiting for it."""
    target = episode_target(spec, episode, rig, stage)
    if rig.begin_episode(spec.seed + episode, target):  # the twin put its robot back
        pose = rig.observe()
    else:  # a real robot: wherever it is, once seen inside the workspace (and its target)
        pose = loop.wait_in_workspace(target, say=rig.note)
        if pose is None:
            return None
    target = target or (pose.target if pose is not None else None)
    if target is None:
        raise RigRefused("no target: give targets, or show a target marker to the camera")
    return loop.run_episode(target, spec.max_steps)


def _mission_episode(rig: Rig, loop: ClosedLoop, plan: MissionPlan) -> LoopOutcome | None:
    """One flight of the mission: on the twin from the mission's start (the simulator's when it
    names none), on hardware from where the robot is once it is seen inside the workspace;
    None if a stop came while waiting for it."""
    from lcn_core.missions.flight import MissionFlight

    flight = MissionFlight(plan)
    start = plan.mission.params.start
    x, y = plan.mission.start or (start.x, start.y)
    first = rig.workspace.to_mm(*flight.target)
    if not rig.begin_mission(rig.workspace.to_mm(x, y), start.a, first) and (
        loop.wait_in_workspace(first, say=rig.note) is None
    ):
        return None
    return loop.run_mission(flight)


def _record_episode(
    factory: sessionmaker[Session],
    run_id: int,
    rig: Rig,
    outcome: LoopOutcome,
    episode: int,
    spec: DeploySpec,
    stage: int,
    holder: str,
    progress: LoopProgress,
    swaps: Sequence[Swap] = (),
) -> None:
    """The episode's trajectory, its fires in the audit log (with the plan that chose each, for
    an adaptive controller), the plans swapped in during it, and its row among the run's
    episodes (what the run's page counts and draws live, as for a training run)."""
    with factory.begin() as session:
        repository.add_episodes(session, run_id, [progress.row(episode, stage, outcome)])
        if outcome.records:
            target = rig.workspace.to_sim(*outcome.target_mm)
            repository.add_trajectory(session, outcome.rows(), target, stage, spec.max_steps, run_id=run_id)
        for record in outcome.records:
            if record.action is not None:
                fired = {"episode": episode, "step": record.step, "leg": record.action + 1}
                if record.plan is not None:  # which of an adaptive controller's plans chose it
                    fired["plan"] = record.plan
                repository.append_audit(session, holder, "fire", fired, f"deploy run {run_id}")
        for swap in swaps:  # each new plan, with the alarms that asked for it and its robot
            detail = f"deploy run {run_id}: plan {swap.version} in use from fire {swap.fire}"
            repository.append_audit(session, holder, "re-plan", swap.to_dict(), detail)
        repository.heartbeat(session, run_id)


def _record_estimates(factory: sessionmaker[Session], run_id: int, snapshots: list[tuple[int, dict]]) -> None:
    """The estimate's snapshots taken since the last call, to the registry (and off the list)."""
    if snapshots:
        with factory.begin() as session:
            repository.add_estimates(session, run_id, snapshots)
        snapshots.clear()


@dataclass
class LoopProgress:
    """The running counts a closed loop's episode rows carry: its fires (env steps) and time."""

    fires: int = 0
    started: float = field(default_factory=time.monotonic)

    def row(self, episode: int, stage: int, outcome: LoopOutcome) -> dict[str, Any]:
        """An episode as the registry keeps a training episode; the rig computes no reward,
        Q-value or epsilon (null)."""
        self.fires += outcome.steps
        return {
            "index": episode,
            "stage": stage,
            "episode_return": None,
            "length": outcome.steps,
            "success": outcome.success,
            "termination": outcome.outcome[:16],
            "average_return": None,
            "q0": None,
            "epsilon": None,
            "env_steps": self.fires,
            "wall_time": time.monotonic() - self.started,
            "saved": False,
            "loss": None,
        }


def loop_result(outcomes: list[LoopOutcome], max_steps: int):
    """The episodes' success rate with its Wilson interval, as an evaluation of the simulator."""
    from lcn_core.rl.evaluation import EvalResult, wilson_interval

    successes = sum(o.success for o in outcomes)
    low, high = wilson_interval(successes, len(outcomes))
    steps = [o.steps for o in outcomes if o.success]
    return EvalResult(
        max_steps,
        len(outcomes),
        successes / len(outcomes),
        low,
        high,
        sum(steps) / len(steps) if steps else float("nan"),
        None,  # the rig computes no reward
        sum(o.outcome in ("boundary", "collided") for o in outcomes) / len(outcomes),  # a mission's wall
        sum(o.outcome in ("step limit", "out of steps") for o in outcomes) / len(outcomes),
    )
