"""Missions flown: the pose planner, the batch's rules, the environment and its training
(lcn_core/missions; docs/missions.md)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from lcn_core.missions.batch import COLLIDED, DONE, OUT_OF_STEPS, MissionBatch, body_length
from lcn_core.missions.courses import COURSES, course
from lcn_core.missions.env import RAY_REACH, MissionVectorEnv
from lcn_core.missions.mission import Mission
from lcn_core.missions.planner import plan_mission
from lcn_core.rl.oracle import Oracle, OracleSpec
from lcn_core.sim.dynamics import heading, measure
from lcn_core.sim.motion import Distribution as D
from lcn_core.sim.motion import LegMotion, MotionModel, normal_model, thesis_model

STAGE4 = thesis_model(4)
STRAIGHT = MotionModel(  # no noise: every fire lands where it is aimed
    left=LegMotion(pre_turn_deg=D.point(-45.0)),
    middle=LegMotion(advance=D.point(20.0)),
    right=LegMotion(pre_turn_deg=D.point(45.0)),
)


def one_waypoint(x: float, y: float, steps: int, **more) -> Mission:
    return Mission.from_dict(
        {"waypoints": [[x, y]], "steps_per_waypoint": steps, "steps_total": None, **more}
    )


def flown(mission: Mission, model: MotionModel, act, episodes: int = 300, seed: int = 3) -> MissionBatch:
    batch = MissionBatch(mission, model, episodes, seed=seed)
    batch.run(act)
    return batch


def dp(plan):
    return lambda b: plan.act(b.waypoint, b.x, b.y, b.a, b.steps_left())


def test_in_open_water_the_planner_agrees_with_the_point_oracle():
    """Away from the wall the pose planner's chance (5 units, 5 degrees) is the point oracle's
    (1 unit, 1 degree) at a horizon short enough for the chance to vary."""
    oracle = Oracle(OracleSpec(stage=4, horizon=6))
    plan = plan_mission(one_waypoint(250, 250, 6), STAGE4)
    rng = np.random.default_rng(0)
    gaps = []
    while len(gaps) < 40:
        x, y, a = rng.uniform(170, 330), rng.uniform(170, 330), rng.uniform(-180, 180)
        d, angle, _ = measure(x, y, *heading(a), 250, 250)
        if d > 30:
            point = float(oracle.value_at(oracle.ceiling_table, np.array([d]), np.array([angle]))[0])
            gaps.append(plan.ceiling(x, y, a) - point)
    assert abs(np.mean(gaps)) < 0.02 and np.max(np.abs(gaps)) < 0.05, gaps


def test_the_dp_controller_goes_round_a_wall_the_point_controller_runs_into():
    mission = course("behind a wall")
    plan = plan_mission(mission, STAGE4)
    assert plan.ceiling(*mission.start, mission.params.start.a) > 0.95
    batch = flown(mission, STAGE4, dp(plan))
    assert (batch.status == DONE).mean() > 0.95
    assert (batch.status == COLLIDED).sum() <= 3
    # the wall is where the planner says nothing can be done: the map is 0 inside it
    assert plan.success_map()[50, 52] == 0.0  # (250, 260): inside the wall's polygon
    point = Oracle(OracleSpec(stage=4, horizon=45), model=STAGE4, ceiling=False).policy()

    def straight_at_it(b):
        d, angle = b.to_waypoint()
        return point.act_at(np.stack([d, angle], axis=1), 0)

    assert (flown(mission, STAGE4, straight_at_it).status == COLLIDED).mean() > 0.9


def test_the_ceiling_is_what_the_dp_controller_achieves_when_the_budget_binds():
    """A budget the robot needs nearly all of: the ceiling is a real prediction, not 100 %."""
    mission = one_waypoint(250, 420, 20, start=[250, 120])
    plan = plan_mission(mission, STAGE4)
    ceiling = plan.ceiling(250, 120, -45.0)
    assert 0.3 < ceiling < 0.95
    achieved = (flown(mission, STAGE4, dp(plan), episodes=2000).status == DONE).mean()
    assert abs(achieved - ceiling) < 0.05, (achieved, ceiling)


def test_one_budget_for_the_whole_mission_is_at_least_as_good_as_the_same_steps_split():
    """With one budget the robot may spend on the first leg what the second does not need."""
    points = {
        "waypoints": [[250, 330], [330, 250]],
        "start": [250, 130],
        "zones": [{"circle": [250, 230, 25]}],
    }
    split = plan_mission(Mission.from_dict({**points, "steps_per_waypoint": 12, "steps_total": None}), STAGE4)
    whole = plan_mission(Mission.from_dict({**points, "steps_total": 24}), STAGE4)
    a = -45.0  # the simulator's start heading
    assert whole.ceiling(250, 130, a) > split.ceiling(250, 130, a) + 0.2  # 0.69 against 0.15


def test_a_robot_collides_on_landing_in_a_zone_and_reaches_waypoints_in_order():
    mission = Mission.from_dict(
        {
            "waypoints": [[250, 300], [250, 360]],
            "zones": [{"circle": [320, 200, 25]}],
            "steps_total": 10,
            "start": [250, 200],
        }
    )
    batch = MissionBatch(mission, STRAIGHT, 3)
    batch.reset(a=np.array([0.0, -90.0, 0.0]))  # 0: nose to +y; -90: nose to +x, at the zone
    for _ in range(2):
        batch.step(np.array([1, 1, 1]))
    assert batch.status[1] == COLLIDED  # (290, 200): 5 from the zone, nearer than the body's 8.3
    assert batch.waypoint[0] == 0 and batch.y[0] == 240.0
    batch.step(np.array([1, 1, 1]))  # (250, 260): 40 short of the first waypoint
    batch.step(np.array([1, 1, 1]))  # (250, 280): within 30 of it
    assert batch.waypoint[0] == 1 and batch.status[0] != DONE
    batch.step(np.array([1, 1, 1]))  # (250, 300)
    batch.step(np.array([1, 1, 1]))  # (250, 320)
    batch.step(np.array([1, 1, 1]))  # (250, 340): within 30 of the second
    assert batch.status[0] == DONE and batch.steps[0] == 7
    assert batch.cross_track[0] == pytest.approx([0.0] * 7)
    assert body_length(mission) == pytest.approx(8.333 * 3.5, rel=1e-3)


def test_a_spent_budget_ends_the_mission():
    mission = one_waypoint(250, 400, 3, start=[250, 100])
    batch = MissionBatch(mission, STRAIGHT, 1)
    batch.run(lambda b: np.zeros(b.n, np.int64))  # turning on the spot
    assert batch.status[0] == OUT_OF_STEPS and batch.steps[0] == 3


def test_the_mission_environment_sees_the_wall_along_its_rays_and_pays_for_a_collision():
    env = gym.make("LCNMission-v0", mission=COURSES["gate"], model=STRAIGHT)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (16,)
    # at (250, 100), nose at -45 degrees: the ray 225 degrees round points down (-y), and free
    # water ends 100 - 10 (the margin) - 8.3 (the body) below it: the last free sample, 80
    assert obs[7 + 5] == 80.0 and obs[7] == RAY_REACH and obs[-1] == 1.0
    ended, reward = False, 0.0
    while not ended:  # straight ahead at -45 degrees: into the gate's left wall
        obs, reward, ended, truncated, info = env.step(1)
        assert not truncated
    assert info["termination"] == "collided" and reward == -10.0


def test_the_vector_environment_resets_an_ended_robot_and_keeps_its_last_observation():
    env = MissionVectorEnv(course("gate"), STRAIGHT, num_envs=2)
    env.reset(seed=0)
    for _ in range(50):
        obs, _, ended, _, info = env.step(np.array([1, 0]))
        if ended[0]:
            break
    assert ended[0] and not ended[1]
    assert info["final_obs"][0][3] != obs[0][3]  # the last landing, not the restart's
    assert obs[0][2:4].tolist() == [250.0, 100.0]


@pytest.mark.slow
def test_a_dqn_trained_on_the_course_flies_it_and_its_policy_file_keeps_its_inputs(tmp_path):
    from lcn_core.missions.training import train_mission
    from lcn_core.rl.policies import load_policy, save_policy

    mission = course("gate")
    trained = train_mission(mission, STAGE4, 30_000, seed=0, evaluations=2)
    (first, _), (last, _) = trained.evaluations  # half-way through the course's stage, and its end
    assert 9_000 + 10_500 <= first < last and last >= 30_000
    policy = trained.policy
    path = save_policy(policy, tmp_path / "mission.pt", {})
    loaded = load_policy(path)
    view = MissionVectorEnv(mission, STAGE4, 1)
    batch = flown(mission, STAGE4, lambda b: loaded.act(_observed(view, b)), episodes=200)
    # far above chance (the point controller blind to the walls makes about half)
    assert (batch.status == DONE).mean() > 0.7


def _observed(view: MissionVectorEnv, batch: MissionBatch) -> np.ndarray:
    view.batch = batch
    return view.observe()


def test_a_drifting_robot_is_planned_for_on_its_own_model():
    """A forward move that turns the robot 25 degrees clockwise, on a budget it needs nearly
    all of: the plan for its own model flies the gate, the stage-4 robot's plan does not."""
    drifting = normal_model(
        {
            "left": {"pre_turn_deg": (-30.0, 5.0), "advance": (0.0, 0.0), "post_turn_deg": (0.0, 0.0)},
            "middle": {"pre_turn_deg": (0.0, 2.0), "advance": (20.0, 2.0), "post_turn_deg": (-25.0, 3.0)},
            "right": {"pre_turn_deg": (30.0, 5.0), "advance": (0.0, 0.0), "post_turn_deg": (0.0, 0.0)},
        }
    )
    mission = Mission.from_dict({**COURSES["gate"], "steps_per_waypoint": 28})
    own, blind = plan_mission(mission, drifting), plan_mission(mission, STAGE4)
    assert own.ceiling(*mission.start, -45.0) > 0.95  # 0.98
    ours = (flown(mission, drifting, dp(own)).status == DONE).mean()
    theirs = (flown(mission, drifting, dp(blind)).status == DONE).mean()
    assert ours > 0.95 and theirs < 0.5, (ours, theirs)  # 1.00 and 0.10 at 1,000 missions


