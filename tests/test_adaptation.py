"""A robot that changes: the motion schedule (a truth that changes with its fires), the
simulator moving by it, and the online estimator's change detector (docs/adaptation.md)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from benchmarks.bench_adapt import BASE, fires_of
from lcn_core.errors import ConfigError
from lcn_core.identification.online import OnlineEstimator
from lcn_core.sim.motion import Distribution, MotionModel
from lcn_core.sim.schedule import Change, MotionSchedule, as_schedule, load_truth
from tests.waiting import eventually


def test_each_kind_of_change_moves_the_part_as_it_says():
    def mean_at(change: Change, fire: int) -> float:
        return MotionSchedule(BASE, (change,)).part_at(change.leg, change.part, fire).mean

    linear = Change("middle", "advance", "mean", "linear", 100, 12.0, 500)
    assert [mean_at(linear, f) for f in (0, 100, 300, 500, 900)] == pytest.approx([20, 20, 16, 12, 12])
    fatigue = Change("middle", "advance", "mean", "fatigue", 0, 12.0, rate=100.0)
    assert mean_at(fatigue, 100) == pytest.approx(12 + 8 / math.e)
    step = Change("left", "pre_turn_deg", "mean", "step", 200, -10.0)
    assert (mean_at(step, 199), mean_at(step, 200)) == (-30.0, -10.0)
    damaged_then_healed = MotionSchedule(
        BASE, (step, Change("left", "pre_turn_deg", "mean", "recovery", 300, end=400))
    )
    assert [damaged_then_healed.part_at("left", "pre_turn_deg", f).mean for f in (250, 350, 400)] == (
        pytest.approx([-10.0, -20.0, -30.0])
    )
    wider = MotionSchedule(BASE, (Change("middle", "advance", "sd", "step", 10, 5.0),))
    assert wider.model_at(10).middle.advance.sd == 5.0 and wider.model_at(10).middle.advance.mean == 20.0


def test_a_schedule_is_a_motion_file_with_its_changes_and_a_bad_change_is_named(tmp_path):
    schedule = MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", 200, -10.0),))
    path = schedule.save(tmp_path / "ageing.json")
    assert load_truth(path) == schedule and as_schedule(str(path)) == schedule
    assert as_schedule(BASE.save(tmp_path / "fixed.json")) is None
    data = json.loads(path.read_text())
    data["changes"][0]["kind"] = "melt"
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(ConfigError, match=r"model\.changes\.0\.kind: must be one of"):
        load_truth(tmp_path / "bad.json")
    with pytest.raises(ConfigError, match=r"^end: a linear change needs an end after its start 5"):
        Change("middle", "advance", "mean", "linear", 5, 1.0)


def test_the_simulator_moves_by_the_robot_as_it_is_at_each_fire():
    """A middle leg that stops advancing at its third fire: the simulator's robot (and so the
    twin's and the lab's) advances twice, then not at all, over episodes too."""
    from lcn_core.sim.env import SwimmerEnv

    seized = MotionSchedule(BASE, (Change("middle", "advance", "mean", "step", 2, 0.0),))
    env = SwimmerEnv(stage=1, reset_mode="clean", model=seized)
    env.reset(seed=0)
    moved = []
    for _ in range(4):
        before = env.pose
        env.step(1)
        moved.append(math.dist(before[:2], env.pose[:2]))
    assert moved[0] > 10 and moved[1] > 10 and moved[2] < 8 and moved[3] < 8
    env.reset(seed=1)  # a new episode: the robot stays as worn as it was
    before = env.pose
    env.step(1)
    assert math.dist(before[:2], env.pose[:2]) < 8 and env.fires == 5


def test_an_unchanging_robot_raises_no_alarm_and_a_damaged_leg_is_named_soon_after():
    from lcn_core.identification.fit import identify

    static = fires_of(MotionSchedule(BASE, ()), 2300, np.random.default_rng(7))
    calm = OnlineEstimator(identify(static[:300]).model)
    for fire in static[300:]:
        calm.observe(fire)
    assert calm.alarms == []

    damaged = MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", 500, -10.0),))
    fires = fires_of(damaged, 900, np.random.default_rng(8))
    watcher = OnlineEstimator(identify(fires[:300]).model)
    for fire in fires[300:]:
        watcher.observe(fire)
    first = watcher.alarms[0]
    assert (first.leg, first.part, first.direction) == ("left", "pre_turn_deg", "up")
    assert 200 <= first.fire <= 300 and abs(first.began - 200) <= 20  # fires counted from the 300th
    assert first.now > first.was + 5 and "left pre_turn_deg changed (up)" in str(first)
    low, high = watcher.snapshot()["legs"]["left"]["pre_turn_deg"]["mean_ci95"]
    assert low < -10.0 + 6 and high > -10.0 - 6  # the estimate followed the leg


def test_the_model_a_re_plan_gets_right_after_an_alarm_has_the_changed_part():
    """A change caught within a few fires leaves the restarted estimate only those few: the
    model a re-plan gets must still carry the changed part's new mean (else it plans for the
    robot as it was, the next alarm comes, and the loop never adapts)."""
    torn = MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", 0, 20.0),))
    watcher = OnlineEstimator(BASE)
    for fire in fires_of(torn, 300, np.random.default_rng(10)):
        if watcher.observe(fire):
            break
    assert watcher.alarms and watcher.estimates["left", "pre_turn_deg"].weight < 5  # caught at once
    left = watcher.current_model().left.pre_turn_deg
    assert left.mean > 0 and left.sd == BASE.left.pre_turn_deg.sd  # the new mean, the old spread
    assert watcher.current_model().right == BASE.right  # what did not change stays as it was


def test_a_kept_snapshot_is_a_model_to_start_from():
    """The registry's snapshot as a motion model: the estimate where enough fires measured a
    part, the model in use's part where too few did."""
    from lcn_core.identification.online import model_from_snapshot

    watcher = OnlineEstimator(BASE)
    for fire in fires_of(MotionSchedule(BASE, ()), 120, np.random.default_rng(11)):
        watcher.observe(fire)
    snapshot = watcher.snapshot()
    model = model_from_snapshot(snapshot, "kept")
    left = snapshot["legs"]["left"]["pre_turn_deg"]
    assert left["weight"] >= 5 and model.left.pre_turn_deg.mean == pytest.approx(left["mean"])
    assert model.left.pre_turn_deg.mean == pytest.approx(-30.0, abs=5.0) and model.name == "kept"
    snapshot["legs"]["right"]["pre_turn_deg"]["weight"] = 1.0  # as if too few fires measured it
    assert model_from_snapshot(snapshot).right.pre_turn_deg == BASE.right.pre_turn_deg
    assert model.left.advance == BASE.left.advance  # no motion stays no motion


