"""Missions: does the pose planner fly the courses as well as it says it can?
(``lcn_core.missions``; docs/missions.md).

The three courses of ``lcn_core.missions.courses`` (a five-waypoint tour round a keep-out
circle, a gate between two keep-out walls, a target behind a wall), each on two robots:

- **stage 4**: the thesis's stage-4 robot, planned for on its own model;
- **drifting robot**: ``bench_identify``'s robot that drifts -25 degrees on every forward move,
  planned for on the model identified from 300 of its fires (``identify``), flown on the truth.

For each, ``--episodes`` missions from the course's start by each controller, all on the robot
itself: the **DP controller** (the pose planner's, ``plan_mission``, at 5 units and 5 degrees),
the **trained policy** (DQN on ``LCNMission-v0``, when ``--train-steps`` > 0), and the **point
controller** (the point oracle towards each waypoint in turn, blind to the zones and the wall);
and the **ceiling** (the planner's chance of finishing from the start, on the model planned
for). Success, collisions, steps of a finished mission, and the cross-track error (each
landing's distance from the straight line of its leg of the tour) in body lengths. Goals: >= 90 %
success wherever the ceiling is >= 95 %, collisions <= 1 %, the DP controller within 2 pp of
its ceiling, the trained policy within 5 pp. And the planner's solve times, where they go, and a
500 x 500 workspace at 5 units and 5 degrees for 200 steps (goal < 10 s).

    python -m benchmarks.bench_missions            # full
    python -m benchmarks.bench_missions --smoke    # seconds (a 10-unit, 10-degree grid)
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from benchmarks.bench_identify import TRUTHS, simulated_fires
from benchmarks.smoke import parse_args
from lcn_core.identification.fit import identify
from lcn_core.missions.batch import COLLIDED, DONE, MissionBatch, body_length
from lcn_core.missions.courses import COURSES, course
from lcn_core.missions.env import MissionVectorEnv
from lcn_core.missions.mission import Mission
from lcn_core.missions.planner import MissionPlan, PlannerSpec, plan_mission
from lcn_core.missions.training import train_mission
from lcn_core.rl.oracle import Oracle, OracleSpec
from lcn_core.sim.motion import MotionModel, thesis_model

IDENTIFY_FIRES = 300
TRAINING_ATTEMPTS = 3  # training seeds tried, in turn, for the trained policy (--smoke: one)


def robots(seed: int) -> dict[str, tuple[MotionModel, MotionModel]]:
    """Each robot: (its truth, the model planned for)."""
    drifting = TRUTHS["drift -25 on forward"]
    identified = identify(simulated_fires(drifting, IDENTIFY_FIRES, np.random.default_rng(seed))).model
    return {"stage 4": (thesis_model(4), thesis_model(4)), "drifting robot": (drifting, identified)}


def point_controller(mission: Mission, model: MotionModel):
    """The point oracle towards the current waypoint, its steps counted from that waypoint."""
    horizon = mission.steps_per_waypoint or mission.steps_total
    policy = Oracle(
        OracleSpec(stage=4, horizon=horizon), params=mission.params, model=model, ceiling=False
    ).policy()

    def act(batch: MissionBatch) -> np.ndarray:
        d, angle = batch.to_waypoint()
        obs = np.stack([d, angle], axis=1)
        actions = np.empty(batch.n, np.int64)
        for step in np.unique(batch.steps_here):
            rows = batch.steps_here == step
            actions[rows] = policy.act_at(obs[rows], int(step))
        return actions

    return act


def dp_controller(plan: MissionPlan):
    def act(batch: MissionBatch) -> np.ndarray:
        actions = np.zeros(batch.n, np.int64)
        f = np.flatnonzero(batch.flying)
        actions[f] = plan.act(batch.waypoint[f], batch.x[f], batch.y[f], batch.a[f], batch.steps_left()[f])
        return actions

    return act


def trained_controller(
    mission: Mission, model: MotionModel, env_steps: int, seed: int, ceiling: float, attempts: int
):
    """The DQN trained on ``LCNMission-v0`` (open water, then the course) for ``model``, the
    best of its evaluations on that model over up to :data:`TRAINING_ATTEMPTS` seeds (until one
    comes within a point of the planner's ceiling); flies a batch through the observation the
    mission environment gives its robots."""
    trained = train_mission(
        mission, model, env_steps, seed=seed, attempts=attempts, good_enough=ceiling - 0.01
    )
    view = MissionVectorEnv(mission, model, 1)  # its observation of whichever batch is flown

    def act(batch: MissionBatch) -> np.ndarray:
        view.batch = batch
        return trained.policy.act(view.observe())

    return act, trained


def flown(mission: Mission, truth: MotionModel, controller, episodes: int, seed: int) -> dict:
    batch = MissionBatch(mission, truth, episodes, seed=seed)
    batch.run(controller)
    done = batch.status == DONE
    track = np.concatenate([np.asarray(t) for t in batch.cross_track]) / body_length(mission)
    return {
        "success": round(float(done.mean()), 4),
        "collisions": round(float((batch.status == COLLIDED).mean()), 4),
        "steps": round(float(batch.steps[done].mean()), 1) if done.any() else None,
        "cross_track_bl": {
            "mean": round(float(track.mean()), 2),
            "p95": round(float(np.percentile(track, 95)), 2),
        },
    }


def solve_timing(model: MotionModel, steps: int, grid: PlannerSpec) -> dict:
    """The issue's figure: one waypoint in the open dish, ``steps`` steps (on the default grid)."""
    mission = Mission.from_dict({"waypoints": [[250, 400]], "steps_per_waypoint": steps, "steps_total": None})
    started = time.perf_counter()
    plan = plan_mission(mission, model, grid)
    wall = time.perf_counter() - started
    return {"steps": steps, "seconds": round(wall, 2), **where_time_went(plan)}


def where_time_went(plan: MissionPlan) -> dict:
    t = plan.times
    return {
        "sweeps": t.sweeps,
        "per_sweep_ms": round(1000 * (t.total - t.build) / max(t.sweeps, 1), 1),
        "turns": round(t.turns, 2),
        "advances": round(t.advances, 2),
        "landing": round(t.masks, 2),
        "build": round(t.build, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--episodes", type=int, default=2000, help="missions per course, robot and controller"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timing-steps", type=int, default=200, help="the open-dish solve's steps")
    parser.add_argument("--courses", nargs="*", default=list(COURSES))
    parser.add_argument(
        "--train-steps", type=int, default=200_000, help="the trained policy's env steps (0: none)"
    )
    parser.add_argument(
        "--training-attempts", type=int, default=TRAINING_ATTEMPTS, help="seeds tried at most"
    )
    parser.add_argument("--cell", type=float, default=5.0, help="the planner's grid, units between points")
    parser.add_argument("--angle-step", type=float, default=5.0, help="the planner's angles, degrees apart")
    parser.add_argument(
        "--tight",
        type=float,
        default=0.7,
        help="each course again at this share of its budget (0: not): DP and ceiling",
    )
    args = parse_args(
        parser,
        episodes=40,
        timing_steps=20,
        courses=["gate"],
        train_steps=1000,
        training_attempts=1,
        tight=0.7,
        cell=10.0,
        angle_step=10.0,
    )
    grid = PlannerSpec(cell=args.cell, angle_step=args.angle_step)
    out: dict = {"solve": solve_timing(thesis_model(4), args.timing_steps, grid), "courses": {}}
    s = out["solve"]
    print(
        f"planner: one waypoint, {s['steps']} steps, 500 x 500 at 5 units and 5 degrees: "
        f"{s['seconds']:.2f} s (goal < 10); a sweep {s['per_sweep_ms']} ms: turns {s['turns']} s, "
        f"advances {s['advances']} s, landing {s['landing']} s"
    )
    for robot, (truth, planned_for) in robots(args.seed).items():
        for name in args.courses:
            mission = course(name)
            started = time.perf_counter()
            plan = plan_mission(mission, planned_for, grid)
            solve = time.perf_counter() - started
            start = mission.params.start
            ceiling = plan.ceiling(*(mission.start or (start.x, start.y)), start.a)
            row = {
                "ceiling": round(ceiling, 4),
                "solve_s": round(solve, 2),
                "solve": where_time_went(plan),
                "DP controller": flown(mission, truth, dp_controller(plan), args.episodes, args.seed + 1),
                "point controller": flown(
                    mission, truth, point_controller(mission, planned_for), args.episodes, args.seed + 1
                ),
            }
            if args.train_steps:
                act, trained = trained_controller(
                    mission, planned_for, args.train_steps, args.seed, ceiling, args.training_attempts
                )
                row["trained policy"] = flown(mission, truth, act, args.episodes, args.seed + 1)
                row["training"] = {"seed": trained.seed, "evaluations": trained.evaluations}
            out["courses"][f"{name} / {robot}"] = row
            print(f"\n{name} / {robot}: ceiling {100 * ceiling:.1f} %, solved in {solve:.2f} s")
            for controller in ("DP controller", "trained policy", "point controller"):
                if controller not in row:
                    continue
                if controller == "trained policy":
                    print(
                        f"  (trained: seed {row['training']['seed']}, "
                        f"evaluations {row['training']['evaluations']})"
                    )
                r = row[controller]
                print(
                    f"  {controller:17s} success {100 * r['success']:5.1f} %"
                    f"  collisions {100 * r['collisions']:4.1f} %"
                    f"  steps {r['steps']}  cross-track {r['cross_track_bl']['mean']:.2f} body lengths"
                    f" (p95 {r['cross_track_bl']['p95']:.2f})"
                )
    if args.tight:
        print(f"\nbudgets that bind ({args.tight:g} of each course's): the ceiling against what the DP flies")
        out["tight"] = {}
        for robot, (truth, planned_for) in robots(args.seed).items():
            for name in args.courses:
                budget = max(1, round(COURSES[name]["steps_per_waypoint"] * args.tight))
                mission = Mission.from_dict({**COURSES[name], "steps_per_waypoint": budget})
                plan = plan_mission(mission, planned_for, grid)
                start = mission.params.start
                ceiling = plan.ceiling(*(mission.start or (start.x, start.y)), start.a)
                flew = flown(mission, truth, dp_controller(plan), args.episodes, args.seed + 1)
                own = flown(mission, planned_for, dp_controller(plan), args.episodes, args.seed + 1)
                out["tight"][f"{name} / {robot}"] = {
                    "steps": budget,
                    "ceiling": round(ceiling, 4),
                    "DP": flew,
                    "DP on the model": own,
                }
                print(
                    f"  {name} / {robot}, {budget} steps a waypoint: ceiling {100 * ceiling:.1f} %, DP "
                    f"{100 * flew['success']:.1f} % on the robot, {100 * own['success']:.1f} % on the model "
                    "planned for"
                )
    print(json.dumps(out))


if __name__ == "__main__":
    main()