@pytest.mark.slow
def test_a_mission_flies_on_the_twin_through_the_api_and_a_bad_one_is_refused_naming_its_mistake(tmp_path):
    """The deploy run with a mission: the pose planner on the rig's stage flies the gate from
    the mission's start, every flight recorded like a deploy episode; a mistake in the mission,
    or a controller other than the planner, is a 422 that names it, and nothing fires."""
    from tests.serving import dashboard
    from tests.waiting import eventually

    settings = {"rig_stage": 4, "rig_time_scale": 50.0, "viser": False, "run_jobs": False}
    with dashboard(tmp_path, "mission-token-0123456789", **settings) as api:
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        assert api.post("/api/rig/arm").status_code == 200
        launch = {"episodes": 3, "fire_duration_s": 0.01, "frame_period_s": 5.0, "baseline": "oracle"}
        inside = {**COURSES["gate"], "waypoints": [[100, 250]]}  # in the gate's left wall
        bad = api.post("/api/rig/runs", json={**launch, "mission": inside})
        assert bad.status_code == 422, bad.text
        assert "mission" in bad.text and "waypoints[0]" in bad.text and "keep-out zone 0" in bad.text
        greedy = api.post("/api/rig/runs", json={**launch, "baseline": "greedy", "mission": COURSES["gate"]})
        assert greedy.status_code == 422 and "baseline" in greedy.text and "pose planner" in greedy.text
        assert api.get("/api/rig/audit", params={"limit": 50}).json()[0]["command"] != "fire"
        started = api.post("/api/rig/runs", json={**launch, "mission": COURSES["gate"]})
        assert started.status_code == 202, started.text
        run_id = started.json()["id"]
        assert "mission 'gate'" in started.json()["name"]
        eventually(lambda: api.get(f"/api/runs/{run_id}").json()["status"] != "running", what="the mission")
        run = api.get(f"/api/runs/{run_id}").json()
        first = api.get(f"/api/runs/{run_id}/trajectories/0").json()
        report = api.get(f"/api/runs/{run_id}/report").text
    assert run["status"] == "succeeded", run
    assert report.count('class="zone"') == 2 * 3 and "<text x=" in report and 'class="waypoint">1<' in report
    [evaluation] = run["evaluations"]
    assert evaluation["episodes"] == 3 and evaluation["success_rate"] == 1.0  # 100 % of 1,000 in the bench
    steps = first["poses"]
    assert (steps[0]["x"], steps[0]["y"]) == pytest.approx((250.0, 100.0), abs=0.5)  # the mission's start
    assert first["outcome"] == "done" and math.hypot(steps[-1]["x"] - 250, steps[-1]["y"] - 400) < 30
    assert all(s["y"] < 240 or 210 < s["x"] < 290 or s["y"] > 260 for s in steps)  # through the gate


def test_a_flight_that_starts_in_a_keep_out_zone_has_collided_before_any_fire():
    from lcn_core.missions.flight import MissionFlight

    mission = course("gate")
    flight = MissionFlight(plan_mission(mission, STRAIGHT))
    assert flight.start(100.0, 250.0, 0.0) == "collided"  # inside the left wall
    assert flight.start(250.0, 100.0, 0.0) is None and flight.target == (250.0, 400.0)
    assert flight.choose(250.0, 100.0, 0.0) == 1  # nose to +y, the gate straight ahead: forward
    assert flight.landed(250.0, 120.0, 0.0) is None and flight.steps == 1
    assert flight.landed(250.0, 380.0, 0.0) == "done" and flight.waypoint == 1