def test_a_model_put_in_use_starts_the_detector_afresh():
    damaged = MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", 0, -10.0),))
    watcher = OnlineEstimator(BASE)
    fires = fires_of(damaged, 300, np.random.default_rng(9))
    for fire in fires[:150]:
        watcher.observe(fire)
    assert watcher.alarms
    watcher.use(damaged.model_at(0))  # re-planned on the damaged leg: nothing to alarm about
    raised = len(watcher.alarms)
    for fire in fires[150:]:
        watcher.observe(fire)
    assert len(watcher.alarms) == raised


def test_the_fast_oracle_solves_what_the_dense_reference_solves():
    """Turns by FFT and the advance's quadrature as one sparse operator: the same value tables,
    to rounding (their policies differ only where two legs tie to rounding)."""
    from lcn_core.rl.oracle import Oracle, OracleSpec

    for model in (None, BASE):  # the thesis's stage 4 (uniform turns), and normal parts
        fast = Oracle(OracleSpec(stage=4, horizon=6), model=model)
        dense = Oracle(OracleSpec(stage=4, horizon=6), model=model, fast=False)
        assert np.abs(fast.ceiling_table - dense.ceiling_table).max() < 1e-5  # single precision
        assert np.abs(fast.discounted_value - dense.discounted_value).max() < 1e-5
        assert (fast.policy_tables == dense.policy_tables).mean() > 0.9
        policy_only = Oracle(OracleSpec(stage=4, horizon=6), model=model, ceiling=False)
        assert policy_only.ceiling_table is None
        assert np.abs(policy_only.discounted_value - fast.discounted_value).max() < 1e-6
        assert (policy_only.policy_tables == fast.policy_tables).mean() > 0.999


def test_a_re_plan_for_a_changed_turn_reuses_the_advance_and_solves_the_changed_robot():
    """Building the advance's operator is most of a short solve; a robot whose turn changed
    keeps its advance, so the re-plan reuses the operator, and still plans for the new turn."""
    from lcn_core.rl.oracle import Oracle, OracleSpec

    spec = OracleSpec(stage=4, horizon=6)
    damaged = replace(BASE, left=replace(BASE.left, pre_turn_deg=Distribution.normal(-10.0, 10.0)))
    first, again = Oracle(spec, model=BASE), Oracle(spec, model=damaged)
    assert again.legs[1][1] is first.legs[1][1]  # the middle leg's advance: the same operator
    dense = Oracle(spec, model=damaged, fast=False)
    assert np.abs(again.discounted_value - dense.discounted_value).max() < 1e-5
    assert np.abs(again.discounted_value - first.discounted_value).max() > 0.01


def test_the_adaptive_oracle_re_plans_on_the_estimate_and_swaps_between_steps():
    from lcn_core.rl.adaptive import AdaptiveOracle
    from lcn_core.rl.oracle import OracleSpec

    damaged = MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", 60, -10.0),))
    controller = AdaptiveOracle(BASE, OracleSpec(stage=4, horizon=4), background=True)
    try:
        obs = np.array([[200.0, 30.0, 150.0, 200.0, 0.0, 250.0, 380.0]])
        assert controller.act_at(obs, 0)[0] in (0, 1, 2) and controller.version == 0
        for fire in fires_of(damaged, 300, np.random.default_rng(11)):
            controller.observe(fire)
        eventually(lambda: controller._pending is None or controller._pending[0].done(), what="the re-plan")
        controller.act_at(obs, 0)  # the swap comes between two steps, when the loop asks
        first = controller.swaps[0]
        assert controller.version >= 1 and first.alarms[0].leg == "left"
        assert first.model.left.pre_turn_deg.mean == pytest.approx(-10.0, abs=6.0)
        assert controller.estimator.model is not BASE  # the detector compares with the new plan's robot
    finally:
        controller.close()


@pytest.mark.slow
def test_an_adaptive_closed_loop_notices_the_twins_damaged_leg_and_re_plans(tmp_path):
    """The twin's hidden robot loses most of its left turn after 15 fires; a closed loop with
    the adaptive oracle (planned for the robot as it was) says which leg changed, re-plans on the
    estimate, and the audit log says which plan chose each fire and what each re-plan was for."""
    from tests.serving import dashboard

    damaged = MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", 15, 20.0),))
    truth = damaged.save(tmp_path / "ageing.json")
    settings = {"rig_stage": 4, "rig_truth": truth, "rig_time_scale": 20.0, "viser": False, "run_jobs": False}
    with dashboard(tmp_path, "adaptive-token-0123456789", **settings) as api:
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        assert api.post("/api/rig/arm").status_code == 200
        none_yet = api.get("/api/estimates/latest")
        assert none_yet.status_code == 404 and "no estimate kept yet" in none_yet.text
        launch = {"episodes": 12, "max_steps": 20, "fire_duration_s": 0.01, "frame_period_s": 5.0}
        refused = api.post("/api/rig/runs", json={**launch, "baseline": "greedy", "adaptive": True})
        assert refused.status_code == 422 and "adaptive" in refused.text
        started = api.post(
            "/api/rig/runs", json={**launch, "baseline": "oracle", "adaptive": True, "model": BASE.to_dict()}
        )
        assert started.status_code == 202, started.text
        run_id = started.json()["id"]
        eventually(lambda: api.get(f"/api/runs/{run_id}").json()["status"] != "running", what="the deploy")
        assert api.get(f"/api/runs/{run_id}").json()["status"] == "succeeded"
        audit = api.get("/api/rig/audit", params={"limit": 500}).json()
        page = api.get(f"/api/runs/{run_id}/report").text  # the report lists the alarms and re-plans
        assert "The robot's changes" in page and "left pre_turn_deg up" in page and "plan 1 in use" in page
        assert "The robot's ageing" in page and 'aria-label="left leg: pre_turn_deg"' in page
        kept = api.get(f"/api/runs/{run_id}/estimates").json()["estimates"]  # the registry's snapshots
        history = api.get("/api/estimates", params={"leg": "left", "part": "pre_turn_deg"}).json()
        refused = api.get("/api/estimates", params={"leg": "knee"})
        latest = api.get("/api/estimates/latest").json()  # where the Identify page starts from
        checked = api.post("/api/runs/validate", json={"preset": "thorough", "model": latest["model"]})
    assert checked.status_code == 200, checked.text  # a model training takes as it is
    assert latest["run_id"] == run_id and latest["fires"] == max(e["fire"] for e in kept)
    assert MotionModel.from_dict(latest["model"]).left.pre_turn_deg.mean == pytest.approx(
        latest["legs"]["left"]["pre_turn_deg"]["mean"]
    )
    left = [e for e in kept if (e["leg"], e["part"]) == ("left", "pre_turn_deg")]
    assert history["estimates"] == left  # every run's history of a part: here the one run's
    assert left[0]["in_use"]["mean"] == -30.0 and left[0]["plan"] == 0
    assert left[-1]["plan"] >= 1 and left[-1]["in_use"]["mean"] > 0 and left[-1]["mean"] > 0  # re-planned
    assert [e["fire"] for e in left] == sorted(e["fire"] for e in left)
    assert refused.status_code == 422 and "leg" in refused.text and "left" in refused.text
    changed = [a for a in audit if a["command"] == "robot-changed"]
    replans = [a for a in audit if a["command"] == "re-plan"]
    fires = [a for a in audit if a["command"] == "fire" and "plan" in a["arguments"]]
    assert changed and changed[-1]["arguments"]["leg"] == "left", changed  # newest first: the first
    assert replans and replans[-1]["arguments"]["version"] == 1 and replans[-1]["arguments"]["model"]
    assert {f["arguments"]["plan"] for f in fires} >= {0, 1}  # chosen by the first plan and the re-plan
